// The planner on its batched path against its scalar reference path: the same result, bitwise,
// and the same statistics, for fixed seeds and candidate counts, on every scenario kind (convex
// scenes batched in lanes, the forest through the broad phase, depth images) and every SIMD target.
#include <cstring>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "kernels/batch/batch_kernels.h"
#include "kernels/planner.h"
#include "scenes/scenarios.h"

namespace rapidplan {
namespace {

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void ExpectSameResult(const PlanResult& a, const PlanResult& b, const std::string& what) {
  ASSERT_EQ(a.found, b.found) << what;
  EXPECT_TRUE(SameBits(a.cost, b.cost)) << what << ": " << a.cost << " vs " << b.cost;
  for (int k = 0; k < 3; ++k) {
    EXPECT_TRUE(SameBits(a.best.alpha[k], b.best.alpha[k])) << what;
    EXPECT_TRUE(SameBits(a.best.beta[k], b.best.beta[k])) << what;
    EXPECT_TRUE(SameBits(a.best.gamma[k], b.best.gamma[k])) << what;
  }
  EXPECT_TRUE(SameBits(a.best.duration, b.best.duration)) << what;
}

void ExpectSameStats(const PlanStats& a, const PlanStats& b, const std::string& what) {
  EXPECT_EQ(a.candidates, b.candidates) << what;
  EXPECT_EQ(a.rejected_by_cost, b.rejected_by_cost) << what;
  EXPECT_EQ(a.infeasible, b.infeasible) << what;
  EXPECT_EQ(a.feasibility_undecided, b.feasibility_undecided) << what;
  EXPECT_EQ(a.out_of_bounds, b.out_of_bounds) << what;
  EXPECT_EQ(a.colliding, b.colliding) << what;
  EXPECT_EQ(a.collision_undecided, b.collision_undecided) << what;
  EXPECT_EQ(a.collision_free, b.collision_free) << what;
}

PlanProblem Problem(const std::string& scenario, uint64_t seed, uint64_t candidates) {
  Random rng(seed);
  PlanProblem problem;
  EXPECT_TRUE(DrawScenarioProblem(scenario, rng, &problem));
  problem.budget.max_candidates = candidates;
  problem.budget.time_ms = 0;
  problem.budget.seed = seed;
  return problem;
}

class BatchPlanner : public ::testing::TestWithParam<int64_t> {
 protected:
  void SetUp() override { ForceSimdTargetForTest(GetParam()); }
  void TearDown() override { ForceSimdTargetForTest(0); }
};

INSTANTIATE_TEST_SUITE_P(EveryTarget, BatchPlanner, ::testing::ValuesIn(AvailableSimdTargets()),
                         [](const ::testing::TestParamInfo<int64_t>& info) {
                           return SimdTargetName(info.param);
                         });

TEST_P(BatchPlanner, BatchedPathGivesTheScalarPathsResultAndStatistics) {
  int found = 0;
  uint64_t collision_checks = 0;
  for (const char* scenario : {"stopping-prisms", "random-sphere", "forest", "rappids-160x120"}) {
    const int problems = std::string(scenario) == "rappids-160x120" ? 2 : 8;
    for (int seed = 1; seed <= problems; ++seed) {
      PlanProblem problem = Problem(scenario, seed, seed % 2 ? 1000 : 237);
      if (seed == 3) problem.cost.kind = CostFunction::Kind::kGoalDistance;
      problem.use_scalar_path = true;
      const PlanResult scalar = Plan(problem);
      problem.use_scalar_path = false;
      const PlanResult batched = Plan(problem);
      const std::string what = std::string(scenario) + " seed " + std::to_string(seed);
      ExpectSameResult(scalar, batched, what);
      ExpectSameStats(scalar.stats, batched.stats, what);
      EXPECT_EQ(scalar.stats.simd_target, "scalar");
      EXPECT_EQ(batched.stats.simd_target, SimdTargetName(GetParam()));
      EXPECT_EQ(batched.stats.candidates, problem.budget.max_candidates);
      found += batched.found;
      collision_checks += batched.stats.colliding + batched.stats.collision_free;
    }
  }
  EXPECT_GT(found, 20);
  EXPECT_GT(collision_checks, 200u);
}

TEST(BatchPlannerDefaults, TheBatchedPathIsTheDefault) {
  const PlanProblem problem = Problem("stopping-prisms", 4, 100);
  EXPECT_FALSE(problem.use_scalar_path);
  EXPECT_EQ(Plan(problem).stats.simd_target, SimdTargetName());
}

}  // namespace
}  // namespace rapidplan

namespace rapidplan {
namespace {

// The result for a fixed seed and candidate count is the same on 1, 2 and 3 threads, on both
// paths (the statistics may differ: what a thread rejects by cost depends on the others).
TEST(BatchPlannerThreads, ResultDoesNotDependOnTheThreadCount) {
  int found = 0;
  for (const char* scenario : {"stopping-prisms", "random-sphere", "forest"}) {
    for (int seed = 1; seed <= 6; ++seed) {
      PlanProblem problem = Problem(scenario, seed, seed % 2 ? 3000 : 1117);
      const PlanResult one = Plan(problem);
      found += one.found;
      for (int threads : {2, 3}) {
        for (bool scalar : {false, true}) {
          problem.threads = threads;
          problem.use_scalar_path = scalar;
          const PlanResult many = Plan(problem);
          const std::string what = std::string(scenario) + " seed " + std::to_string(seed) +
                                   " threads " + std::to_string(threads) +
                                   (scalar ? " scalar" : " batched");
          ExpectSameResult(one, many, what);
          EXPECT_EQ(many.stats.candidates, problem.budget.max_candidates) << what;
          EXPECT_EQ(many.stats.threads, static_cast<uint32_t>(threads)) << what;
        }
      }
    }
  }
  EXPECT_GT(found, 10);
}

// Many rounds (a round is 512 candidates per thread), drawn while the last one is evaluated.
TEST(BatchPlannerThreads, LargeBudgetsDoNotDependOnTheThreadCount) {
  for (const char* scenario : {"stopping-prisms", "random-sphere", "forest"}) {
    PlanProblem problem = Problem(scenario, 21, 40000 + 7);
    const PlanResult one = Plan(problem);
    for (int threads : {2, 3}) {
      problem.threads = threads;
      const PlanResult many = Plan(problem);
      const std::string what = std::string(scenario) + " threads " + std::to_string(threads);
      ExpectSameResult(one, many, what);
      EXPECT_EQ(many.stats.candidates, problem.budget.max_candidates) << what;
    }
  }
}

// should_stop stops a team, and only the calling thread calls it (a caller's test need not be
// thread-safe).
TEST(BatchPlannerThreads, ShouldStopStopsTheTeamFromTheCallingThread) {
  PlanProblem problem = Problem("stopping-prisms", 9, 100000000);
  problem.threads = 2;
  const std::thread::id caller = std::this_thread::get_id();
  bool other_thread = false;
  int calls = 0;
  const PlanResult r = Plan(problem, [&] {
    other_thread |= std::this_thread::get_id() != caller;
    return ++calls > 20;
  });
  EXPECT_FALSE(other_thread);
  EXPECT_GT(r.stats.candidates, 0u);
  EXPECT_LT(r.stats.candidates, problem.budget.max_candidates);
}

TEST(BatchPlannerThreads, TimeBudgetStopsEveryThread) {
  PlanProblem problem = Problem("stopping-prisms", 9, 0);
  problem.budget.time_ms = 5;
  problem.threads = 2;
  const PlanResult r = Plan(problem);
  EXPECT_GT(r.stats.candidates, 0u);
}

}  // namespace
}  // namespace rapidplan
