// A log-bucketed histogram of positive values (HdrHistogram-style): bounded memory, a fixed
// relative precision, and mergeable, so each load-test thread records into its own and the
// summary merges them.
//
// Buckets are geometric: bucket k holds values in [kMin * g^k, kMin * g^(k+1)) with g = 1.02, from
// kMin = 1e-3 (1 us when values are milliseconds) to about 1e7 (2.8 h): 1164 buckets, 9 kB. A
// percentile is answered with the geometric centre of the bucket that holds the nearest-rank
// sample (clamped to the exact min / max), so it is within 1% of the exact nearest-rank sample.
// Values at or below kMin go to bucket 0, above the top to the last bucket; count, min, max and
// the sum (mean) are exact.
//
// Example:
//   LogHistogram h;                 // per thread
//   h.Record(latency_ms);
//   total.Merge(h);                 // after the threads stop
//   double p99 = total.Percentile(99);
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace rapidplan {

class LogHistogram {
 public:
  static constexpr double kMin = 1e-3;
  static constexpr double kGrowth = 1.02;
  static constexpr std::size_t kBuckets = 1164;

  void Record(double value);
  void Merge(const LogHistogram& other);

  uint64_t count() const { return count_; }
  double min() const { return count_ ? min_ : 0.0; }
  double max() const { return count_ ? max_ : 0.0; }
  double mean() const { return count_ ? sum_ / static_cast<double>(count_) : 0.0; }
  // Nearest-rank percentile (percent in (0, 100]), within 1%; 0 when empty.
  double Percentile(double percent) const;

  // Bucket layout, for charts: the index a value falls in and a bucket's bounds.
  static std::size_t BucketOf(double value);
  static double BucketLow(std::size_t bucket);
  static double BucketHigh(std::size_t bucket);
  // Counts per bucket (kBuckets entries, or empty while nothing was recorded).
  const std::vector<uint64_t>& counts() const { return counts_; }

 private:
  std::vector<uint64_t> counts_;  // allocated on the first Record / Merge
  uint64_t count_ = 0;
  double min_ = 0, max_ = 0, sum_ = 0;
};

}  // namespace rapidplan
