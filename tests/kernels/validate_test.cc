// The kernels refuse bad input themselves (kernels/validate.h), whatever the caller validated:
// every Plan problem fault the wire refuses, with the same message; Check problems with NaN or
// overlong trajectories, bad meshes, meshes under the fast checker, nothing to check.
#include "kernels/validate.h"

#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/check_trajectories.h"
#include "kernels/planner.h"
#include "scenes/scenarios.h"
#include "tests/support/bad_plan_problems.h"

namespace rapidplan {
namespace {

PlanProblem ValidProblem() {
  Random rng(3);
  PlanProblem problem;
  EXPECT_TRUE(DrawScenarioProblem("stopping-prisms", rng, &problem));
  problem.budget.time_ms = 0;
  problem.budget.max_candidates = 50;
  return problem;
}

TEST(ValidatePlanProblem, AcceptsTheScenarios) {
  for (const std::string& name : ScenarioNames()) {
    Random rng(1);
    PlanProblem problem;
    ASSERT_TRUE(DrawScenarioProblem(name, rng, &problem)) << name;
    problem.budget.max_candidates = 10;
    const Status s = ValidatePlanProblem(problem);
    EXPECT_TRUE(s.ok()) << name << ": " << s.message();
  }
}

TEST(ValidatePlanProblem, RefusesEachFaultNamingTheField) {
  const PlanProblem valid = ValidProblem();
  ASSERT_TRUE(ValidatePlanProblem(valid).ok());
  const auto cases = testing::BadPlanProblems(valid.scene.obstacles.size());
  ASSERT_GE(cases.size(), 20u);
  for (const testing::BadPlanProblem& c : cases) {
    PlanProblem problem = valid;
    c.mutate(&problem);
    const Status s = ValidatePlanProblem(problem);
    EXPECT_EQ(s.code(), Status::Code::kInvalidArgument) << c.name;
    EXPECT_EQ(s.message(), c.message) << c.name;
    // Plan itself refuses it with the same status, at once, and finds nothing.
    const PlanResult result = Plan(problem);
    EXPECT_EQ(result.status.message(), c.message) << c.name;
    EXPECT_FALSE(result.found) << c.name;
    EXPECT_EQ(result.stats.candidates, 0u) << c.name;
  }
}

TEST(ValidatePlanProblem, DefaultProblemIsRefusedNotSearchedForever) {
  const PlanResult result = Plan(PlanProblem{});
  EXPECT_FALSE(result.status.ok());
  EXPECT_NE(result.status.message().find("would never stop"), std::string::npos)
      << result.status.message();
}

TEST(ValidatePlanProblem, RefusesWhatTheWireCannotSay) {
  PlanProblem problem = ValidProblem();
  problem.sampler.end = static_cast<EndCondition>(7);
  EXPECT_EQ(ValidatePlanProblem(problem).message(), "sampler.end: unknown value 7");

  problem = ValidProblem();
  ConvexObstacle box = ConvexObstacle::MakeBox(Vec3(1, 2, 3), Vec3(1, 1, 1));
  box.R_WB(0, 0) = 2;  // not a rotation
  problem.scene.obstacles.push_back(box);
  EXPECT_NE(ValidatePlanProblem(problem).message().find("box.orientation must be a rotation"),
            std::string::npos);

  problem = ValidProblem();
  ConvexObstacle polytope;
  polytope.kind = ConvexObstacle::Kind::kPolytope;  // and no polytope
  problem.scene.obstacles.push_back(polytope);
  EXPECT_NE(ValidatePlanProblem(problem).message().find(".polytope is missing"), std::string::npos);

  problem = ValidProblem();
  problem.depth.emplace();
  EXPECT_EQ(ValidatePlanProblem(problem).message(), "depth: the scene has no image");
}

CheckProblem ValidCheck() {
  const PlanProblem plan = ValidProblem();
  CheckProblem problem;
  problem.gravity = plan.gravity;
  problem.limits = plan.limits;
  problem.scene = plan.scene;
  Random rng(5);
  for (int i = 0; i < 40; ++i) {
    problem.trajectories.push_back(DrawCandidate(plan.initial, plan.sampler, rng));
  }
  problem.options.ground_truth = true;
  return problem;
}

TriangleMesh OneTriangle() {
  TriangleMesh mesh;
  mesh.vertices_W = {Vec3(5, 0, 0), Vec3(5, 1, 0), Vec3(5, 0, 1)};
  mesh.triangles = {Eigen::Vector3i(0, 1, 2)};
  return mesh;
}

TEST(ValidateCheckProblem, RefusesEachFaultNamingTheField) {
  const CheckProblem valid = ValidCheck();
  ASSERT_TRUE(ValidateCheckProblem(valid).ok());
  const double nan = std::nan("");
  struct Case {
    const char* name;
    std::function<void(CheckProblem*)> mutate;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"nan alpha", [=](CheckProblem* p) { p->trajectories[7].alpha.y() = nan; },
       "trajectories[7].alpha.y is NaN"},
      {"nan start", [=](CheckProblem* p) { p->trajectories[3].initial.velocity.z() = nan; },
       "trajectories[3].initial.velocity.z is NaN"},
      {"huge gamma", [](CheckProblem* p) { p->trajectories[0].gamma.x() = -1e13; },
       "trajectories[0].gamma.x is -1e+13; magnitudes above 1e+12 are rejected"},
      {"zero duration", [](CheckProblem* p) { p->trajectories[39].duration = 0; },
       "trajectories[39].duration must be positive, got 0"},
      {"long duration", [](CheckProblem* p) { p->trajectories[2].duration = 1e6; },
       "trajectories[2].duration is 1e+06 s; the limit is 60 s"},
      {"nothing to check",
       [](CheckProblem* p) {
         p->options.fast = false;
         p->options.ground_truth = false;
       },
       "skip_fast is set and ground_truth is not: nothing to check"},
      {"negative tolerance", [](CheckProblem* p) { p->options.tolerance = -1; },
       "ground_truth_tolerance must be positive, got -1"},
      {"coarse tolerance", [](CheckProblem* p) { p->options.tolerance = 5; },
       "ground_truth_tolerance is 5 m; at most 1 m"},
      {"mesh under the fast checker", [](CheckProblem* p) { p->meshes.push_back(OneTriangle()); },
       "convex: the scene has meshes, which only the ground truth checks; set skip_fast"},
      {"mesh index out of range",
       [](CheckProblem* p) {
         p->options.fast = false;
         p->meshes.push_back(OneTriangle());
         p->meshes[0].triangles[0][1] = 4;
       },
       "meshes[0].triangles[0] has index 4; the mesh has 3 vertices"},
      {"empty mesh",
       [](CheckProblem* p) {
         p->options.fast = false;
         p->meshes.emplace_back();
       },
       "meshes[0].triangles is empty; a mesh needs at least one triangle"},
      {"far mesh vertex",
       [](CheckProblem* p) {
         p->options.fast = false;
         p->meshes.push_back(OneTriangle());
         p->meshes[0].vertices_W[2].z() = 5e9;
       },
       "meshes[0].vertices[2].z is 5e+09; obstacle coordinates and sizes beyond 1e+09 m are "
       "rejected"},
      {"negative sphere radius",
       [](CheckProblem* p) {
         p->scene.obstacles.push_back(ConvexObstacle::MakeSphere(Vec3(0, 0, 0), -2));
       },
       "convex.obstacles[" + std::to_string(valid.scene.obstacles.size()) +
           "].sphere.radius must be positive, got -2"},
      {"bad limits", [](CheckProblem* p) { p->limits.body_rate_max = -1; },
       "limits.body_rate_max must be positive, got -1"},
  };
  for (const Case& c : cases) {
    CheckProblem problem = valid;
    c.mutate(&problem);
    const Status s = ValidateCheckProblem(problem);
    EXPECT_EQ(s.code(), Status::Code::kInvalidArgument) << c.name;
    EXPECT_EQ(s.message(), c.message) << c.name;
    // CheckTrajectories refuses it with the same status and labels nothing.
    std::vector<TrajectoryCheck> results;
    const Status refused = CheckTrajectories(problem, &results);
    EXPECT_EQ(refused.message(), c.message) << c.name;
    EXPECT_TRUE(results.empty()) << c.name;
  }
}

// The trajectory check is a single pass on valid input, and agrees with the detailed one.
TEST(ValidateTrajectory, FastPredicateAgreesWithTheDetailedCheck) {
  Random rng(11);
  const double specials[] = {std::nan(""), INFINITY, -INFINITY, 1e12, 1.0000001e12, 0, -0.0, 60,
                             60.0000001};
  for (int i = 0; i < 2000; ++i) {
    Trajectory t = DrawRandomSphereTrajectory(rng);
    double* fields[] = {&t.alpha.x(), &t.beta.y(), &t.gamma.z(), &t.initial.position.x(),
                        &t.duration};
    *fields[i % 5] = specials[(i / 5) % 9];
    EXPECT_EQ(TrajectoryIsValid(t), ValidateTrajectory(t).ok()) << i;
  }
}

}  // namespace
}  // namespace rapidplan
