// Open-loop arrival schedules: constant and Poisson gaps, step and line rates, their checks.
#include "client/load_model.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace rapidplan {
namespace {

LoadSchedule Const(double rate) {
  LoadSchedule s;
  s.start = rate;
  return s;
}

TEST(ArrivalSchedule, ConstantGapsAreOneOverTheRate) {
  ArrivalSchedule a(Const(200), /*poisson=*/false, 1);
  double previous = a.Next();
  EXPECT_EQ(previous, 0.0);
  for (int i = 1; i < 1000; ++i) {
    const double t = a.Next();
    EXPECT_NEAR(t - previous, 0.005, 1e-12);
    previous = t;
  }
}

TEST(ArrivalSchedule, PoissonIsDeterministicFromTheSeedWithTheRightMeanRate) {
  ArrivalSchedule a(Const(1000), true, 7), b(Const(1000), true, 7), c(Const(1000), true, 8);
  std::vector<double> ta, tb, tc;
  for (int i = 0; i < 20000; ++i) {
    ta.push_back(a.Next());
    tb.push_back(b.Next());
    tc.push_back(c.Next());
  }
  EXPECT_EQ(ta, tb);
  EXPECT_NE(ta, tc);
  // 20000 exponential gaps of mean 1 ms: the total is 20 s within a few standard deviations
  // (sd = sqrt(20000) ms = 0.14 s).
  EXPECT_NEAR(ta.back(), 20.0, 0.7);
  // The squared coefficient of variation of exponential gaps is 1 (constant gaps: 0).
  double sum = 0, sum2 = 0;
  for (std::size_t i = 1; i < ta.size(); ++i) {
    const double g = ta[i] - ta[i - 1];
    sum += g;
    sum2 += g * g;
  }
  const double n = ta.size() - 1, mean = sum / n, var = sum2 / n - mean * mean;
  EXPECT_NEAR(var / (mean * mean), 1.0, 0.1);
}

TEST(LoadSchedule, StepRisesEveryStepDurationAndStopsAtTheEnd) {
  LoadSchedule s;
  s.kind = LoadSchedule::Kind::kStep;
  s.start = 100;
  s.step = 50;
  s.end = 200;
  s.step_duration = 2;
  EXPECT_EQ(s.RateAt(0), 100);
  EXPECT_EQ(s.RateAt(1.99), 100);
  EXPECT_EQ(s.RateAt(2), 150);
  EXPECT_EQ(s.RateAt(4.5), 200);
  EXPECT_EQ(s.RateAt(100), 200);
  EXPECT_DOUBLE_EQ(s.NaturalDuration(), 6.0);  // 100, 150, 200: three steps
  EXPECT_EQ(s.Validate(), "");
}

TEST(LoadSchedule, LineRisesContinuously) {
  LoadSchedule s;
  s.kind = LoadSchedule::Kind::kLine;
  s.start = 100;
  s.step = 10;
  s.end = 150;
  s.step_duration = 1;
  EXPECT_DOUBLE_EQ(s.RateAt(0.5), 105);
  EXPECT_DOUBLE_EQ(s.RateAt(2.5), 125);
  EXPECT_DOUBLE_EQ(s.RateAt(10), 150);
  EXPECT_DOUBLE_EQ(s.NaturalDuration(), 6.0);
}

TEST(LoadSchedule, ArrivalsFollowTheRate) {
  LoadSchedule s;
  s.kind = LoadSchedule::Kind::kStep;
  s.start = 100;
  s.step = 100;
  s.end = 300;
  s.step_duration = 1;
  ArrivalSchedule a(s, false, 1);
  int per_second[4] = {0, 0, 0, 0};
  for (;;) {
    const double t = a.Next();
    if (t >= 4) break;
    ++per_second[static_cast<int>(t)];
  }
  EXPECT_NEAR(per_second[0], 100, 1);
  EXPECT_NEAR(per_second[1], 200, 1);
  EXPECT_NEAR(per_second[2], 300, 1);
  EXPECT_NEAR(per_second[3], 300, 1);
}

TEST(LoadSchedule, ValidationNamesTheFlag) {
  LoadSchedule s;
  EXPECT_NE(s.Validate().find("--rate"), std::string::npos);
  s.start = 10;
  s.kind = LoadSchedule::Kind::kStep;
  EXPECT_NE(s.Validate().find("--load-step"), std::string::npos);
  s.step = 5;
  s.step_duration = 0;
  EXPECT_NE(s.Validate().find("--load-step-duration"), std::string::npos);
  s.step_duration = 1;
  s.end = 5;  // below the start while the step goes up
  EXPECT_NE(s.Validate().find("--load-end"), std::string::npos);
  s.step = -1;
  EXPECT_EQ(s.Validate(), "");
  LoadSchedule::Kind kind;
  EXPECT_TRUE(LoadSchedule::ParseKind("line", &kind));
  EXPECT_EQ(kind, LoadSchedule::Kind::kLine);
  EXPECT_FALSE(LoadSchedule::ParseKind("ramp", &kind));
}

}  // namespace
}  // namespace rapidplan
