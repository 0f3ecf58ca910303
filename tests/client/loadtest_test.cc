// The load test's pieces that need no server: option checks and the request seeds.
#include "client/loadtest.h"

#include <set>

#include <gtest/gtest.h>

namespace rapidplan {
namespace {

LoadtestOptions Valid() {
  LoadtestOptions o;
  o.target = "127.0.0.1:1";
  o.scenario = "stopping-prisms";
  o.requests = 10;
  return o;
}

TEST(ValidateLoadtestOptions, AcceptsAValidRun) { EXPECT_EQ(ValidateLoadtestOptions(Valid()), ""); }

TEST(ValidateLoadtestOptions, UnknownScenarioListsTheKnownOnes) {
  LoadtestOptions o = Valid();
  o.scenario = "no-such-scenario";
  const std::string message = ValidateLoadtestOptions(o);
  EXPECT_NE(message.find("no-such-scenario"), std::string::npos) << message;
  EXPECT_NE(message.find("stopping-prisms"), std::string::npos) << message;
  EXPECT_NE(message.find("random-sphere"), std::string::npos) << message;
}

TEST(ValidateLoadtestOptions, NeedsExactlyOneOfRequestsAndDuration) {
  LoadtestOptions o = Valid();
  o.duration_s = 1;
  EXPECT_NE(ValidateLoadtestOptions(o).find("not both"), std::string::npos);
  o.requests = 0;
  EXPECT_EQ(ValidateLoadtestOptions(o), "");
  o.duration_s = 0;
  EXPECT_NE(ValidateLoadtestOptions(o).find("one of"), std::string::npos);
}

TEST(ValidateLoadtestOptions, ConcurrencyAtLeastOne) {
  LoadtestOptions o = Valid();
  o.concurrency = 0;
  EXPECT_NE(ValidateLoadtestOptions(o).find("--concurrency"), std::string::npos);
}

TEST(ValidateLoadtestOptions, AnOverriddenBudgetMustStop) {
  LoadtestOptions o = Valid();
  o.override_budget = true;
  EXPECT_NE(ValidateLoadtestOptions(o).find("forever"), std::string::npos);
  o.candidates = 5;
  EXPECT_EQ(ValidateLoadtestOptions(o), "");
}

TEST(RequestSeed, DependsOnSeedStreamAndIndexOnly) {
  EXPECT_EQ(RequestSeed(1, 0, 7), RequestSeed(1, 0, 7));
  std::set<uint64_t> seen;
  for (uint64_t seed = 0; seed < 4; ++seed) {
    for (uint64_t stream = 0; stream < 2; ++stream) {
      for (uint64_t index = 0; index < 100; ++index) seen.insert(RequestSeed(seed, stream, index));
    }
  }
  EXPECT_EQ(seen.size(), 4u * 2u * 100u);
}

}  // namespace
}  // namespace rapidplan
