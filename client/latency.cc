#include "client/latency.h"

#include "client/histogram.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <numeric>

namespace rapidplan {
namespace {

constexpr double kBucketGrowth = 1.02;
constexpr double kSmallestUs = 1.0;

}  // namespace

double NearestRankPercentile(const std::vector<double>& sorted, double percent) {
  const double n = static_cast<double>(sorted.size());
  // The rank is computed with a small tolerance so that e.g. 0.9 * 100 is 90, not 90.000000001.
  const double rank = std::ceil(percent / 100.0 * n - 1e-9);
  const std::size_t index = static_cast<std::size_t>(std::clamp(rank, 1.0, n)) - 1;
  return sorted[index];
}

LatencySummary SummarizeLatencies(std::vector<double> samples_ms) {
  LatencySummary s;
  s.count = samples_ms.size();
  if (samples_ms.empty()) return s;
  std::sort(samples_ms.begin(), samples_ms.end());
  s.min_ms = samples_ms.front();
  s.max_ms = samples_ms.back();
  s.mean_ms = std::accumulate(samples_ms.begin(), samples_ms.end(), 0.0) / samples_ms.size();
  s.p50_ms = NearestRankPercentile(samples_ms, 50);
  s.p90_ms = NearestRankPercentile(samples_ms, 90);
  s.p99_ms = NearestRankPercentile(samples_ms, 99);
  s.p10_ms = NearestRankPercentile(samples_ms, 10);
  s.p25_ms = NearestRankPercentile(samples_ms, 25);
  s.p75_ms = NearestRankPercentile(samples_ms, 75);
  s.p95_ms = NearestRankPercentile(samples_ms, 95);
  s.p999_ms = NearestRankPercentile(samples_ms, 99.9);
  return s;
}

LatencySummary SummarizeHistogram(const LogHistogram& h) {
  LatencySummary s;
  s.count = h.count();
  if (s.count == 0) return s;
  s.min_ms = h.min();
  s.max_ms = h.max();
  s.mean_ms = h.mean();
  s.p10_ms = h.Percentile(10);
  s.p25_ms = h.Percentile(25);
  s.p50_ms = h.Percentile(50);
  s.p75_ms = h.Percentile(75);
  s.p90_ms = h.Percentile(90);
  s.p95_ms = h.Percentile(95);
  s.p99_ms = h.Percentile(99);
  s.p999_ms = h.Percentile(99.9);
  return s;
}

std::vector<double> MergeLatencies(std::vector<std::vector<double>>&& per_worker) {
  std::size_t total = 0;
  for (const auto& samples : per_worker) total += samples.size();
  std::vector<double> merged;
  merged.reserve(total);
  for (auto& samples : per_worker) {
    merged.insert(merged.end(), std::make_move_iterator(samples.begin()),
                  std::make_move_iterator(samples.end()));
  }
  per_worker.clear();
  return merged;
}

void LiveLatencyHistogram::Record(double latency_ms) {
  const double us = latency_ms * 1000.0;
  std::size_t bucket = 0;
  if (us > kSmallestUs) {
    const double index = std::log(us / kSmallestUs) / std::log(kBucketGrowth);
    bucket = static_cast<std::size_t>(std::min(index, static_cast<double>(kBuckets - 1)));
  }
  counts_[bucket].fetch_add(1, std::memory_order_relaxed);
}

double LiveLatencyHistogram::ApproximatePercentile(double percent) const {
  std::array<uint64_t, kBuckets> counts;
  uint64_t total = 0;
  for (std::size_t i = 0; i < kBuckets; ++i) {
    counts[i] = counts_[i].load(std::memory_order_relaxed);
    total += counts[i];
  }
  if (total == 0) return 0.0;
  const uint64_t rank = std::max<uint64_t>(
      1, static_cast<uint64_t>(std::ceil(percent / 100.0 * static_cast<double>(total) - 1e-9)));
  uint64_t seen = 0;
  std::size_t bucket = 0;
  for (; bucket < kBuckets; ++bucket) {
    seen += counts[bucket];
    if (seen >= rank) break;
  }
  bucket = std::min(bucket, kBuckets - 1);
  return kSmallestUs * std::pow(kBucketGrowth, bucket + 0.5) / 1000.0;
}

}  // namespace rapidplan
