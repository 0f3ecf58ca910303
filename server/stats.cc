#include "server/stats.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace rapidplan {
namespace {

// A Prometheus float: shortest round-trip form, +Inf spelled as the format wants.
std::string Number(double v) {
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  char buffer[64];
  for (int precision = 6; precision <= 17; ++precision) {  // the shortest that reads back exactly
    std::snprintf(buffer, sizeof buffer, "%.*g", precision, v);
    if (std::strtod(buffer, nullptr) == v) break;
  }
  return buffer;
}

// Label values escape backslash, double quote and newline (exposition format 0.0.4).
std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '\\') out += "\\\\";
    else if (c == '"') out += "\\\"";
    else if (c == '\n') out += "\\n";
    else out += c;
  }
  return out;
}

}  // namespace

const char* StatusCodeName(int code) {
  static const char* const kNames[] = {
      "OK",        "CANCELLED",         "UNKNOWN",          "INVALID_ARGUMENT",  "DEADLINE_EXCEEDED",
      "NOT_FOUND", "ALREADY_EXISTS",    "PERMISSION_DENIED", "RESOURCE_EXHAUSTED",
      "FAILED_PRECONDITION", "ABORTED", "OUT_OF_RANGE",     "UNIMPLEMENTED",     "INTERNAL",
      "UNAVAILABLE", "DATA_LOSS",       "UNAUTHENTICATED"};
  if (code < 0 || code > 16) return "UNKNOWN";
  return kNames[code];
}

double ServerStatistics::BucketUpperMs(int k) { return 0.05 * std::ldexp(1.0, k); }

ServerStatistics::ServerStatistics() : start_(std::chrono::steady_clock::now()) {}

double ServerStatistics::UptimeSeconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void ServerStatistics::RecordCall(const std::string& method, const std::string& code,
                                  double latency_ms) {
  int bucket = 0;
  while (bucket < kBuckets && latency_ms > BucketUpperMs(bucket)) ++bucket;
  std::lock_guard<std::mutex> lock(mutex_);
  ++calls_[{method, code}];
  Histogram& h = latency_[method];
  ++h.counts[bucket];
  ++h.count;
  h.sum_ms += latency_ms;
}

void ServerStatistics::ToProto(const Gauges& gauges, v1::ServerStats* out) const {
  out->set_candidates_evaluated(candidates_.load(std::memory_order_relaxed));
  out->set_queued_calls(gauges.queued_calls);
  out->set_running_calls(gauges.running_calls);
  out->set_frames_dropped(frames_dropped_.load(std::memory_order_relaxed));
  out->set_uptime_s(UptimeSeconds());
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& [key, count] : calls_) {
    (*out->mutable_calls_by_method_and_code())[key.first + "/" + key.second] = count;
  }
  for (const auto& [method, h] : latency_) {
    v1::LatencyHistogram& p = (*out->mutable_latency_ms())[method];
    uint64_t cumulative = 0;
    for (int k = 0; k <= kBuckets; ++k) {
      cumulative += h.counts[k];
      p.add_upper_bounds_ms(k < kBuckets ? BucketUpperMs(k) : INFINITY);
      p.add_cumulative_counts(cumulative);
    }
    p.set_count(h.count);
    p.set_sum_ms(h.sum_ms);
  }
}

std::string ServerStatistics::PrometheusText(const Gauges& gauges) const {
  std::string out;
  out += "# HELP rapidplan_calls_total Finished calls by RPC and gRPC status code.\n";
  out += "# TYPE rapidplan_calls_total counter\n";
  std::map<std::string, Histogram> latency;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [key, count] : calls_) {
      out += "rapidplan_calls_total{method=\"" + Escape(key.first) + "\",code=\"" +
             Escape(key.second) + "\"} " + std::to_string(count) + "\n";
    }
    latency = latency_;
  }
  out += "# HELP rapidplan_call_latency_seconds Wall time of finished calls by RPC.\n";
  out += "# TYPE rapidplan_call_latency_seconds histogram\n";
  for (const auto& [method, h] : latency) {
    const std::string label = "method=\"" + Escape(method) + "\"";
    uint64_t cumulative = 0;
    for (int k = 0; k <= kBuckets; ++k) {
      cumulative += h.counts[k];
      const std::string le = k < kBuckets ? Number(BucketUpperMs(k) / 1000.0) : "+Inf";
      out += "rapidplan_call_latency_seconds_bucket{" + label + ",le=\"" + le + "\"} " +
             std::to_string(cumulative) + "\n";
    }
    out += "rapidplan_call_latency_seconds_sum{" + label + "} " + Number(h.sum_ms / 1000.0) + "\n";
    out += "rapidplan_call_latency_seconds_count{" + label + "} " + std::to_string(h.count) + "\n";
  }
  out += "# HELP rapidplan_candidates_evaluated_total Candidate trajectories evaluated.\n";
  out += "# TYPE rapidplan_candidates_evaluated_total counter\n";
  out += "rapidplan_candidates_evaluated_total " +
         std::to_string(candidates_.load(std::memory_order_relaxed)) + "\n";
  out += "# HELP rapidplan_stream_frames_dropped_total PlanStream frames dropped as stale.\n";
  out += "# TYPE rapidplan_stream_frames_dropped_total counter\n";
  out += "rapidplan_stream_frames_dropped_total " +
         std::to_string(frames_dropped_.load(std::memory_order_relaxed)) + "\n";
  out += "# HELP rapidplan_queued_calls Calls waiting for a planning slot.\n";
  out += "# TYPE rapidplan_queued_calls gauge\n";
  out += "rapidplan_queued_calls " + std::to_string(gauges.queued_calls) + "\n";
  out += "# HELP rapidplan_running_calls Planning slots in use.\n";
  out += "# TYPE rapidplan_running_calls gauge\n";
  out += "rapidplan_running_calls " + std::to_string(gauges.running_calls) + "\n";
  out += "# HELP rapidplan_threads Planning slots (--threads).\n";
  out += "# TYPE rapidplan_threads gauge\n";
  out += "rapidplan_threads " + std::to_string(gauges.threads) + "\n";
  out += "# HELP rapidplan_max_queued_calls Queue limit (--max-queued-calls).\n";
  out += "# TYPE rapidplan_max_queued_calls gauge\n";
  out += "rapidplan_max_queued_calls " + std::to_string(gauges.max_queued_calls) + "\n";
  out += "# HELP rapidplan_uptime_seconds Seconds since the server started.\n";
  out += "# TYPE rapidplan_uptime_seconds gauge\n";
  out += "rapidplan_uptime_seconds " + Number(UptimeSeconds()) + "\n";
  return out;
}

}  // namespace rapidplan
