// End to end, the real rapidplan-server on a loopback socket: backpressure (bounded queue),
// statistics (GetStats and the Prometheus endpoint), PlanBatch, and faults (cancelled and
// disconnected clients, SIGTERM under load, bursts, malformed bytes on the wire).
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>
#include <vector>

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "tests/support/server_calls.h"
#include "tests/support/server_process.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

using namespace std::chrono_literals;
using testing::CallCount;
using testing::CallPlan;
using testing::Eventually;
using testing::GetStats;
using testing::ScenarioRequest;
using testing::Connection;
using testing::ServerProcess;
using testing::TimedRequest;

// A Plan call on its own thread, with its own context (so it can be cancelled).
struct AsyncPlan {
  AsyncPlan(v1::Planner::Stub* stub, v1::PlanRequest request,
            std::chrono::milliseconds deadline = 20s) {
    context.set_deadline(testing::In(deadline));
    thread = std::thread([this, stub, request] { status = stub->Plan(&context, request, &response); });
  }
  ~AsyncPlan() {
    if (thread.joinable()) thread.join();
  }
  grpc::Status Wait() {
    thread.join();
    return status;
  }
  grpc::ClientContext context;
  v1::PlanResponse response;
  grpc::Status status;
  std::thread thread;
};

// ---------- backpressure ----------

TEST(Backpressure, CallsBeyondTheQueueAreRefusedAtOnceWithTheLimitNamed) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--max-queued-calls", "2"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  {
    grpc::ClientContext context;
    v1::ServerInfo info;
    ASSERT_OK(c.stub->GetServerInfo(&context, {}, &info));
    EXPECT_EQ(info.threads(), 1u);
    EXPECT_EQ(info.limits().max_queued_calls(), 2u);
    EXPECT_EQ(info.limits().max_batch_problems(), 1024u);
    EXPECT_EQ(info.limits().max_message_bytes(), 64u << 20);
  }
  AsyncPlan running(c.stub.get(), TimedRequest(1, 3000));
  ASSERT_TRUE(Eventually([&] { return GetStats(c.stub.get()).running_calls() == 1; }));
  AsyncPlan queued1(c.stub.get(), TimedRequest(2, 5));
  AsyncPlan queued2(c.stub.get(), TimedRequest(3, 5));
  ASSERT_TRUE(Eventually([&] { return GetStats(c.stub.get()).queued_calls() == 2; }));
  v1::PlanResponse response;
  const grpc::Status refused = CallPlan(c.stub.get(), TimedRequest(4, 5), &response);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(refused.error_message().find("--max-queued-calls 2"), std::string::npos)
      << refused.error_message();
  EXPECT_OK(running.Wait());
  EXPECT_OK(queued1.Wait());
  EXPECT_OK(queued2.Wait());
  const v1::ServerStats stats = GetStats(c.stub.get());
  EXPECT_EQ(CallCount(stats, "Plan/OK"), 3u);
  EXPECT_EQ(CallCount(stats, "Plan/RESOURCE_EXHAUSTED"), 1u);
  EXPECT_EQ(stats.queued_calls(), 0u);
}

TEST(Backpressure, QueuedCallsLeaveAtTheirDeadlineOrWhenCancelled) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  AsyncPlan running(c.stub.get(), TimedRequest(1, 4000));
  ASSERT_TRUE(Eventually([&] { return GetStats(c.stub.get()).running_calls() == 1; }));
  {
    // 1 s: long enough for the call to reach the server's queue on a loaded machine, and 3 s
    // before the running plan ends. gRPC cancels such a call ~6 ms before context->deadline()
    // says: still a deadline, not a cancellation (CallDeadline::near).
    v1::PlanResponse response;
    const grpc::Status late = CallPlan(c.stub.get(), TimedRequest(2, 5), &response, 1000ms);
    EXPECT_EQ(late.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  }
  // The server side of it: counted as DEADLINE_EXCEEDED, and out of the queue.
  EXPECT_TRUE(Eventually([&] {
    const v1::ServerStats s = GetStats(c.stub.get());
    return CallCount(s, "Plan/DEADLINE_EXCEEDED") == 1 && s.queued_calls() == 0;
  })) << [&] {
    const v1::ServerStats s = GetStats(c.stub.get());
    std::string calls = "queued " + std::to_string(s.queued_calls()) + ", running " +
                        std::to_string(s.running_calls()) + ";";
    for (const auto& [key, n] : s.calls_by_method_and_code()) calls += " " + key + "=" + std::to_string(n);
    return calls;
  }();
  AsyncPlan cancelled(c.stub.get(), TimedRequest(3, 5));
  ASSERT_TRUE(Eventually([&] { return GetStats(c.stub.get()).queued_calls() == 1; }));
  cancelled.context.TryCancel();
  EXPECT_EQ(cancelled.Wait().error_code(), grpc::StatusCode::CANCELLED);
  EXPECT_TRUE(Eventually([&] { return GetStats(c.stub.get()).queued_calls() == 0; }));
  EXPECT_OK(running.Wait());
  v1::PlanResponse response;
  EXPECT_OK(CallPlan(c.stub.get(), ScenarioRequest(4), &response));
}

// gRPC's own check, with the limit from --max-message-bytes: RESOURCE_EXHAUSTED, and the server
// keeps serving.
TEST(Backpressure, MessagesOverTheSizeLimitAreResourceExhausted) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--max-message-bytes", "65536"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  v1::PlanRequest big = ScenarioRequest(1);
  for (int i = 0; i < 3000; ++i) {
    auto* s = big.mutable_convex()->add_obstacles()->mutable_sphere();
    s->mutable_center()->set_x(100 + i);
    s->mutable_center()->set_y(0.5);
    s->set_radius(0.1);
  }
  ASSERT_GT(big.ByteSizeLong(), 65536u);
  v1::PlanResponse response;
  const grpc::Status status = CallPlan(c.stub.get(), big, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << status.error_message();
  EXPECT_OK(CallPlan(c.stub.get(), ScenarioRequest(1), &response));
  grpc::ClientContext context;
  v1::ServerInfo info;
  ASSERT_OK(c.stub->GetServerInfo(&context, {}, &info));
  EXPECT_EQ(info.limits().max_message_bytes(), 65536u);
}

// ---------- statistics ----------

// Parses Prometheus text exposition: series (name with labels, as written) -> value.
std::map<std::string, double> ParseExposition(const std::string& text) {
  std::map<std::string, double> series;
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.empty() || line[0] == '#') continue;
    const size_t space = line.rfind(' ');
    EXPECT_NE(space, std::string::npos) << line;
    if (space == std::string::npos) continue;
    const std::string value = line.substr(space + 1);
    series[line.substr(0, space)] = value == "+Inf" ? INFINITY : std::stod(value);
  }
  return series;
}

TEST(Statistics, GetStatsAndMetricsCountTheCallsMade) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "2", "--metrics-listen", "127.0.0.1:0"});
  ASSERT_FALSE(server.address().empty());
  ASSERT_FALSE(server.metrics_address().empty());
  Connection c(server);
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    v1::PlanResponse response;
    ASSERT_OK(CallPlan(c.stub.get(), ScenarioRequest(seed), &response));
    ASSERT_EQ(response.stats().candidates(), 100u);
  }
  for (int k = 0; k < 2; ++k) {
    v1::PlanRequest bad = ScenarioRequest(1);
    bad.mutable_state()->mutable_velocity()->set_x(std::nan(""));
    v1::PlanResponse response;
    ASSERT_EQ(CallPlan(c.stub.get(), bad, &response).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  }
  const v1::ServerStats stats = GetStats(c.stub.get());
  EXPECT_EQ(CallCount(stats, "Plan/OK"), 5u);
  EXPECT_EQ(CallCount(stats, "Plan/INVALID_ARGUMENT"), 2u);
  EXPECT_EQ(stats.candidates_evaluated(), 500u);
  EXPECT_EQ(stats.queued_calls(), 0u);
  EXPECT_GT(stats.uptime_s(), 0);
  const v1::LatencyHistogram& plan = stats.latency_ms().at("Plan");
  EXPECT_EQ(plan.count(), 7u);
  EXPECT_EQ(plan.cumulative_counts(plan.cumulative_counts_size() - 1), 7u);
  for (int k = 1; k < plan.cumulative_counts_size(); ++k) {
    EXPECT_LE(plan.cumulative_counts(k - 1), plan.cumulative_counts(k));
    EXPECT_LT(plan.upper_bounds_ms(k - 1), plan.upper_bounds_ms(k));
  }
  EXPECT_GT(plan.sum_ms(), 0);

  const std::string reply = testing::HttpExchange(
      server.metrics_address(), "GET /metrics HTTP/1.1\r\nHost: localhost\r\n\r\n");
  ASSERT_EQ(reply.rfind("HTTP/1.1 200 OK\r\n", 0), 0u) << reply;
  EXPECT_NE(reply.find("Content-Type: text/plain; version=0.0.4"), std::string::npos);
  const size_t body_at = reply.find("\r\n\r\n");
  ASSERT_NE(body_at, std::string::npos);
  const std::string body = reply.substr(body_at + 4);
  const size_t length_at = reply.find("Content-Length: ");
  ASSERT_NE(length_at, std::string::npos);
  EXPECT_EQ(std::stoul(reply.substr(length_at + 16)), body.size());
  const std::map<std::string, double> m = ParseExposition(body);
  EXPECT_EQ(m.at("rapidplan_calls_total{method=\"Plan\",code=\"OK\"}"), 5);
  EXPECT_EQ(m.at("rapidplan_calls_total{method=\"Plan\",code=\"INVALID_ARGUMENT\"}"), 2);
  EXPECT_EQ(m.at("rapidplan_calls_total{method=\"GetStats\",code=\"OK\"}"), 1);
  EXPECT_EQ(m.at("rapidplan_call_latency_seconds_count{method=\"Plan\"}"), 7);
  EXPECT_EQ(m.at("rapidplan_call_latency_seconds_bucket{method=\"Plan\",le=\"+Inf\"}"), 7);
  EXPECT_EQ(m.at("rapidplan_candidates_evaluated_total"), 500);
  EXPECT_EQ(m.at("rapidplan_queued_calls"), 0);
  EXPECT_EQ(m.at("rapidplan_threads"), 2);
  EXPECT_EQ(m.at("rapidplan_max_queued_calls"), 8);
  EXPECT_GT(m.at("rapidplan_uptime_seconds"), 0);
  // And the reference parser (Debian's python3-prometheus-client, hence /usr/bin/python3) reads it
  // the same way.
  testing::RunOptions parser;
  parser.stdin_path = testing::TempPath("metrics.txt");
  ASSERT_TRUE(testing::WriteFile(parser.stdin_path, body));
  const testing::ProcessResult parsed = testing::RunProcess(
      {"/usr/bin/python3", RAPIDPLAN_SOURCE_DIR "/tests/server/check_exposition.py", "5", "2", "500"},
      parser);
  std::remove(parser.stdin_path.c_str());
  EXPECT_EQ(parsed.exit_code, 0) << "check_exposition.py refused it: " << parsed.output();
  EXPECT_EQ(testing::HttpExchange(server.metrics_address(), "GET /other HTTP/1.1\r\n\r\n")
                .rfind("HTTP/1.1 404", 0),
            0u);
}

TEST(Statistics, MetricsAddressFollowsTheLoopbackRule) {
  const auto [code, output] =
      testing::RunServerToExit(RAPIDPLAN_SERVER_BINARY, "--metrics-listen 0.0.0.0:0");
  EXPECT_EQ(code, 2) << output;
  EXPECT_NE(output.find("--metrics-listen 0.0.0.0:0 is not a loopback address"), std::string::npos)
      << output;
}

// ---------- PlanBatch ----------

TEST(PlanBatch, ResultsEqualIndividualPlanCallsInRequestOrder) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "2"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  v1::PlanBatchRequest batch;
  for (uint64_t seed = 1; seed <= 9; ++seed) {
    v1::PlanRequest r = ScenarioRequest(seed, seed % 3 == 0 ? "rappids-160x120" : "stopping-prisms");
    r.set_frame_id(1000 + seed);
    r.set_sample_points(seed % 2 ? 4 : 0);
    *batch.add_problems() = r;
  }
  grpc::ClientContext context;
  context.set_deadline(testing::In(60s));
  v1::PlanBatchResponse response;
  const grpc::Status status = c.stub->PlanBatch(&context, batch, &response);
  ASSERT_OK(status);
  ASSERT_EQ(response.results_size(), batch.problems_size());
  int found = 0;
  for (int i = 0; i < batch.problems_size(); ++i) {
    v1::PlanResponse single;
    ASSERT_OK(CallPlan(c.stub.get(), batch.problems(i), &single));
    const v1::PlanResponse& r = response.results(i);
    EXPECT_EQ(r.frame_id(), batch.problems(i).frame_id());
    EXPECT_EQ(r.found(), single.found()) << i;
    found += r.found();
    EXPECT_EQ(r.cost(), single.cost()) << i;
    EXPECT_EQ(r.trajectory().SerializeAsString(), single.trajectory().SerializeAsString()) << i;
    EXPECT_EQ(r.samples_size(), single.samples_size());
    for (int k = 0; k < r.samples_size(); ++k) {
      EXPECT_EQ(r.samples(k).SerializeAsString(), single.samples(k).SerializeAsString());
    }
    EXPECT_EQ(r.stats().candidates(), single.stats().candidates());
    EXPECT_EQ(r.stats().infeasible(), single.stats().infeasible());
    EXPECT_EQ(r.stats().colliding(), single.stats().colliding());
  }
  EXPECT_GT(found, 0);
  const v1::ServerStats stats = GetStats(c.stub.get());
  EXPECT_EQ(CallCount(stats, "PlanBatch/OK"), 1u);
  EXPECT_EQ(stats.candidates_evaluated(), 2u * 9 * 100);
  EXPECT_EQ(stats.running_calls(), 0u);
}

// The team is min(--threads, problems) slots: with 3 slots and 2 time-budgeted problems, 2 run at
// once and never 3.
TEST(PlanBatch, TeamUsesFreeSlotsUpToTheProblemCount) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "3"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  v1::PlanBatchRequest batch;
  *batch.add_problems() = TimedRequest(1, 600);
  *batch.add_problems() = TimedRequest(2, 600);
  v1::PlanBatchResponse response;
  grpc::Status status;
  std::thread call([&] {
    grpc::ClientContext context;
    context.set_deadline(testing::In(30s));
    status = c.stub->PlanBatch(&context, batch, &response);
  });
  uint32_t most = 0;
  const bool two = Eventually([&] {
    most = std::max(most, GetStats(c.stub.get()).running_calls());
    return most >= 2;
  });
  call.join();
  EXPECT_TRUE(two);
  EXPECT_EQ(most, 2u);
  ASSERT_OK(status);
  ASSERT_EQ(response.results_size(), 2);
  for (const v1::PlanResponse& r : response.results()) EXPECT_GT(r.stats().candidates(), 0u);
  EXPECT_EQ(GetStats(c.stub.get()).running_calls(), 0u);
}

TEST(PlanBatch, BadProblemsAndLimitsAreNamed) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--max-batch-problems", "4"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  auto call = [&](const v1::PlanBatchRequest& request, std::chrono::milliseconds deadline = 20s) {
    grpc::ClientContext context;
    context.set_deadline(testing::In(deadline));
    v1::PlanBatchResponse response;
    return c.stub->PlanBatch(&context, request, &response);
  };
  v1::PlanBatchRequest request;
  grpc::Status s = call(request);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("problems is empty"), std::string::npos) << s.error_message();

  for (uint64_t seed = 1; seed <= 3; ++seed) *request.add_problems() = ScenarioRequest(seed);
  request.mutable_problems(2)->mutable_state()->mutable_velocity()->set_x(std::nan(""));
  s = call(request);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("problems[2].state.velocity.x is NaN"), std::string::npos)
      << s.error_message();
  request.mutable_problems(2)->mutable_limits()->clear_thrust_max();
  request.mutable_problems(2)->mutable_state()->mutable_velocity()->set_x(0);
  s = call(request);
  EXPECT_NE(s.error_message().find("problems[2].limits.thrust_max"), std::string::npos)
      << s.error_message();

  v1::PlanBatchRequest five;
  for (uint64_t seed = 1; seed <= 5; ++seed) *five.add_problems() = ScenarioRequest(seed);
  s = call(five);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("problems has 5 entries; the limit is 4"), std::string::npos)
      << s.error_message();

  // A count-only budget the call's deadline cuts short fails rather than answering less.
  v1::PlanBatchRequest slow;
  *slow.add_problems() = ScenarioRequest(1);
  slow.mutable_problems(0)->mutable_budget()->set_max_candidates(100000000);
  s = call(slow, 300ms);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << s.error_message();
  v1::PlanResponse response;
  EXPECT_OK(CallPlan(c.stub.get(), ScenarioRequest(1), &response));
}

// ---------- faults ----------

TEST(Faults, CancelledCallFreesItsSlot) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  AsyncPlan long_call(c.stub.get(), TimedRequest(1, 8000));
  ASSERT_TRUE(Eventually([&] { return GetStats(c.stub.get()).running_calls() == 1; }));
  long_call.context.TryCancel();
  EXPECT_EQ(long_call.Wait().error_code(), grpc::StatusCode::CANCELLED);
  // With the only slot still held, this call would wait for the 8 s plan and miss its deadline.
  v1::PlanResponse response;
  const grpc::Status status = CallPlan(c.stub.get(), ScenarioRequest(2), &response, 4000ms);
  EXPECT_OK(status);
  EXPECT_TRUE(Eventually([&] { return GetStats(c.stub.get()).running_calls() == 0; }));
}

TEST(Faults, DisconnectedClientFreesItsSlot) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  // The real client in an 8 s Plan call, killed mid-call (its socket closes with it).
  std::string client = RAPIDPLAN_CLIENT_BINARY, plan = "plan", target_flag = "--target",
              target = server.address(), scene_flag = "--scene",
              scene = RAPIDPLAN_SOURCE_DIR "/scenes/examples/stopping-prisms.json", budget_flag = "--budget-ms",
              budget = "8000";
  char* argv[] = {client.data(), plan.data(), target_flag.data(), target.data(), scene_flag.data(),
                  scene.data(), budget_flag.data(), budget.data(), nullptr};
  posix_spawn_file_actions_t quiet;
  posix_spawn_file_actions_init(&quiet);
  posix_spawn_file_actions_addopen(&quiet, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&quiet, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
  pid_t child = 0;
  ASSERT_EQ(posix_spawn(&child, client.c_str(), &quiet, nullptr, argv, environ), 0);
  posix_spawn_file_actions_destroy(&quiet);
  const bool started = Eventually([&] { return GetStats(c.stub.get()).running_calls() == 1; });
  kill(child, SIGKILL);
  waitpid(child, nullptr, 0);
  ASSERT_TRUE(started);
  v1::PlanResponse response;
  const grpc::Status status = CallPlan(c.stub.get(), ScenarioRequest(2), &response, 4000ms);
  EXPECT_OK(status);
  EXPECT_TRUE(Eventually([&] {
    return CallCount(GetStats(c.stub.get()), "Plan/CANCELLED") == 1;
  }));
}

TEST(Faults, SigtermDuringLoadFinishesOrFailsEveryCallCleanly) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "2", "--max-queued-calls", "64"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  constexpr int kClients = 6;
  std::mutex mutex;
  std::map<grpc::StatusCode, int> codes;
  std::atomic<int> ok_calls{0};
  std::vector<std::thread> clients;
  for (int k = 0; k < kClients; ++k) {
    clients.emplace_back([&, k] {
      // Each client its own connection; calls until one fails (the server is going away).
      Connection own(server);
      for (uint64_t i = 0;; ++i) {
        v1::PlanResponse response;
        const grpc::Status s = CallPlan(own.stub.get(), TimedRequest(k * 1000 + i, 30), &response, 20s);
        std::lock_guard<std::mutex> lock(mutex);
        ++codes[s.error_code()];
        if (!s.ok()) return;
        ++ok_calls;
      }
    });
  }
  ASSERT_TRUE(Eventually([&] { return ok_calls >= 12; }));
  kill(server.pid(), SIGTERM);
  for (std::thread& t : clients) t.join();  // none hangs: each ends by an answer or a failure
  ASSERT_TRUE(server.WaitForExit(std::chrono::seconds(15)));
  EXPECT_TRUE(WIFEXITED(server.exit_status()));
  EXPECT_EQ(WEXITSTATUS(server.exit_status()), 0);
  for (const auto& [code, count] : codes) {
    std::printf("after SIGTERM under load: status %d x %d\n", static_cast<int>(code), count);
    EXPECT_TRUE(code == grpc::StatusCode::OK || code == grpc::StatusCode::UNAVAILABLE ||
                code == grpc::StatusCode::CANCELLED)
        << "code " << code << " x" << count;
  }
  EXPECT_EQ(codes[grpc::StatusCode::DEADLINE_EXCEEDED], 0);
}

TEST(Faults, BurstFarAboveTheQueueIsRefusedThenServiceRecovers) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--max-queued-calls", "2"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  constexpr int kBurst = 40;
  std::atomic<int> ok{0}, exhausted{0}, other{0};
  std::atomic<bool> go{false};
  std::vector<std::thread> burst;
  for (int k = 0; k < kBurst; ++k) {
    burst.emplace_back([&, k] {
      while (!go) std::this_thread::yield();
      v1::PlanResponse response;
      const grpc::Status s = CallPlan(c.stub.get(), TimedRequest(k, 40), &response, 30s);
      if (s.ok()) ++ok;
      else if (s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) ++exhausted;
      else ++other;
    });
  }
  go = true;
  for (std::thread& t : burst) t.join();
  EXPECT_EQ(ok + exhausted, kBurst) << other << " other codes";
  EXPECT_GT(exhausted, 0);
  EXPECT_GE(ok, 1);
  v1::PlanResponse response;
  EXPECT_OK(CallPlan(c.stub.get(), ScenarioRequest(1), &response));
  const v1::ServerStats stats = GetStats(c.stub.get());
  EXPECT_EQ(CallCount(stats, "Plan/RESOURCE_EXHAUSTED"), static_cast<uint64_t>(exhausted.load()));
  EXPECT_EQ(CallCount(stats, "Plan/OK"), static_cast<uint64_t>(ok.load()) + 1);
}

using testing::RawCall;

TEST(Faults, MalformedAndTruncatedMessagesAreRefusedAndTheServerKeepsServing) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  grpc::GenericStub generic(c.channel);
  const std::string whole = ScenarioRequest(1).SerializeAsString();
  const std::string truncated = whole.substr(0, 10);  // inside the `state` submessage
  ASSERT_FALSE(v1::PlanRequest().ParseFromString(truncated));
  const std::string garbage("\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\x01", 11);
  ASSERT_FALSE(v1::PlanRequest().ParseFromString(garbage));
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"/rapidplan.v1.Planner/Plan", garbage},
      {"/rapidplan.v1.Planner/Plan", truncated},
      {"/rapidplan.v1.Planner/PlanBatch", garbage},
      {"/rapidplan.v1.Planner/Check", truncated},
      {"/rapidplan.v1.Planner/GetStats", garbage},
  };
  for (const auto& [method, bytes] : cases) {
    const grpc::Status s = RawCall(&generic, method, bytes);
    EXPECT_TRUE(s.error_code() == grpc::StatusCode::INTERNAL ||
                s.error_code() == grpc::StatusCode::INVALID_ARGUMENT)
        << method << ": " << s.error_code() << " " << s.error_message();
  }
  // A valid message of the wrong type: PlanRequest bytes parse as something, validation refuses.
  EXPECT_EQ(RawCall(&generic, "/rapidplan.v1.Planner/Check", whole).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(RawCall(&generic, "/rapidplan.v1.Planner/NoSuchMethod", whole).error_code(),
            grpc::StatusCode::UNIMPLEMENTED);
  // Not HTTP/2 at all, on the gRPC port.
  const std::string reply = testing::HttpExchange(server.address(), "GET / HTTP/1.1\r\n\r\n\x01\x02");
  (void)reply;
  v1::PlanResponse response;
  EXPECT_OK(CallPlan(c.stub.get(), ScenarioRequest(1), &response));
  EXPECT_EQ(response.stats().candidates(), 100u);
}

}  // namespace
}  // namespace rapidplan
