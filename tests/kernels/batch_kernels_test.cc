// The batched SIMD kernels against the scalar kernels, candidate for candidate, on every SIMD
// target this machine has and on the portable scalar fallback (each forced in turn): bitwise equal
// coefficients and costs, equal labels on 10^5 random cases per checker.
#include "kernels/batch/batch_kernels.h"

#include <algorithm>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "kernels/convex_obstacle.h"
#include "kernels/feasibility.h"
#include "kernels/planner.h"
#include "kernels/random.h"
#include "scenes/scenarios.h"
#include "tests/kernels/shapes.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

constexpr int kCases = 100000;

class BatchKernels : public ::testing::TestWithParam<int64_t> {
 protected:
  void SetUp() override { ForceSimdTargetForTest(GetParam()); }
  void TearDown() override { ForceSimdTargetForTest(0); }
};

std::string TargetParamName(const ::testing::TestParamInfo<int64_t>& info) {
  return SimdTargetName(info.param);
}

INSTANTIATE_TEST_SUITE_P(EveryTarget, BatchKernels, ::testing::ValuesIn(AvailableSimdTargets()),
                         TargetParamName);

TEST_P(BatchKernels, DispatchUsesTheForcedTarget) {
  EXPECT_EQ(std::string(SimdTargetName()), SimdTargetName(GetParam()));
}

TEST(BatchKernelsTargets, TheScalarFallbackIsAmongTheTargets) {
  const std::vector<int64_t> targets = AvailableSimdTargets();
  std::vector<std::string> names;
  for (int64_t t : targets) names.push_back(SimdTargetName(t));
  EXPECT_TRUE(std::find(names.begin(), names.end(), "EMU128") != names.end() ||
              std::find(names.begin(), names.end(), "SCALAR") != names.end());
  EXPECT_STRNE(SimdTargetName(), "");
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Every combination of free end values (the planner's three and the other five), random values.
TEST_P(BatchKernels, GenerationAndCostAreBitwiseTheScalarOnes) {
  Random rng(11);
  int checked = 0;
  for (int round = 0; round < kCases / kBatchBlock; ++round) {
    const int which = round % 8;
    const VehicleState initial{UniformIn(rng, -4, 4), UniformIn(rng, -4, 4), UniformIn(rng, -4, 4)};
    EndBlock ends;
    ends.count = 1 + static_cast<int>(rng.Next() % kBatchBlock);
    EndState flags;
    flags.free_position.setConstant(which & 4);
    flags.free_velocity.setConstant(which & 2);
    flags.free_acceleration.setConstant(which & 1);
    if (round % 16 >= 8) flags.free_velocity[1] = !flags.free_velocity[1];  // mixed per axis
    ends.SetFlags(flags);
    std::vector<EndState> end(ends.count, flags);
    std::vector<double> T(ends.count);
    for (int i = 0; i < ends.count; ++i) {
      end[i].position = UniformIn(rng, -4, 4);
      end[i].velocity = UniformIn(rng, -4, 4);
      end[i].acceleration = UniformIn(rng, -4, 4);
      T[i] = rng.Uniform(0.05, 5);
      ends.Set(i, end[i], T[i]);
    }
    ends.PadLanes();
    TrajectoryBlock block;
    GenerateBlock(initial, ends, &block);
    double cost[kBatchBlock];
    MinJerkCostBlock(block, cost);
    ASSERT_EQ(block.count, ends.count);
    for (int i = 0; i < ends.count; ++i) {
      const Trajectory expected = MinJerkTrajectory(initial, end[i], T[i]);
      const Trajectory got = block.Get(i);
      for (int k = 0; k < 3; ++k) {
        ASSERT_TRUE(SameBits(got.alpha[k], expected.alpha[k])) << "case " << which << " lane " << i;
        ASSERT_TRUE(SameBits(got.beta[k], expected.beta[k])) << "case " << which << " lane " << i;
        ASSERT_TRUE(SameBits(got.gamma[k], expected.gamma[k])) << "case " << which << " lane " << i;
        ASSERT_TRUE(SameBits(got.initial.position[k], expected.initial.position[k]));
      }
      ASSERT_TRUE(SameBits(got.duration, expected.duration));
      ASSERT_TRUE(SameBits(cost[i], expected.Cost())) << cost[i] << " vs " << expected.Cost();
      ++checked;
    }
  }
  EXPECT_GT(checked, kCases / 3);
}

// Candidates from the papers' distributions and wider ones, so every label occurs.
std::vector<Trajectory> MixedTrajectories(uint64_t seed, int count) {
  Random rng(seed);
  std::vector<Trajectory> out;
  PlanProblem problem;
  while (static_cast<int>(out.size()) < count) {
    switch (out.size() / 100 % 3) {
      case 0:
        out.push_back(DrawRandomSphereTrajectory(rng));
        break;
      case 1:
        DrawScenarioProblem("stopping-prisms", rng, &problem);
        for (int i = 0; i < 100; ++i) out.push_back(DrawCandidate(problem.initial, problem.sampler, rng));
        break;
      default: {
        const VehicleState start{UniformIn(rng, -1, 1), UniformIn(rng, -6, 6), UniformIn(rng, -8, 8)};
        EndState end = EndState::AtRest(UniformIn(rng, -3, 3));
        if (rng.Next() % 2) end.free_acceleration.setConstant(true);
        out.push_back(MinJerkTrajectory(start, end, rng.Uniform(0.01, 3)));
        break;
      }
    }
  }
  out.resize(count);
  return out;
}

TEST_P(BatchKernels, FeasibilityLabelsAreTheScalarLabels) {
  const std::vector<Trajectory> trajs = MixedTrajectories(21, kCases);
  Random rng(22);
  BatchCounters counters;
  int counts[3] = {0, 0, 0};
  for (int start = 0; start < kCases; start += kBatchBlock) {
    const int n = std::min(kBatchBlock, kCases - start);
    TrajectoryBlock block;
    block.Assign(&trajs[start], n);
    VehicleLimits limits;
    if (start / kBatchBlock % 4 == 1) limits.thrust_min = 0;
    if (start / kBatchBlock % 4 == 2) limits.body_rate_max = 5;
    if (start / kBatchBlock % 4 == 3) limits.min_section_time = rng.Uniform(0.001, 0.5);
    const Vec3 gravity = start / kBatchBlock % 5 == 4 ? Vec3(0, 9.81, 0) : Vec3(0, 0, -9.81);
    uint8_t active[kBatchBlock];
    for (int i = 0; i < kBatchBlock; ++i) active[i] = (rng.Next() % 8) != 0;
    Feasibility got[kBatchBlock];
    CheckInputFeasibilityBlock(block, gravity, limits, active, got, &counters);
    for (int i = 0; i < n; ++i) {
      if (!active[i]) continue;
      const Feasibility expected = CheckInputFeasibility(trajs[start + i], gravity, limits);
      ASSERT_EQ(got[i], expected) << "case " << start + i << ": " << ToString(got[i]) << " vs "
                                  << ToString(expected);
      ++counts[static_cast<int>(expected)];
    }
  }
  EXPECT_GT(counts[0], 1000);
  EXPECT_GT(counts[1], 1000);
  EXPECT_LT(counters.FeasibilityFallbackFraction(), 0.5);
  RecordProperty("feasibility_fallback_fraction", std::to_string(counters.FeasibilityFallbackFraction()));
}

// Limits set at a trajectory's own sampled extremes (times 1 + eps, eps from -1e-3 to 1e-3 and
// 0): the bound of a section that holds the extreme then neither passes nor fails down to
// min_section_time, so the recursion ends in UNDECIDED leaves, and the lanes' margins are tested
// where the scalar decisions are closest to the limits. The lanes decide such a candidate
// themselves only when every section on its way down was clear (FeasibilityCodesImpl); each
// label must be the scalar one either way.
TEST_P(BatchKernels, FeasibilityAtTheLimitsIsTheScalarLabel) {
  const std::vector<Trajectory> trajs = MixedTrajectories(31, 20000);
  const Vec3 gravity(0, 0, -9.81);
  const double eps[] = {-1e-3, -1e-6, -1e-9, -1e-12, -1e-15, 0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-3};
  Random rng(32);
  BatchCounters counters;
  int counts[3] = {0, 0, 0};
  for (size_t start = 0; start + kBatchBlock <= trajs.size(); start += kBatchBlock) {
    TrajectoryBlock block;
    block.Assign(&trajs[start], kBatchBlock);
    // One set of limits per block, from its first trajectory's extremes.
    const Trajectory& t0 = trajs[start];
    double f_lo = 1e300, f_hi = 0, rate_hi = 0;
    for (int k = 0; k <= 2000; ++k) {
      const double t = t0.duration * k / 2000;
      const Vec3 f = t0.Acceleration(t) - gravity;
      const double fn = f.norm();
      f_lo = std::min(f_lo, fn);
      f_hi = std::max(f_hi, fn);
      if (fn > 0) rate_hi = std::max(rate_hi, t0.Jerk(t).cross(f).norm() / (fn * fn));
    }
    const double e = eps[rng.Next() % (sizeof eps / sizeof eps[0])];
    VehicleLimits limits;
    limits.min_section_time = rng.Uniform(0.0005, 0.02);
    switch (start / kBatchBlock % 3) {
      case 0: limits.thrust_max = f_hi * (1 + e); limits.thrust_min = 0.5 * f_lo; break;
      case 1: limits.thrust_min = f_lo * (1 + e); limits.thrust_max = 2 * f_hi + 1; break;
      default:
        limits.thrust_min = 0.5 * f_lo;
        limits.thrust_max = 2 * f_hi + 1;
        limits.body_rate_max = std::max(1e-3, rate_hi * (1 + e));
        break;
    }
    Feasibility got[kBatchBlock];
    CheckInputFeasibilityBlock(block, gravity, limits, nullptr, got, &counters);
    for (int i = 0; i < kBatchBlock; ++i) {
      const Feasibility expected = CheckInputFeasibility(trajs[start + i], gravity, limits);
      ASSERT_EQ(got[i], expected) << "case " << start + i << ", eps " << e << ": "
                                  << ToString(got[i]) << " vs " << ToString(expected);
      ++counts[static_cast<int>(expected)];
    }
  }
  EXPECT_GT(counts[static_cast<int>(Feasibility::kUndecided)], 100);
  RecordProperty("undecided", std::to_string(counts[2]));
  RecordProperty("feasibility_fallback_fraction", std::to_string(counters.FeasibilityFallbackFraction()));
}

// Collision labels of one block against `obstacle` compared with the scalar kernel.
void ExpectSameCollisionLabels(const std::vector<Trajectory>& trajs, int start,
                               const ConvexObstacle& obstacle, double radius, double t_min,
                               BatchCounters* counters, int counts[3]) {
  const int n = std::min<int>(kBatchBlock, static_cast<int>(trajs.size()) - start);
  TrajectoryBlock block;
  block.Assign(&trajs[start], n);
  CollisionLabel got[kBatchBlock];
  CheckCollisionBlock(block, obstacle, radius, t_min, nullptr, got, counters);
  for (int i = 0; i < n; ++i) {
    const CollisionLabel expected = CheckCollision(trajs[start + i], obstacle, radius, t_min);
    ASSERT_EQ(got[i], expected) << "case " << start + i << ": " << ToString(got[i]) << " vs "
                                << ToString(expected);
    ++counts[static_cast<int>(expected)];
  }
}

TEST_P(BatchKernels, RandomSphereLabelsAreTheScalarLabels) {
  Random rng(31);
  std::vector<Trajectory> trajs;
  std::vector<ConvexObstacle> spheres;
  for (int i = 0; i < kCases / kBatchBlock; ++i) spheres.push_back(DrawRandomSphereObstacle(rng));
  for (int i = 0; i < kCases; ++i) trajs.push_back(DrawRandomSphereTrajectory(rng));
  BatchCounters counters;
  int counts[3] = {0, 0, 0};
  for (int b = 0; b < kCases / kBatchBlock; ++b) {
    ConvexObstacle sphere = spheres[b];
    if (b % 3 == 1) {  // a thrown ball
      sphere.moving = true;
      sphere.motion[0] = UniformIn(rng, -3, 3);
      sphere.motion[1] = Vec3(0, 0, -4.905);
    }
    const double radius = b % 2 ? 0.0 : rng.Uniform(0, 0.5);
    const double t_min = b % 7 == 6 ? rng.Uniform(0.1, 3) : 0.002;
    ExpectSameCollisionLabels(trajs, b * kBatchBlock, sphere, radius, t_min, &counters, counts);
    if (HasFatalFailure()) return;
  }
  EXPECT_GT(counts[0], 1000);
  EXPECT_GT(counts[1], 1000);
  EXPECT_LT(counters.CollisionFallbackFraction(), 0.5);
  RecordProperty("sphere_fallback_fraction", std::to_string(counters.CollisionFallbackFraction()));
}

TEST_P(BatchKernels, OrientedBoxLabelsAreTheScalarLabels) {
  Random rng(41);
  const std::vector<Trajectory> trajs = MixedTrajectories(42, kCases);
  BatchCounters counters;
  int counts[3] = {0, 0, 0};
  for (int b = 0; b < kCases / kBatchBlock; ++b) {
    const Eigen::Matrix3d R = Eigen::Quaterniond(rng.Uniform(-1, 1), rng.Uniform(-1, 1),
                                                 rng.Uniform(-1, 1), rng.Uniform(-1, 1))
                                  .normalized()
                                  .toRotationMatrix();
    ConvexObstacle box = ConvexObstacle::MakeBox(UniformIn(rng, -3, 3), UniformIn(rng, 0.05, 1.5),
                                                 b % 4 == 0 ? Eigen::Matrix3d::Identity() : R);
    if (b % 5 == 2) {
      box.moving = true;
      box.motion[0] = UniformIn(rng, -2, 2);
    }
    const double radius = b % 2 ? 0.0 : rng.Uniform(0, 0.5);
    ExpectSameCollisionLabels(trajs, b * kBatchBlock, box, radius, 0.002, &counters, counts);
    if (HasFatalFailure()) return;
  }
  EXPECT_GT(counts[0], 1000);
  EXPECT_GT(counts[1], 1000);
  EXPECT_LT(counters.CollisionFallbackFraction(), 0.5);
}

// Adversarial: every lane of a block passes within +-1 cm, down to 1e-9 m, of the inflated surface
// of a sphere or box placed against its first lane's path, with section times down to 1e-6 s, so
// the recursion goes deep, UNDECIDED and COLLIDES leaves meet in one tree (the depth-first order
// decides), many sections need the scalar kernel's step, and some trees outgrow the lanes' depth.
TEST_P(BatchKernels, GrazingLabelsAreTheScalarLabels) {
  Random rng(61);
  BatchCounters counters;
  int counts[3] = {0, 0, 0};
  constexpr int kBlocks = 1500;
  for (int b = 0; b < kBlocks; ++b) {
    const VehicleState start{UniformIn(rng, -1, 1), UniformIn(rng, -6, 6), UniformIn(rng, -8, 8)};
    const EndState end = EndState::AtRest(UniformIn(rng, -3, 3));
    const double T = rng.Uniform(0.2, 3);
    const Vec3 wobble_dir = UniformIn(rng, -1, 1);
    const double wobble = std::pow(10.0, rng.Uniform(-9, -2));
    std::vector<Trajectory> trajs;
    for (int i = 0; i < kBatchBlock; ++i) {
      EndState e = end;
      e.position += (i * wobble) * wobble_dir;
      trajs.push_back(MinJerkTrajectory(start, e, T));
    }
    // Against lane 0 at t*: a direction normal to its velocity there, the surface at gap delta.
    const double t_star = rng.Uniform(0.1, 0.9) * T;
    const Vec3 x = trajs[0].Position(t_star);
    const Vec3 v = trajs[0].Velocity(t_star);
    Vec3 n = v.cross(UniformIn(rng, -1, 1));
    if (n.norm() < 1e-9) n = Vec3::UnitX();
    n.normalize();
    const double radius = b % 2 ? 0.0 : 0.2;
    const double delta = (rng.Next() % 2 ? 1 : -1) * std::pow(10.0, rng.Uniform(-9, -2));
    const double size = rng.Uniform(0.1, 1.5);
    const double gap = size + radius + kContactMargin + delta;
    ConvexObstacle obstacle;
    if (b % 2 == 0) {
      obstacle = ConvexObstacle::MakeSphere(x + gap * n, size);
    } else {
      // A box whose face (third axis) is tangent at x.
      Eigen::Matrix3d R;
      R.col(2) = -n;
      R.col(0) = n.unitOrthogonal();
      R.col(1) = R.col(2).cross(R.col(0));
      obstacle = ConvexObstacle::MakeBox(x + gap * n, Vec3(rng.Uniform(0.1, 2), rng.Uniform(0.1, 2), size), R);
    }
    // Now and then a section time so short that trees outgrow the lanes' depth limit.
    const double t_min = b % 50 == 0 ? 1e-16 : std::pow(10.0, -rng.Uniform(2.7, 6));
    ExpectSameCollisionLabels(trajs, 0, obstacle, radius, t_min, &counters, counts);
    if (HasFatalFailure()) return;
  }
  EXPECT_GT(counts[0], 500);
  EXPECT_GT(counts[1], 500);
  EXPECT_GT(counts[2], 300);
  RecordProperty("grazing_scalar_section_fraction", std::to_string(counters.ScalarSectionFraction()));
}

// The five-prism scene and a mixed scene (boxes, spheres, a cylinder and a polytope, which run the
// scalar kernel per lane), with inactive lanes.
TEST_P(BatchKernels, SceneLabelsAreTheScalarLabels) {
  Random rng(51);
  const std::vector<Trajectory> trajs = MixedTrajectories(52, kCases);
  const ConvexScene prisms = StoppingPrismsScene();
  ConvexScene mixed;
  mixed.obstacles.push_back(ConvexObstacle::MakeSphere(Vec3(1, 0.5, 0), 0.6));
  mixed.obstacles.push_back(ConvexObstacle::MakeBox(Vec3(-1, 0, 1), Vec3(0.3, 2, 0.4)));
  mixed.obstacles.push_back(ConvexObstacle::MakeCylinder(Vec3(0, -2, -1), Vec3(0, 0.2, 1), 0.3, 3));
  const testing::PolytopeSpec spec = testing::RandomPolytope(rng);
  auto polytope = std::make_shared<Polytope>();
  ASSERT_OK(Polytope::Create(spec.normals, spec.offsets, spec.vertices, polytope.get()));
  mixed.obstacles.push_back(ConvexObstacle::MakePolytope(polytope));
  BatchCounters counters;
  int counts[3] = {0, 0, 0};
  for (int start = 0; start < kCases; start += kBatchBlock) {
    const bool use_prisms = start / kBatchBlock % 4 != 3;
    const ConvexScene& scene = use_prisms ? prisms : mixed;
    const int n = std::min(kBatchBlock, kCases - start);
    TrajectoryBlock block;
    block.Assign(&trajs[start], n);
    uint8_t active[kBatchBlock];
    for (int i = 0; i < kBatchBlock; ++i) active[i] = (rng.Next() % 8) != 0;
    const double radius = start / kBatchBlock % 2 ? 0.0 : 0.1;
    CollisionLabel got[kBatchBlock];
    CheckCollisionBlock(block, scene, radius, 0.002, active, got, &counters);
    for (int i = 0; i < n; ++i) {
      if (!active[i]) continue;
      const CollisionLabel expected = CheckCollision(trajs[start + i], scene, radius, 0.002);
      ASSERT_EQ(got[i], expected) << "case " << start + i;
      ++counts[static_cast<int>(expected)];
    }
  }
  EXPECT_GT(counts[0], 1000);
  EXPECT_GT(counts[1], 1000);
}

}  // namespace
}  // namespace rapidplan
