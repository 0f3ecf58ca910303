#include "kernels/feasibility.h"

#include <cmath>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "kernels/random.h"
#include "scenes/scenarios.h"

namespace rapidplan {
namespace {

const Vec3 kGravity(0, 0, -9.81);

// The random-sphere distribution of section 5.4: everything ~ U(-4, 4), T ~ U(0.2, 4).
struct PointCheck {
  double thrust, rate;
};

PointCheck Evaluate(const Trajectory& traj, double t) {
  const Vec3 thrust = traj.Acceleration(t) - kGravity;
  const double f = thrust.norm();
  return {f, traj.Jerk(t).cross(thrust).norm() / (f * f)};
}

bool Violates(const PointCheck& p, const VehicleLimits& limits) {
  return p.thrust < limits.thrust_min || p.thrust > limits.thrust_max ||
         p.rate > limits.body_rate_max;
}

// Dense samples on a dyadic grid (which includes every midpoint the check can split at).
bool AnySampleViolates(const Trajectory& traj, const VehicleLimits& limits, int samples) {
  for (int k = 0; k <= samples; ++k) {
    if (Violates(Evaluate(traj, traj.duration * k / samples), limits)) return true;
  }
  return false;
}

TEST(Feasibility, FeasibleIsNeverContradictedByDenseSampling) {
  Random rng(11);
  const VehicleLimits limits;  // thrust in [5, 30], body rate <= 20, 2 ms sections
  int counts[3] = {0, 0, 0};
  for (int trial = 0; trial < 100000; ++trial) {
    const Trajectory traj = DrawRandomSphereTrajectory(rng);
    const Feasibility f = CheckInputFeasibility(traj, kGravity, limits);
    ++counts[static_cast<int>(f)];
    if (f == Feasibility::kFeasible) {
      ASSERT_FALSE(AnySampleViolates(traj, limits, 512)) << "trial " << trial;
    }
  }
  // The distribution exercises every answer.
  EXPECT_GT(counts[0], 1000);
  EXPECT_GT(counts[1], 1000);
  std::printf("feasible %d infeasible %d undecided %d\n", counts[0], counts[1], counts[2]);
}

TEST(Feasibility, InfeasibleIsConfirmedBySampling) {
  Random rng(12);
  const VehicleLimits limits;
  int infeasible = 0;
  for (int trial = 0; trial < 10000; ++trial) {
    const Trajectory traj = DrawRandomSphereTrajectory(rng);
    if (CheckInputFeasibility(traj, kGravity, limits) != Feasibility::kInfeasible) continue;
    ++infeasible;
    ASSERT_TRUE(AnySampleViolates(traj, limits, 1 << 12)) << "trial " << trial;
  }
  EXPECT_GT(infeasible, 100);
}

TEST(Feasibility, TighterAndLooserLimits) {
  Random rng(13);
  for (int trial = 0; trial < 20000; ++trial) {
    VehicleLimits limits;
    limits.thrust_min = rng.Uniform(0, 9);
    limits.thrust_max = limits.thrust_min + rng.Uniform(0.5, 40);
    limits.body_rate_max = rng.Uniform(0.5, 40);
    limits.min_section_time = rng.Uniform(0.001, 0.05);
    const Trajectory traj = DrawRandomSphereTrajectory(rng);
    if (CheckInputFeasibility(traj, kGravity, limits) == Feasibility::kFeasible) {
      ASSERT_FALSE(AnySampleViolates(traj, limits, 512)) << "trial " << trial;
    }
  }
}

TEST(Feasibility, HoverIsFeasibleAndFreeFallIsNot) {
  Trajectory hover;
  hover.duration = 2;
  EXPECT_EQ(CheckInputFeasibility(hover, kGravity, VehicleLimits{}), Feasibility::kFeasible);
  Trajectory fall;
  fall.duration = 2;
  fall.initial.acceleration = kGravity;  // zero thrust
  EXPECT_EQ(CheckInputFeasibility(fall, kGravity, VehicleLimits{}), Feasibility::kInfeasible);
}

TEST(Feasibility, ViolationOnlyInsideTheTrajectoryIsFound) {
  // Starts and ends hovering but the thrust peaks mid-way: the end points alone would pass.
  const VehicleState start{Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
  const Trajectory traj = MinJerkTrajectory(start, EndState::AtRest(Vec3(0, 0, 3)), 0.8);
  VehicleLimits limits;
  limits.thrust_max = 30;
  ASSERT_TRUE(AnySampleViolates(traj, limits, 4096));
  EXPECT_EQ(CheckInputFeasibility(traj, kGravity, limits), Feasibility::kInfeasible);
}

bool AnySampleOutside(const Trajectory& traj, const OrientedBox& box, int samples) {
  for (int k = 0; k <= samples; ++k) {
    const Vec3 p_B = box.R_WB.transpose() * (traj.Position(traj.duration * k / samples) - box.center);
    if ((p_B.cwiseAbs() - box.half_extents).maxCoeff() > 0) return true;
  }
  return false;
}

TEST(PositionBox, AgreesWithDenseSampling) {
  Random rng(14);
  int inside = 0, outside = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const Trajectory traj = DrawRandomSphereTrajectory(rng);
    OrientedBox box;
    box.center = UniformIn(rng, -1, 1);
    box.half_extents = UniformIn(rng, 2, 8);
    box.R_WB = Eigen::Quaterniond(Eigen::Vector4d::Random().normalized()).toRotationMatrix();
    if (trial % 2) box.R_WB.setIdentity();
    const bool stays = StaysInBox(traj, box, 0);
    const bool sampled_outside = AnySampleOutside(traj, box, 2000);
    if (stays) {
      ++inside;
      ASSERT_FALSE(sampled_outside) << "trial " << trial;
    } else {
      ++outside;
      // Misses by sampling are possible only for excursions thinner than the grid.
      if (!sampled_outside) ASSERT_TRUE(AnySampleOutside(traj, box, 200000)) << "trial " << trial;
    }
  }
  EXPECT_GT(inside, 1000);
  EXPECT_GT(outside, 1000);
}

TEST(PositionBox, MarginShrinksTheBox) {
  Trajectory still;
  still.duration = 1;
  still.initial.position = Vec3(0.95, 0, 0);
  OrientedBox box;
  box.half_extents = Vec3::Ones();
  EXPECT_TRUE(StaysInBox(still, box, 0.0));
  EXPECT_FALSE(StaysInBox(still, box, 0.1));
}

}  // namespace
}  // namespace rapidplan
