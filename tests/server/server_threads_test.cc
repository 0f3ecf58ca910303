// End to end: the team of a Plan or Check call (budget.threads, CheckRequest.threads) against the
// real rapidplan-server binary on a loopback socket. A team gives the same answers as one thread,
// is reported in PlanStats.threads, never exceeds the free planning slots, and is refused past the
// limit with the field named; the server's OpenMP threads wait passively.
#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "rapidplan/v1/planner.grpc.pb.h"
#include "scenes/scenarios.h"
#include "server/wire.h"
#include "tests/support/server_calls.h"
#include "tests/support/server_process.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

using testing::CallPlan;
using testing::ScenarioRequest;
using testing::ServerProcess;

class ServerThreadsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(server_.address().empty()) << "rapidplan-server did not start";
    stub_ = v1::Planner::NewStub(
        grpc::CreateChannel(server_.address(), grpc::InsecureChannelCredentials()));
  }

  ServerProcess server_{RAPIDPLAN_SERVER_BINARY, {"--threads", "2"}};
  std::unique_ptr<v1::Planner::Stub> stub_;
};

v1::PlanRequest LargePlan(uint64_t seed, const char* scenario, uint32_t threads) {
  v1::PlanRequest request = ScenarioRequest(seed, scenario);
  request.mutable_budget()->set_time_ms(0);
  request.mutable_budget()->set_max_candidates(20000);
  request.mutable_budget()->set_seed(seed);
  request.mutable_budget()->set_threads(threads);
  return request;
}

// Protobuf's serialisation of a message is deterministic for the same contents (no maps here):
// equal bytes mean the same trajectory, bit for bit.
std::string Bytes(const google::protobuf::Message& m) { return m.SerializeAsString(); }

TEST_F(ServerThreadsTest, PlanWithATeamGivesTheSameTrajectoryAndReportsTheTeam) {
  int found = 0;
  for (const char* scenario : {"stopping-prisms", "random-sphere", "forest"}) {
    for (uint64_t seed : {1, 2, 3}) {
      SCOPED_TRACE(std::string(scenario) + " seed " + std::to_string(seed));
      v1::PlanResponse one, two, defaulted;
      ASSERT_OK(CallPlan(stub_.get(), LargePlan(seed, scenario, 1), &one));
      ASSERT_OK(CallPlan(stub_.get(), LargePlan(seed, scenario, 2), &two));
      ASSERT_OK(CallPlan(stub_.get(), LargePlan(seed, scenario, 0), &defaulted));
      EXPECT_EQ(one.stats().threads(), 1u);
      EXPECT_EQ(two.stats().threads(), 2u);
      EXPECT_EQ(defaulted.stats().threads(), 1u);  // the server default
      ASSERT_EQ(one.found(), two.found());
      found += one.found();
      EXPECT_EQ(Bytes(one.trajectory()), Bytes(two.trajectory()));
      EXPECT_EQ(one.cost(), two.cost());
      EXPECT_EQ(two.stats().candidates(), 20000u);
    }
  }
  EXPECT_GT(found, 3);
}

TEST_F(ServerThreadsTest, TeamIsCutToTheSlotsAndDepthScenesUseOne) {
  v1::PlanResponse response;
  ASSERT_OK(CallPlan(stub_.get(), LargePlan(4, "stopping-prisms", 8), &response));
  EXPECT_EQ(response.stats().threads(), 2u);  // --threads 2
  v1::PlanRequest depth = LargePlan(4, "rappids-160x120", 2);
  depth.mutable_budget()->set_max_candidates(2000);
  ASSERT_OK(CallPlan(stub_.get(), depth, &response));
  EXPECT_EQ(response.stats().threads(), 1u);
}

v1::CheckRequest CheckOf(const char* scenario, uint64_t seed, int count, bool ground_truth) {
  v1::CheckRequest request = testing::DrawCheckRequest(scenario, seed, count, ground_truth);
  EXPECT_EQ(request.items_size(), count) << scenario;
  return request;
}

TEST(ServerDefaultTeam, ThreadsZeroTakesTheServerDefault) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "2", "--default-request-threads", "2"});
  ASSERT_FALSE(server.address().empty());
  auto stub = v1::Planner::NewStub(
      grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()));
  v1::PlanResponse response;
  ASSERT_OK(CallPlan(stub.get(), LargePlan(5, "stopping-prisms", 0), &response));
  EXPECT_EQ(response.stats().threads(), 2u);
  ASSERT_OK(CallPlan(stub.get(), LargePlan(5, "stopping-prisms", 1), &response));
  EXPECT_EQ(response.stats().threads(), 1u);
}

TEST_F(ServerThreadsTest, TooManyThreadsNameTheField) {
  v1::PlanResponse response;
  const grpc::Status plan = CallPlan(stub_.get(), LargePlan(1, "stopping-prisms", 257), &response);
  EXPECT_EQ(plan.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(plan.error_message(), "budget.threads is 257; the limit is 256 (0 = the server's default)");

  v1::CheckRequest check = CheckOf("stopping-prisms", 1, 1, false);
  check.set_threads(4000000000u);
  grpc::ClientContext context;
  context.set_deadline(testing::In(std::chrono::seconds(10)));
  v1::CheckResponse check_response;
  const grpc::Status status = stub_->Check(&context, check, &check_response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(status.error_message(), "threads is 4000000000; the limit is 256 (0 = the server's default)");
}

grpc::Status CallCheck(v1::Planner::Stub* stub, const v1::CheckRequest& request,
                       v1::CheckResponse* response) {
  grpc::ClientContext context;
  context.set_deadline(testing::In(std::chrono::seconds(60)));
  return stub->Check(&context, request, response);
}

// The results without their timings.
v1::CheckResponse WithoutTimes(v1::CheckResponse response) {
  for (v1::CheckResult& r : *response.mutable_results()) {
    r.clear_fast_us();
    r.clear_ground_truth_us();
  }
  return response;
}

TEST_F(ServerThreadsTest, CheckWithATeamGivesTheSameLabelsInRequestOrder) {
  struct Case {
    const char* scenario;
    int count;
    bool ground_truth;
  };
  for (const Case& c : {Case{"random-sphere", 4000, false}, Case{"stopping-prisms", 4000, false},
                        Case{"forest", 3000, false}, Case{"stopping-prisms", 300, true}}) {
    SCOPED_TRACE(std::string(c.scenario) + (c.ground_truth ? " with the ground truth" : ""));
    v1::CheckRequest request = CheckOf(c.scenario, 9, c.count, c.ground_truth);
    v1::CheckResponse one, two;
    request.set_threads(1);
    ASSERT_OK(CallCheck(stub_.get(), request, &one));
    request.set_threads(2);
    ASSERT_OK(CallCheck(stub_.get(), request, &two));
    ASSERT_EQ(two.results_size(), c.count);
    EXPECT_EQ(Bytes(WithoutTimes(one)), Bytes(WithoutTimes(two)));
    int free = 0, collides = 0;
    for (const v1::CheckResult& r : two.results()) {
      free += r.fast() == v1::LABEL_FREE;
      collides += r.fast() == v1::LABEL_COLLIDES;
    }
    EXPECT_GT(free, 0);
    EXPECT_GT(collides, 0);
  }
}

// A Check with a team of 2 holds both planning slots while it runs (GetStats' running_calls), and
// a cancelled one frees them.
TEST_F(ServerThreadsTest, CheckTeamHoldsItsSlots) {
  const v1::CheckRequest request = CheckOf("stopping-prisms", 5, 50000, true);
  v1::CheckRequest with_team = request;
  with_team.set_threads(2);
  grpc::ClientContext context;
  context.set_deadline(testing::In(std::chrono::seconds(120)));
  v1::CheckResponse response;
  grpc::Status status;
  std::thread call([&] { status = stub_->Check(&context, with_team, &response); });
  const bool both_held =
      testing::Eventually([&] { return testing::GetStats(stub_.get()).running_calls() == 2; });
  context.TryCancel();
  call.join();
  EXPECT_TRUE(both_held);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::CANCELLED);
  EXPECT_TRUE(
      testing::Eventually([&] { return testing::GetStats(stub_.get()).running_calls() == 0; }));
}

std::string EnvironmentOf(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/environ", std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(ServerWaitPolicy, OpenMpWaitsPassivelyUnlessTheCallerChose) {
  if (std::getenv("OMP_WAIT_POLICY") != nullptr) GTEST_SKIP() << "OMP_WAIT_POLICY is set here";
  ServerProcess defaulted(RAPIDPLAN_SERVER_BINARY);
  ASSERT_FALSE(defaulted.address().empty());
  EXPECT_NE(EnvironmentOf(defaulted.pid()).find(std::string("OMP_WAIT_POLICY=passive") + '\0'),
            std::string::npos);
  ServerProcess chosen(RAPIDPLAN_SERVER_BINARY, {}, {"OMP_WAIT_POLICY=active"});
  ASSERT_FALSE(chosen.address().empty());
  const std::string environment = EnvironmentOf(chosen.pid());
  EXPECT_NE(environment.find(std::string("OMP_WAIT_POLICY=active") + '\0'), std::string::npos);
  EXPECT_EQ(environment.find("OMP_WAIT_POLICY=passive"), std::string::npos);
}

}  // namespace
}  // namespace rapidplan
