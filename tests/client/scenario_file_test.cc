// Load-test scenarios from spec files: a convex scene file, a folder of depth PNGs, the state
// distribution, and errors that name the field.
#include "client/scenario_file.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "scenes/depth_io.h"
#include "scenes/depth_scenarios.h"
#include "tests/support/status_matchers.h"
#include "tests/support/temp_files.h"

namespace rapidplan {
namespace {

namespace fs = std::filesystem;

class ScenarioFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(scratch_.ok());
    dir_ = scratch_.path();
    fs::create_directories(dir_ / "frames");
    std::ofstream(dir_ / "scene.json")
        << R"({"obstacles": [{"sphere": {"center": [1, 0, 0], "radius": 0.3}}],
               "bounds": {"center": [0, 0, 0], "half_extents": [3, 3, 3]}})";
    // Two synthetic section 6.4 frames, written as 16-bit millimetre PNGs.
    for (int k = 0; k < 2; ++k) {
      const SyntheticDepthImage scene = RenderStripScene(RappidsIntrinsics(160, 120), 10 + k);
      DepthPixels16 png;
      png.width = 160;
      png.height = 120;
      for (float d : scene.depth) png.values.push_back(static_cast<uint16_t>(std::lround(d * 1000)));
      ASSERT_OK(WriteDepthPng((dir_ / "frames" / ("f" + std::to_string(k) + ".png")).string(), png));
    }
  }

  std::string Write(const std::string& name, const std::string& text) {
    const fs::path path = dir_ / name;
    std::ofstream(path) << text;
    return path.string();
  }

  testing::TempDir scratch_;  // removed with the fixture
  fs::path dir_;
};

TEST_F(ScenarioFileTest, ConvexSceneWithAStateDistribution) {
  const std::string path = Write("spec.json", R"({
    "name": "one-ball", "scene": "scene.json",
    "state": {"position": {"min": [-1, -1, 0], "max": [-0.5, 1, 0.5]}, "velocity": [1, 0, 0]},
    "limits": {"radius": 0.1}, "sampler": {"duration": [0.5, 1.5]},
    "budget": {"max_candidates": 50}})");
  ScenarioSpec spec;
  ASSERT_EQ(LoadScenarioSpec(path, &spec), "");
  EXPECT_EQ(spec.name, "one-ball");
  ASSERT_EQ(spec.scene.obstacles.size(), 1u);
  EXPECT_TRUE(spec.scene.has_bounds);
  // The sampler box defaults to the scene's bounds.
  EXPECT_EQ(spec.sampler.end_position_min, Vec3(-3, -3, -3));
  EXPECT_EQ(spec.sampler.end_position_max, Vec3(3, 3, 3));
  for (uint64_t i = 0; i < 50; ++i) {
    Random rng(i), again(i);
    PlanProblem p, q;
    DrawSpecProblem(spec, i, rng, &p);
    DrawSpecProblem(spec, i, again, &q);
    EXPECT_EQ(p.initial.position, q.initial.position);  // deterministic from the seed
    EXPECT_GE(p.initial.position.x(), -1);
    EXPECT_LE(p.initial.position.x(), -0.5);
    EXPECT_EQ(p.initial.velocity, Vec3(1, 0, 0));
    EXPECT_EQ(p.budget.max_candidates, 50u);
    EXPECT_EQ(p.limits.radius, 0.1);
    EXPECT_FALSE(p.depth.has_value());
  }
}

TEST_F(ScenarioFileTest, AFolderOfDepthPngsIsUsedInTurn) {
  const std::string path = Write("depth.json", R"({
    "depth": {"images": "frames", "intrinsics": [160, 120, 96.66, 96.66, 80, 60]},
    "state": {"velocity": {"min": [0, 0, 1], "max": [0, 0, 2]}}})");
  ScenarioSpec spec;
  ASSERT_EQ(LoadScenarioSpec(path, &spec), "");
  EXPECT_EQ(spec.name, "depth");
  ASSERT_EQ(spec.images.size(), 2u);
  EXPECT_EQ(spec.gravity, Vec3(0, 9.81, 0));  // camera frame default
  Random rng(1);
  PlanProblem p0, p1, p2;
  DrawSpecProblem(spec, 0, rng, &p0);
  DrawSpecProblem(spec, 1, rng, &p1);
  DrawSpecProblem(spec, 2, rng, &p2);
  ASSERT_TRUE(p0.depth && p1.depth && p2.depth);
  EXPECT_EQ(p0.depth->image, spec.images[0]);
  EXPECT_EQ(p1.depth->image, spec.images[1]);
  EXPECT_EQ(p2.depth->image, spec.images[0]);
  EXPECT_GE(p0.initial.velocity.z(), 1);
}

TEST_F(ScenarioFileTest, ErrorsNameTheFileAndTheField) {
  ScenarioSpec spec;
  auto error = [&](const std::string& text) { return LoadScenarioSpec(Write("bad.json", text), &spec); };
  EXPECT_NE(error("{").find("not valid JSON"), std::string::npos);
  EXPECT_NE(error(R"({"state": {}})").find("exactly one of scene or depth"), std::string::npos);
  EXPECT_NE(error(R"({"scene": "scene.json", "speed": 1})").find("speed: unknown key"),
            std::string::npos);
  EXPECT_NE(error(R"({"scene": "missing.json"})").find("scene:"), std::string::npos);
  EXPECT_NE(error(R"({"scene": "scene.json", "state": {"velocity": [1, 2]}})")
                .find("state.velocity must be an array of 3 numbers"),
            std::string::npos);
  EXPECT_NE(error(R"({"scene": "scene.json", "limits": {"thrust_max": 1}})")
                .find("limits.thrust_max must exceed limits.thrust_min"),
            std::string::npos);
  EXPECT_NE(error(R"({"scene": "scene.json", "state": {"position": {"min": [1, 0, 0], "max": [0, 0, 0]}}})")
                .find("state.position.min exceeds"),
            std::string::npos);
  EXPECT_NE(error(R"({"depth": {"images": "frames"}})").find("depth.intrinsics is missing"),
            std::string::npos);
  EXPECT_NE(error(R"({"depth": {"images": "nowhere", "intrinsics": [160, 120, 96, 96, 80, 60]}})")
                .find("is not a folder"),
            std::string::npos);
  EXPECT_NE(error(R"({"depth": {"images": "frames", "intrinsics": [640, 480, 96, 96, 80, 60]}})")
                .find("depth.images"),
            std::string::npos);  // the PNGs are 160 x 120
  EXPECT_NE(error(R"({"scene": "scene.json", "budget": {"time_ms": 0}})").find("budget"),
            std::string::npos);
  EXPECT_NE(error(R"({"depth": {"images": "frames", "intrinsics": [160, 120, 96, 96, 80, 60], "no_return": "free"}})")
                .find("depth.no_return must be"),
            std::string::npos);
  EXPECT_NE(error(R"({"depth": {"images": "frames", "intrinsics": [160, 120, 96, 96, 80, 60], "hole_fill": 1}})")
                .find("depth.hole_fill must be"),
            std::string::npos);
  EXPECT_NE(error(R"({"depth": {"images": "frames", "intrinsics": [160, 120, 96, 96, 80, 60], "max_hole_width": 0}})")
                .find("depth.max_hole_width must be"),
            std::string::npos);
  EXPECT_EQ(error(R"({"depth": {"images": "frames", "intrinsics": [160, 120, 96, 96, 80, 60],
                      "no_return": "unknown", "hole_fill": "none", "max_hole_width": 4}})"),
            "");
  ASSERT_FALSE(spec.images.empty());
  EXPECT_EQ(spec.images[0]->options().no_return, DepthOptions::NoReturn::kUnknown);
  EXPECT_EQ(spec.images[0]->options().hole_fill, DepthOptions::HoleFill::kNone);
  EXPECT_EQ(spec.images[0]->options().max_hole_width, 4);
  EXPECT_EQ(error(R"({"scene": 3})").rfind((dir_ / "bad.json").string() + ": scene", 0), 0u);
  EXPECT_EQ(error(R"({"scene": "scene.json"})"), "");
}

}  // namespace
}  // namespace rapidplan
