// `rapidplan-client fly` end to end: the real client flies a short seeded tunnel flight against a
// real rapidplan-server on loopback (PlanStream, Embree rendering and ground truth, no mocks). The
// flight is bounded in simulated time and made deterministic (a candidate budget instead of a time
// budget, a fixed simulated latency); the test asserts no collision, progress along the tunnel,
// the JSON report's fields, and the HTML report rendered by headless Chromium (Debian's
// `chromium`; the rendering test skips, saying so, only when it is absent). No timing assertions.
#include <signal.h>
#include <unistd.h>

#include <chrono>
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
using testing::RunClient;
using testing::TempPath;

// A short seeded tunnel flight: 160x120 frames (the D435-like field of view), noise and dropout
// on, 6 s of simulated time, 1500 candidates a frame, 40 ms simulated latency.
std::vector<std::string> ShortFlight(const std::string& target, const std::string& max_time = "6") {
  return {"fly", "--target", target, "--world", "tunnel", "--flights", "1", "--seed", "3",
          "--resolution", "160", "120", "--max-time", max_time, "--budget-ms", "0", "--candidates",
          "1500", "--sim-latency-ms", "40", "--quiet"};
}

class FlyE2E : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_FALSE(server_.address().empty()) << "the server did not start"; }
  testing::ServerProcess server_{RAPIDPLAN_SERVER_BINARY, {"--threads", "1"}};
};

// The flight and its report: every field the issue names, no collision, progress.
TEST_F(FlyE2E, ShortTunnelFlightMakesProgressWithoutCollision) {
  const std::string report = TempPath("report.json");
  std::vector<std::string> args = ShortFlight(server_.address());
  args.insert(args.end(), {"--report-json", report});
  const ProcessResult run = RunClient(args);
  ASSERT_EQ(run.exit_code, 0) << run.out << run.err;
  EXPECT_NE(run.out.find("collisions 0"), std::string::npos) << run.out;
  const json r = json::parse(ReadFile(report), nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(r.is_discarded()) << "the report is not JSON";
  for (const char* k : {"flights", "collisions", "goal_reached_fraction", "stage_success_fraction",
                        "top_speed_mps", "mean_speed_mps", "latency_ms", "diagnostics",
                        "candidates_per_stage", "pyramids_per_stage", "min_clearance_m",
                        "settings", "flight_rows"}) {
    EXPECT_TRUE(r.contains(k)) << k;
  }
  EXPECT_EQ(r["flights"], 1);
  EXPECT_EQ(r["collisions"], 0);
  EXPECT_EQ(r["errors"], 0);
  ASSERT_EQ(r["flight_rows"].size(), 1u);
  const json& f = r["flight_rows"][0];
  for (const char* k : {"reached_goal", "time_s", "distance_m", "mean_speed_mps", "top_speed_mps",
                        "stage_success_fraction", "candidates_per_stage", "pyramids_per_stage",
                        "latency_ms", "fallbacks", "min_clearance_m", "diagnostics",
                        "candidates_by_cause", "progress_m"}) {
    EXPECT_TRUE(f.contains(k)) << k;
  }
  EXPECT_FALSE(f["collided"].get<bool>());
  EXPECT_NE(f["end"], "error") << f.dump();
  EXPECT_GT(f["stages"].get<uint64_t>(), 10u);
  EXPECT_GT(f["stage_success_fraction"].get<double>(), 0.0);
  EXPECT_GT(f["min_clearance_m"].get<double>(), 0.0);
  // The vehicle started at rest 1 m into the first leg; after 6 s it is well down the tunnel.
  EXPECT_GT(f["progress_m"].get<double>(), 5.0) << f.dump();
  EXPECT_GT(f["distance_m"].get<double>(), 5.0);
  EXPECT_GT(r["top_speed_mps"].get<double>(), 0.5);
  std::remove(report.c_str());
}

// An OBJ world: a closed 30 m corridor with four pillars, each a closed box mesh, written here.
std::string WriteCorridorObj(const std::string& path) {
  std::ofstream out(path);
  int vertices = 0;
  const auto box = [&](double x0, double y0, double z0, double x1, double y1, double z1) {
    for (int i = 0; i < 8; ++i) {
      out << "v " << (i & 1 ? x1 : x0) << " " << (i & 2 ? y1 : y0) << " " << (i & 4 ? z1 : z0)
          << "\n";
    }
    const int faces[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1},
                             {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
    for (const auto& f : faces) {
      out << "f " << vertices + f[0] + 1 << " " << vertices + f[1] + 1 << " "
          << vertices + f[2] + 1 << " " << vertices + f[3] + 1 << "\n";
    }
    vertices += 8;
  };
  box(-1, -3, -0.2, 31, 3, 0);    // floor
  box(-1, -3, 3, 31, 3, 3.2);     // ceiling
  box(-1, -3.2, 0, 31, -3, 3);    // walls
  box(-1, 3, 0, 31, 3.2, 3);
  box(-1.2, -3, 0, -1, 3, 3);
  box(31, -3, 0, 31.2, 3, 3);
  for (const auto& [x, y] : std::vector<std::pair<double, double>>{{6, 0.5}, {12, -1}, {18, 1.2}, {24, 0}}) {
    box(x - 0.3, y - 0.3, 0, x + 0.3, y + 0.3, 3);
  }
  return path;
}

TEST_F(FlyE2E, ObjWorldFlightMakesProgressWithoutCollision) {
  const std::string obj = WriteCorridorObj(TempPath("corridor.obj"));
  const std::string report = TempPath("report.json");
  const ProcessResult run = RunClient(
      {"fly", "--target", server_.address(), "--world", obj, "--start", "0", "0", "1.5", "--goal",
       "28", "0", "1.5", "--flights", "1", "--seed", "5", "--resolution", "160", "120",
       "--max-time", "4", "--budget-ms", "0", "--candidates", "1500", "--sim-latency-ms", "40",
       "--quiet", "--report-json", report});
  ASSERT_EQ(run.exit_code, 0) << run.out << run.err;
  const json r = json::parse(ReadFile(report), nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(r.is_discarded());
  EXPECT_EQ(r["collisions"], 0);
  const json& f = r["flight_rows"][0];
  EXPECT_FALSE(f["collided"].get<bool>());
  EXPECT_GT(f["progress_m"].get<double>(), 5.0) << f.dump();
  EXPECT_GT(f["min_clearance_m"].get<double>(), 0.0);
  std::remove(report.c_str());
  std::remove(obj.c_str());
}

TEST(FlyUsage, BadFlagsNameTheFlag) {
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--flights", "0"}, "--flights"},
      {{"--guidance", "wander"}, "--guidance"},
      {{"--dropout", "1.5"}, "--dropout"},
      {{"--min-range", "20"}, "--min-range"},
      {{"--world", "/nonexistent/world.obj", "--start", "0", "0", "1", "--goal", "5", "0", "1"},
       "--world"},
      {{"--world", "/nonexistent/world.obj"}, "--start"},
  };
  for (const auto& [extra, flag] : cases) {
    std::vector<std::string> args = {"fly", "--target", "127.0.0.1:1"};
    args.insert(args.end(), extra.begin(), extra.end());
    const ProcessResult run = RunClient(args);
    EXPECT_EQ(run.exit_code, 2) << flag << ": " << run.err;
    EXPECT_NE(run.err.find(flag), std::string::npos) << run.err;
  }
}

// ---------- the HTML report in a real browser ----------

using testing::HaveChromium;

TEST_F(FlyE2E, TheHtmlReportRendersInHeadlessChromium) {
  if (!HaveChromium()) {
    GTEST_SKIP() << "chromium is not installed (scripts/install-deps installs it): the HTML "
                    "report was not rendered";
  }
  const std::string html = TempPath("report.html"), shot = TempPath("shot.png");
  std::vector<std::string> args = ShortFlight(server_.address(), "3");
  args.insert(args.end(), {"--report-html", html});
  const ProcessResult run = RunClient(args);
  ASSERT_EQ(run.exit_code, 0) << run.out << run.err;
  const ProcessResult dom = testing::ChromiumDumpDom(html);
  ASSERT_EQ(dom.exit_code, 0) << dom.err;
  // The DOM as the browser parsed it: every view and chart is an SVG element with drawn content.
  for (const char* id : {"top-view", "side-view", "top-view-0", "speed-over-time",
                         "stage-success-over-time", "depth-frame-0"}) {
    EXPECT_NE(dom.out.find(std::string("<svg id=\"") + id + "\""), std::string::npos) << id;
  }
  EXPECT_NE(dom.out.find("<polyline class=\"path\""), std::string::npos) << "no flown path drawn";
  EXPECT_NE(dom.out.find("class=\"obstacle\""), std::string::npos) << "no obstacle drawn";
  EXPECT_NE(dom.out.find("<polyline class=\"series\""), std::string::npos);
  EXPECT_NE(dom.out.find("<polyline class=\"trajectory\""), std::string::npos);
  EXPECT_NE(dom.out.find("data:image/png;base64,"), std::string::npos);

  testing::ExpectScreenshotDrawn(html, shot, 900, 2400,
                                 "tables, the grey obstacles of three views, charts and depth frames");
}

}  // namespace
}  // namespace rapidplan
