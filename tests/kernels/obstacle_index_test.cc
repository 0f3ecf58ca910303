#include "kernels/obstacle_index.h"

#include <gtest/gtest.h>

#include "kernels/planner.h"
#include "scenes/scenarios.h"
#include "tests/kernels/shapes.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

// A scene of every shape, some of them moving.
ConvexScene MixedScene(Random& rng, int count) {
  ConvexScene scene;
  for (int i = 0; i < count; ++i) {
    const Vec3 at = UniformIn(rng, -6, 6);
    switch (i % 4) {
      case 0: scene.obstacles.push_back(ConvexObstacle::MakeSphere(at, rng.Uniform(0.1, 0.8))); break;
      case 1:
        scene.obstacles.push_back(ConvexObstacle::MakeBox(at, UniformIn(rng, 0.05, 0.8),
            Eigen::Quaterniond(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1),
                               rng.Uniform(-1, 1)).normalized().toRotationMatrix()));
        break;
      case 2:
        scene.obstacles.push_back(
            ConvexObstacle::MakeCylinder(at, UniformIn(rng, -1, 1), rng.Uniform(0.05, 0.5), rng.Uniform(0.2, 3)));
        break;
      case 3: {
        const testing::PolytopeSpec spec = testing::RandomPolytope(rng);
        auto p = std::make_shared<Polytope>();
        EXPECT_OK(Polytope::Create(spec.normals, spec.offsets, spec.vertices, p.get()));
        scene.obstacles.push_back(ConvexObstacle::MakePolytope(p));
        break;
      }
    }
    if (i % 7 == 0) {
      scene.obstacles.back().moving = true;
      scene.obstacles.back().motion[0] = UniformIn(rng, -3, 3);
      scene.obstacles.back().motion[1] = Vec3(0, 0, -4.905);
    }
  }
  return scene;
}

// The broad phase only skips obstacles the path cannot reach, so its label is the full scan's.
TEST(ObstacleIndex, GivesTheSameLabelsAsCheckingEveryObstacle) {
  Random rng(41);
  int counts[3] = {0, 0, 0};
  for (int scene_index = 0; scene_index < 60; ++scene_index) {
    const double radius = rng.Uniform(0, 0.4);
    const ConvexScene scene = MixedScene(rng, 5 + scene_index * 3);
    ObstacleIndex index(scene, radius);
    for (int trial = 0; trial < 300; ++trial) {
      const VehicleState start{UniformIn(rng, -3, 3), UniformIn(rng, -4, 4), UniformIn(rng, -4, 4)};
      EndState end;
      end.position = UniformIn(rng, -5, 5);
      end.velocity = UniformIn(rng, -4, 4);
      end.acceleration = UniformIn(rng, -4, 4);
      const Trajectory traj = MinJerkTrajectory(start, end, rng.Uniform(0.2, 4));
      const CollisionLabel full = CheckCollision(traj, scene, radius, 0.002);
      ASSERT_EQ(index.Check(traj, 0.002), full) << "scene " << scene_index << " trial " << trial;
      ++counts[static_cast<int>(full)];
    }
  }
  EXPECT_GT(counts[0], 1000);
  EXPECT_GT(counts[1], 1000);
}

TEST(ObstacleIndex, ChecksOnlyNearbyObstaclesInALargeForest) {
  Random rng(42);
  const ConvexScene forest = ForestScene(1000, rng);
  ObstacleIndex index(forest, 0.25);
  PlanProblem problem;
  DrawScenarioProblem("forest", rng, &problem);
  Random draws(7);
  int checked = 0;
  for (int i = 0; i < 200; ++i) {
    index.Check(DrawCandidate(problem.initial, problem.sampler, draws), 0.002);
    checked += index.last_checked();
  }
  EXPECT_LT(checked / 200.0, 60.0);  // of 1000 trees
}

}  // namespace
}  // namespace rapidplan
