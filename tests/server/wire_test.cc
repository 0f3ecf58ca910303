// server/wire.h without a server: proto -> kernel problem conversion round-trips, and every
// validation rule server_e2e_test exercises over gRPC (the same table, tests/support/
// bad_requests.h) gives its field-naming INVALID_ARGUMENT straight from the conversion functions.
#include "server/wire.h"

#include <string>

#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>

#include "kernels/planner.h"
#include "kernels/random.h"
#include "scenes/scenarios.h"
#include "tests/support/bad_requests.h"
#include "tests/support/requests.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

using google::protobuf::util::MessageDifferencer;

v1::PlanRequest StoppingRequest() {
  v1::PlanRequest request;
  EXPECT_TRUE(testing::DrawScenarioRequest("stopping-prisms", 1, &request));
  return request;
}

// The stopping-prisms Check request of server_e2e_test: its scene, ground truth on, one item.
v1::CheckRequest StoppingCheckRequest() {
  Random rng(3);
  PlanProblem problem;
  EXPECT_TRUE(DrawScenarioProblem("stopping-prisms", rng, &problem));
  v1::PlanRequest plan;
  PlanProblemToProto(problem, &plan);
  v1::CheckRequest request;
  *request.mutable_gravity() = plan.gravity();
  *request.mutable_limits() = plan.limits();
  *request.mutable_convex() = plan.convex();
  request.set_ground_truth(true);
  *request.add_items()->mutable_explicit_() =
      TrajectoryToProto(DrawCandidate(problem.initial, problem.sampler, rng));
  return request;
}

// The rappids-160x120 depth request of server_e2e_test, in the camera frame.
v1::PlanRequest DepthRequest() {
  v1::PlanRequest request;
  EXPECT_TRUE(testing::DrawScenarioRequest("rappids-160x120", 13, &request));
  return request;
}

void ExpectSameState(const VehicleState& a, const VehicleState& b) {
  EXPECT_EQ(a.position, b.position);
  EXPECT_EQ(a.velocity, b.velocity);
  EXPECT_EQ(a.acceleration, b.acceleration);
}

// ---------- conversion ----------

TEST(WireConversion, EveryScenarioRoundTripsThroughTheRequest) {
  for (const std::string& scenario : ScenarioNames()) {
    Random rng(5);
    PlanProblem drawn;
    ASSERT_TRUE(DrawScenarioProblem(scenario, rng, &drawn)) << scenario;
    v1::PlanRequest request;
    PlanProblemToProto(drawn, &request);
    PlanProblem parsed;
    ASSERT_OK(PlanProblemFromProto(request, WireLimits{}, &parsed)) << scenario;
    ExpectSameState(parsed.initial, drawn.initial);
    EXPECT_EQ(parsed.gravity, drawn.gravity) << scenario;
    EXPECT_EQ(parsed.limits.thrust_min, drawn.limits.thrust_min) << scenario;
    EXPECT_EQ(parsed.limits.thrust_max, drawn.limits.thrust_max) << scenario;
    EXPECT_EQ(parsed.limits.body_rate_max, drawn.limits.body_rate_max) << scenario;
    EXPECT_EQ(parsed.limits.radius, drawn.limits.radius) << scenario;
    EXPECT_EQ(parsed.depth.has_value(), drawn.depth.has_value()) << scenario;
    EXPECT_EQ(parsed.scene.obstacles.size(), drawn.scene.obstacles.size()) << scenario;
    EXPECT_EQ(parsed.budget.max_candidates, drawn.budget.max_candidates) << scenario;
    EXPECT_EQ(parsed.budget.time_ms, drawn.budget.time_ms) << scenario;
    // And back: the parsed problem gives the request it came from, field for field (orientations
    // are normalised on the way in, which may move their last bits).
    v1::PlanRequest again;
    PlanProblemToProto(parsed, &again);
    std::string difference;
    MessageDifferencer approximately;
    approximately.set_float_comparison(MessageDifferencer::APPROXIMATE);
    approximately.ReportDifferencesToString(&difference);
    EXPECT_TRUE(approximately.Compare(request, again)) << scenario << ":\n" << difference;
  }
}

TEST(WireConversion, TrajectoriesRoundTripExactly) {
  Random rng(9);
  PlanProblem problem;
  ASSERT_TRUE(DrawScenarioProblem("stopping-prisms", rng, &problem));
  for (int i = 0; i < 20; ++i) {
    const Trajectory t = DrawCandidate(problem.initial, problem.sampler, rng);
    const Trajectory back = TrajectoryFromProto(TrajectoryToProto(t));
    ExpectSameState(back.initial, t.initial);
    EXPECT_EQ(back.alpha, t.alpha);
    EXPECT_EQ(back.beta, t.beta);
    EXPECT_EQ(back.gamma, t.gamma);
    EXPECT_EQ(back.duration, t.duration);
  }
}

TEST(WireConversion, ACheckRequestGivesItsItemsAndScene) {
  const v1::CheckRequest request = StoppingCheckRequest();
  CheckProblem problem;
  ASSERT_OK(CheckProblemFromProto(request, WireLimits{}, &problem));
  EXPECT_EQ(problem.scene.obstacles.size(), static_cast<size_t>(request.convex().obstacles_size()));
  ASSERT_EQ(problem.trajectories.size(), 1u);
  const Trajectory expected = TrajectoryFromProto(request.items(0).explicit_());
  EXPECT_EQ(problem.trajectories[0].alpha, expected.alpha);
  EXPECT_EQ(problem.trajectories[0].duration, expected.duration);
  EXPECT_FALSE(problem.depth.has_value());
}

// ---------- validation: the rules of server_e2e_test, without the server ----------

void ExpectRefused(const Status& status, const char* message) {
  EXPECT_EQ(status.code(), Status::Code::kInvalidArgument) << message << ": " << status.message();
  EXPECT_NE(status.message().find(message), std::string::npos)
      << "expected \"" << message << "\", got \"" << status.message() << "\"";
}

TEST(WireValidation, BadPlanRequestsNameTheField) {
  const v1::PlanRequest base = StoppingRequest();
  PlanProblem problem;
  ASSERT_OK(PlanProblemFromProto(base, WireLimits{}, &problem));  // the base itself is valid
  for (const auto& bad : testing::BadPlanRequests()) {
    v1::PlanRequest request = base;
    bad.mutate(&request);
    ExpectRefused(PlanProblemFromProto(request, WireLimits{}, &problem), bad.message);
  }
}

TEST(WireValidation, BadCheckRequestsNameTheField) {
  const v1::CheckRequest base = StoppingCheckRequest();
  CheckProblem problem;
  ASSERT_OK(CheckProblemFromProto(base, WireLimits{}, &problem));
  for (const auto& bad : testing::BadCheckRequests()) {
    v1::CheckRequest request = base;
    bad.mutate(&request);
    ExpectRefused(CheckProblemFromProto(request, WireLimits{}, &problem), bad.message);
  }
}

TEST(WireValidation, BadDepthRequestsNameTheField) {
  const v1::PlanRequest base = DepthRequest();
  PlanProblem problem;
  ASSERT_OK(PlanProblemFromProto(base, WireLimits{}, &problem));
  for (const auto& bad : testing::BadDepthPlanRequests()) {
    v1::PlanRequest request = base;
    bad.mutate(&request);
    ExpectRefused(PlanProblemFromProto(request, WireLimits{}, &problem), bad.message);
  }
}

TEST(WireValidation, TooManyObstaclesStatesTheLimit) {
  v1::PlanRequest request = StoppingRequest();
  WireLimits limits;
  limits.max_obstacles = 7;
  for (int i = 0; i < 3; ++i) {
    auto* s = request.mutable_convex()->add_obstacles()->mutable_sphere();
    s->mutable_center()->set_x(100 + i);
    s->set_radius(0.1);
  }
  PlanProblem problem;
  ExpectRefused(PlanProblemFromProto(request, limits, &problem), "the limit is 7");
  limits.max_obstacles = 8;
  EXPECT_OK(PlanProblemFromProto(request, limits, &problem));
}

// `stop` is asked during validation: true ends it with kAborted.
TEST(WireValidation, StopAbortsTheValidation) {
  const v1::PlanRequest request = StoppingRequest();
  const std::function<bool()> stop = [] { return true; };
  PlanProblem problem;
  const Status status = PlanProblemFromProto(request, WireLimits{}, &problem, nullptr, &stop);
  EXPECT_EQ(status.code(), Status::Code::kAborted) << status.message();
}

}  // namespace
}  // namespace rapidplan
