// The server's wire conversion and the kernels' own validation refuse the same Plan problems with
// the same message: each fault of tests/support/bad_plan_problems.h, converted to a PlanRequest
// (PlanProblemToProto) and read back (PlanProblemFromProto), gets ValidatePlanProblem's words.
#include <string>

#include <gtest/gtest.h>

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
