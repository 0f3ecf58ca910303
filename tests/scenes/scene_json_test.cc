#include "scenes/scene_json.h"

#include <gtest/gtest.h>

#include "scenes/scenarios.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

TEST(SceneJson, ParsesSpheresBoxesMotionAndBounds) {
  ConvexScene scene;
  const Status s = ParseConvexSceneJson(R"({
    "obstacles": [
      {"id": "ball", "sphere": {"center": [1, 0, 0], "radius": 0.5},
       "motion": [[0, 0, 3], [0, 0, -4.905]]},
      {"box": {"center": [0, 2, 0], "half_extents": [0.25, 0.25, 2.5],
               "orientation": [0.9238795, 0, 0, 0.3826834]}}
    ],
    "bounds": {"center": [0, 0, 0], "half_extents": [1.7, 2.7, 1.55]}
  })", &scene);
  ASSERT_OK(s);
  ASSERT_EQ(scene.obstacles.size(), 2u);
  EXPECT_EQ(scene.obstacles[0].kind, ConvexObstacle::Kind::kSphere);
  EXPECT_TRUE(scene.obstacles[0].moving);
  EXPECT_EQ(scene.obstacles[0].motion[1], Vec3(0, 0, -4.905));
  EXPECT_EQ(scene.obstacles[1].kind, ConvexObstacle::Kind::kBox);
  EXPECT_NEAR(scene.obstacles[1].R_WB(0, 0), std::sqrt(0.5), 1e-6);  // 45 deg about z
  EXPECT_TRUE(scene.has_bounds);
  EXPECT_EQ(scene.bounds.half_extents, Vec3(1.7, 2.7, 1.55));
}

TEST(SceneJson, ErrorsNameTheJsonPath) {
  const std::pair<const char*, const char*> cases[] = {
      {"not json", "not valid JSON"},
      {"[]", "must be a JSON object"},
      {"{}", "obstacles is missing"},
      {R"({"obstacles": [{"sphere": {"center": [0, 0, 0], "radius": -1}}]})",
       "obstacles[0].sphere.radius must be positive"},
      {R"({"obstacles": [{}, {"sphere": {"center": [0, 0], "radius": 1}}]})",
       "obstacles[0] needs a shape"},
      {R"({"obstacles": [{"sphere": {"center": [0, 0], "radius": 1}}]})",
       "obstacles[0].sphere.center must be an array of 3 numbers"},
      {R"({"obstacles": [{"box": {"center": [0, 0, 0], "half_extents": [1, 0, 1]}}]})",
       "obstacles[0].box.half_extents[1] must be positive"},
      {R"({"obstacles": [{"box": {"center": [0, 0, 0], "half_extents": [1, 1, 1],
           "orientation": [0, 0, 0, 0]}}]})",
       "obstacles[0].box.orientation must be a non-zero quaternion"},
      {R"({"obstacles": [{"cylinder": {"base_center": [0, 0, 0], "radius": 1}}]})",
       "obstacles[0].cylinder.height is missing"},
      {R"({"obstacles": [{"polytope": {"planes": [], "vertices": []}}]})",
       "obstacles[0].polytope.planes has 0 entries"},
      {R"({"obstacles": [{"mesh": {}}]})", "obstacles[0].mesh: meshes come from OBJ files"},
      {R"({"obstacles": [], "bounds": {"center": [0, 0, "x"], "half_extents": [1, 1, 1]}})",
       "bounds.center[2] must be a number"},
  };
  for (const auto& [text, expected] : cases) {
    ConvexScene scene;
    const Status s = ParseConvexSceneJson(text, &scene);
    EXPECT_FALSE(s.ok()) << text;
    EXPECT_NE(s.message().find(expected), std::string::npos) << "got: " << s.message();
  }
}

TEST(SceneJson, RoundTrips) {
  const ConvexScene original = StoppingPrismsScene();
  ConvexScene parsed;
  ASSERT_OK(ParseConvexSceneJson(ConvexSceneToJson(original), &parsed));
  ASSERT_EQ(parsed.obstacles.size(), original.obstacles.size());
  for (size_t i = 0; i < parsed.obstacles.size(); ++i) {
    EXPECT_LT((parsed.obstacles[i].center - original.obstacles[i].center).norm(), 1e-12);
    EXPECT_LT((parsed.obstacles[i].R_WB - original.obstacles[i].R_WB).norm(), 1e-12);
  }
}

// scenes/examples/stopping-prisms.json is the built-in scenario's scene.
TEST(SceneJson, StoppingPrismsExampleIsTheBuiltInScene) {
  ConvexScene file;
  const Status s = LoadConvexSceneFile(RAPIDPLAN_SOURCE_DIR "/scenes/examples/stopping-prisms.json", &file);
  ASSERT_OK(s);
  const ConvexScene built_in = StoppingPrismsScene();
  ASSERT_EQ(file.obstacles.size(), built_in.obstacles.size());
  for (size_t i = 0; i < file.obstacles.size(); ++i) {
    EXPECT_LT((file.obstacles[i].center - built_in.obstacles[i].center).norm(), 1e-9);
    EXPECT_LT((file.obstacles[i].half_extents - built_in.obstacles[i].half_extents).norm(), 1e-9);
    EXPECT_LT((file.obstacles[i].R_WB - built_in.obstacles[i].R_WB).norm(), 1e-9);
  }
}

TEST(SceneJson, MissingFileIsNotFound) {
  ConvexScene scene;
  EXPECT_EQ(LoadConvexSceneFile("/nonexistent/scene.json", &scene).code(), Status::Code::kNotFound);
}

}  // namespace
}  // namespace rapidplan
