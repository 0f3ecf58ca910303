// The log-bucketed histogram against exact nearest-rank percentiles of the same samples.
#include "client/histogram.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "client/latency.h"
#include "kernels/random.h"

namespace rapidplan {
namespace {

const double kPercents[] = {1, 10, 25, 50, 75, 90, 95, 99, 99.9, 100};

// Latency-like samples: log-uniform over four decades (0.05 .. 500 ms) with a few outliers.
std::vector<double> Samples(uint64_t seed, int n) {
  Random rng(seed);
  std::vector<double> v;
  for (int i = 0; i < n; ++i) {
    double x = 0.05 * std::pow(10.0, rng.Uniform(0, 4));
    if (i % 997 == 0) x *= 20;
    v.push_back(x);
  }
  return v;
}

TEST(LogHistogram, PercentilesWithinOnePercentOfTheExactOnes) {
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    const std::vector<double> samples = Samples(seed, 20000 + 1000 * static_cast<int>(seed));
    LogHistogram h;
    for (double x : samples) h.Record(x);
    std::vector<double> sorted = samples;
    std::sort(sorted.begin(), sorted.end());
    for (double p : kPercents) {
      const double exact = NearestRankPercentile(sorted, p);
      EXPECT_NEAR(h.Percentile(p), exact, 0.01 * exact) << "seed " << seed << " p" << p;
    }
    EXPECT_EQ(h.count(), samples.size());
    EXPECT_EQ(h.min(), sorted.front());
    EXPECT_EQ(h.max(), sorted.back());
    double sum = 0;
    for (double x : samples) sum += x;
    EXPECT_NEAR(h.mean(), sum / samples.size(), 1e-9 * sum / samples.size());
  }
}

TEST(LogHistogram, UniformAndNarrowData) {
  Random rng(9);
  std::vector<double> samples;
  for (int i = 0; i < 5000; ++i) samples.push_back(rng.Uniform(0.3, 0.32));  // one 7% band
  LogHistogram h;
  for (double x : samples) h.Record(x);
  std::sort(samples.begin(), samples.end());
  for (double p : kPercents) {
    const double exact = NearestRankPercentile(samples, p);
    EXPECT_NEAR(h.Percentile(p), exact, 0.01 * exact) << "p" << p;
  }
}

TEST(LogHistogram, MergingEqualsRecordingEverythingInOne) {
  const std::vector<double> samples = Samples(3, 12000);
  LogHistogram all, parts[4];
  for (std::size_t i = 0; i < samples.size(); ++i) {
    all.Record(samples[i]);
    parts[i % 4].Record(samples[i]);
  }
  LogHistogram merged;
  for (const LogHistogram& part : parts) merged.Merge(part);
  EXPECT_EQ(merged.count(), all.count());
  EXPECT_EQ(merged.counts(), all.counts());
  EXPECT_EQ(merged.min(), all.min());
  EXPECT_EQ(merged.max(), all.max());
  for (double p : kPercents) EXPECT_EQ(merged.Percentile(p), all.Percentile(p));
}

TEST(LogHistogram, BoundedMemoryAndExtremes) {
  LogHistogram h;
  EXPECT_EQ(h.Percentile(50), 0.0);
  EXPECT_EQ(h.count(), 0u);
  h.Record(1e-9);   // below the first bucket
  h.Record(1e12);   // above the last
  h.Record(5.0);
  EXPECT_EQ(h.counts().size(), LogHistogram::kBuckets);
  EXPECT_EQ(h.min(), 1e-9);
  EXPECT_EQ(h.max(), 1e12);
  EXPECT_EQ(h.Percentile(100), 1e12);
  EXPECT_NEAR(h.Percentile(50), 5.0, 0.05);
  for (int i = 0; i < 100000; ++i) h.Record(i * 0.01);
  EXPECT_EQ(h.counts().size(), LogHistogram::kBuckets);  // never grows
}

TEST(LogHistogram, BucketsAreTwoPercentWide) {
  for (std::size_t b : {0ul, 100ul, 700ul, LogHistogram::kBuckets - 2}) {
    EXPECT_NEAR(LogHistogram::BucketHigh(b) / LogHistogram::BucketLow(b), 1.02, 1e-12);
    const double mid = std::sqrt(LogHistogram::BucketLow(b) * LogHistogram::BucketHigh(b));
    EXPECT_EQ(LogHistogram::BucketOf(mid), b);
  }
}

TEST(SummarizeHistogram, MatchesTheExactSummaryWithinOnePercent) {
  const std::vector<double> samples = Samples(11, 30000);
  LogHistogram h;
  for (double x : samples) h.Record(x);
  const LatencySummary exact = SummarizeLatencies(samples);
  const LatencySummary approx = SummarizeHistogram(h);
  EXPECT_EQ(approx.count, exact.count);
  EXPECT_EQ(approx.min_ms, exact.min_ms);
  EXPECT_EQ(approx.max_ms, exact.max_ms);
  EXPECT_NEAR(approx.mean_ms, exact.mean_ms, 1e-9 * exact.mean_ms);
  EXPECT_NEAR(approx.p50_ms, exact.p50_ms, 0.01 * exact.p50_ms);
  EXPECT_NEAR(approx.p90_ms, exact.p90_ms, 0.01 * exact.p90_ms);
  EXPECT_NEAR(approx.p99_ms, exact.p99_ms, 0.01 * exact.p99_ms);
  EXPECT_NEAR(approx.p999_ms, exact.p999_ms, 0.01 * exact.p999_ms);
}

}  // namespace
}  // namespace rapidplan
