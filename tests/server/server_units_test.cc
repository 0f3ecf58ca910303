// The server's parts without gRPC: admission (slots + bounded queue), statistics and their
// Prometheus text, and the metrics HTTP endpoint on a real loopback socket.
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <functional>
#include <chrono>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "server/admission.h"
#include "server/metrics_http.h"
#include "server/stats.h"
#include "tests/support/http.h"

namespace rapidplan {
namespace {

using Clock = std::chrono::system_clock;
constexpr auto kNever = Clock::time_point::max();

void WaitUntil(const std::function<bool()>& condition) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!condition() && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_TRUE(condition());
}

TEST(Admission, QueueBeyondItsLimitIsRefusedAtOnce) {
  Admission admission(1, 2);
  ASSERT_EQ(admission.Acquire(kNever, nullptr), Admission::Result::kAdmitted);
  std::atomic<int> admitted{0};
  std::thread a([&] {
    if (admission.Acquire(kNever, nullptr) == Admission::Result::kAdmitted) ++admitted, admission.Release();
  });
  std::thread b([&] {
    if (admission.Acquire(kNever, nullptr) == Admission::Result::kAdmitted) ++admitted, admission.Release();
  });
  WaitUntil([&] { return admission.queued() == 2; });
  EXPECT_EQ(admission.Acquire(kNever, nullptr), Admission::Result::kQueueFull);
  EXPECT_EQ(admission.running(), 1u);
  admission.Release();
  a.join();
  b.join();
  EXPECT_EQ(admitted, 2);
  EXPECT_EQ(admission.queued(), 0u);
  EXPECT_EQ(admission.running(), 0u);
}

TEST(Admission, WaitingCallsLeaveAtTheirDeadlineOrWhenCancelled) {
  Admission admission(1, 4);
  ASSERT_EQ(admission.Acquire(kNever, nullptr), Admission::Result::kAdmitted);
  EXPECT_EQ(admission.Acquire(Clock::now() + std::chrono::milliseconds(30), nullptr),
            Admission::Result::kDeadline);
  std::atomic<bool> cancel{false};
  Admission::Result result = Admission::Result::kAdmitted;
  std::thread waiter([&] { result = admission.Acquire(kNever, [&] { return cancel.load(); }); });
  WaitUntil([&] { return admission.queued() == 1; });
  cancel = true;
  waiter.join();
  EXPECT_EQ(result, Admission::Result::kCancelled);
  EXPECT_EQ(admission.queued(), 0u);
  admission.Release();
  EXPECT_EQ(admission.Acquire(kNever, nullptr), Admission::Result::kAdmitted);
}

TEST(Admission, ZeroQueueRefusesWhenBusy) {
  Admission admission(2, 0);
  ASSERT_EQ(admission.Acquire(kNever, nullptr), Admission::Result::kAdmitted);
  ASSERT_EQ(admission.Acquire(kNever, nullptr), Admission::Result::kAdmitted);
  EXPECT_EQ(admission.Acquire(kNever, nullptr), Admission::Result::kQueueFull);
}

TEST(Admission, ExtraSlotsOnlyWhenFreeAndNobodyWaits) {
  Admission admission(3, 4);
  ASSERT_EQ(admission.Acquire(kNever, nullptr), Admission::Result::kAdmitted);
  EXPECT_EQ(admission.TryAcquireMore(5), 2u);
  EXPECT_EQ(admission.running(), 3u);
  EXPECT_EQ(admission.TryAcquireMore(1), 0u);
  admission.Release(3);
  EXPECT_EQ(admission.running(), 0u);
}

TEST(Statistics, CountsAndHistogramsMatchTheRecordedCalls) {
  ServerStatistics stats;
  stats.RecordCall("Plan", "OK", 0.01);   // first bucket (<= 0.05 ms)
  stats.RecordCall("Plan", "OK", 3.0);    // <= 3.2 ms
  stats.RecordCall("Plan", "INVALID_ARGUMENT", 1e9);  // +Inf
  stats.AddCandidates(250);
  v1::ServerStats proto;
  ServerStatistics::Gauges gauges;
  gauges.queued_calls = 3;
  stats.ToProto(gauges, &proto);
  EXPECT_EQ(proto.calls_by_method_and_code().at("Plan/OK"), 2u);
  EXPECT_EQ(proto.calls_by_method_and_code().at("Plan/INVALID_ARGUMENT"), 1u);
  EXPECT_EQ(proto.candidates_evaluated(), 250u);
  EXPECT_EQ(proto.queued_calls(), 3u);
  const v1::LatencyHistogram& h = proto.latency_ms().at("Plan");
  ASSERT_EQ(h.upper_bounds_ms_size(), ServerStatistics::kBuckets + 1);
  EXPECT_EQ(h.cumulative_counts(0), 1u);
  EXPECT_EQ(h.cumulative_counts(6), 2u);  // 0.05 * 2^6 = 3.2 ms
  EXPECT_EQ(h.cumulative_counts(5), 1u);  // 1.6 ms
  EXPECT_EQ(h.cumulative_counts(ServerStatistics::kBuckets), 3u);
  EXPECT_TRUE(std::isinf(h.upper_bounds_ms(ServerStatistics::kBuckets)));
  EXPECT_EQ(h.count(), 3u);

  const std::string text = stats.PrometheusText(gauges);
  EXPECT_NE(text.find("rapidplan_calls_total{method=\"Plan\",code=\"OK\"} 2\n"), std::string::npos);
  EXPECT_NE(text.find("rapidplan_call_latency_seconds_bucket{method=\"Plan\",le=\"+Inf\"} 3\n"),
            std::string::npos);
  EXPECT_NE(text.find("rapidplan_call_latency_seconds_count{method=\"Plan\"} 3\n"), std::string::npos);
  EXPECT_NE(text.find("rapidplan_candidates_evaluated_total 250\n"), std::string::npos);
  EXPECT_NE(text.find("rapidplan_queued_calls 3\n"), std::string::npos);
  // Every line is a comment or `name{labels} value` with a number that parses.
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.rfind("# ", 0) == 0) continue;
    const size_t space = line.rfind(' ');
    ASSERT_NE(space, std::string::npos) << line;
    const std::string value = line.substr(space + 1);
    if (value != "+Inf") {
      size_t used = 0;
      std::stod(value, &used);
      EXPECT_EQ(used, value.size()) << line;
    }
  }
}

std::string HttpExchange(int port, const std::string& request) {
  return testing::HttpExchange("127.0.0.1:" + std::to_string(port), request);
}

TEST(MetricsHttp, ServesMetricsAndRefusesEverythingElse) {
  int scrapes = 0;
  MetricsHttpServer server([&] { return "up " + std::to_string(++scrapes) + "\n"; });
  std::string error;
  ASSERT_TRUE(server.Start("127.0.0.1:0", &error)) << error;
  ASSERT_GT(server.port(), 0);
  const std::string ok = HttpExchange(server.port(), "GET /metrics HTTP/1.1\r\nHost: x\r\n\r\n");
  EXPECT_EQ(ok.rfind("HTTP/1.1 200 OK\r\n", 0), 0u) << ok;
  EXPECT_NE(ok.find("Content-Type: text/plain; version=0.0.4"), std::string::npos);
  EXPECT_NE(ok.find("Content-Length: 5\r\n"), std::string::npos);
  EXPECT_EQ(ok.substr(ok.find("\r\n\r\n") + 4), "up 1\n");
  // The request head may arrive in pieces.
  EXPECT_EQ(HttpExchange(server.port(), "GET /metrics?x=1 HTTP/1.0\r\n\r\n").rfind("HTTP/1.1 200", 0), 0u);
  EXPECT_EQ(HttpExchange(server.port(), "GET / HTTP/1.1\r\n\r\n").rfind("HTTP/1.1 404", 0), 0u);
  EXPECT_EQ(HttpExchange(server.port(), "POST /metrics HTTP/1.1\r\n\r\n").rfind("HTTP/1.1 405", 0), 0u);
  EXPECT_EQ(HttpExchange(server.port(), "garbage\r\n\r\n").rfind("HTTP/1.1 400", 0), 0u);
  EXPECT_EQ(HttpExchange(server.port(), std::string(10000, 'a')).rfind("HTTP/1.1 400", 0), 0u);
  const std::string head = HttpExchange(server.port(), "HEAD /metrics HTTP/1.1\r\n\r\n");
  EXPECT_EQ(head.rfind("HTTP/1.1 200", 0), 0u);
  EXPECT_EQ(head.substr(head.find("\r\n\r\n") + 4), "");
  // A client that connects and sends nothing does not wedge it (2 s head timeout).
  const int idle = testing::ConnectLoopback("127.0.0.1:" + std::to_string(server.port()));
  ASSERT_GE(idle, 0);
  EXPECT_EQ(HttpExchange(server.port(), "GET /metrics HTTP/1.1\r\n\r\n").rfind("HTTP/1.1 200", 0), 0u);
  close(idle);
  server.Stop();
}

// The head limit is 8192 bytes, its closing blank line included.
TEST(MetricsHttp, TheHeadLimitIs8KiBExactly) {
  MetricsHttpServer server([] { return std::string("up 1\n"); });
  std::string error;
  ASSERT_TRUE(server.Start("127.0.0.1:0", &error)) << error;
  auto head_of = [](size_t size) {
    std::string head = "GET /metrics HTTP/1.1\r\nX-Pad: ";
    head += std::string(size - head.size() - 4, 'p');
    return head + "\r\n\r\n";
  };
  ASSERT_EQ(head_of(8192).size(), 8192u);
  EXPECT_EQ(HttpExchange(server.port(), head_of(8192)).rfind("HTTP/1.1 200", 0), 0u);
  EXPECT_EQ(HttpExchange(server.port(), head_of(8193)).rfind("HTTP/1.1 400", 0), 0u);
  EXPECT_EQ(HttpExchange(server.port(), head_of(9216)).rfind("HTTP/1.1 400", 0), 0u);
}

TEST(MetricsHttp, BadAddressesAreErrorsNamingTheFlag) {
  MetricsHttpServer server([] { return std::string(); });
  std::string error;
  EXPECT_FALSE(server.Start("no-port", &error));
  EXPECT_NE(error.find("--metrics-listen no-port"), std::string::npos) << error;
}

}  // namespace
}  // namespace rapidplan
