// Server-side statistics: calls by RPC and status code, a latency histogram per RPC (log-spaced
// buckets), candidates evaluated, stream frames dropped, uptime. Thread-safe; cheap enough to
// record every call (one mutex, a few map look-ups). Exported as the GetStats message and as
// Prometheus text exposition format 0.0.4.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>

#include "rapidplan/v1/planner.pb.h"

namespace rapidplan {

class ServerStatistics {
 public:
  // Bucket upper bounds in ms: 0.05 * 2^k, k = 0..kBuckets-1 (50 us .. ~6.7 min), then +Inf.
  static constexpr int kBuckets = 24;
  static double BucketUpperMs(int k);

  ServerStatistics();

  // One finished call: its RPC name ("Plan"), status code name ("OK") and wall time.
  void RecordCall(const std::string& method, const std::string& code, double latency_ms);
  void AddCandidates(uint64_t n) { candidates_.fetch_add(n, std::memory_order_relaxed); }
  void AddFramesDropped(uint64_t n) { frames_dropped_.fetch_add(n, std::memory_order_relaxed); }
  double UptimeSeconds() const;

  // Gauges read at export time (queue depth, calls running).
  struct Gauges {
    uint32_t queued_calls = 0;
    uint32_t running_calls = 0;
    uint32_t threads = 0;
    uint32_t max_queued_calls = 0;
  };
  void ToProto(const Gauges& gauges, v1::ServerStats* out) const;
  std::string PrometheusText(const Gauges& gauges) const;

 private:
  struct Histogram {
    std::array<uint64_t, kBuckets + 1> counts{};  // per bucket, not cumulative; last is +Inf
    uint64_t count = 0;
    double sum_ms = 0;
  };
  const std::chrono::steady_clock::time_point start_;
  mutable std::mutex mutex_;
  std::map<std::pair<std::string, std::string>, uint64_t> calls_;
  std::map<std::string, Histogram> latency_;
  std::atomic<uint64_t> candidates_{0};
  std::atomic<uint64_t> frames_dropped_{0};
};

// The gRPC status code's canonical name, e.g. "RESOURCE_EXHAUSTED".
const char* StatusCodeName(int code);

}  // namespace rapidplan
