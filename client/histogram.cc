#include "client/histogram.h"

#include <algorithm>
#include <cmath>

namespace rapidplan {

std::size_t LogHistogram::BucketOf(double value) {
  if (!(value > kMin)) return 0;  // also NaN
  const double index = std::log(value / kMin) / std::log(kGrowth);
  if (!(index < static_cast<double>(kBuckets - 1))) return kBuckets - 1;
  return static_cast<std::size_t>(index);
}

double LogHistogram::BucketLow(std::size_t bucket) { return kMin * std::pow(kGrowth, bucket); }
double LogHistogram::BucketHigh(std::size_t bucket) { return kMin * std::pow(kGrowth, bucket + 1); }

void LogHistogram::Record(double value) {
  if (counts_.empty()) counts_.assign(kBuckets, 0);
  ++counts_[BucketOf(value)];
  if (count_ == 0) {
    min_ = max_ = value;
  } else {
    min_ = std::min(min_, value);
    max_ = std::max(max_, value);
  }
  ++count_;
  sum_ += value;
}

void LogHistogram::Merge(const LogHistogram& other) {
  if (other.count_ == 0) return;
  if (counts_.empty()) counts_.assign(kBuckets, 0);
  for (std::size_t i = 0; i < kBuckets; ++i) counts_[i] += other.counts_[i];
  if (count_ == 0) {
    min_ = other.min_;
    max_ = other.max_;
  } else {
    min_ = std::min(min_, other.min_);
    max_ = std::max(max_, other.max_);
  }
  count_ += other.count_;
  sum_ += other.sum_;
}

double LogHistogram::Percentile(double percent) const {
  if (count_ == 0) return 0.0;
  const double n = static_cast<double>(count_);
  const uint64_t rank = static_cast<uint64_t>(
      std::clamp(std::ceil(percent / 100.0 * n - 1e-9), 1.0, n));
  if (rank == count_) return max_;
  if (rank == 1) return min_;
  uint64_t seen = 0;
  std::size_t bucket = 0;
  for (; bucket < kBuckets; ++bucket) {
    seen += counts_[bucket];
    if (seen >= rank) break;
  }
  bucket = std::min(bucket, kBuckets - 1);
  const double centre = std::sqrt(BucketLow(bucket) * BucketHigh(bucket));
  return std::clamp(centre, min_, max_);
}

}  // namespace rapidplan
