#include "scenes/trajectory_json.h"
#include "tests/support/status_matchers.h"

#include <gtest/gtest.h>

namespace rapidplan {
namespace {

TEST(TrajectoryJson, ReadsExplicitAndGeneratedEntries) {
  std::vector<TrajectoryEntry> entries;
  const Status s = ParseTrajectoriesJson(R"({"trajectories": [
    {"initial": {"position": [0, 0, 0], "velocity": [1, 0, 0]},
     "alpha": [1, 2, 3], "beta": [0, 0, 0], "gamma": [0, 0, 1], "duration": 2.0},
    {"initial": {"position": [0, 0, 1]},
     "end": {"position": [2, 1, 0], "free_acceleration": [true, false, true]}, "duration": 1.5}
  ]})", &entries);
  ASSERT_OK(s);
  ASSERT_EQ(entries.size(), 2u);
  EXPECT_FALSE(entries[0].generated);
  EXPECT_EQ(entries[0].Resolve().alpha, Vec3(1, 2, 3));
  EXPECT_EQ(entries[0].Resolve().initial.velocity, Vec3(1, 0, 0));
  EXPECT_TRUE(entries[1].generated);
  const Trajectory t = entries[1].Resolve();
  EXPECT_LT((t.Position(1.5) - Vec3(2, 1, 0)).norm(), 1e-9);
  EXPECT_NEAR(t.Jerk(1.5).x(), 0, 1e-9);  // free end acceleration: zero end jerk
}

TEST(TrajectoryJson, ErrorsNameTheJsonPath) {
  const std::pair<const char*, const char*> cases[] = {
      {"[]", "trajectories must be an array"},
      {R"({"trajectories": [{"initial": {}, "duration": 0}]})", "trajectories[0].duration must be positive"},
      {R"({"trajectories": [{"duration": 1}]})", "trajectories[0].initial must be an object"},
      {R"({"trajectories": [{"initial": {"velocity": [1, 2]}, "duration": 1}]})",
       "trajectories[0].initial.velocity must be an array of 3 numbers"},
      {R"({"trajectories": [{"initial": {}, "duration": 1, "end": {"free_velocity": [1, 0, 0]}}]})",
       "trajectories[0].end.free_velocity[0] must be a boolean"},
  };
  for (const auto& [text, expected] : cases) {
    std::vector<TrajectoryEntry> entries;
    const Status s = ParseTrajectoriesJson(text, &entries);
    EXPECT_FALSE(s.ok());
    EXPECT_NE(s.message().find(expected), std::string::npos) << "got: " << s.message();
  }
}

}  // namespace
}  // namespace rapidplan
