// Request latencies of a load test: exact summaries of every recorded sample, and a coarse live
// histogram for the progress line.
//
// Percentiles are nearest-rank on the sorted samples: p_k is the smallest sample x such that at
// least k% of the samples are <= x, i.e. the sample at 1-based rank ceil(k/100 * n). Every value is
// in milliseconds.
//
// Example:
//   std::vector<std::vector<double>> per_worker = ...;   // each worker appends its own samples
//   LatencySummary s = SummarizeLatencies(MergeLatencies(std::move(per_worker)));
//   std::printf("p99 %.3f ms\n", s.p99_ms);
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace rapidplan {

struct LatencySummary {
  std::size_t count = 0;  // all other fields are 0 when count is 0
  double min_ms = 0, mean_ms = 0, p50_ms = 0, p90_ms = 0, p99_ms = 0, max_ms = 0;
  double p10_ms = 0, p25_ms = 0, p75_ms = 0, p95_ms = 0, p999_ms = 0;
};

class LogHistogram;
// The same summary from a log-bucketed histogram (client/histogram.h): min, max and mean exact,
// percentiles within 1%. This is what the load test reports.
LatencySummary SummarizeHistogram(const LogHistogram& histogram);

// Nearest-rank percentile of `sorted` (ascending, non-empty), percent in (0, 100].
double NearestRankPercentile(const std::vector<double>& sorted, double percent);

// Sorts `samples_ms` and summarises them.
LatencySummary SummarizeLatencies(std::vector<double> samples_ms);

// Concatenates the workers' samples (each worker records into its own vector, without locks).
std::vector<double> MergeLatencies(std::vector<std::vector<double>>&& per_worker);

// A fixed, log-spaced histogram that any number of threads record into while another reads
// quantiles: cheap enough to read four times a second whatever the sample count, at the cost of
// precision (buckets grow by 2%, from 1 us to about 48 min). For the live progress line only.
class LiveLatencyHistogram {
 public:
  void Record(double latency_ms);
  // Approximate quantile (geometric centre of the bucket holding the nearest-rank sample); 0 when
  // empty. Concurrent records may or may not be seen.
  double ApproximatePercentile(double percent) const;

 private:
  static constexpr std::size_t kBuckets = 1100;
  std::array<std::atomic<uint64_t>, kBuckets> counts_{};
};

}  // namespace rapidplan
