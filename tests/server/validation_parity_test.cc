// The server's wire conversion and the kernels' own validation refuse the same Plan problems with
// the same message: each fault of tests/support/bad_plan_problems.h, converted to a PlanRequest
// (PlanProblemToProto) and read back (PlanProblemFromProto), gets ValidatePlanProblem's words.
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "kernels/check_trajectories.h"
#include "kernels/planner.h"
#include "kernels/random.h"
#include "scenes/scenarios.h"
#include "scenes/trajectory_rows.h"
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

namespace rapidplan {
namespace {

// Label's end-state rows and Check's generated items are one conversion: the same end states give
// the same trajectories bit for bit, and the same too-far end is refused with the same words (the
// path aside).
TEST(ValidationParity, EndStateRowsAreChecksGeneratedItems) {
  v1::CheckRequest check;
  check.mutable_limits()->set_thrust_min(5);
  check.mutable_limits()->set_thrust_max(30);
  check.mutable_limits()->set_body_rate_max(20);
  check.mutable_limits()->set_min_section_time(0.002);
  check.mutable_convex();
  v1::LabelRequest label;
  *label.mutable_setup()->mutable_limits() = check.limits();
  label.mutable_setup()->mutable_convex();
  label.mutable_end_states()->mutable_free_velocity()->set_z(true);
  Random rng(9);
  std::string data;
  for (int i = 0; i < 50; ++i) {
    double row[19];
    for (int c = 0; c < 18; ++c) row[c] = rng.Uniform(-3, 3);
    row[18] = rng.Uniform(0.2, 4);
    data.append(reinterpret_cast<const char*>(row), sizeof row);
    v1::GeneratedTrajectory* g = check.add_items()->mutable_generated();
    v1::Vec3* vectors[6] = {g->mutable_initial()->mutable_position(),
                            g->mutable_initial()->mutable_velocity(),
                            g->mutable_initial()->mutable_acceleration(),
                            g->mutable_spec()->mutable_end_position(),
                            g->mutable_spec()->mutable_end_velocity(),
                            g->mutable_spec()->mutable_end_acceleration()};
    for (int v = 0; v < 6; ++v) {
      vectors[v]->set_x(row[3 * v]);
      vectors[v]->set_y(row[3 * v + 1]);
      vectors[v]->set_z(row[3 * v + 2]);
    }
    g->mutable_spec()->mutable_free_velocity()->set_z(true);
    g->mutable_spec()->set_duration(row[18]);
  }
  label.mutable_end_states()->set_data(data);
  CheckProblem from_check, from_label;
  ASSERT_TRUE(CheckProblemFromProto(check, WireLimits{}, &from_check).ok());
  std::shared_ptr<const DepthImage> image;
  ASSERT_TRUE(LabelSetupFromProto(label.setup(), WireLimits{}, &from_label, &image).ok());
  ASSERT_TRUE(LabelRowsFromProto(label, WireLimits{}, image, &from_label).ok());
  ASSERT_EQ(from_label.trajectories.size(), from_check.trajectories.size());
  for (size_t i = 0; i < from_check.trajectories.size(); ++i) {
    std::string a, b;
    AppendTrajectoryRow(from_check.trajectories[i], &a);
    AppendTrajectoryRow(from_label.trajectories[i], &b);
    EXPECT_TRUE(a == b) << "row " << i;
  }

  // Row 7's end far away, reached in a millisecond.
  const double far[2] = {1e11, 1e-3};
  data.replace(7 * 152 + 9 * 8, 8, reinterpret_cast<const char*>(&far[0]), 8);
  data.replace(7 * 152 + 18 * 8, 8, reinterpret_cast<const char*>(&far[1]), 8);
  label.mutable_end_states()->set_data(data);
  check.mutable_items(7)->mutable_generated()->mutable_spec()->mutable_end_position()->set_x(far[0]);
  check.mutable_items(7)->mutable_generated()->mutable_spec()->set_duration(far[1]);
  const Status checked = CheckProblemFromProto(check, WireLimits{}, &from_check);
  const Status labelled = LabelRowsFromProto(label, WireLimits{}, image, &from_label);
  ASSERT_EQ(checked.code(), Status::Code::kInvalidArgument);
  ASSERT_EQ(labelled.code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(checked.message().rfind("items[7].", 0), 0u) << checked.message();
  EXPECT_EQ(labelled.message().rfind("end_states row 7.", 0), 0u) << labelled.message();
  EXPECT_EQ(checked.message().substr(std::string("items[7]").size()),
            labelled.message().substr(std::string("end_states row 7").size()));
}

}  // namespace
}  // namespace rapidplan
