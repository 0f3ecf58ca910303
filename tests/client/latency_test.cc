#include "client/latency.h"

#include <gtest/gtest.h>

namespace rapidplan {
namespace {

TEST(NearestRankPercentile, OneToTen) {
  const std::vector<double> sorted = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  EXPECT_EQ(NearestRankPercentile(sorted, 50), 5);
  EXPECT_EQ(NearestRankPercentile(sorted, 90), 9);
  EXPECT_EQ(NearestRankPercentile(sorted, 99), 10);
  EXPECT_EQ(NearestRankPercentile(sorted, 100), 10);
  EXPECT_EQ(NearestRankPercentile(sorted, 1), 1);
}

TEST(NearestRankPercentile, RankIsRoundedUpNotInterpolated) {
  const std::vector<double> sorted = {10, 20, 30, 40};
  EXPECT_EQ(NearestRankPercentile(sorted, 50), 20);  // rank 2
  EXPECT_EQ(NearestRankPercentile(sorted, 51), 30);  // rank ceil(2.04) = 3
  EXPECT_EQ(NearestRankPercentile(sorted, 99), 40);
}

TEST(NearestRankPercentile, SingleSampleIsEveryPercentile) {
  const std::vector<double> sorted = {3.5};
  EXPECT_EQ(NearestRankPercentile(sorted, 50), 3.5);
  EXPECT_EQ(NearestRankPercentile(sorted, 99), 3.5);
}

TEST(SummarizeLatencies, SortsAndSummarises) {
  std::vector<double> samples;
  for (int i = 200; i >= 1; --i) samples.push_back(i);  // descending on purpose
  const LatencySummary s = SummarizeLatencies(samples);
  EXPECT_EQ(s.count, 200u);
  EXPECT_EQ(s.min_ms, 1);
  EXPECT_EQ(s.max_ms, 200);
  EXPECT_DOUBLE_EQ(s.mean_ms, 100.5);
  EXPECT_EQ(s.p50_ms, 100);
  EXPECT_EQ(s.p90_ms, 180);
  EXPECT_EQ(s.p99_ms, 198);
}

TEST(SummarizeLatencies, EmptyIsAllZero) {
  const LatencySummary s = SummarizeLatencies({});
  EXPECT_EQ(s.count, 0u);
  EXPECT_EQ(s.max_ms, 0);
}

TEST(MergeLatencies, KeepsEverySample) {
  std::vector<std::vector<double>> per_worker = {{1, 2}, {}, {3}};
  const std::vector<double> merged = MergeLatencies(std::move(per_worker));
  EXPECT_EQ(merged, (std::vector<double>{1, 2, 3}));
}

TEST(LiveLatencyHistogram, PercentilesWithinTheBucketResolution) {
  LiveLatencyHistogram histogram;
  EXPECT_EQ(histogram.ApproximatePercentile(50), 0);
  for (int i = 1; i <= 1000; ++i) histogram.Record(0.01 * i);  // 0.01 .. 10 ms
  EXPECT_NEAR(histogram.ApproximatePercentile(50), 5.0, 5.0 * 0.021);
  EXPECT_NEAR(histogram.ApproximatePercentile(99), 9.9, 9.9 * 0.021);
}

}  // namespace
}  // namespace rapidplan
