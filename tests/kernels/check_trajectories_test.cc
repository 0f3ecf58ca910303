// Batch labelling with a team of threads: the same results, item for item, as on one thread, on a
// convex scene (fast checker and ground truth on the team) and a depth scene (fast checker in
// item order, ground truth on the team); should_stop is never called by two threads at once and
// stops the team.
#include "kernels/check_trajectories.h"

#include <atomic>
#include <cstring>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "kernels/planner.h"
#include "scenes/scenarios.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Everything but the timings.
void ExpectSameChecks(const std::vector<TrajectoryCheck>& a, const std::vector<TrajectoryCheck>& b,
                      const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (size_t i = 0; i < a.size(); ++i) {
    SCOPED_TRACE(what + ", item " + std::to_string(i));
    EXPECT_EQ(a[i].feasibility, b[i].feasibility);
    EXPECT_EQ(a[i].fast_checked, b[i].fast_checked);
    EXPECT_EQ(a[i].fast, b[i].fast);
    EXPECT_EQ(a[i].bounds_checked, b[i].bounds_checked);
    EXPECT_EQ(a[i].in_bounds, b[i].in_bounds);
    EXPECT_EQ(a[i].ground_truth_checked, b[i].ground_truth_checked);
    EXPECT_EQ(a[i].ground_truth.label, b[i].ground_truth.label);
    EXPECT_TRUE(SameBits(a[i].ground_truth.clearance, b[i].ground_truth.clearance));
    EXPECT_TRUE(SameBits(a[i].ground_truth.first_contact_time, b[i].ground_truth.first_contact_time));
  }
}

// `count` candidates of a scenario's problem as a Check problem (fast checker only).
CheckProblem ScenarioCheck(const std::string& scenario, uint64_t seed, int count) {
  Random rng(seed);
  PlanProblem plan;
  EXPECT_TRUE(DrawScenarioProblem(scenario, rng, &plan));
  CheckProblem problem;
  problem.gravity = plan.gravity;
  problem.limits = plan.limits;
  problem.scene = plan.scene;
  problem.depth = plan.depth;
  for (int i = 0; i < count; ++i) {
    if (plan.depth) {
      // Rest points in front of the camera, 1.5-3 m deep, spread over the image.
      const DepthImage& image = *plan.depth->image;
      const Vec3 end = image.Deproject(rng.Uniform(0, image.width() - 1),
                                       rng.Uniform(0, image.height() - 1), rng.Uniform(1.5, 3.0));
      problem.trajectories.push_back(MinJerkTrajectory(
          plan.initial, EndState::AtRest(end + plan.initial.position), rng.Uniform(1.0, 3.0)));
    } else {
      problem.trajectories.push_back(DrawCandidate(plan.initial, plan.sampler, rng));
    }
  }
  return problem;
}

TEST(CheckTrajectoriesTeam, ConvexLabelsDoNotDependOnTheTeam) {
  int collides = 0;
  for (const char* scenario : {"stopping-prisms", "random-sphere", "forest"}) {
    CheckProblem problem = ScenarioCheck(scenario, 7, 3000);
    std::vector<TrajectoryCheck> one, many;
    ASSERT_OK(CheckTrajectories(problem, &one));
    for (const TrajectoryCheck& r : one) collides += r.fast == CollisionLabel::kCollides;
    for (int threads : {2, 3}) {
      problem.threads = threads;
      ASSERT_OK(CheckTrajectories(problem, &many));
      ExpectSameChecks(one, many, std::string(scenario) + ", " + std::to_string(threads) + " threads");
    }
  }
  EXPECT_GT(collides, 100);  // the scenes are not trivially free
}

// Blocks of items through the batched kernels (the default), against the scalar kernels item by
// item, on scenes the batched scene check takes (up to kBatchedSceneLimit obstacles, moving ones
// included) and one it leaves to the tree (the forest); 3001 items, so the last block is partial.
TEST(CheckTrajectoriesBatched, LabelsAreTheScalarPathsOnes) {
  for (const std::string scenario : {"stopping-prisms", "random-sphere", "thrown-sphere", "forest"}) {
    const bool thrown = scenario == "thrown-sphere";
    CheckProblem problem = ScenarioCheck(thrown ? "random-sphere" : scenario, 13, 3001);
    if (thrown) {  // the sphere as a ball thrown across the path
      for (ConvexObstacle& o : problem.scene.obstacles) {
        o.moving = true;
        o.motion[0] = Vec3(1.5, -0.5, 2.0);
        o.motion[1] = Vec3(0, 0, -4.905);
      }
    }
    std::vector<TrajectoryCheck> scalar, batched;
    problem.use_scalar_path = true;
    ASSERT_OK(CheckTrajectories(problem, &scalar));
    problem.use_scalar_path = false;
    ASSERT_OK(CheckTrajectories(problem, &batched));
    ExpectSameChecks(scalar, batched, scenario);
    problem.threads = 2;
    ASSERT_OK(CheckTrajectories(problem, &batched));
    ExpectSameChecks(scalar, batched, scenario + ", 2 threads");
  }
}

TEST(CheckTrajectoriesTeam, GroundTruthDoesNotDependOnTheTeam) {
  for (const char* scenario : {"stopping-prisms", "rappids-160x120"}) {
    CheckProblem problem = ScenarioCheck(scenario, 11, 200);
    problem.options.ground_truth = true;
    std::vector<TrajectoryCheck> one, many;
    ASSERT_OK(CheckTrajectories(problem, &one));
    problem.threads = 2;
    ASSERT_OK(CheckTrajectories(problem, &many));
    ExpectSameChecks(one, many, scenario);
    for (const TrajectoryCheck& r : many) ASSERT_TRUE(r.ground_truth_checked && r.fast_checked);
  }
}

// The depth scene's pyramids are built as items need them, so an item's label may depend on the
// items before it: with a team the fast checker still sees them in order.
TEST(CheckTrajectoriesTeam, DepthFastLabelsKeepTheItemOrder) {
  CheckProblem problem = ScenarioCheck("rappids-640x480", 5, 2000);
  std::vector<TrajectoryCheck> one, many;
  ASSERT_OK(CheckTrajectories(problem, &one));
  problem.threads = 2;
  ASSERT_OK(CheckTrajectories(problem, &many));
  ExpectSameChecks(one, many, "rappids-640x480");
}

TEST(CheckTrajectoriesTeam, ShouldStopIsSerialisedAndStopsTheTeam) {
  CheckProblem problem = ScenarioCheck("forest", 3, 20000);
  problem.threads = 2;
  std::atomic<int> inside{0}, calls{0};
  bool overlapped = false;
  std::vector<TrajectoryCheck> results;
  const Status status = CheckTrajectories(problem, &results, [&] {
    if (inside.fetch_add(1) != 0) overlapped = true;
    std::this_thread::sleep_for(std::chrono::microseconds(20));  // widen any overlap
    // Stop early: with the batched kernels the whole job takes only ~100 of these 20 us polls
    // on a loaded machine, so waiting for the 100th could let it finish first.
    const bool stop = calls.fetch_add(1) >= 10;
    inside.fetch_sub(1);
    return stop;
  });
  EXPECT_EQ(status.code(), Status::Code::kAborted);
  EXPECT_FALSE(overlapped);
  int checked = 0;
  for (const TrajectoryCheck& r : results) checked += r.fast_checked;
  EXPECT_GE(checked, 10);
  EXPECT_LT(checked, 20000);
}

// A depth scene's ground truth is stopped inside an item, not only between items: one item that
// needs ~10^6 distance queries (1.5e-6 rad off a shadow wall, as in depth_ground_truth_test) ends
// at the poll after should_stop turns true.
TEST(CheckTrajectoriesTest, ShouldStopEndsALongDepthGroundTruthItem) {
  const CameraIntrinsics in{64, 48, 40, 40, 31.5, 23.5};
  std::vector<float> metres(64 * 48, 8.0f);
  for (int row = 0; row < 48; ++row) {
    for (int col = 0; col < 32; ++col) metres[static_cast<size_t>(row) * 64 + col] = 1.0f;
  }
  auto image = std::make_shared<DepthImage>();
  ASSERT_OK(DepthImage::FromFloat32(in, metres.data(), metres.size(), DepthOptions(), image.get()));
  CheckProblem problem;
  problem.depth.emplace();
  problem.depth->image = image;
  problem.limits.radius = 0;
  problem.options.fast = false;
  problem.options.ground_truth = true;
  Trajectory path;
  path.initial.velocity = Vec3(6 * 1.5e-6, 0, 6);
  path.duration = 1;
  problem.trajectories = {path};
  int calls = 0;
  std::vector<TrajectoryCheck> results;
  const Status status = CheckTrajectories(problem, &results, [&calls] { return ++calls >= 3; });
  EXPECT_EQ(status.code(), Status::Code::kAborted) << status;
  EXPECT_EQ(calls, 3);
}

// A library caller cannot get a FREE through a mesh: the fast checker does not see meshes, so a
// problem asking for it with meshes is refused (the server refuses it too, with the same words).
TEST(CheckTrajectoriesTest, MeshesWithTheFastCheckerAreRefused) {
  CheckProblem problem;
  TriangleMesh wall;
  wall.vertices_W = {Vec3(1, -5, -5), Vec3(1, 5, -5), Vec3(1, 0, 5)};
  wall.triangles = {Eigen::Vector3i(0, 1, 2)};
  problem.meshes.push_back(wall);
  problem.trajectories.push_back(MinJerkTrajectory(VehicleState(), EndState::AtRest(Vec3(2, 0, 0)), 1.0));
  std::vector<TrajectoryCheck> results;
  const Status refused = CheckTrajectories(problem, &results);
  EXPECT_EQ(refused.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(refused.message().find("set skip_fast"), std::string::npos) << refused.message();
  problem.options.fast = false;
  problem.options.ground_truth = true;
  ASSERT_OK(CheckTrajectories(problem, &results));
  ASSERT_EQ(results.size(), 1u);
  EXPECT_EQ(results[0].ground_truth.label, CollisionLabel::kCollides);
}

}  // namespace
}  // namespace rapidplan
