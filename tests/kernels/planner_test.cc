#include "kernels/planner.h"

#include <limits>

#include <gtest/gtest.h>

#include "kernels/feasibility.h"
#include "scenes/scenarios.h"

namespace rapidplan {
namespace {

PlanProblem StoppingProblem(uint64_t seed, uint64_t candidates) {
  Random rng(seed);
  PlanProblem problem;
  EXPECT_TRUE(DrawScenarioProblem("stopping-prisms", rng, &problem));
  problem.budget.max_candidates = candidates;
  problem.budget.time_ms = 0;
  return problem;
}

void ExpectSameTrajectory(const Trajectory& a, const Trajectory& b) {
  EXPECT_EQ(a.alpha, b.alpha);
  EXPECT_EQ(a.beta, b.beta);
  EXPECT_EQ(a.gamma, b.gamma);
  EXPECT_EQ(a.duration, b.duration);
}

TEST(Planner, SameSeedAndCountGiveTheSameAnswer) {
  const PlanProblem problem = StoppingProblem(5, 1000);
  const PlanResult first = Plan(problem);
  const PlanResult second = Plan(problem);
  ASSERT_TRUE(first.found);
  EXPECT_EQ(first.stats.candidates, 1000u);
  EXPECT_EQ(first.found, second.found);
  EXPECT_EQ(first.cost, second.cost);
  ExpectSameTrajectory(first.best, second.best);
}

// The planner's answer is the cheapest candidate that passes every test, whatever order its
// blocks evaluate the stages in: compare with a one-candidate-at-a-time search over the same draws.
TEST(Planner, ReturnsTheCheapestAcceptableCandidate) {
  for (uint64_t seed = 1; seed <= 40; ++seed) {
    PlanProblem problem = StoppingProblem(seed, 333);
    if (seed % 2) {  // also exercise the room bounds
      problem.scene.has_bounds = true;
      problem.scene.bounds.half_extents = Vec3(2.4, 2.0, 1.5);
    }
    const PlanResult result = Plan(problem);

    Random rng(problem.budget.seed);
    double best_cost = std::numeric_limits<double>::infinity();
    Trajectory best;
    for (int i = 0; i < 333; ++i) {
      const Trajectory c = DrawCandidate(problem.initial, problem.sampler, rng);
      const double cost = problem.cost.Evaluate(c);
      if (!(cost < best_cost)) continue;
      if (CheckInputFeasibility(c, problem.gravity, problem.limits) != Feasibility::kFeasible) continue;
      if (problem.scene.has_bounds && !StaysInBox(c, problem.scene.bounds, problem.limits.radius)) continue;
      if (CheckCollision(c, problem.scene, problem.limits.radius, problem.limits.min_section_time) !=
          CollisionLabel::kFree) {
        continue;
      }
      best_cost = cost;
      best = c;
    }
    ASSERT_EQ(result.found, best_cost < std::numeric_limits<double>::infinity()) << "seed " << seed;
    if (result.found) {
      EXPECT_EQ(result.cost, best_cost) << "seed " << seed;
      ExpectSameTrajectory(result.best, best);
    }
  }
}

TEST(Planner, StatisticsAccountForEveryCandidate) {
  const PlanResult r = Plan(StoppingProblem(9, 5000));
  const PlanStats& s = r.stats;
  EXPECT_EQ(s.candidates, s.rejected_by_cost + s.infeasible + s.feasibility_undecided +
                              s.out_of_bounds + s.colliding + s.collision_undecided +
                              s.collision_free);
  EXPECT_GT(s.collision_free, 0u);
  EXPECT_GT(s.colliding, 0u);
  EXPECT_GE(s.time_ms, s.generate_ms);
}

TEST(Planner, TimeBudgetStops) {
  PlanProblem problem = StoppingProblem(3, 0);
  problem.budget.time_ms = 5;
  const PlanResult r = Plan(problem);
  EXPECT_GT(r.stats.candidates, 0u);
  EXPECT_GE(r.stats.time_ms, 5.0);
}

TEST(Planner, ShouldStopIsHonoured) {
  PlanProblem problem = StoppingProblem(3, 0);
  problem.budget.time_ms = 60000;
  int polls = 0;
  const PlanResult r = Plan(problem, [&] { return ++polls >= 3; });
  EXPECT_EQ(polls, 3);  // stopped at the third poll, long before the 60 s budget
  EXPECT_GT(r.stats.candidates, 0u);
  EXPECT_LT(r.stats.time_ms, 30000);
}

TEST(Planner, NoAcceptableCandidateIsReported) {
  PlanProblem problem = StoppingProblem(3, 200);
  // Every end position inside one big obstacle.
  problem.scene.obstacles.push_back(ConvexObstacle::MakeSphere(Vec3::Zero(), 10));
  const PlanResult r = Plan(problem);
  EXPECT_FALSE(r.found);
  EXPECT_EQ(r.stats.collision_free, 0u);
}

TEST(Planner, CostsRankAsDocumented) {
  Trajectory forward;
  forward.duration = 2;
  forward.initial.velocity = Vec3(1, 0, 0);
  CostFunction explore;
  explore.kind = CostFunction::Kind::kExploration;
  explore.direction = Vec3(1, 0, 0);
  EXPECT_DOUBLE_EQ(explore.Evaluate(forward), -1.0);  // 1 m/s of progress along +x
  CostFunction goal;
  goal.kind = CostFunction::Kind::kGoalDistance;
  goal.goal = Vec3(2, 0, 1);
  EXPECT_DOUBLE_EQ(goal.Evaluate(forward), 1.0);
}

}  // namespace
}  // namespace rapidplan
