// End to end: the real rapidplan-client binary against the real rapidplan-server binary on a
// loopback port. The server is started per test by a fixture member, so it is stopped (SIGTERM,
// then waitpid) however the test ends.
#include <chrono>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/process.h"
#include "tests/support/server_process.h"
#include "tests/support/temp_files.h"

namespace rapidplan {
namespace {

using nlohmann::json;

using testing::ProcessResult;
using testing::ReadFile;
using testing::RunClient;
using testing::TempPath;

class ClientTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(server_.address().empty()) << "rapidplan-server did not start";
  }

  json RunLoadtest(int concurrency, int requests) {
    const std::string report = TempPath("report.json");
    const ProcessResult run = RunClient(
        {"loadtest", "--target", server_.address(), "--scenario", "stopping-prisms", "--requests",
         std::to_string(requests), "--concurrency", std::to_string(concurrency), "--report-json",
         report, "--quiet"});
    EXPECT_EQ(run.exit_code, 0) << run.out << run.err;
    EXPECT_EQ(run.err, "") << "--quiet prints nothing on stderr";
    const json parsed = json::parse(ReadFile(report), nullptr, /*allow_exceptions=*/false);
    std::remove(report.c_str());
    EXPECT_FALSE(parsed.is_discarded()) << "the report is not JSON";
    return parsed;
  }

  testing::ServerProcess server_{RAPIDPLAN_SERVER_BINARY, {"--threads", "2"}};
};

TEST_F(ClientTest, LoadtestOf200RequestsAllOkWithOrderedLatencies) {
  const json report = RunLoadtest(/*concurrency=*/2, /*requests=*/200);
  ASSERT_TRUE(report.is_object());
  EXPECT_EQ(report["count"], 200);
  EXPECT_EQ(report["status_codes"]["OK"], 200);
  EXPECT_EQ(report["status_codes"].size(), 1u) << report["status_codes"].dump();
  const json& l = report["latency_ms"];
  EXPECT_GT(l["min"].get<double>(), 0);
  EXPECT_LE(l["min"].get<double>(), l["p50"].get<double>());
  EXPECT_LE(l["p50"].get<double>(), l["p90"].get<double>());
  EXPECT_LE(l["p90"].get<double>(), l["p99"].get<double>());
  EXPECT_LE(l["p99"].get<double>(), l["max"].get<double>());
  EXPECT_LE(l["min"].get<double>(), l["mean"].get<double>());
  EXPECT_LE(l["mean"].get<double>(), l["max"].get<double>());
  EXPECT_GT(report["rps"].get<double>(), 0);
  EXPECT_GT(report["total_s"].get<double>(), 0);
  // The scenario's budget: 100 candidates per request.
  EXPECT_EQ(report["planner"]["mean_candidates"].get<double>(), 100);
  EXPECT_GE(report["planner"]["found_fraction"].get<double>(), 0);
  EXPECT_LE(report["planner"]["found_fraction"].get<double>(), 1);
  EXPECT_GT(report["planner"]["mean_plan_ms"].get<double>(), 0);
  const json& settings = report["settings"];
  EXPECT_EQ(settings["target"], server_.address());
  EXPECT_EQ(settings["scenario"], "stopping-prisms");
  EXPECT_EQ(settings["seed"], 1);
  EXPECT_EQ(settings["concurrency"], 2);
  EXPECT_EQ(settings["requests"], 200);
  EXPECT_EQ(settings["budget"]["max_candidates"], 100);
  EXPECT_EQ(settings["budget"]["source"], "scenario");
}

TEST_F(ClientTest, LoadtestSendsTheSameProblemsWhateverTheConcurrency) {
  // A candidate-count budget makes each answer depend only on its problem, so equal planner
  // statistics mean equal request sets.
  const json one = RunLoadtest(/*concurrency=*/1, /*requests=*/60);
  const json three = RunLoadtest(/*concurrency=*/3, /*requests=*/60);
  ASSERT_TRUE(one.is_object() && three.is_object());
  EXPECT_EQ(one["planner"]["found_fraction"], three["planner"]["found_fraction"]);
  EXPECT_EQ(one["planner"]["mean_candidates"], three["planner"]["mean_candidates"]);
}

TEST_F(ClientTest, LoadtestSummaryIsPrintedOnStdout) {
  const ProcessResult run =
      RunClient({"loadtest", "--target", server_.address(), "--scenario", "random-sphere",
                 "--duration", "0.3", "--concurrency", "2", "--warmup", "0.1"});
  EXPECT_EQ(run.exit_code, 0) << run.err;
  for (const char* part : {"Requests/s:", "p99", "[OK]", "Planner", "Warmup:"}) {
    EXPECT_NE(run.out.find(part), std::string::npos) << part << " missing in:\n" << run.out;
  }
  // stderr is a file here, not a terminal: plain progress lines, no carriage returns.
  EXPECT_EQ(run.err.find('\r'), std::string::npos);
}

TEST_F(ClientTest, FailedRequestsMakeTheLoadtestFail) {
  // A 10 us deadline: no reply can arrive in time, so every call fails.
  const ProcessResult run = RunClient({"loadtest", "--target", server_.address(), "--scenario",
                                       "stopping-prisms", "--requests", "20", "--deadline-ms",
                                       "0.01", "--quiet"});
  EXPECT_EQ(run.exit_code, 1) << run.out << run.err;
  EXPECT_NE(run.out.find("[DEADLINE_EXCEEDED]"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("Error distribution"), std::string::npos) << run.out;
}

TEST_F(ClientTest, PlanJsonOnTheExampleSceneFindsATrajectory) {
  const ProcessResult run = RunClient(
      {"plan", "--target", server_.address(), "--scene",
       RAPIDPLAN_SOURCE_DIR "/scenes/examples/stopping-prisms.json", "--position", "-2.5", "0",
       "0", "--velocity", "4", "0", "0", "--budget-ms", "0", "--candidates", "2000", "--samples",
       "11", "--json"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const json answer = json::parse(run.out, nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(answer.is_discarded()) << run.out;
  EXPECT_EQ(answer["found"], true) << run.out;
  EXPECT_EQ(answer["stats"]["candidates"], 2000);
  EXPECT_EQ(answer["samples"].size(), 11u);
  EXPECT_EQ(answer["trajectory"]["initial"]["position"], json::array({-2.5, 0.0, 0.0}));
  // At rest at the end (the default end condition).
  for (double v : answer["end_state"]["velocity"]) EXPECT_NEAR(v, 0, 1e-9);
}

// `check` on the example room: every label from the server, no FREE contradicted (exit 0).
TEST_F(ClientTest, CheckLabelsTheExampleTrajectoriesWithTheGroundTruth) {
  const ProcessResult run = RunClient(
      {"check", "--target", server_.address(), "--scene",
       RAPIDPLAN_SOURCE_DIR "/scenes/examples/room.json", "--trajectories",
       RAPIDPLAN_SOURCE_DIR "/scenes/examples/room-trajectories.json", "--ground-truth",
       "--radius", "0.1", "--json"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const json answer = json::parse(run.out, nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(answer.is_discarded()) << run.out;
  EXPECT_EQ(answer["count"], 5);
  EXPECT_EQ(answer["contradicted_free"], 0);
  ASSERT_EQ(answer["results"].size(), 5u);
  EXPECT_EQ(answer["results"][0]["ground_truth"], "COLLIDES");  // straight through the ball
  EXPECT_EQ(answer["results"][1]["ground_truth"], "FREE");      // a metre beside it
  EXPECT_EQ(answer["results"][4]["bounds"], "COLLIDES");        // overshoots the room
}

TEST_F(ClientTest, CheckWithAnObjMeshNeedsSkipFast) {
  const std::string obj = TempPath("cube.obj");
  std::ofstream(obj) << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                        "f 1 2 3 4\nf 5 8 7 6\nf 1 5 6 2\nf 2 6 7 3\nf 3 7 8 4\nf 4 8 5 1\n";
  const std::vector<std::string> base = {
      "check", "--target", server_.address(), "--scene",
      RAPIDPLAN_SOURCE_DIR "/scenes/examples/room.json", "--trajectories",
      RAPIDPLAN_SOURCE_DIR "/scenes/examples/room-trajectories.json", "--mesh", obj,
      "--ground-truth"};
  EXPECT_EQ(RunClient(base).exit_code, 2);
  std::vector<std::string> args = base;
  args.push_back("--skip-fast");
  const ProcessResult run = RunClient(args);
  EXPECT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("5 trajectories"), std::string::npos) << run.out;
}

// `plan --depth` on the example 16-bit PNG (two strips, section 6.4), state in the camera frame.
TEST_F(ClientTest, PlanOnADepthImageFindsATrajectory) {
  const ProcessResult run = RunClient(
      {"plan", "--target", server_.address(), "--depth",
       RAPIDPLAN_SOURCE_DIR "/scenes/examples/strips-160x120.png", "--intrinsics", "160", "120",
       "96.66", "96.66", "80", "60", "--velocity", "0", "0", "2", "--gravity", "0", "9.81", "0",
       "--radius", "0.2", "--duration-min", "2", "--duration-max", "3", "--budget-ms", "0",
       "--candidates", "3000", "--json"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const json answer = json::parse(run.out, nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(answer.is_discarded()) << run.out;
  EXPECT_EQ(answer["found"], true) << run.out;
  EXPECT_EQ(answer["stats"]["candidates"], 3000);
  // Without intrinsics it is a usage error.
  EXPECT_EQ(RunClient({"plan", "--target", server_.address(), "--depth",
                       RAPIDPLAN_SOURCE_DIR "/scenes/examples/strips-160x120.png"})
                .exit_code,
            2);
}

// `plan --depth` on a real frame (TUM RGB-D, units of 1/5000 m): the PNG goes to the server as
// the camera wrote it, gravity defaults to the camera frame's +y, the JSON carries the depth
// frame's pixels, the pyramids and the depth options; the wrong scale is warned about in words.
TEST_F(ClientTest, PlanOnARealFrameReportsItsPixelsAndWarnings) {
  const std::vector<std::string> frame = {
      "plan", "--target", server_.address(), "--depth",
      RAPIDPLAN_SOURCE_DIR "/scenes/examples/real/tum-desk-depth.png", "--intrinsics", "640",
      "480", "525", "525", "319.5", "239.5", "--radius", "0.25", "--target-depth-min", "1",
      "--target-depth-max", "2", "--duration-min", "1", "--duration-max", "3", "--budget-ms", "0",
      "--candidates", "100000", "--deadline-ms", "30000"};
  std::vector<std::string> args = frame;
  args.insert(args.end(), {"--depth-scale", "0.0002", "--json"});
  ProcessResult run = RunClient(args);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const json answer = json::parse(run.out, nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(answer.is_discarded()) << run.out;
  EXPECT_EQ(answer["found"], true) << run.out;
  EXPECT_GT(answer["stats"]["pyramids"].get<int>(), 0);
  EXPECT_EQ(answer["depth_frame"]["pixels"], 640 * 480);
  EXPECT_GT(answer["depth_frame"]["holes_filled"].get<int>(), 0);
  EXPECT_GT(answer["depth_frame"]["start_clearance_m"].get<double>(), 0);
  EXPECT_EQ(answer["diagnostics"].size(), 0u) << run.out;
  EXPECT_EQ(answer["request"]["depth"]["no_return"], "unknown-beyond-near-field");
  EXPECT_EQ(answer["request"]["depth"]["max_hole_width"], 32);
  // The same frame read as millimetres (the default scale), as text.
  run = RunClient(frame);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("warning: MOSTLY_BEYOND_MAX_RANGE"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("depth frame: 307200 pixels"), std::string::npos) << run.out;
  // A frame over the server's pixel limit gets the pixel-limit message (the PNG is sent as it
  // is, not expanded to floats that would first hit gRPC's message size).
  const ProcessResult big = RunClient(
      {"plan", "--target", server_.address(), "--depth",
       RAPIDPLAN_SOURCE_DIR "/scenes/examples/real/tum-desk-depth.png", "--intrinsics", "4096",
       "4096", "525", "525", "2047.5", "2047.5"});
  EXPECT_EQ(big.exit_code, 1);
  EXPECT_NE(big.err.find("4096 x 4096 pixels; the limit is"), std::string::npos) << big.err;
  // The strict rule: nothing found, and why.
  args = frame;
  args.insert(args.end(), {"--depth-scale", "0.0002", "--no-return", "unknown", "--hole-fill", "none"});
  run = RunClient(args);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("found: no"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("warning: START_NOT_FREE"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("why: ALL_COLLIDED"), std::string::npos) << run.out;
}

TEST_F(ClientTest, LoadtestOnTheRappidsScenario) {
  const std::string report = TempPath("report.json");
  const ProcessResult run =
      RunClient({"loadtest", "--target", server_.address(), "--scenario", "rappids-160x120",
                 "--requests", "40", "--concurrency", "2", "--quiet", "--report-json", report});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const json r = json::parse(ReadFile(report), nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(r.is_discarded());
  EXPECT_EQ(r["count"], 40);
  EXPECT_EQ(r["status_codes"]["OK"], 40);
}

TEST_F(ClientTest, PlanPrintsAReadableAnswer) {
  const ProcessResult run = RunClient(
      {"plan", "--target", server_.address(), "--scene",
       RAPIDPLAN_SOURCE_DIR "/scenes/examples/stopping-prisms.json", "--position", "-2.5", "0",
       "0", "--budget-ms", "0", "--candidates", "500"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  for (const char* part : {"found: yes", "alpha", "end state", "candidates", "colliding"}) {
    EXPECT_NE(run.out.find(part), std::string::npos) << part << " missing in:\n" << run.out;
  }
}

TEST_F(ClientTest, PlanRejectedByTheServerPrintsTheCodeAndExitsOne) {
  const ProcessResult run = RunClient(
      {"plan", "--target", server_.address(), "--scene",
       RAPIDPLAN_SOURCE_DIR "/scenes/examples/stopping-prisms.json", "--thrust-min", "40"});
  EXPECT_EQ(run.exit_code, 1) << run.out;
  EXPECT_EQ(run.err.rfind("error: INVALID_ARGUMENT: ", 0), 0u) << run.err;
  EXPECT_NE(run.err.find("thrust_max"), std::string::npos) << run.err;
}

TEST_F(ClientTest, InfoPrintsTheServerVersion) {
  const ProcessResult run = RunClient({"info", "--target", server_.address()});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("version:"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("planning threads: 2"), std::string::npos) << run.out;
}

TEST(ClientUsage, UnknownScenarioExitsTwoListingTheKnownOnes) {
  const ProcessResult run = RunClient({"loadtest", "--target", "127.0.0.1:1", "--scenario",
                                       "no-such-scenario", "--requests", "1"});
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("no-such-scenario"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("stopping-prisms"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("random-sphere"), std::string::npos) << run.err;
}

TEST(ClientUsage, RequestsAndDurationAreExclusive) {
  const ProcessResult run = RunClient({"loadtest", "--target", "127.0.0.1:1", "--scenario",
                                       "stopping-prisms", "--requests", "1", "--duration", "1"});
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("not both"), std::string::npos) << run.err;
}

TEST(ClientUsage, HelpExplainsEveryLoadtestFlag) {
  const ProcessResult run = RunClient({"loadtest", "--help"});
  EXPECT_EQ(run.exit_code, 0);
  for (const char* flag : {"--target", "--scenario", "--requests", "--duration", "--concurrency",
                           "--seed", "--budget-ms", "--candidates", "--deadline-ms", "--warmup",
                           "--report-json", "--quiet"}) {
    EXPECT_NE(run.out.find(flag), std::string::npos) << flag;
  }
}

TEST(ClientUsage, UnreachableServerIsAnRpcError) {
  // Port 1 on loopback: nothing listens there in a test environment.
  const ProcessResult run = RunClient({"info", "--target", "127.0.0.1:1", "--deadline-ms", "2000"});
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_EQ(run.err.rfind("error: UNAVAILABLE: ", 0), 0u) << run.err;
}

}  // namespace
}  // namespace rapidplan
