// Measurements of the service, not tests (nothing here asserts a time): each starts the real
// rapidplan-server and prints what a probe costs. Built with the tests (it needs GoogleTest and
// the server binary), never registered with ctest. Run one on a quiet machine:
//   build/bench/rapidplan-bench-service-probes --gtest_filter='CallTime.SlowItem'
//   build/bench/rapidplan-bench-service-probes --gtest_list_tests
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "rapidplan/v1/planner.grpc.pb.h"
#include "server/stats.h"
#include "tests/support/hostile_requests.h"
#include "tests/support/requests.h"
#include "tests/support/server_calls.h"
#include "tests/support/server_process.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

using namespace std::chrono_literals;
using testing::BatchOf;
using testing::Bipyramid32;
using testing::CallBatch;
using testing::CallPlan;
using testing::Connection;
using testing::GetStats;
using testing::Gray16Png;
using testing::PngDepthRequest;
using testing::Prism32;
using testing::ScenarioRequest;
using testing::ServerProcess;

// `n` stopping-prisms items, each labelled by the ground truth.
v1::CheckRequest LongCheck(int n) { return testing::DrawCheckRequest("stopping-prisms", 6, n, true); }

grpc::Status CallCheck(v1::Planner::Stub* stub, const v1::CheckRequest& request,
                       v1::CheckResponse* response) {
  grpc::ClientContext context;
  context.set_deadline(testing::In(std::chrono::seconds(60)));
  return stub->Check(&context, request, response);
}

// The VmHWM line of /proc/PID/status: the process's peak resident set.
std::string PeakRss(pid_t pid) {
  std::string peak;
  if (FILE* f = std::fopen(("/proc/" + std::to_string(pid) + "/status").c_str(), "r")) {
    char line[256];
    while (std::fgets(line, sizeof line, f)) {
      if (std::strncmp(line, "VmHWM:", 6) == 0) peak = std::string(line + 6, std::strlen(line + 6) - 1);
    }
    std::fclose(f);
  }
  return peak;
}

// A 2048 x 2048 PNG16 whose stream holds 2 GiB of zeros after the rows (~2 MB on the wire), sent
// with a 30 s deadline; prints the time to the answer and the server's peak RSS.
TEST(PngLimits, BloatedPngCost) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  v1::PlanRequest request = testing::Png2048DepthRequest(uint64_t{2} << 30);
  v1::DepthImage* image = request.mutable_depth()->mutable_image();
  std::printf("payload %zu bytes\n", image->data().size());
  const auto start = std::chrono::steady_clock::now();
  v1::PlanResponse response;
  const grpc::Status status = testing::CallPlan(c.stub.get(), request, &response, 30000ms);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::string peak;
  if (FILE* f = std::fopen(("/proc/" + std::to_string(server.pid()) + "/status").c_str(), "r")) {
    char line[256];
    while (std::fgets(line, sizeof line, f)) {
      if (std::strncmp(line, "VmHWM", 5) == 0) peak = line;
    }
    std::fclose(f);
  }
  std::printf("answer %s after %.1f ms: %s; server %s", StatusCodeName(status.error_code()), ms,
              status.error_message().c_str(), peak.c_str());
}


TEST(CallTime, BipyramidValidationCost) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  Connection c(server);
  for (int n : {1, 100, 1000}) {
    v1::CheckRequest request = LongCheck(1);
    for (int i = 0; i < n; ++i) {
      *request.mutable_convex()->add_obstacles() = Bipyramid32(100 + 3 * (i % 100), 3 * (i / 100));
    }
    const auto start = std::chrono::steady_clock::now();
    grpc::ClientContext context;
    v1::CheckResponse response;
    const grpc::Status status = c.stub->Check(&context, request, &response);
    std::printf("%d bipyramids (%zu bytes): %s %.1f ms\n", n, request.ByteSizeLong(),
                status.error_message().c_str(),
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  }
}

TEST(CallTime, PrismValidationCost) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  Connection c(server);
  for (int n : {1, 100, 1000}) {
    v1::CheckRequest request = LongCheck(1);
    for (int i = 0; i < n; ++i) *request.mutable_convex()->add_obstacles() = Prism32(100 + 3 * (i % 100), 3 * (i / 100));
    const auto start = std::chrono::steady_clock::now();
    grpc::ClientContext context;
    v1::CheckResponse response;
    const grpc::Status status = c.stub->Check(&context, request, &response);
    std::printf("%d prisms: %s %.1f ms\n", n, status.error_message().c_str(),
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  }
}


TEST(CallTime, LongCheckCost) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  Connection c(server);
  for (int n : {1000, 10000}) {
    const auto start = std::chrono::steady_clock::now();
    grpc::ClientContext context;
    v1::CheckResponse response;
    const grpc::Status status = c.stub->Check(&context, LongCheck(n), &response);
    std::printf("%d items: %s %.1f ms\n", n, status.error_message().c_str(),
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  }
}


// Each probe on a fresh server: the answer, the time to it, the server's peak RSS.
TEST(Probes, ProbeCosts) {
  auto run = [](const char* name, const std::function<grpc::Status(v1::Planner::Stub*)>& call) {
    ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
    grpc::ChannelArguments arguments;
    arguments.SetMaxReceiveMessageSize(-1);
    auto stub = v1::Planner::NewStub(
        grpc::CreateCustomChannel(server.address(), grpc::InsecureChannelCredentials(), arguments));
    const auto start = std::chrono::steady_clock::now();
    const grpc::Status status = call(stub.get());
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    std::printf("%s: %s after %.0f ms (%s); server peak RSS %s\n", name,
                StatusCodeName(status.error_code()), ms, status.error_message().substr(0, 120).c_str(),
                PeakRss(server.pid()).c_str());
  };
  run("batch 1024 x 10000 samples", [](v1::Planner::Stub* stub) {
    v1::PlanBatchResponse response;
    return CallBatch(stub, BatchOf(1024, 10000), &response, 120s);
  });
  run("batch of 5 2048x2048 PNG16", [](v1::Planner::Stub* stub) {
    const v1::PlanRequest big = testing::Png2048DepthRequest(0);
    v1::PlanBatchRequest batch;
    for (int i = 0; i < 5; ++i) *batch.add_problems() = big;
    v1::PlanBatchResponse response;
    return CallBatch(stub, batch, &response, 120s);
  });
  run("Check, one mesh of 3e7 empty vertices (60 MB)", [](v1::Planner::Stub* stub) {
    v1::CheckRequest request = LongCheck(1);
    request.set_skip_fast(true);
    v1::Mesh* mesh = request.mutable_convex()->add_obstacles()->mutable_mesh();
    for (int i = 0; i < 30000000; ++i) mesh->add_vertices();
    for (int i = 0; i < 3; ++i) mesh->add_indices(static_cast<uint32_t>(i));
    grpc::ClientContext context;
    context.set_deadline(testing::In(120s));
    v1::CheckResponse response;
    return stub->Check(&context, request, &response);
  });
}

// One Check item whose ground truth spends its whole query budget (~1e6 queries), alone and then
// with a 200 ms deadline: prints the item's time, and how long the deadline-bound call took to
// answer and to free its slot.
TEST(CallTime, SlowItem) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  Connection c(server);
  v1::CheckRequest request = LongCheck(1);
  v1::Trajectory* t = request.mutable_items(0)->mutable_explicit_();
  t->mutable_alpha()->set_x(1e12), t->mutable_alpha()->set_y(-1e12), t->mutable_alpha()->set_z(1e12);
  t->mutable_beta()->set_x(-1e12), t->mutable_beta()->set_y(1e12), t->mutable_beta()->set_z(-1e12);
  t->set_duration(60);
  {
    grpc::ClientContext context;
    v1::CheckResponse response;
    const grpc::Status status = c.stub->Check(&context, request, &response);
    std::printf("alone: %s, ground truth %.0f ms, query limit %d\n", status.error_message().c_str(),
                response.results_size() ? response.results(0).ground_truth_us() / 1000 : -1.0,
                response.results_size() ? response.results(0).ground_truth_query_limit_reached() : -1);
  }
  const auto start = std::chrono::steady_clock::now();
  grpc::ClientContext context;
  context.set_deadline(testing::In(200ms));
  v1::CheckResponse response;
  const grpc::Status status = c.stub->Check(&context, request, &response);
  const double answered =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  while (GetStats(c.stub.get()).running_calls() != 0) std::this_thread::sleep_for(1ms);
  const double freed =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::printf("200 ms deadline: %s after %.0f ms, slot free after %.0f ms\n",
              StatusCodeName(status.error_code()), answered, freed);
}


// Prints problems/s for separate Plan calls from one client, and for one PlanBatch, with
// --threads 1 and 2.
TEST(PlanBatch, BatchThroughput) {
  for (uint64_t candidates : {100u, 2000u}) {
    std::vector<v1::PlanRequest> problems;
    for (uint64_t seed = 1; seed <= 200; ++seed) {
      v1::PlanRequest r = ScenarioRequest(seed);
      r.mutable_budget()->set_max_candidates(candidates);
      problems.push_back(r);
    }
    for (const char* threads : {"1", "2"}) {
      ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", threads});
      ASSERT_FALSE(server.address().empty());
      Connection c(server);
      auto start = std::chrono::steady_clock::now();
      for (const v1::PlanRequest& r : problems) {
        v1::PlanResponse response;
        ASSERT_OK(CallPlan(c.stub.get(), r, &response));
      }
      const double plan_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      v1::PlanBatchRequest batch;
      for (const v1::PlanRequest& r : problems) *batch.add_problems() = r;
      start = std::chrono::steady_clock::now();
      grpc::ClientContext context;
      context.set_deadline(testing::In(120s));
      v1::PlanBatchResponse response;
      ASSERT_OK(c.stub->PlanBatch(&context, batch, &response));
      const double batch_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::printf("%llu candidates, --threads %s: Plan one by one %.0f problems/s, PlanBatch %.0f "
                  "problems/s (x%.2f)\n",
                  static_cast<unsigned long long>(candidates), threads, 200 / plan_s, 200 / batch_s,
                  plan_s / batch_s);
    }
  }
}


// Through the server (--threads 2), 1 and 2 threads alternating, medians of 7: a Check of 20,000
// stopping-prism trajectories (fast checker) and a 200,000-candidate stopping-prisms Plan.
TEST(ServerThreads, TeamThroughput) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "2"});
  ASSERT_FALSE(server.address().empty());
  Connection connection(server);
  v1::Planner::Stub* stub = connection.stub.get();
  const v1::CheckRequest check = testing::DrawCheckRequest("stopping-prisms", 12, 20000, false);
  v1::PlanRequest plan = ScenarioRequest(6);
  plan.mutable_budget()->set_time_ms(0);
  plan.mutable_budget()->set_max_candidates(200000);
  plan.mutable_budget()->set_seed(6);
  auto seconds = [](auto&& call) {
    const auto start = std::chrono::steady_clock::now();
    call();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  std::vector<double> check_s[2], plan_s[2];
  for (int run = 0; run < 7; ++run) {
    for (uint32_t threads : {1u, 2u}) {
      v1::CheckRequest c = check;
      c.set_threads(threads);
      v1::CheckResponse check_response;
      check_s[threads - 1].push_back(
          seconds([&] { ASSERT_OK(CallCheck(stub, c, &check_response)); }));
      plan.mutable_budget()->set_threads(threads);
      v1::PlanResponse plan_response;
      plan_s[threads - 1].push_back(
          seconds([&] { ASSERT_OK(CallPlan(stub, plan, &plan_response)); }));
      ASSERT_EQ(plan_response.stats().threads(), threads);
    }
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  std::printf("Check 20000 items: 1 thread %.1f ms, 2 threads %.1f ms (x%.2f)\n",
              1e3 * median(check_s[0]), 1e3 * median(check_s[1]),
              median(check_s[0]) / median(check_s[1]));
  std::printf("Plan 200000 candidates: 1 thread %.1f ms, 2 threads %.1f ms (x%.2f)\n",
              1e3 * median(plan_s[0]), 1e3 * median(plan_s[1]),
              median(plan_s[0]) / median(plan_s[1]));
}

}  // namespace
}  // namespace rapidplan
