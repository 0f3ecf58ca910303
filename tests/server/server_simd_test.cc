// End to end: the SIMD target the real rapidplan-server reports, and --scalar-path. Two servers on
// loopback, one batched (the default) and one with --scalar-path, get the same seeded requests:
// the reports name the kernels' dispatched target or the forced scalar path, and the answers are
// the same trajectories.
#include <cstdio>
#include <string>

#include <google/protobuf/util/message_differencer.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "kernels/batch/batch_kernels.h"
#include "kernels/planner.h"
#include "kernels/random.h"
#include "scenes/scenarios.h"
#include "rapidplan/v1/planner.grpc.pb.h"
#include "server/wire.h"
#include "tests/support/server_calls.h"
#include "tests/support/server_process.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

using google::protobuf::util::MessageDifferencer;
using testing::CallPlan;
using testing::ScenarioRequest;
using testing::ServerProcess;

struct Connection {
  explicit Connection(const ServerProcess& server)
      : stub(v1::Planner::NewStub(
            grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()))) {}
  v1::ServerInfo Info() {
    grpc::ClientContext context;
    context.set_deadline(testing::In(std::chrono::seconds(10)));
    v1::ServerInfo info;
    EXPECT_OK(stub->GetServerInfo(&context, v1::GetServerInfoRequest(), &info));
    return info;
  }
  std::unique_ptr<v1::Planner::Stub> stub;
};

class ServerSimd : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(batched_server_.address().empty()) << "rapidplan-server did not start";
    ASSERT_FALSE(scalar_server_.address().empty()) << "rapidplan-server --scalar-path did not start";
  }

  ServerProcess batched_server_{RAPIDPLAN_SERVER_BINARY, {"--threads", "1"}};
  ServerProcess scalar_server_{RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--scalar-path"}};
};

TEST_F(ServerSimd, ServerInfoNamesTheKernelsDispatchedTarget) {
  Connection batched(batched_server_), scalar(scalar_server_);
  const std::string target = batched.Info().simd_target();
  EXPECT_FALSE(target.empty());
  // This test links the same kernels and runs on the same CPU, so Highway picks the same target.
  EXPECT_EQ(target, SimdTargetName());
  EXPECT_NE(target, "scalar");
  EXPECT_EQ(scalar.Info().simd_target(), kForcedScalarSimdTarget);
}

// Convex (boxes in lanes) and depth-image requests, count-only budgets: the same answer from both
// servers, and each reply's statistics name the path that ran.
TEST_F(ServerSimd, ScalarPathGivesTheSameTrajectoriesAndSaysSo) {
  Connection batched(batched_server_), scalar(scalar_server_);
  int found = 0;
  for (const char* scenario : {"stopping-prisms", "random-sphere", "rappids-160x120"}) {
    for (uint64_t seed = 1; seed <= 8; ++seed) {
      SCOPED_TRACE(std::string(scenario) + " seed " + std::to_string(seed));
      v1::PlanRequest request = ScenarioRequest(seed, scenario);
      request.mutable_budget()->set_time_ms(0);
      request.mutable_budget()->set_max_candidates(200);
      request.set_sample_points(5);
      v1::PlanResponse a, b;
      const grpc::Status sa = CallPlan(batched.stub.get(), request, &a);
      const grpc::Status sb = CallPlan(scalar.stub.get(), request, &b);
      ASSERT_OK(sa);
      ASSERT_OK(sb);
      EXPECT_EQ(a.stats().simd_target(), SimdTargetName());
      EXPECT_EQ(b.stats().simd_target(), kForcedScalarSimdTarget);
      ASSERT_EQ(a.found(), b.found());
      EXPECT_EQ(a.stats().candidates(), 200u);
      EXPECT_EQ(b.stats().candidates(), 200u);
      EXPECT_EQ(a.stats().collision_free(), b.stats().collision_free());
      EXPECT_EQ(a.stats().infeasible(), b.stats().infeasible());
      if (!a.found()) continue;
      ++found;
      // Bitwise: the batched coefficients and costs are the scalar ones, not merely close.
      EXPECT_TRUE(MessageDifferencer::Equals(a.trajectory(), b.trajectory()))
          << a.trajectory().DebugString() << "\nvs\n" << b.trajectory().DebugString();
      EXPECT_EQ(a.cost(), b.cost());
      ASSERT_EQ(a.samples_size(), b.samples_size());
      for (int i = 0; i < a.samples_size(); ++i) {
        EXPECT_TRUE(MessageDifferencer::Equals(a.samples(i), b.samples(i)));
      }
    }
  }
  EXPECT_GT(found, 10);  // the comparison compared something
}

// Check labels blocks of items with the batched kernels by default: the same labels, item for item,
// as the --scalar-path server's, on the prisms (1000 candidates, so blocks end part full).
TEST_F(ServerSimd, CheckGivesTheSameLabelsOnBothPaths) {
  Connection batched(batched_server_), scalar(scalar_server_);
  Random rng(17);
  PlanProblem problem;
  ASSERT_TRUE(DrawScenarioProblem("stopping-prisms", rng, &problem));
  v1::PlanRequest plan;
  PlanProblemToProto(problem, &plan);
  v1::CheckRequest request;
  *request.mutable_gravity() = plan.gravity();
  *request.mutable_limits() = plan.limits();
  *request.mutable_convex() = plan.convex();
  for (int i = 0; i < 1000; ++i) {
    *request.add_items()->mutable_explicit_() =
        TrajectoryToProto(DrawCandidate(problem.initial, problem.sampler, rng));
  }
  v1::CheckResponse a, b;
  for (auto [c, response] : {std::pair{&batched, &a}, std::pair{&scalar, &b}}) {
    grpc::ClientContext context;
    context.set_deadline(testing::In(std::chrono::seconds(30)));
    const grpc::Status status = c->stub->Check(&context, request, response);
    ASSERT_OK(status);
  }
  ASSERT_EQ(a.results_size(), 1000);
  ASSERT_EQ(b.results_size(), 1000);
  int collides = 0;
  for (int i = 0; i < 1000; ++i) {
    EXPECT_EQ(a.results(i).fast(), b.results(i).fast()) << "item " << i;
    EXPECT_EQ(a.results(i).feasibility(), b.results(i).feasibility()) << "item " << i;
    collides += a.results(i).fast() == v1::LABEL_COLLIDES;
  }
  EXPECT_GT(collides, 100);
  EXPECT_LT(collides, 900);
}

TEST_F(ServerSimd, PlanBatchRepliesNameThePath) {
  Connection batched(batched_server_), scalar(scalar_server_);
  v1::PlanBatchRequest request;
  for (uint64_t seed = 1; seed <= 4; ++seed) *request.add_problems() = ScenarioRequest(seed);
  for (Connection* c : {&batched, &scalar}) {
    grpc::ClientContext context;
    context.set_deadline(testing::In(std::chrono::seconds(20)));
    v1::PlanBatchResponse response;
    const grpc::Status status = c->stub->PlanBatch(&context, request, &response);
    ASSERT_OK(status);
    ASSERT_EQ(response.results_size(), 4);
    for (const v1::PlanResponse& r : response.results()) {
      EXPECT_EQ(r.stats().simd_target(),
                c == &scalar ? std::string(kForcedScalarSimdTarget) : std::string(SimdTargetName()));
    }
  }
}

TEST(ServerSimdFlags, HelpDocumentsScalarPath) {
  const testing::ProcessResult help = testing::RunProcess({RAPIDPLAN_SERVER_BINARY, "--help"});
  EXPECT_EQ(help.exit_code, 0) << help.err;
  EXPECT_NE(help.out.find("--scalar-path"), std::string::npos) << help.out;
}

}  // namespace
}  // namespace rapidplan
