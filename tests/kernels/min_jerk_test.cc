#include "kernels/min_jerk.h"

#include <cmath>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "kernels/random.h"

namespace rapidplan {
namespace {

EndState DrawEnd(Random& rng, int free_mask_per_axis[3]) {
  EndState end;
  end.position = UniformIn(rng, -4, 4);
  end.velocity = UniformIn(rng, -4, 4);
  end.acceleration = UniformIn(rng, -4, 4);
  for (int i = 0; i < 3; ++i) {
    end.free_position[i] = free_mask_per_axis[i] & 4;
    end.free_velocity[i] = free_mask_per_axis[i] & 2;
    end.free_acceleration[i] = free_mask_per_axis[i] & 1;
  }
  return end;
}

// Mean squared jerk by composite Simpson's rule.
double NumericalCost(const Trajectory& traj) {
  const int n = 2000;
  const double h = traj.duration / n;
  double sum = 0;
  for (int k = 0; k <= n; ++k) {
    const double w = (k == 0 || k == n) ? 1 : (k % 2 ? 4 : 2);
    sum += w * traj.Jerk(k * h).squaredNorm();
  }
  return sum * h / 3 / traj.duration;
}

TEST(MinJerk, MeetsBoundaryConditionsForEveryFreeCombination) {
  Random rng(1);
  for (int trial = 0; trial < 20000; ++trial) {
    int mask[3] = {int(rng.Next() % 8), int(rng.Next() % 8), int(rng.Next() % 8)};
    const VehicleState start{UniformIn(rng, -4, 4), UniformIn(rng, -4, 4), UniformIn(rng, -4, 4)};
    const EndState end = DrawEnd(rng, mask);
    const double T = rng.Uniform(0.2, 4);
    const Trajectory traj = MinJerkTrajectory(start, end, T);
    ASSERT_LT((traj.Position(0) - start.position).norm(), 1e-12);
    ASSERT_LT((traj.Velocity(0) - start.velocity).norm(), 1e-12);
    ASSERT_LT((traj.Acceleration(0) - start.acceleration).norm(), 1e-12);
    const Vec3 p = traj.Position(T), v = traj.Velocity(T), a = traj.Acceleration(T), j = traj.Jerk(T);
    for (int i = 0; i < 3; ++i) {
      if (end.free_position[i]) EXPECT_EQ(traj.alpha[i], 0.0);
      else ASSERT_NEAR(p[i], end.position[i], 1e-9) << "trial " << trial << " axis " << i;
      if (end.free_velocity[i]) ASSERT_NEAR(traj.alpha[i] * T + traj.beta[i], 0, 1e-9);
      else ASSERT_NEAR(v[i], end.velocity[i], 1e-9) << "trial " << trial << " axis " << i;
      if (end.free_acceleration[i]) ASSERT_NEAR(j[i], 0, 1e-9);
      else ASSERT_NEAR(a[i], end.acceleration[i], 1e-9) << "trial " << trial << " axis " << i;
    }
  }
}

TEST(MinJerk, ClosedFormMatchesGenericLinearSolve) {
  Random rng(2);
  for (int trial = 0; trial < 5000; ++trial) {
    int mask[3] = {int(rng.Next() % 8), int(rng.Next() % 8), int(rng.Next() % 8)};
    const VehicleState start{UniformIn(rng, -4, 4), UniformIn(rng, -4, 4), UniformIn(rng, -4, 4)};
    const EndState end = DrawEnd(rng, mask);
    const double T = rng.Uniform(0.2, 4);
    const Trajectory traj = MinJerkTrajectory(start, end, T);
    for (int i = 0; i < 3; ++i) {
      const double dp = end.position[i] - start.position[i] - start.velocity[i] * T -
                        start.acceleration[i] * T * T / 2;
      const double dv = end.velocity[i] - start.velocity[i] - start.acceleration[i] * T;
      const double da = end.acceleration[i] - start.acceleration[i];
      // Rows: the end condition or, for a free value, its optimality condition.
      const Eigen::RowVector3d p_row(std::pow(T, 5) / 120, std::pow(T, 4) / 24, std::pow(T, 3) / 6);
      const Eigen::RowVector3d v_row(std::pow(T, 4) / 24, std::pow(T, 3) / 6, T * T / 2);
      const Eigen::RowVector3d a_row(std::pow(T, 3) / 6, T * T / 2, T);
      Eigen::Matrix3d A;
      Eigen::Vector3d b;
      A.row(0) = end.free_position[i] ? Eigen::RowVector3d(1, 0, 0) : p_row;
      b[0] = end.free_position[i] ? 0 : dp;
      A.row(1) = end.free_velocity[i] ? Eigen::RowVector3d(T, 1, 0) : v_row;
      b[1] = end.free_velocity[i] ? 0 : dv;
      A.row(2) = end.free_acceleration[i] ? Eigen::RowVector3d(T * T / 2, T, 1) : a_row;
      b[2] = end.free_acceleration[i] ? 0 : da;
      const Eigen::Vector3d x = A.fullPivLu().solve(b);
      const double scale = 1 + x.norm();
      ASSERT_NEAR(traj.alpha[i], x[0], 1e-8 * scale);
      ASSERT_NEAR(traj.beta[i], x[1], 1e-8 * scale);
      ASSERT_NEAR(traj.gamma[i], x[2], 1e-8 * scale);
    }
  }
}

TEST(MinJerk, CostEqualsNumericalIntegration) {
  Random rng(3);
  for (int trial = 0; trial < 2000; ++trial) {
    int mask[3] = {int(rng.Next() % 8), int(rng.Next() % 8), int(rng.Next() % 8)};
    const VehicleState start{UniformIn(rng, -4, 4), UniformIn(rng, -4, 4), UniformIn(rng, -4, 4)};
    const Trajectory traj = MinJerkTrajectory(start, DrawEnd(rng, mask), rng.Uniform(0.2, 4));
    const double numerical = NumericalCost(traj);
    ASSERT_NEAR(traj.Cost(), numerical, 1e-8 * (1 + numerical)) << "trial " << trial;
  }
}

// A free end value is the cost-optimal one: fixing it to anything else never costs less.
TEST(MinJerk, PerturbingAFreeEndValueNeverLowersTheCost) {
  Random rng(4);
  for (int trial = 0; trial < 20000; ++trial) {
    int mask[3] = {int(rng.Next() % 8), int(rng.Next() % 8), int(rng.Next() % 8)};
    const VehicleState start{UniformIn(rng, -4, 4), UniformIn(rng, -4, 4), UniformIn(rng, -4, 4)};
    const EndState end = DrawEnd(rng, mask);
    const double T = rng.Uniform(0.2, 4);
    const Trajectory optimum = MinJerkTrajectory(start, end, T);
    // Fix every free value at the optimum's own end value, then perturb one of them.
    EndState fixed = end;
    fixed.position = optimum.Position(T);
    fixed.velocity = optimum.Velocity(T);
    fixed.acceleration = optimum.Acceleration(T);
    fixed.free_position.setConstant(false);
    fixed.free_velocity.setConstant(false);
    fixed.free_acceleration.setConstant(false);
    ASSERT_NEAR(MinJerkTrajectory(start, fixed, T).Cost(), optimum.Cost(),
                1e-7 * (1 + optimum.Cost()));
    const int axis = int(rng.Next() % 3);
    const double delta = rng.Uniform(-1, 1) * std::pow(10.0, -int(rng.Next() % 6));
    if (end.free_position[axis]) fixed.position[axis] += delta;
    else if (end.free_velocity[axis]) fixed.velocity[axis] += delta;
    else if (end.free_acceleration[axis]) fixed.acceleration[axis] += delta;
    else continue;
    EXPECT_GE(MinJerkTrajectory(start, fixed, T).Cost(), optimum.Cost() * (1 - 1e-12) - 1e-12)
        << "trial " << trial;
  }
}

TEST(MinJerk, AtRestEndsAtRest) {
  const VehicleState start{Vec3(-2.5, 0, 0), Vec3(5, 1, -1), Vec3(7, 0, 1)};
  const Trajectory traj = MinJerkTrajectory(start, EndState::AtRest(Vec3(1, 2, 0)), 1.2);
  EXPECT_LT((traj.Position(1.2) - Vec3(1, 2, 0)).norm(), 1e-12);
  EXPECT_LT(traj.Velocity(1.2).norm(), 1e-12);
  EXPECT_LT(traj.Acceleration(1.2).norm(), 1e-12);
}

}  // namespace
}  // namespace rapidplan
