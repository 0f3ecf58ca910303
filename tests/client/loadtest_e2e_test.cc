// The load test end to end: the real rapidplan-client against two real rapidplan-server processes
// on loopback ports, balanced by gRPC's round_robin, every answer verified; the JSON report's
// fields; the HTML report rendered by headless Chromium (Debian's `chromium`, installed by
// scripts/install-deps; the rendering test skips, saying so, only when it is absent).

#include <chrono>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/browser.h"
#include "tests/support/process.h"
#include "tests/support/server_process.h"
#include "tests/support/temp_files.h"

namespace rapidplan {
namespace {

using nlohmann::json;

using testing::ProcessResult;
using testing::ReadFile;
using testing::TempPath;

using testing::RunClient;

// Every field the interface names, with sane values.
void ExpectReportFields(const json& r, uint64_t count) {
  ASSERT_FALSE(r.is_discarded()) << "the report is not JSON";
  EXPECT_EQ(r["count"], count);
  EXPECT_GT(r["total_s"].get<double>(), 0);
  EXPECT_GT(r["rps"].get<double>(), 0);
  const json& l = r["latency_ms"];
  for (const char* k : {"min", "mean", "p50", "p90", "p99", "p999", "max"}) {
    EXPECT_TRUE(l.contains(k)) << k;
  }
  EXPECT_LE(l["min"].get<double>(), l["p50"].get<double>());
  EXPECT_LE(l["p50"].get<double>(), l["p90"].get<double>());
  EXPECT_LE(l["p90"].get<double>(), l["p99"].get<double>());
  EXPECT_LE(l["p99"].get<double>(), l["p999"].get<double>());
  EXPECT_LE(l["p999"].get<double>(), l["max"].get<double>());
  EXPECT_EQ(r["status_codes"]["OK"], count);
  EXPECT_TRUE(r["targets"].is_object());
  EXPECT_TRUE(r["verification"].contains("checked"));
  EXPECT_TRUE(r["verification"]["violations"].is_object());
  for (const char* k : {"scenario", "seed", "load_model"}) EXPECT_TRUE(r["settings"].contains(k)) << k;
  for (const char* k : {"mean_candidates", "mean_pyramids", "found_fraction"}) {
    EXPECT_TRUE(r["planner"].contains(k)) << k;
  }
}

class LoadtestE2E : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(a_.address().empty()) << "the first rapidplan-server did not start";
    ASSERT_FALSE(b_.address().empty()) << "the second rapidplan-server did not start";
  }
  std::string Targets() const { return a_.address() + "," + b_.address(); }

  // A deep queue: these tests are about the client; an open-loop burst on a loaded machine must
  // not meet the servers' backpressure (RESOURCE_EXHAUSTED, tested in tests/server).
  testing::ServerProcess a_{RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--max-queued-calls", "256"}};
  testing::ServerProcess b_{RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--max-queued-calls", "256"}};
};

TEST_F(LoadtestE2E, ClosedLoopAcrossTwoServersEveryAnswerVerified) {
  const std::string report = TempPath("report.json"), html = TempPath("report.html");
  const ProcessResult run = RunClient(
      {"loadtest", "--target", Targets(), "--scenario", "stopping-prisms", "--requests", "300",
       "--concurrency", "2", "--verify", "--report-json", report, "--report-html", html,
       "--quiet"});
  EXPECT_EQ(run.exit_code, 0) << run.out << run.err;
  const json r = json::parse(ReadFile(report), nullptr, false);
  ExpectReportFields(r, 300);
  // Both servers served: gRPC's round_robin, counted from ClientContext::peer().
  ASSERT_EQ(r["targets"].size(), 2u) << r["targets"].dump();
  EXPECT_GT(r["targets"][a_.address()].get<uint64_t>(), 0u);
  EXPECT_GT(r["targets"][b_.address()].get<uint64_t>(), 0u);
  EXPECT_EQ(r["targets"][a_.address()].get<uint64_t>() + r["targets"][b_.address()].get<uint64_t>(),
            300u);
  // Every returned trajectory verified, none wrong.
  const json& v = r["verification"];
  EXPECT_TRUE(v["enabled"].get<bool>());
  EXPECT_GT(v["checked"].get<uint64_t>(), 250u);  // stopping-prisms finds one almost always
  EXPECT_EQ(v["checked"], v["submitted"]);
  EXPECT_EQ(v["skipped_queue_full"], 0);
  for (const auto& [kind, count] : v["violations"].items()) EXPECT_EQ(count, 0) << kind;
  EXPECT_EQ(r["settings"]["load_model"]["kind"], "closed");
  EXPECT_EQ(r["settings"]["scenario"], "stopping-prisms");
  const std::string page = ReadFile(html);
  for (const char* id : {"latency-histogram", "latency-over-time", "throughput-over-time",
                         "candidates-distribution"}) {
    EXPECT_NE(page.find(std::string("<svg id=\"") + id + "\""), std::string::npos) << id;
  }
  EXPECT_EQ(page.find("<script"), std::string::npos);
  EXPECT_NE(run.out.find("Verification"), std::string::npos) << run.out;
  std::remove(report.c_str());
  std::remove(html.c_str());
}

TEST_F(LoadtestE2E, OpenLoopOnADepthScenarioAcrossTwoServers) {
  const std::string report = TempPath("report.json"), html = TempPath("report.html");
  const ProcessResult run = RunClient(
      {"loadtest", "--target", Targets(), "--scenario", "rappids-160x120", "--rate", "50",
       "--arrivals", "constant", "--requests", "60", "--verify", "--report-json", report,
       "--report-html", html, "--quiet"});
  EXPECT_EQ(run.exit_code, 0) << run.out << run.err;
  const json r = json::parse(ReadFile(report), nullptr, false);
  ExpectReportFields(r, 60);
  EXPECT_EQ(r["targets"].size(), 2u) << r["targets"].dump();
  EXPECT_EQ(r["settings"]["load_model"]["kind"], "open");
  EXPECT_EQ(r["settings"]["load_model"]["arrivals"], "constant");
  EXPECT_TRUE(r["open_loop"].contains("late"));
  EXPECT_TRUE(r["open_loop"].contains("not_sent"));
  EXPECT_GT(r["planner"]["mean_pyramids"].get<double>(), 0);
  for (const auto& [kind, count] : r["verification"]["violations"].items()) {
    EXPECT_EQ(count, 0) << kind;
  }
  EXPECT_NE(ReadFile(html).find("<svg id=\"depth-example-0\""), std::string::npos);
  std::remove(report.c_str());
  std::remove(html.c_str());
}

// Batch labelling through Check: every FREE label of a feasible candidate is re-checked by the
// exact ground truth; both servers served; the JSON report holds the labels.
TEST_F(LoadtestE2E, CheckLoadEveryFreeLabelVerified) {
  const std::string report = TempPath("report.json");
  const ProcessResult run = RunClient(
      {"loadtest", "--target", Targets(), "--scenario", "random-sphere", "--rpc", "check",
       "--trajectories-per-call", "200", "--requests", "40", "--concurrency", "2", "--verify",
       "--verify-threads", "2", "--request-threads", "2", "--report-json", report, "--quiet"});
  EXPECT_EQ(run.exit_code, 0) << run.out << run.err;
  const json r = json::parse(ReadFile(report), nullptr, false);
  ExpectReportFields(r, 40);
  EXPECT_EQ(r["settings"]["rpc"], "check");
  EXPECT_EQ(r["settings"]["request_threads"], 2);
  EXPECT_EQ(r["targets"].size(), 2u) << r["targets"].dump();
  const json& c = r["check"];
  EXPECT_EQ(c["trajectories"], 8000);
  EXPECT_EQ(c["free"].get<uint64_t>() + c["collides"].get<uint64_t>() +
                c["undecided"].get<uint64_t>(),
            8000u);
  EXPECT_GT(c["free"].get<uint64_t>(), 0u);
  EXPECT_GT(c["collides"].get<uint64_t>(), 0u);
  const json& v = r["verification"];
  EXPECT_GT(v["checked"].get<uint64_t>(), 1000u);
  EXPECT_EQ(v["checked"], v["submitted"]);
  for (const auto& [kind, count] : v["violations"].items()) EXPECT_EQ(count, 0) << kind;
  EXPECT_NE(run.out.find("trajectories labelled"), std::string::npos) << run.out;
  std::remove(report.c_str());
}

// PlanBatch calls of 8 problems (the service's highest-throughput path): every answer verified
// against its own problem; the JSON report counts problems as well as calls.
TEST_F(LoadtestE2E, BatchLoadEveryAnswerVerified) {
  const std::string report = TempPath("report.json");
  const ProcessResult run = RunClient(
      {"loadtest", "--target", Targets(), "--scenario", "stopping-prisms", "--rpc", "batch",
       "--problems-per-call", "8", "--requests", "30", "--concurrency", "2", "--verify",
       "--report-json", report, "--quiet"});
  EXPECT_EQ(run.exit_code, 0) << run.out << run.err;
  const json r = json::parse(ReadFile(report), nullptr, false);
  ExpectReportFields(r, 30);
  EXPECT_EQ(r["settings"]["rpc"], "batch");
  EXPECT_EQ(r["batch"]["problems_per_call"], 8);
  EXPECT_EQ(r["batch"]["problems"], 240);
  EXPECT_GT(r["batch"]["problems_per_s"].get<double>(), 0);
  EXPECT_GT(r["planner"]["found_fraction"].get<double>(), 0.5);
  const json& v = r["verification"];
  EXPECT_GT(v["checked"].get<uint64_t>(), 120u);
  EXPECT_EQ(v["checked"], v["submitted"]);
  for (const auto& [kind, count] : v["violations"].items()) EXPECT_EQ(count, 0) << kind;
  EXPECT_NE(run.out.find("problems per second"), std::string::npos) << run.out;
  std::remove(report.c_str());
}

// A rendered world (a ray-cast forest) as the depth scenario, every answer verified.
TEST_F(LoadtestE2E, RenderedForestScenarioVerified) {
  const std::string report = TempPath("report.json");
  const ProcessResult run = RunClient(
      {"loadtest", "--target", Targets(), "--scenario", "rendered-forest-160x120", "--requests",
       "30", "--concurrency", "2", "--verify", "--report-json", report, "--quiet"});
  EXPECT_EQ(run.exit_code, 0) << run.out << run.err;
  const json r = json::parse(ReadFile(report), nullptr, false);
  ExpectReportFields(r, 30);
  EXPECT_GT(r["planner"]["mean_pyramids"].get<double>(), 0);
  for (const auto& [kind, count] : r["verification"]["violations"].items()) {
    EXPECT_EQ(count, 0) << kind;
  }
  std::remove(report.c_str());
}

TEST_F(LoadtestE2E, StepScheduleReportsEachStep) {
  const std::string report = TempPath("report.json");
  const ProcessResult run = RunClient(
      {"loadtest", "--target", Targets(), "--scenario", "stopping-prisms", "--rate", "50",
       "--load-schedule", "step", "--load-step", "50", "--load-end", "150",
       "--load-step-duration", "0.5", "--report-json", report, "--quiet"});
  EXPECT_EQ(run.exit_code, 0) << run.out << run.err;
  const json r = json::parse(ReadFile(report), nullptr, false);
  ASSERT_FALSE(r.is_discarded());
  ASSERT_EQ(r["steps"].size(), 3u) << r["steps"].dump();
  EXPECT_EQ(r["steps"][0]["target_rps"], 50);
  EXPECT_EQ(r["steps"][2]["target_rps"], 150);
  // 25, 50 and 75 arrivals (constant would be exact; Poisson varies), each step answered.
  uint64_t total = 0;
  for (const json& s : r["steps"]) {
    EXPECT_GT(s["done"].get<uint64_t>(), 0u);
    EXPECT_TRUE(s.contains("p99_ms"));
    total += s["done"].get<uint64_t>() + s["not_sent"].get<uint64_t>();
  }
  EXPECT_EQ(total, r["count"].get<uint64_t>() + r["open_loop"]["not_sent"].get<uint64_t>());
  // Later steps carry more load: compare ratios, never times.
  EXPECT_GT(r["steps"][2]["sent"].get<double>(), r["steps"][0]["sent"].get<double>());
  std::remove(report.c_str());
}

TEST_F(LoadtestE2E, ScenarioFilesConvexAndDepthFolder) {
  for (const char* spec : {"room-spec.json", "depth-frames-spec.json"}) {
    const std::string report = TempPath("report.json");
    const ProcessResult run = RunClient(
        {"loadtest", "--target", Targets(), "--scenario-file",
         std::string(RAPIDPLAN_SOURCE_DIR) + "/client/examples/" + spec, "--requests", "60",
         "--concurrency", "2", "--verify", "--report-json", report, "--quiet"});
    EXPECT_EQ(run.exit_code, 0) << spec << run.out << run.err;
    const json r = json::parse(ReadFile(report), nullptr, false);
    ExpectReportFields(r, 60);
    EXPECT_EQ(r["settings"]["scenario"].get<std::string>().rfind("file:", 0), 0u);
    EXPECT_GT(r["verification"]["checked"].get<uint64_t>(), 0u) << spec;
    for (const auto& [kind, count] : r["verification"]["violations"].items()) {
      EXPECT_EQ(count, 0) << spec << " " << kind;
    }
    std::remove(report.c_str());
  }
  const ProcessResult bad = RunClient({"loadtest", "--target", Targets(), "--scenario-file",
                                       std::string(RAPIDPLAN_SOURCE_DIR) + "/README.md",
                                       "--requests", "1"});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--scenario-file"), std::string::npos) << bad.err;
}

TEST(LoadtestUsage, BadFlagsNameTheFlag) {
  ProcessResult run = RunClient({"loadtest", "--target", "127.0.0.1:1", "--scenario",
                                 "stopping-prisms", "--duration", "1", "--load-schedule", "step"});
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("--rate"), std::string::npos) << run.err;
  run = RunClient({"loadtest", "--target", "127.0.0.1:1", "--scenario", "stopping-prisms",
                   "--duration", "1", "--rate", "100", "--load-schedule", "step"});
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("--load-step"), std::string::npos) << run.err;
  run = RunClient({"loadtest", "--target", "127.0.0.1:1,", "--scenario", "stopping-prisms",
                   "--duration", "1"});
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("--target"), std::string::npos) << run.err;
  run = RunClient({"loadtest", "--target", "127.0.0.1:1", "--scenario", "stopping-prisms",
                   "--duration", "1", "--arrivals", "bursty"});
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("--arrivals"), std::string::npos) << run.err;
  run = RunClient({"loadtest", "--target", "127.0.0.1:1", "--scenario", "random-sphere",
                   "--duration", "1", "--rpc", "check", "--trajectories-per-call", "0"});
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("--trajectories-per-call"), std::string::npos) << run.err;
  run = RunClient({"loadtest", "--target", "127.0.0.1:1", "--scenario", "random-sphere",
                   "--duration", "1", "--request-threads", "257"});
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("--request-threads"), std::string::npos) << run.err;
  run = RunClient({"loadtest", "--target", "127.0.0.1:1", "--scenario", "random-sphere",
                   "--duration", "1", "--rpc", "batch", "--problems-per-call", "0"});
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("--problems-per-call"), std::string::npos) << run.err;
  run = RunClient({"loadtest", "--target", "127.0.0.1:1", "--scenario", "random-sphere",
                   "--duration", "1", "--rpc", "label-stream"});
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("--rpc"), std::string::npos) << run.err;
}

// ---------- the HTML report in a real browser ----------

using testing::HaveChromium;

TEST_F(LoadtestE2E, TheHtmlReportRendersInHeadlessChromium) {
  if (!HaveChromium()) {
    GTEST_SKIP() << "chromium is not installed (scripts/install-deps installs it): the HTML "
                    "report was not rendered";
  }
  const std::string html = TempPath("report.html"), shot = TempPath("shot.png");
  const ProcessResult run = RunClient(
      {"loadtest", "--target", Targets(), "--scenario", "rappids-160x120", "--requests", "40",
       "--concurrency", "2", "--report-html", html, "--quiet"});
  ASSERT_EQ(run.exit_code, 0) << run.out << run.err;
  const ProcessResult dom = testing::ChromiumDumpDom(html);
  ASSERT_EQ(dom.exit_code, 0) << dom.err;
  // The DOM as the browser parsed it: every chart is an SVG element with drawn content.
  for (const char* id : {"latency-histogram", "latency-over-time", "throughput-over-time",
                         "candidates-distribution", "depth-example-0"}) {
    EXPECT_NE(dom.out.find(std::string("<svg id=\"") + id + "\""), std::string::npos) << id;
  }
  EXPECT_NE(dom.out.find("<rect class=\"bar\""), std::string::npos);
  EXPECT_NE(dom.out.find("<polyline class=\"series\""), std::string::npos);
  EXPECT_NE(dom.out.find("<polyline class=\"trajectory\""), std::string::npos);
  EXPECT_NE(dom.out.find("data:image/png;base64,"), std::string::npos);

  testing::ExpectScreenshotDrawn(html, shot, 900, 3000,
                                 "text, axes, bars and three mostly dark depth images");
}

}  // namespace
}  // namespace rapidplan
