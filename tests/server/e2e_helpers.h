// Helpers shared by the server's end-to-end tests: requests from the built-in scenarios, calls
// with deadlines, GetStats, raw HTTP on a real socket, waiting for a condition.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <chrono>
#include <functional>
#include <string>
#include <thread>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "kernels/planner.h"
#include "kernels/random.h"
#include "rapidplan/v1/planner.grpc.pb.h"
#include "scenes/scenarios.h"
#include "server/wire.h"

namespace rapidplan::testing {

// A stopping-prisms problem (100 candidates by default) drawn from `seed`.
inline v1::PlanRequest ScenarioRequest(uint64_t seed, const char* scenario = "stopping-prisms") {
  Random rng(seed);
  PlanProblem problem;
  EXPECT_TRUE(DrawScenarioProblem(scenario, rng, &problem));
  v1::PlanRequest request;
  PlanProblemToProto(problem, &request);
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

inline v1::ServerStats GetStats(v1::Planner::Stub* stub) {
  grpc::ClientContext context;
  context.set_deadline(In(std::chrono::seconds(10)));
  v1::ServerStats stats;
  EXPECT_TRUE(stub->GetStats(&context, v1::GetStatsRequest(), &stats).ok());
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

// Sends `request` to 127.0.0.1:port and returns everything the server answers until it closes.
inline std::string HttpExchange(const std::string& address, const std::string& request) {
  const int port = std::stoi(address.substr(address.rfind(':') + 1));
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  timeval timeout{5, 0};  // a server that never closes fails the test rather than hanging it
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return "";
  }
  send(fd, request.data(), request.size(), MSG_NOSIGNAL);
  std::string reply;
  char buffer[4096];
  ssize_t n;
  while ((n = recv(fd, buffer, sizeof buffer, 0)) > 0) reply.append(buffer, static_cast<size_t>(n));
  close(fd);
  return reply;
}

}  // namespace rapidplan::testing
