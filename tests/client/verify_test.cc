// The load test's verifier fed right and wrong answers: each wrong one must be caught under its
// kind, and right ones (the kernels' own planner on the scenarios) must pass.
#include "client/verify.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include <gtest/gtest.h>

#include "kernels/planner.h"
#include "kernels/random.h"
#include "scenes/scenarios.h"

namespace rapidplan {
namespace {

bool Has(const std::vector<Violation>& v, const std::string& kind) {
  return std::any_of(v.begin(), v.end(), [&](const Violation& x) { return x.kind == kind; });
}

std::string Kinds(const std::vector<Violation>& v) {
  std::string out;
  for (const Violation& x : v) out += x.kind + ": " + x.detail + "\n";
  return out;
}

// A problem of the scenario and the planner's own answer, for the first of kSeedsTried seeds from
// `seed` that finds one; a failure (not a hang) when none does.
constexpr uint64_t kSeedsTried = 50;
void PlannedAnswer(const std::string& scenario, uint64_t seed, PlanProblem* problem,
                   Trajectory* answer) {
  for (uint64_t s = seed; s < seed + kSeedsTried; ++s) {
    Random rng(s);
    ASSERT_TRUE(DrawScenarioProblem(scenario, rng, problem));
    const PlanResult result = Plan(*problem);
    if (result.found) {
      *answer = result.best;
      return;
    }
  }
  FAIL() << scenario << ": no plan found for seeds " << seed << " to " << seed + kSeedsTried - 1;
}

TEST(VerifyPlanAnswer, ThePlannersAnswersPassOnEveryScenario) {
  for (const std::string& scenario : ScenarioNames()) {
    for (uint64_t seed = 1; seed <= 3; ++seed) {
      PlanProblem problem;
      Trajectory answer;
      PlannedAnswer(scenario, seed * 100, &problem, &answer);
      const std::vector<Violation> v = VerifyPlanAnswer(problem, answer);
      EXPECT_TRUE(v.empty()) << scenario << " seed " << seed << ":\n" << Kinds(v);
    }
  }
}

TEST(VerifyPlanAnswer, CatchesATrajectoryThroughAnObstacle) {
  PlanProblem problem;
  Trajectory answer;
  PlannedAnswer("stopping-prisms", 1, &problem, &answer);
  // Come to rest inside the middle prism (centre (0.25, 0, 0)), from the request's own state.
  const Trajectory through =
      MinJerkTrajectory(problem.initial, EndState::AtRest(Vec3(0.25, 0, 0)), 1.5);
  const std::vector<Violation> v = VerifyPlanAnswer(problem, through);
  EXPECT_TRUE(Has(v, "collision")) << Kinds(v);
  EXPECT_FALSE(Has(v, "initial_state")) << Kinds(v);
  EXPECT_FALSE(Has(v, "end_condition")) << Kinds(v);
}

TEST(VerifyPlanAnswer, CatchesBrokenBoundaryConditions) {
  PlanProblem problem;
  Trajectory answer;
  PlannedAnswer("stopping-prisms", 1, &problem, &answer);
  Trajectory moved = answer;
  moved.initial.position.y() += 0.01;
  EXPECT_TRUE(Has(VerifyPlanAnswer(problem, moved), "initial_state"));
  Trajectory faster = answer;
  faster.initial.velocity.x() += 0.5;
  EXPECT_TRUE(Has(VerifyPlanAnswer(problem, faster), "initial_state"));

  // Not at rest at the end: the same end position reached with a velocity left over.
  EndState moving = EndState::AtRest(answer.Position(answer.duration));
  moving.velocity = Vec3(0.5, 0, 0);
  const Trajectory not_at_rest = MinJerkTrajectory(problem.initial, moving, answer.duration);
  EXPECT_TRUE(Has(VerifyPlanAnswer(problem, not_at_rest), "end_condition"));

  // Ending outside the sampler's box, and lasting longer than the sampler allows.
  const Trajectory outside =
      MinJerkTrajectory(problem.initial, EndState::AtRest(Vec3(2.4, 0, 2.6)), 1.5);
  EXPECT_TRUE(Has(VerifyPlanAnswer(problem, outside), "end_condition"));
  const Trajectory slow = MinJerkTrajectory(problem.initial, EndState::AtRest(Vec3(2, 0, 0)), 2.5);
  EXPECT_TRUE(Has(VerifyPlanAnswer(problem, slow), "duration"));
}

TEST(VerifyPlanAnswer, CatchesThrustAndBodyRateOutOfLimits) {
  PlanProblem problem;
  Trajectory answer;
  PlannedAnswer("stopping-prisms", 1, &problem, &answer);
  // A hard stop: from 2..8 m/s to rest within 1 cm in 0.5 s needs far more than 30 m/s^2.
  const Trajectory hard = MinJerkTrajectory(
      problem.initial, EndState::AtRest(problem.initial.position + Vec3(0.01, 0, 0)), 0.5);
  const std::vector<Violation> v = VerifyPlanAnswer(problem, hard);
  EXPECT_TRUE(Has(v, "input_limits")) << Kinds(v);
  EXPECT_FALSE(Has(v, "initial_state")) << Kinds(v);

  // The same answer against a vehicle that cannot hover (thrust_max below g).
  PlanProblem weak = problem;
  weak.limits.thrust_max = 6;
  EXPECT_TRUE(Has(VerifyPlanAnswer(weak, answer), "input_limits"));
  // And one that turns slowly.
  PlanProblem stiff = problem;
  stiff.limits.body_rate_max = 0.01;
  EXPECT_TRUE(Has(VerifyPlanAnswer(stiff, answer), "input_limits"));
}

TEST(VerifyPlanAnswer, CatchesATrajectoryLeavingTheFieldOfView) {
  PlanProblem problem;
  Trajectory answer;
  PlannedAnswer("rappids-160x120", 1, &problem, &answer);
  ASSERT_TRUE(problem.depth.has_value());
  // To rest 3 m to the side of the camera at 1.5 m depth: outside the ~80 deg field of view.
  const Trajectory sideways = MinJerkTrajectory(
      problem.initial, EndState::AtRest(problem.initial.position + Vec3(3, 0, 1.5)), 2.5);
  const std::vector<Violation> v = VerifyPlanAnswer(problem, sideways);
  EXPECT_TRUE(Has(v, "left_field_of_view")) << Kinds(v);
  EXPECT_TRUE(Has(v, "end_condition")) << Kinds(v);  // its end does not project into the image
  EXPECT_FALSE(Has(v, "collision")) << Kinds(v);     // counted once, as leaving the view
}

TEST(VerifyPlanAnswer, CatchesADepthTrajectoryThroughAStrip) {
  // Find a problem whose image has a strip, then fly straight through a strip pixel to rest
  // behind it (the depth scene's ground truth: behind a surface is unknown).
  PlanProblem problem;
  Trajectory answer;
  PlannedAnswer("rappids-160x120", 1, &problem, &answer);
  const DepthImage& image = *problem.depth->image;
  // The strip pixel nearest the image centre.
  int col = -1, row = -1;
  double best = 1e300;
  for (int r = 0; r < image.height(); ++r) {
    for (int c = 0; c < image.width(); ++c) {
      const double d = std::hypot(c - image.width() / 2.0, r - image.height() / 2.0);
      if (image.OccupiedFrom(c, r) < 3.0 && d < best) {
        best = d;
        col = c;
        row = r;
      }
    }
  }
  ASSERT_GE(col, 0) << "no strip in the image";
  const double depth = image.OccupiedFrom(col, row);
  const Vec3 behind = image.Deproject(col, row, std::min(depth + 0.5, 2.99));
  const Trajectory through = MinJerkTrajectory(
      problem.initial, EndState::AtRest(problem.initial.position + behind), 2.5);
  const std::vector<Violation> v = VerifyPlanAnswer(problem, through);
  EXPECT_TRUE(Has(v, "collision")) << Kinds(v);
  EXPECT_FALSE(Has(v, "left_field_of_view")) << Kinds(v);
}

TEST(Verifier, CountsEveryKindOffThePool) {
  PlanProblem problem;
  Trajectory answer;
  PlannedAnswer("stopping-prisms", 1, &problem, &answer);
  auto shared = std::make_shared<const PlanProblem>(problem);
  Verifier verifier(2, 1000);
  verifier.Submit(shared, answer);
  verifier.Submit(shared, answer);
  verifier.Submit(shared, MinJerkTrajectory(problem.initial, EndState::AtRest(Vec3(0.25, 0, 0)), 1.5));
  Trajectory moved = answer;
  moved.initial.position.y() += 0.01;
  verifier.Submit(shared, moved);
  const VerificationSummary s = verifier.Finish();
  EXPECT_EQ(s.submitted, 4u);
  EXPECT_EQ(s.checked, 4u);
  EXPECT_EQ(s.skipped_queue_full, 0u);
  EXPECT_EQ(s.failed_answers, 2u);
  EXPECT_EQ(s.violations.at("collision"), 1u);
  EXPECT_GE(s.violations.at("initial_state"), 1u);
  EXPECT_EQ(s.violations.size(), VerificationKinds().size());
  EXPECT_FALSE(s.examples.empty());
}

TEST(Verifier, AFullQueueIsCountedNotBlocking) {
  PlanProblem problem;
  Trajectory answer;
  PlannedAnswer("rappids-160x120", 1, &problem, &answer);
  auto shared = std::make_shared<const PlanProblem>(problem);
  Verifier verifier(1, 1);
  for (int i = 0; i < 50; ++i) verifier.Submit(shared, answer);
  const VerificationSummary s = verifier.Finish();
  EXPECT_EQ(s.submitted, 50u);
  EXPECT_EQ(s.checked + s.skipped_queue_full, 50u);
  EXPECT_GT(s.skipped_queue_full, 0u);  // one depth ground truth takes far longer than 49 submits
  EXPECT_EQ(s.total_violations(), 0u);
}

}  // namespace
}  // namespace rapidplan
