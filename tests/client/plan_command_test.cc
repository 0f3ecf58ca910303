// The plan command's request building, checked against the server's own validation.
#include "client/plan_command.h"

#include <cmath>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "scenes/scenarios.h"
#include "server/wire.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

TEST(DefaultEndBox, WithoutBoundsIsTheUnitOfTheScenarios) {
  Vec3 lo, hi;
  DefaultEndBox(StoppingPrismsScene(), &lo, &hi);
  EXPECT_EQ(lo, Vec3::Constant(-2.5));
  EXPECT_EQ(hi, Vec3::Constant(2.5));
}

TEST(DefaultEndBox, RotatedBoundsGiveTheirAxisAlignedHull) {
  ConvexScene scene;
  scene.has_bounds = true;
  scene.bounds.center = Vec3(1, 0, 0);
  scene.bounds.half_extents = Vec3(2, 1, 1);
  scene.bounds.R_WB = Eigen::AngleAxisd(M_PI / 2, Vec3::UnitZ()).toRotationMatrix();
  Vec3 lo, hi;
  DefaultEndBox(scene, &lo, &hi);
  EXPECT_TRUE(lo.isApprox(Vec3(0, -2, -1), 1e-12)) << lo.transpose();
  EXPECT_TRUE(hi.isApprox(Vec3(2, 2, 1), 1e-12)) << hi.transpose();
}

TEST(BuildPlanRequest, PassesTheServersValidationWithTheFlagsValues) {
  PlanOptions options;
  options.initial.position = Vec3(-2.5, 0, 0);
  options.initial.velocity = Vec3(4, 0, 0);
  options.end_min = Vec3(-1, -1, -1);
  options.end = EndCondition::kFreeAcceleration;
  options.candidates = 50;
  options.seed = 9;
  options.samples = 5;
  const v1::PlanRequest request = BuildPlanRequest(options, StoppingPrismsScene());

  PlanProblem problem;
  const Status status = PlanProblemFromProto(request, WireLimits{}, &problem);
  ASSERT_OK(status);
  EXPECT_EQ(problem.initial.velocity, Vec3(4, 0, 0));
  EXPECT_EQ(problem.sampler.end_position_min, Vec3(-1, -1, -1));
  EXPECT_EQ(problem.sampler.end_position_max, Vec3::Constant(2.5));  // default side
  EXPECT_EQ(problem.sampler.end, EndCondition::kFreeAcceleration);
  EXPECT_EQ(problem.budget.time_ms, 10.0);
  EXPECT_EQ(problem.budget.max_candidates, 50u);
  EXPECT_EQ(problem.budget.seed, 9u);
  EXPECT_EQ(problem.scene.obstacles.size(), 5u);
  EXPECT_EQ(request.sample_points(), 5u);
}

TEST(ValidatePlanOptions, RejectsBudgetsThatNeverStopAndEmptyDurations) {
  PlanOptions options;
  EXPECT_EQ(ValidatePlanOptions(options), "");
  options.budget_ms = 0;
  EXPECT_NE(ValidatePlanOptions(options).find("forever"), std::string::npos);
  options.budget_ms = 10;
  options.duration_min = 3;
  EXPECT_NE(ValidatePlanOptions(options).find("--duration-min"), std::string::npos);
}

}  // namespace
}  // namespace rapidplan
