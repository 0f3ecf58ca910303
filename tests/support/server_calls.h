// gRPC helpers shared by the server's end-to-end tests: a channel and stub to a ServerProcess,
// requests from the built-in scenarios, calls with deadlines, GetStats, waiting for a condition.
//   testing::ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
//   testing::Connection c(server);
//   EXPECT_OK(testing::CallPlan(c.stub.get(), testing::ScenarioRequest(1), &response));
#pragma once

#include <sys/resource.h>

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>
#include <thread>

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "rapidplan/v1/planner.grpc.pb.h"
#include "tests/support/http.h"
#include "tests/support/requests.h"
#include "tests/support/server_process.h"
#include "tests/support/status_matchers.h"

namespace rapidplan::testing {

// An insecure channel to the server and a Planner stub on it.
struct Connection {
  explicit Connection(const ServerProcess& server)
      : channel(grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials())),
        stub(v1::Planner::NewStub(channel)) {}
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Planner::Stub> stub;
};

// A unary call of `method` ("/rapidplan.v1.Planner/Check") with raw bytes as the request message
// (for bytes the typed stubs cannot send); its status.
inline grpc::Status RawCall(grpc::GenericStub* stub, const std::string& method,
                            const std::string& bytes,
                            std::chrono::milliseconds timeout = std::chrono::seconds(120)) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + timeout);
  grpc::Slice slice(bytes);
  grpc::ByteBuffer request(&slice, 1), response;
  grpc::CompletionQueue cq;
  auto call = stub->PrepareUnaryCall(&context, method, request, &cq);
  call->StartCall();
  grpc::Status status;
  call->Finish(&response, &status, reinterpret_cast<void*>(1));
  void* tag;
  bool ok;
  EXPECT_TRUE(cq.Next(&tag, &ok));
  return status;
}

// The health service's status for the whole server on `channel` (HealthCheck): "SERVING",
// "NOT_SERVING", or "" when the call failed.
inline std::string HealthStatus(const std::shared_ptr<grpc::Channel>& channel);

// Lowers a running server's descriptor limit to `limit` (prlimit, soft and hard), then opens
// `count` idle loopback connections to `address` into `flood`: a flood that exhausts the
// descriptors. False when the limit could not be lowered.
inline bool FloodUnderLimit(pid_t pid, const std::string& address, rlim_t limit, int count,
                            std::vector<int>* flood) {
  const rlimit tight{limit, limit};
  if (prlimit(pid, RLIMIT_NOFILE, &tight, nullptr) != 0) return false;
  for (int i = 0; i < count; ++i) flood->push_back(ConnectLoopback(address));
  return true;
}

// A stopping-prisms problem (100 candidates by default) drawn from `seed`.
inline v1::PlanRequest ScenarioRequest(uint64_t seed, const char* scenario = "stopping-prisms") {
  v1::PlanRequest request;
  EXPECT_TRUE(DrawScenarioRequest(scenario, seed, &request)) << scenario;
  return request;
}

// The same request with a time budget only (ms).
inline v1::PlanRequest TimedRequest(uint64_t seed, double time_ms) {
  v1::PlanRequest request = ScenarioRequest(seed);
  request.mutable_budget()->set_max_candidates(0);
  request.mutable_budget()->set_time_ms(time_ms);
  return request;
}

inline std::chrono::system_clock::time_point In(std::chrono::milliseconds ms) {
  return std::chrono::system_clock::now() + ms;
}

inline grpc::Status CallPlan(v1::Planner::Stub* stub, const v1::PlanRequest& request,
                             v1::PlanResponse* response,
                             std::chrono::milliseconds deadline = std::chrono::seconds(20)) {
  grpc::ClientContext context;
  context.set_deadline(In(deadline));
  return stub->Plan(&context, request, response);
}

// A PlanBatch of the scenario's first `n` problems (seeds 1 to n), each asking for `sample_points`.
inline v1::PlanBatchRequest BatchOf(int n, uint32_t sample_points, const char* scenario = "stopping-prisms") {
  v1::PlanBatchRequest batch;
  for (int i = 0; i < n; ++i) {
    v1::PlanRequest* p = batch.add_problems();
    *p = ScenarioRequest(static_cast<uint64_t>(i + 1), scenario);
    p->set_sample_points(sample_points);
  }
  return batch;
}

// PlanBatch with a deadline, waiting for the channel to be ready.
inline grpc::Status CallBatch(v1::Planner::Stub* stub, const v1::PlanBatchRequest& request,
                       v1::PlanBatchResponse* response, std::chrono::milliseconds deadline = std::chrono::seconds(60)) {
  grpc::ClientContext context;
  context.set_deadline(In(deadline));
  context.set_wait_for_ready(true);
  return stub->PlanBatch(&context, request, response);
}

// grpc.health.v1.Health/Check of the empty request (service ""), with a 5 s deadline. `reply`
// gets the answer's bytes: "\x08\x01" SERVING, "\x08\x02" NOT_SERVING ("" when the call fails).
inline grpc::Status HealthCheck(const std::shared_ptr<grpc::Channel>& channel, std::string* reply) {
  grpc::ClientContext context;
  context.set_deadline(In(std::chrono::seconds(5)));
  grpc::Slice empty("");
  grpc::ByteBuffer request_bytes(&empty, 1), response_bytes;
  grpc::GenericStub generic(channel);
  grpc::CompletionQueue cq;
  auto call = generic.PrepareUnaryCall(&context, "/grpc.health.v1.Health/Check", request_bytes, &cq);
  call->StartCall();
  grpc::Status status;
  call->Finish(&response_bytes, &status, reinterpret_cast<void*>(1));
  void* tag;
  bool ok;
  cq.Next(&tag, &ok);
  reply->clear();
  std::vector<grpc::Slice> slices;
  if (status.ok() && response_bytes.Dump(&slices).ok()) {
    for (const auto& slice : slices) reply->append(reinterpret_cast<const char*>(slice.begin()), slice.size());
  }
  return status;
}

inline std::string HealthStatus(const std::shared_ptr<grpc::Channel>& channel) {
  std::string bytes;
  HealthCheck(channel, &bytes);
  if (bytes == std::string("\x08\x01", 2)) return "SERVING";
  if (bytes == std::string("\x08\x02", 2)) return "NOT_SERVING";
  return bytes;
}

inline v1::ServerStats GetStats(v1::Planner::Stub* stub) {
  grpc::ClientContext context;
  context.set_deadline(In(std::chrono::seconds(10)));
  v1::ServerStats stats;
  EXPECT_OK(stub->GetStats(&context, v1::GetStatsRequest(), &stats));
  return stats;
}

inline uint64_t CallCount(const v1::ServerStats& stats, const std::string& key) {
  const auto found = stats.calls_by_method_and_code().find(key);
  return found == stats.calls_by_method_and_code().end() ? 0 : found->second;
}

// Polls `condition` every 2 ms for up to 20 s; false if it never held.
inline bool Eventually(const std::function<bool()>& condition) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < until) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return condition();
}

}  // namespace rapidplan::testing
