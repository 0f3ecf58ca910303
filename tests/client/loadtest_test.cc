// The load test's pieces that need no server: option checks and the request seeds.
#include "client/loadtest.h"

#include "client/rpc.h"

#include <algorithm>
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

TEST(ValidateLoadtestOptions, OpenLoopSchedules) {
  LoadtestOptions o = Valid();
  o.schedule.kind = LoadSchedule::Kind::kStep;
  EXPECT_NE(ValidateLoadtestOptions(o).find("--rate"), std::string::npos);  // closed loop
  o.open_loop = true;
  o.schedule.start = 100;
  EXPECT_NE(ValidateLoadtestOptions(o).find("--load-step"), std::string::npos);
  o.schedule.step = 100;
  EXPECT_EQ(ValidateLoadtestOptions(o), "");
  // A schedule with an end needs neither --requests nor --duration.
  o.requests = 0;
  EXPECT_NE(ValidateLoadtestOptions(o).find("one of"), std::string::npos);
  o.schedule.end = 300;
  EXPECT_EQ(ValidateLoadtestOptions(o), "");
}

TEST(ValidateLoadtestOptions, BoundsThatKeepTheClientSmall) {
  LoadtestOptions o = Valid();
  o.concurrency = 100000;
  EXPECT_NE(ValidateLoadtestOptions(o).find("--concurrency must be in 1..4096"), std::string::npos);
  o = Valid();
  o.open_loop = true;
  o.schedule.start = 1e9;
  EXPECT_NE(ValidateLoadtestOptions(o).find("--rate"), std::string::npos);
  o.schedule.start = 100;
  o.schedule.kind = LoadSchedule::Kind::kStep;
  o.schedule.step = 10;
  o.schedule.step_duration = 0.001;
  EXPECT_NE(ValidateLoadtestOptions(o).find("--load-step-duration"), std::string::npos);
  o.schedule.step_duration = 0.01;
  o.requests = 0;
  o.duration_s = 1000;  // 100000 steps
  EXPECT_NE(ValidateLoadtestOptions(o).find("10000 steps"), std::string::npos);
  o = Valid();
  o.deadline_ms = 0;
  EXPECT_NE(ValidateLoadtestOptions(o).find("--deadline-ms"), std::string::npos);
  o = Valid();
  o.warmup_s = -1;
  EXPECT_NE(ValidateLoadtestOptions(o).find("--warmup"), std::string::npos);
  o = Valid();
  o.scenario = "";
  EXPECT_NE(ValidateLoadtestOptions(o).find("--scenario-file"), std::string::npos);
  o.scenario = "forest";
  o.scenario_file = "x.json";
  EXPECT_NE(ValidateLoadtestOptions(o).find("not both"), std::string::npos);
}

TEST(ValidateLoadtestOptions, EmptyTargetInAList) {
  LoadtestOptions o = Valid();
  o.target = "127.0.0.1:1,,127.0.0.1:2";
  EXPECT_NE(ValidateLoadtestOptions(o).find("--target"), std::string::npos);
}

TEST(SplitTargets, CommaListsAndUris) {
  EXPECT_EQ(SplitTargets("a:1"), std::vector<std::string>({"a:1"}));
  EXPECT_EQ(SplitTargets("127.0.0.1:1,127.0.0.1:2"),
            std::vector<std::string>({"127.0.0.1:1", "127.0.0.1:2"}));
  EXPECT_EQ(SplitTargets("dns:///planner.local:50051"),
            std::vector<std::string>({"dns:///planner.local:50051"}));
}

TEST(ChannelTarget, SeveralAddressesUseGrpcRoundRobin) {
  bool balanced = true;
  EXPECT_EQ(ChannelTarget("127.0.0.1:5000", &balanced), "127.0.0.1:5000");
  EXPECT_FALSE(balanced);
  EXPECT_EQ(ChannelTarget("127.0.0.1:5000,127.0.0.1:5001", &balanced),
            "ipv4:127.0.0.1:5000,127.0.0.1:5001");
  EXPECT_TRUE(balanced);
  EXPECT_EQ(ChannelTarget("[::1]:5000,[::1]:5001", &balanced), "ipv6:[::1]:5000,[::1]:5001");
  EXPECT_EQ(ChannelTarget("dns:///planner:50051", &balanced), "dns:///planner:50051");
  EXPECT_TRUE(balanced);
}

// The servers a job opens a stream to: a comma list's and an ipv4:/ipv6: URI's addresses, a dns:
// name's records (localhost: 127.0.0.1 here), with the name as authority; nothing for what is
// left to gRPC.
TEST(ServerTargets, ExpandsListsAndNames) {
  std::string authority, error;
  using List = std::vector<std::string>;
  EXPECT_EQ(ServerTargets("127.0.0.1:5000", &authority, &error), List({"127.0.0.1:5000"}));
  EXPECT_EQ(ServerTargets("a:1, b:2", &authority, &error), List({"a:1", "b:2"}));
  EXPECT_EQ(ServerTargets("ipv4:127.0.0.1:5000,127.0.0.1:5001", &authority, &error),
            List({"ipv4:127.0.0.1:5000", "ipv4:127.0.0.1:5001"}));
  EXPECT_EQ(ServerTargets("ipv6:[::1]:5000,[::1]:5001", &authority, &error),
            List({"ipv6:[::1]:5000", "ipv6:[::1]:5001"}));
  EXPECT_TRUE(authority.empty());
  for (const char* name : {"dns:///localhost:5000", "dns:localhost:5000"}) {
    const List targets = ServerTargets(name, &authority, &error);
    EXPECT_TRUE(error.empty()) << error;
    ASSERT_FALSE(targets.empty()) << name;
    EXPECT_NE(std::find(targets.begin(), targets.end(), "ipv4:127.0.0.1:5000"), targets.end())
        << name;
    EXPECT_EQ(authority, "localhost:5000") << name;
  }
  for (const char* kept : {"dns://8.8.8.8/planner:5000", "unix:/tmp/planner.sock",
                           "xds:///planner"}) {
    EXPECT_TRUE(ServerTargets(kept, &authority, &error).empty()) << kept;
    EXPECT_TRUE(error.empty()) << kept;
  }
  EXPECT_TRUE(ServerTargets("dns:///no-such-host.invalid:5000", &authority, &error).empty());
  EXPECT_NE(error.find("no-such-host.invalid"), std::string::npos) << error;
}

}  // namespace
}  // namespace rapidplan
