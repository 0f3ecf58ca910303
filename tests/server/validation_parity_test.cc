// The server's wire conversion and the kernels' own validation refuse the same Plan problems with
// the same message: each fault of tests/support/bad_plan_problems.h, converted to a PlanRequest
// (PlanProblemToProto) and read back (PlanProblemFromProto), gets ValidatePlanProblem's words.
#include <string>

#include <gtest/gtest.h>

#include "kernels/check_trajectories.h"
#include "kernels/planner.h"
#include "scenes/scenarios.h"
#include "server/wire.h"
#include "tests/support/bad_plan_problems.h"

namespace rapidplan {
namespace {

TEST(ValidationParity, WireAndKernelRefusePlanProblemsAlike) {
  Random rng(3);
  PlanProblem valid;
  ASSERT_TRUE(DrawScenarioProblem("stopping-prisms", rng, &valid));
  valid.budget.time_ms = 0;
  valid.budget.max_candidates = 50;
  v1::PlanRequest request;
  PlanProblemToProto(valid, &request);
  PlanProblem read;
  ASSERT_TRUE(PlanProblemFromProto(request, WireLimits{}, &read).ok());

  for (const testing::BadPlanProblem& c : testing::BadPlanProblems(valid.scene.obstacles.size())) {
    PlanProblem problem = valid;
    c.mutate(&problem);
    PlanProblemToProto(problem, &request);
    const Status wire = PlanProblemFromProto(request, WireLimits{}, &read);
    const Status kernel = ValidatePlanProblem(problem);
    EXPECT_EQ(wire.code(), Status::Code::kInvalidArgument) << c.name;
    EXPECT_EQ(wire.message(), kernel.message()) << c.name;
    EXPECT_EQ(wire.message(), c.message) << c.name;
  }
}

}  // namespace
}  // namespace rapidplan

namespace rapidplan {
namespace {

// A generated item whose inputs are all within the limits can still give coefficients beyond
// them (a far end reached in a short time); the wire refuses it as the kernels would, naming the
// item, instead of handing the kernels a problem they refuse.
TEST(ValidationParity, WireRefusesGeneratedTrajectoriesTheKernelsWould) {
  v1::CheckRequest request;
  request.mutable_limits()->set_thrust_min(5);
  request.mutable_limits()->set_thrust_max(30);
  request.mutable_limits()->set_body_rate_max(20);
  request.mutable_limits()->set_min_section_time(0.002);
  request.mutable_convex();
  v1::GeneratedTrajectory* g = request.add_items()->mutable_generated();
  g->mutable_spec()->mutable_end_position()->set_x(1e11);
  g->mutable_spec()->set_duration(1e-3);
  CheckProblem problem;
  const Status s = CheckProblemFromProto(request, WireLimits{}, &problem);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(s.message().rfind("items[0].alpha.x is ", 0), 0u) << s.message();
  EXPECT_NE(s.message().find("magnitudes above 1e+12 are rejected"), std::string::npos);
}

}  // namespace
}  // namespace rapidplan
