#include "kernels/ground_truth.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "kernels/conservative_advancement.h"
#include "kernels/random.h"
#include "scenes/scenarios.h"
#include "tests/kernels/shapes.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

constexpr double kTolerance = 1e-6;
const Vec3 kGravity(0, 0, -9.81);

Eigen::Matrix3d DrawRotation(Random& rng) {
  return Eigen::Quaterniond(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1),
                            rng.Uniform(-1, 1))
      .normalized()
      .toRotationMatrix();
}

// A ball thrown at t = 0 from `release` with velocity `v0`, falling under gravity (5.9).
ConvexObstacle ThrownBall(const Vec3& release, const Vec3& v0, double radius) {
  ConvexObstacle ball = ConvexObstacle::MakeSphere(release, radius);
  ball.moving = true;
  ball.motion[0] = v0;
  ball.motion[1] = kGravity / 2;
  return ball;
}

ConvexObstacle RandomPolytopeObstacle(Random& rng) {
  const testing::PolytopeSpec spec = testing::RandomPolytope(rng);
  auto polytope = std::make_shared<Polytope>();
  EXPECT_OK(Polytope::Create(spec.normals, spec.offsets, spec.vertices, polytope.get()));
  return ConvexObstacle::MakePolytope(polytope);
}

std::unique_ptr<GroundTruth> Build(const ConvexScene& scene) {
  std::unique_ptr<GroundTruth> truth;
  const Status status = GroundTruth::Create(scene, {}, &truth);
  EXPECT_OK(status);
  return truth;
}

ConvexScene SceneOf(std::vector<ConvexObstacle> obstacles) {
  ConvexScene scene;
  scene.obstacles = std::move(obstacles);
  return scene;
}

// The analytic clearance of the scene at time t: min over obstacles of the distance to the shape
// (ConvexObstacle::Distance, 0 inside), minus the vehicle radius.
double AnalyticClearance(const ConvexScene& scene, const Vec3& p, double t, double radius) {
  double d = INFINITY;
  for (const ConvexObstacle& o : scene.obstacles) d = std::min(d, o.Distance(p - o.Displacement(t)));
  return d - radius;
}

double SampledClearance(const ConvexScene& scene, const Trajectory& traj, double radius,
                        int samples) {
  double c = INFINITY;
  for (int k = 0; k <= samples; ++k) {
    const double t = traj.duration * k / samples;
    c = std::min(c, AnalyticClearance(scene, traj.Position(t), t, radius));
  }
  return c;
}

// ---- 1. Distances

TEST(GroundTruthDistance, MatchesAnalyticDistanceOfRandomShapes) {
  Random rng(11);
  for (int scene_index = 0; scene_index < 20; ++scene_index) {
    ConvexScene scene = SceneOf({
        ConvexObstacle::MakeSphere(UniformIn(rng, -2, 2), rng.Uniform(0.1, 1.5)),
        ConvexObstacle::MakeBox(UniformIn(rng, -2, 2), UniformIn(rng, 0.05, 1), DrawRotation(rng)),
        ConvexObstacle::MakeBox(UniformIn(rng, -2, 2), UniformIn(rng, 0.05, 1), DrawRotation(rng)),
        ConvexObstacle::MakeCylinder(UniformIn(rng, -2, 2), UniformIn(rng, -1, 1), rng.Uniform(0.1, 1),
                                     rng.Uniform(0.1, 2)),
        RandomPolytopeObstacle(rng),
    });
    const auto truth = Build(scene);
    ASSERT_TRUE(truth);
    for (int k = 0; k < 2000; ++k) {
      const Vec3 p = UniformIn(rng, -4, 4);
      const double expected = AnalyticClearance(scene, p, 0, 0);
      const double signed_distance = truth->SignedDistance(p, 0);
      ASSERT_NEAR(std::max(0.0, signed_distance), expected, 1e-9)
          << "scene " << scene_index << " point " << k;
      if (expected == 0) {
        ASSERT_LE(signed_distance, 0) << "scene " << scene_index;
      }
    }
  }
}

TEST(GroundTruthDistance, IsMinusTheDepthInsideABoxAndASphere) {
  Random rng(12);
  const ConvexObstacle box =
      ConvexObstacle::MakeBox(Vec3(1, 2, 3), Vec3(0.3, 0.7, 1.1), DrawRotation(rng));
  const ConvexObstacle sphere = ConvexObstacle::MakeSphere(Vec3(-1, 0, 0), 0.8);
  const auto box_truth = Build(SceneOf({box}));
  const auto sphere_truth = Build(SceneOf({sphere}));
  ASSERT_TRUE(box_truth && sphere_truth);
  for (int k = 0; k < 1000; ++k) {
    const Vec3 p_B = UniformIn(rng, -1, 1).cwiseProduct(box.half_extents);
    const double depth = (box.half_extents - p_B.cwiseAbs()).minCoeff();
    ASSERT_NEAR(box_truth->SignedDistance(box.center + box.R_WB * p_B, 0), -depth, 1e-9);
    const Vec3 q = sphere.center + UniformIn(rng, -0.46, 0.46);
    ASSERT_NEAR(sphere_truth->SignedDistance(q, 0), (q - sphere.center).norm() - 0.8, 1e-12);
  }
}

TEST(GroundTruthDistance, FollowsMovingObstacles) {
  Random rng(13);
  ConvexObstacle box = ConvexObstacle::MakeBox(Vec3(0, 0, 1), Vec3(0.2, 0.4, 0.6), DrawRotation(rng));
  box.moving = true;
  box.motion[0] = Vec3(1, -2, 3);
  box.motion[2] = Vec3(0.5, 0, -0.1);
  const ConvexScene scene = SceneOf({box, ThrownBall(Vec3(1, 1, 0), Vec3(2, 0, 4), 0.3)});
  const auto truth = Build(scene);
  ASSERT_TRUE(truth);
  for (int k = 0; k < 2000; ++k) {
    const double t = rng.Uniform(0, 2);
    const Vec3 p = UniformIn(rng, -4, 6);
    ASSERT_NEAR(std::max(0.0, truth->SignedDistance(p, t)), AnalyticClearance(scene, p, t, 0),
                1e-9);
  }
}

// A torus (major radius 1, minor 0.35, axis z) as a closed, non-convex triangle mesh with 96 x 48
// quads; its vertices lie on the true torus, so the mesh is within the sagitta (< 1e-3 m) of it.
TriangleMesh TorusMesh(const Vec3& center) {
  constexpr int kAround = 96, kTube = 48;
  TriangleMesh mesh;
  for (int i = 0; i < kAround; ++i) {
    const double u = 2 * M_PI * i / kAround;
    for (int j = 0; j < kTube; ++j) {
      const double v = 2 * M_PI * j / kTube;
      mesh.vertices_W.push_back(center + Vec3((1 + 0.35 * std::cos(v)) * std::cos(u),
                                              (1 + 0.35 * std::cos(v)) * std::sin(u),
                                              0.35 * std::sin(v)));
    }
  }
  auto index = [&](int i, int j) { return (i % kAround) * kTube + j % kTube; };
  for (int i = 0; i < kAround; ++i) {
    for (int j = 0; j < kTube; ++j) {
      mesh.triangles.emplace_back(index(i, j), index(i + 1, j), index(i + 1, j + 1));
      mesh.triangles.emplace_back(index(i, j), index(i + 1, j + 1), index(i, j + 1));
    }
  }
  return mesh;
}

// Inside a closed non-convex mesh by ray parity: agrees with the analytic torus wherever the point
// is farther from the surface than the mesh's approximation error, and the distance agrees too.
TEST(GroundTruthDistance, ClosedNonConvexMeshHasAnInsideByRayParity) {
  const Vec3 center(0.5, -0.5, 0.25);
  std::unique_ptr<GroundTruth> truth;
  ASSERT_OK(GroundTruth::Create(ConvexScene{}, {TorusMesh(center)}, &truth));
  ASSERT_TRUE(truth->MeshIsClosed(0));
  Random rng(14);
  int inside = 0;
  for (int k = 0; k < 20000; ++k) {
    const Vec3 p = center + Vec3(rng.Uniform(-1.5, 1.5), rng.Uniform(-1.5, 1.5), rng.Uniform(-0.5, 0.5));
    const Vec3 q = p - center;
    const double torus = std::hypot(std::hypot(q.x(), q.y()) - 1, q.z()) - 0.35;
    if (std::abs(torus) < 2e-3) continue;
    const double d = truth->SignedDistance(p, 0);
    ASSERT_EQ(d < 0, torus < 0) << "point " << k << " torus distance " << torus;
    ASSERT_NEAR(d, torus, 2e-3) << "point " << k;
    inside += torus < 0;
  }
  EXPECT_GT(inside, 1000);
  // Through the hole is free; through the tube collides; starting inside the tube collides at 0.
  const Trajectory hole = Trajectory::ConstantVelocity(center + Vec3(0, 0, -1), Vec3(0, 0, 2), 1);
  EXPECT_EQ(truth->Check(hole, 0.3, kTolerance).label, CollisionLabel::kFree);
  const Trajectory tube = Trajectory::ConstantVelocity(center + Vec3(1, 0, -1), Vec3(0, 0, 2), 1);
  EXPECT_EQ(truth->Check(tube, 0, kTolerance).label, CollisionLabel::kCollides);
  const GroundTruthResult start_inside =
      truth->Check(Trajectory::ConstantVelocity(center + Vec3(0, 1, 0), Vec3(1, 0, 0), 0.1), 0, kTolerance);
  EXPECT_EQ(start_inside.label, CollisionLabel::kCollides);
  EXPECT_EQ(start_inside.first_contact_time, 0);
}

// ---- 2. The central property

struct Confusion {
  // [ground truth FREE / COLLIDES][fast FREE / COLLIDES / UNDECIDED]
  long counts[2][3] = {{0, 0, 0}, {0, 0, 0}};
  void Add(CollisionLabel truth, CollisionLabel fast) {
    counts[truth == CollisionLabel::kFree ? 0 : 1][static_cast<int>(fast)]++;
  }
};

TEST(GroundTruthProperty, FastCheckerNeverSaysFreeWhenGroundTruthCollides) {
  Random rng(2024);
  Confusion confusion;
  int contradictions = 0, limit_hits = 0;
  long trajectories = 0, queries = 0;
  double worst_excess = -INFINITY;  // how far a FREE clearance exceeds the 1000-sample minimum
  for (int scene_index = 0; scene_index < 500; ++scene_index) {
    // One to four obstacles: the random sphere of section 5.4, a rotated box (down to thin
    // plates), a thrown ball crossing the volume, and sometimes a cylinder or a polytope.
    std::vector<ConvexObstacle> obstacles;
    if (rng.Uniform() < 0.7) {
      obstacles.push_back(ConvexObstacle::MakeSphere(UniformIn(rng, -4, 4), rng.Uniform(0.1, 1.5)));
    }
    if (rng.Uniform() < 0.7) {
      Vec3 half = UniformIn(rng, 0.05, 1);
      if (rng.Uniform() < 0.3) half[rng.Next() % 3] = 0.005;
      obstacles.push_back(ConvexObstacle::MakeBox(UniformIn(rng, -4, 4), half, DrawRotation(rng)));
    }
    if (rng.Uniform() < 0.7) {
      obstacles.push_back(ThrownBall(UniformIn(rng, -4, 4), UniformIn(rng, -4, 4), rng.Uniform(0.1, 0.5)));
    }
    if (rng.Uniform() < 0.2) {
      obstacles.push_back(ConvexObstacle::MakeCylinder(UniformIn(rng, -4, 4), UniformIn(rng, -1, 1),
                                                       rng.Uniform(0.1, 1), rng.Uniform(0.2, 3)));
    }
    if (rng.Uniform() < 0.2) obstacles.push_back(RandomPolytopeObstacle(rng));
    if (obstacles.empty()) obstacles.push_back(ConvexObstacle::MakeSphere(UniformIn(rng, -4, 4), 1.0));
    const ConvexScene scene = SceneOf(obstacles);
    const auto truth = Build(scene);
    ASSERT_TRUE(truth);

    for (int trial = 0; trial < 20; ++trial, ++trajectories) {
      const Trajectory traj = DrawRandomSphereTrajectory(rng);
      const double radius = rng.Uniform(0, 0.5);
      const CollisionLabel fast = CheckCollision(traj, scene, radius, 0.002);
      const GroundTruthResult gt = truth->Check(traj, radius, kTolerance);
      queries += gt.queries;
      limit_hits += gt.query_limit_reached;
      confusion.Add(gt.label, fast);
      const std::string where =
          "scene " + std::to_string(scene_index) + " trial " + std::to_string(trial);
      if (fast == CollisionLabel::kFree && gt.label == CollisionLabel::kCollides) {
        ++contradictions;
        ADD_FAILURE() << "fast FREE contradicted: " << where << " contact at t = "
                      << gt.first_contact_time << " clearance " << gt.clearance;
      }
      // The ground truth against the analytic distances: FREE is never contradicted by dense
      // sampling, and a contact is a point where the analytic clearance is within the tolerance.
      if (gt.label == CollisionLabel::kFree) {
        const double sampled = SampledClearance(scene, traj, radius, 1000);
        ASSERT_GT(sampled, 0) << where;
        ASSERT_LE(gt.clearance_lower_bound, sampled + 1e-12) << where;
        ASSERT_LE(gt.clearance_lower_bound, gt.clearance) << where;
        ASSERT_GT(gt.clearance_lower_bound, 0) << where;
        worst_excess = std::max(worst_excess, gt.clearance - sampled);
      } else if (!gt.query_limit_reached) {
        const double t = gt.first_contact_time;
        ASSERT_LE(AnalyticClearance(scene, traj.Position(t), t, radius), kTolerance + 1e-9)
            << where;
      }
    }
  }
  std::printf("ground truth vs fast checker over %ld trajectories (rows: ground truth)\n",
              trajectories);
  std::printf("                 fast FREE  fast COLLIDES  fast UNDECIDED\n");
  std::printf("  GT FREE      %10ld %14ld %15ld\n", confusion.counts[0][0], confusion.counts[0][1],
              confusion.counts[0][2]);
  std::printf("  GT COLLIDES  %10ld %14ld %15ld\n", confusion.counts[1][0], confusion.counts[1][1],
              confusion.counts[1][2]);
  std::printf("ground truth: %.0f queries per check (mean), %d query-limit hits\n",
              static_cast<double>(queries) / trajectories, limit_hits);
  std::printf("FREE clearance minus the 1000-sample minimum: at most %.2e m\n", worst_excess);
  EXPECT_EQ(contradictions, 0);
  EXPECT_EQ(limit_hits, 0);
  EXPECT_GE(trajectories, 10000);
}

// Random grazes: for a random trajectory that is FREE of a random obstacle, grow the vehicle radius
// by the reported clearance plus `depth`. The reported clearance is at least the true minimum, so
// the path now penetrates by at least `depth` at an arbitrary tangency (a face, an edge, a corner,
// a cylinder's rim, a thrown ball): the ground truth must find it and the fast checker must not
// answer FREE.
TEST(GroundTruthProperty, RandomGrazesWithinAMicronAreNeverFree) {
  Random rng(77);
  int cases = 0;
  long fast_counts[3] = {0, 0, 0};
  for (int k = 0; cases < 3000 && k < 100000; ++k) {
    ConvexObstacle obstacle;
    switch (k % 5) {
      case 0: obstacle = ConvexObstacle::MakeSphere(UniformIn(rng, -3, 3), rng.Uniform(0.1, 1.5)); break;
      case 1: obstacle = ConvexObstacle::MakeBox(UniformIn(rng, -3, 3), UniformIn(rng, 0.05, 1), DrawRotation(rng)); break;
      case 2: obstacle = ThrownBall(UniformIn(rng, -3, 3), UniformIn(rng, -4, 4), rng.Uniform(0.1, 0.5)); break;
      case 3:
        obstacle = ConvexObstacle::MakeCylinder(UniformIn(rng, -3, 3), UniformIn(rng, -1, 1),
                                                rng.Uniform(0.1, 1), rng.Uniform(0.2, 2));
        break;
      default: obstacle = RandomPolytopeObstacle(rng); break;
    }
    const ConvexScene scene = SceneOf({obstacle});
    const auto truth = Build(scene);
    ASSERT_TRUE(truth);
    const Trajectory traj = DrawRandomSphereTrajectory(rng);
    const double radius = rng.Uniform(0, 0.3);
    const GroundTruthResult free = truth->Check(traj, radius, kTolerance);
    if (free.label != CollisionLabel::kFree || free.clearance > 2.0) continue;
    for (double depth : {1e-6, 1e-9}) {
      const double touching = radius + free.clearance + depth;
      const GroundTruthResult gt = truth->Check(traj, touching, kTolerance);
      const CollisionLabel fast = CheckCollision(traj, scene, touching, 0.002);
      fast_counts[static_cast<int>(fast)]++;
      ASSERT_EQ(gt.label, CollisionLabel::kCollides) << "case " << k << " depth " << depth;
      ASSERT_NE(fast, CollisionLabel::kFree)
          << "fast FREE contradicted: case " << k << " (kind " << k % 5 << ") depth " << depth
          << " radius " << touching << " contact at t = " << gt.first_contact_time;
    }
    ++cases;
  }
  std::printf("%d random grazes, 2 depths each: fast FREE %ld, COLLIDES %ld, UNDECIDED %ld\n", cases,
              fast_counts[0], fast_counts[1], fast_counts[2]);
  EXPECT_EQ(cases, 3000);
}

// ---- 3. Adversarial cases

// A straight line at `speed` through p_closest in direction `direction` (unit), centred on
// p_closest in time: it passes p_closest at t = duration / 2.
Trajectory LineThrough(const Vec3& p_closest, const Vec3& direction, double speed,
                       double duration) {
  return Trajectory::ConstantVelocity(p_closest - direction * speed * duration / 2, direction * speed, duration);
}

struct Graze {
  const char* name;
  Vec3 closest_B;    // the box feature's point nearest the line, in the box frame
  Vec3 outward_B;    // unit, from the feature to the line's closest point
  Vec3 direction_B;  // unit, perpendicular to outward_B
};

// For a line whose clearance from the shape is `offset` at its closest point: grazes at +1e-5 m
// are FREE with that clearance, at -1e-6 m COLLIDES; the fast checker is never FREE for the
// latter.
void ExpectGraze(const ConvexScene& scene, const Trajectory& traj, double radius, double offset,
                 const std::string& name) {
  const auto truth = Build(scene);
  ASSERT_TRUE(truth);
  const GroundTruthResult gt = truth->Check(traj, radius, kTolerance);
  const CollisionLabel fast = CheckCollision(traj, scene, radius, 0.002);
  std::printf("%-28s offset %+.0e: GT %-8s clearance %+.6e (lower bound %+.3e, %lld queries), "
              "fast %s\n",
              name.c_str(), offset, ToString(gt.label), gt.clearance, gt.clearance_lower_bound,
              static_cast<long long>(gt.queries), ToString(fast));
  EXPECT_FALSE(gt.query_limit_reached) << name;
  if (offset > 0) {
    EXPECT_EQ(gt.label, CollisionLabel::kFree) << name;
    // The bracket the header promises: [lower bound, clearance] holds the true minimum, at worst
    // [clearance / 2, clearance], and within 1% when the refinement budget suffices.
    EXPECT_GE(gt.clearance, offset - 1e-12) << name;
    EXPECT_LE(gt.clearance, offset * 1.01) << name;
    EXPECT_LE(gt.clearance_lower_bound, offset + 1e-12) << name;
    EXPECT_GE(gt.clearance_lower_bound, gt.clearance / 2 - 1e-15) << name;
  } else {
    EXPECT_EQ(gt.label, CollisionLabel::kCollides) << name;
    EXPECT_LE(gt.clearance, kTolerance) << name;
    EXPECT_NE(fast, CollisionLabel::kFree) << name;
  }
}

TEST(GroundTruthAdversarial, GrazesASphere) {
  const double radius = 0.2;
  for (double offset : {1e-5, -1e-6}) {
    const ConvexObstacle sphere = ConvexObstacle::MakeSphere(Vec3(0.3, -0.2, 0.1), 1.0);
    const Vec3 closest = sphere.center + Vec3(0, 1, 1).normalized() * (1.0 + radius + offset);
    ExpectGraze(SceneOf({sphere}), LineThrough(closest, Vec3(1, 0, 0), 5, 1), radius, offset,
                "sphere");
  }
}

TEST(GroundTruthAdversarial, GrazesABoxFaceEdgeAndCorner) {
  Random rng(31);
  const ConvexObstacle box =
      ConvexObstacle::MakeBox(Vec3(0.5, -1, 0.2), Vec3(0.4, 0.5, 0.3), DrawRotation(rng));
  const Vec3& h = box.half_extents;
  const Graze grazes[] = {
      {"box face", Vec3(h.x(), 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)},
      {"box edge", Vec3(h.x(), h.y(), 0), Vec3(1, 1, 0).normalized(), Vec3(1, -1, 0).normalized()},
      {"box edge (skew line)", Vec3(h.x(), h.y(), 0.1), Vec3(1, 1, 0).normalized(),
       Vec3(1, -1, 1).normalized()},
      {"box corner", h, Vec3(1, 1, 1).normalized(), Vec3(1, -1, 0).normalized()},
  };
  for (double radius : {0.0, 0.25}) {
    for (const Graze& g : grazes) {
      for (double offset : {1e-5, -1e-6}) {
        const Vec3 closest_W = box.center + box.R_WB * (g.closest_B + g.outward_B * (radius + offset));
        // Along the face the line runs 1.2 m, past both ends of the 1 m face.
        const Trajectory traj = LineThrough(closest_W, box.R_WB * g.direction_B, 6, 0.2);
        ExpectGraze(SceneOf({box}), traj, radius, offset,
                    std::string(g.name) + (radius > 0 ? " r=0.25" : " r=0"));
      }
    }
  }
}

// The step bound on a 1 cm plate (half-thickness 5 mm): fast straight and curved crossings at
// random angles are all found, with the contact where the path first meets the inflated plate.
TEST(GroundTruthAdversarial, FindsEveryFastCrossingOfAThinPlate) {
  Random rng(41);
  const ConvexObstacle plate =
      ConvexObstacle::MakeBox(Vec3(0, 0, 0), Vec3(1, 1, 0.005), DrawRotation(rng));
  const ConvexScene scene = SceneOf({plate});
  const auto truth = Build(scene);
  ASSERT_TRUE(truth);
  const Vec3 normal = plate.R_WB.col(2);
  for (int k = 0; k < 200; ++k) {
    const double radius = k % 2 ? 0.0 : rng.Uniform(0, 0.1);
    const double speed = rng.Uniform(10, 40);
    // A crossing point on the plate, and a direction at least 10 degrees from the plate's plane.
    const Vec3 cross_W = plate.R_WB * Vec3(rng.Uniform(-0.8, 0.8), rng.Uniform(-0.8, 0.8), 0);
    Vec3 direction = UniformIn(rng, -1, 1);
    direction += normal * (direction.dot(normal) >= 0 ? 0.2 : -0.2) * direction.norm();
    direction.normalize();
    if (std::abs(direction.dot(normal)) < std::sin(10 * M_PI / 180)) continue;
    const Trajectory traj = LineThrough(cross_W, direction, speed, 0.2);
    const GroundTruthResult gt = truth->Check(traj, radius, kTolerance);
    ASSERT_EQ(gt.label, CollisionLabel::kCollides) << "crossing " << k;
    EXPECT_NE(CheckCollision(traj, scene, radius, 0.002), CollisionLabel::kFree) << "crossing " << k;
    // The line meets the plate inflated by the radius near its middle; check the contact's place.
    const double t = gt.first_contact_time;
    EXPECT_LE(AnalyticClearance(scene, traj.Position(t), t, radius), kTolerance) << "crossing " << k;
    EXPECT_GT(t, 0) << "crossing " << k;
    EXPECT_LT(t, 0.1) << "crossing " << k;
  }
  // A curved minimum-jerk path through the plate at about 20 m/s.
  VehicleState start{-normal * 1.0 + plate.R_WB.col(0) * 0.3, normal * 20, Vec3(3, -2, 1)};
  const Trajectory curved = MinJerkTrajectory(start, EndState::AtRest(normal * 1.0), 0.12);
  EXPECT_EQ(truth->Check(curved, 0, kTolerance).label, CollisionLabel::kCollides);
  // Beside the plate, 1 cm clear of its edge: free.
  const Trajectory beside = LineThrough(plate.R_WB * Vec3(1.01, 0, 0), normal, 20, 0.2);
  const GroundTruthResult gt_beside = truth->Check(beside, 0, kTolerance);
  EXPECT_EQ(gt_beside.label, CollisionLabel::kFree);
  EXPECT_NEAR(gt_beside.clearance, 0.01, 1e-9);
}

TEST(GroundTruthAdversarial, StartInsideAnObstacleCollidesAtTimeZero) {
  Random rng(51);
  const ConvexObstacle box =
      ConvexObstacle::MakeBox(Vec3(1, 1, 1), Vec3(0.5, 0.6, 0.7), DrawRotation(rng));
  const ConvexObstacle sphere = ConvexObstacle::MakeSphere(Vec3(-3, 0, 0), 0.9);
  const auto truth = Build(SceneOf({box, sphere}));
  ASSERT_TRUE(truth);
  const double radius = 0.1;

  const GroundTruthResult in_box = truth->Check(Trajectory::ConstantVelocity(box.center, Vec3(0, 0, 9), 1), radius, kTolerance);
  EXPECT_EQ(in_box.label, CollisionLabel::kCollides);
  EXPECT_EQ(in_box.first_contact_time, 0);
  EXPECT_NEAR(in_box.clearance, -0.5 - radius, 1e-9);

  const GroundTruthResult in_sphere =
      truth->Check(Trajectory::ConstantVelocity(sphere.center + Vec3(0.2, 0, 0), Vec3(0, 1, 0), 1), radius, kTolerance);
  EXPECT_EQ(in_sphere.label, CollisionLabel::kCollides);
  EXPECT_EQ(in_sphere.first_contact_time, 0);
  EXPECT_NEAR(in_sphere.clearance, -0.7 - radius, 1e-12);
}

TEST(GroundTruthAdversarial, EndInsideAnObstacleCollidesWhereThePathEntersIt) {
  const ConvexObstacle sphere = ConvexObstacle::MakeSphere(Vec3(0, 0, 0), 1.0);
  const ConvexObstacle box = ConvexObstacle::MakeBox(Vec3(5, 0, 0), Vec3(0.5, 0.5, 0.5));
  const auto truth = Build(SceneOf({sphere, box}));
  ASSERT_TRUE(truth);
  const double speed = 2, duration = 1;
  // Along -x, ending 1 mm deep in the sphere: enters at T - 1e-3 / speed.
  const Trajectory into_sphere = Trajectory::ConstantVelocity(Vec3(2.999, 0, 0), Vec3(-speed, 0, 0), duration);
  const GroundTruthResult a = truth->Check(into_sphere, 0, kTolerance);
  EXPECT_EQ(a.label, CollisionLabel::kCollides);
  EXPECT_LE(a.first_contact_time, duration - 1e-3 / speed + 1e-12);
  EXPECT_GE(a.first_contact_time, duration - 1e-3 / speed - kTolerance / speed - 1e-12);
  // Along +x, ending in the box's middle: enters where x = 4.5 - r, at t = 0.5 - r / speed.
  const double radius = 0.2;
  const Trajectory into_box = Trajectory::ConstantVelocity(Vec3(3, 0, 0), Vec3(speed, 0, 0), duration);
  const GroundTruthResult b = truth->Check(into_box, radius, kTolerance);
  EXPECT_EQ(b.label, CollisionLabel::kCollides);
  EXPECT_NEAR(b.first_contact_time, 0.75 - radius / speed, kTolerance / speed + 1e-12);
}

// The first contact time of a head-on approach is bracketed as the header states.
TEST(GroundTruthAdversarial, FirstContactTimeIsBracketed) {
  const ConvexObstacle sphere = ConvexObstacle::MakeSphere(Vec3(0, 0, 0), 0.5);
  const auto truth = Build(SceneOf({sphere}));
  ASSERT_TRUE(truth);
  const double speed = 7, radius = 0.3;
  const GroundTruthResult r =
      truth->Check(Trajectory::ConstantVelocity(Vec3(-3, 0, 0), Vec3(speed, 0, 0), 1), radius, kTolerance);
  const double t_touch = (3 - 0.5 - radius) / speed;
  EXPECT_EQ(r.label, CollisionLabel::kCollides);
  EXPECT_LE(r.first_contact_time, t_touch + 1e-12);
  EXPECT_GE(r.first_contact_time, t_touch - kTolerance / speed - 1e-12);
}

// The vehicle flies along x through the origin at t = 1 s; a ball is thrown so that its centre
// passes the origin at t_ball.
TEST(GroundTruthAdversarial, ThrownBallCrossingThePath) {
  const Trajectory traj = Trajectory::ConstantVelocity(Vec3(-2, 0, 0), Vec3(2, 0, 0), 2);
  const double radius = 0.1, ball_radius = 0.2;
  const Vec3 v0(0, 3, 5);
  for (double t_ball : {1.0, 1.2}) {
    const Vec3 release = -v0 * t_ball - kGravity / 2 * t_ball * t_ball;
    const ConvexScene scene = SceneOf({ThrownBall(release, v0, ball_radius)});
    const auto truth = Build(scene);
    ASSERT_TRUE(truth);
    const GroundTruthResult gt = truth->Check(traj, radius, kTolerance);
    const CollisionLabel fast = CheckCollision(traj, scene, radius, 0.002);
    const double sampled = SampledClearance(scene, traj, radius, 20000);
    std::printf("ball through the origin at t = %.1f: GT %s (clearance %.4f, t = %.4f), fast %s, "
                "sampled clearance %.4f\n",
                t_ball, ToString(gt.label), gt.clearance, gt.first_contact_time, ToString(fast),
                sampled);
    if (t_ball == 1.0) {
      EXPECT_EQ(gt.label, CollisionLabel::kCollides);
      EXPECT_LT(gt.first_contact_time, 1.0);
      EXPECT_GT(gt.first_contact_time, 0.8);
      EXPECT_NE(fast, CollisionLabel::kFree);
    } else {
      // 0.2 s later the vehicle is 0.4 m past: clear of the 0.3 m inflated ball.
      EXPECT_EQ(gt.label, CollisionLabel::kFree);
      EXPECT_GT(sampled, 0);
      // The certified bracket holds the dense-sampling minimum and is within 1%.
      EXPECT_LE(gt.clearance_lower_bound, sampled);
      EXPECT_GE(gt.clearance_lower_bound, 0.99 * gt.clearance);
      EXPECT_NEAR(gt.clearance, sampled, 0.01 * sampled);
    }
  }
}

TEST(GroundTruthAdversarial, MovingBoxCrossingThePath) {
  const Trajectory traj = Trajectory::ConstantVelocity(Vec3(-2, 0, 0), Vec3(2, 0, 0), 2);
  ConvexObstacle box = ConvexObstacle::MakeBox(Vec3(0, -3, 0), Vec3(0.05, 0.3, 0.3));
  box.moving = true;
  box.motion[0] = Vec3(0, 3, 0);  // centre at the origin at t = 1
  const ConvexScene scene = SceneOf({box});
  const auto truth = Build(scene);
  ASSERT_TRUE(truth);
  const GroundTruthResult gt = truth->Check(traj, 0.05, kTolerance);
  EXPECT_EQ(gt.label, CollisionLabel::kCollides);
  const double t = gt.first_contact_time;
  EXPECT_LE(AnalyticClearance(scene, traj.Position(t), t, 0.05), kTolerance);
  EXPECT_NE(CheckCollision(traj, scene, 0.05, 0.002), CollisionLabel::kFree);
}

// ---- Budget, inputs, construction

TEST(GroundTruthCheck, AnswersCollidesWhenTheQueryBudgetRunsOut) {
  const ConvexObstacle box = ConvexObstacle::MakeBox(Vec3(0, 0, 0), Vec3(0.5, 0.5, 0.5));
  const auto truth = Build(SceneOf({box}));
  ASSERT_TRUE(truth);
  // Parallel to a face, 10 um off: about 1e5 steps of 10 um each.
  const Trajectory graze = LineThrough(Vec3(0.5 + 1e-5, 0, 0), Vec3(0, 1, 0), 5, 0.4);
  const GroundTruthResult limited = truth->Check(graze, 0, kTolerance, 1000);
  EXPECT_EQ(limited.label, CollisionLabel::kCollides);
  EXPECT_TRUE(limited.query_limit_reached);
  EXPECT_EQ(limited.queries, 1000);
  EXPECT_GT(limited.first_contact_time, 0);
  const GroundTruthResult full = truth->Check(graze, 0, kTolerance);
  EXPECT_EQ(full.label, CollisionLabel::kFree);
  EXPECT_FALSE(full.query_limit_reached);
}

TEST(GroundTruthCheck, RejectsInvalidInputsConservatively) {
  const auto truth = Build(SceneOf({ConvexObstacle::MakeSphere(Vec3(5, 5, 5), 1)}));
  ASSERT_TRUE(truth);
  const Trajectory traj = Trajectory::ConstantVelocity(Vec3::Zero(), Vec3(1, 0, 0), 1);
  Trajectory nan_traj = traj;
  nan_traj.alpha.x() = NAN;
  for (const GroundTruthResult& r :
       {truth->Check(traj, 0, 0), truth->Check(traj, -1, kTolerance),
        truth->Check(nan_traj, 0, kTolerance), truth->Check(traj, 0, kTolerance, 0)}) {
    EXPECT_EQ(r.label, CollisionLabel::kCollides);
    EXPECT_TRUE(r.invalid_input);
  }
  EXPECT_EQ(truth->Check(traj, 0, kTolerance).label, CollisionLabel::kFree);
}

TEST(GroundTruthCheck, EmptySceneIsFreeAndZeroDurationIsChecked) {
  const auto empty = Build(ConvexScene{});
  ASSERT_TRUE(empty);
  const GroundTruthResult r = empty->Check(Trajectory::ConstantVelocity(Vec3::Zero(), Vec3(1, 0, 0), 1), 0, kTolerance);
  EXPECT_EQ(r.label, CollisionLabel::kFree);
  EXPECT_EQ(r.clearance, INFINITY);

  const auto truth = Build(SceneOf({ConvexObstacle::MakeSphere(Vec3::Zero(), 1)}));
  ASSERT_TRUE(truth);
  EXPECT_EQ(truth->Check(Trajectory::ConstantVelocity(Vec3(0.5, 0, 0), Vec3::Zero(), 0), 0, kTolerance).label,
            CollisionLabel::kCollides);
  EXPECT_EQ(truth->Check(Trajectory::ConstantVelocity(Vec3(2, 0, 0), Vec3::Zero(), 0), 0, kTolerance).label,
            CollisionLabel::kFree);
}

// Check is const and keeps its state on the stack: two threads sharing one ground truth get the
// answers one thread gets.
TEST(GroundTruthCheck, ConcurrentChecksAgreeWithSequentialOnes) {
  Random rng(61);
  TriangleMesh torus = TorusMesh(Vec3(0, 0, 0));
  std::unique_ptr<GroundTruth> truth;
  ASSERT_TRUE(GroundTruth::Create(
                  SceneOf({ConvexObstacle::MakeBox(UniformIn(rng, -3, 3), Vec3(0.5, 0.2, 1), DrawRotation(rng)),
                           ThrownBall(UniformIn(rng, -3, 3), UniformIn(rng, -4, 4), 0.3)}),
                  {torus}, &truth)
                  .ok());
  std::vector<Trajectory> trajectories;
  for (int k = 0; k < 400; ++k) trajectories.push_back(DrawRandomSphereTrajectory(rng));
  std::vector<GroundTruthResult> sequential, threaded(trajectories.size());
  for (const Trajectory& traj : trajectories) sequential.push_back(truth->Check(traj, 0.1, kTolerance));
  auto run = [&](size_t first) {
    for (size_t k = first; k < trajectories.size(); k += 2) {
      threaded[k] = truth->Check(trajectories[k], 0.1, kTolerance);
    }
  };
  std::thread a(run, 0), b(run, 1);
  a.join();
  b.join();
  for (size_t k = 0; k < trajectories.size(); ++k) {
    EXPECT_EQ(threaded[k].label, sequential[k].label) << k;
    EXPECT_EQ(threaded[k].clearance, sequential[k].clearance) << k;
    EXPECT_EQ(threaded[k].queries, sequential[k].queries) << k;
  }
}

TEST(GroundTruthCreate, NamesTheInvalidField) {
  std::unique_ptr<GroundTruth> truth;
  Status s = GroundTruth::Create(
      SceneOf({ConvexObstacle::MakeSphere(Vec3::Zero(), 1), ConvexObstacle::MakeSphere(Vec3::Zero(), -1)}),
      {}, &truth);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("obstacles[1].radius"), std::string::npos) << s.message();

  s = GroundTruth::Create(SceneOf({ConvexObstacle::MakeBox(Vec3::Zero(), Vec3(1, 1, 1),
                                                           2 * Eigen::Matrix3d::Identity())}),
                          {}, &truth);
  EXPECT_NE(s.message().find("obstacles[0].R_WB"), std::string::npos) << s.message();

  TriangleMesh mesh;
  mesh.vertices_W = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  mesh.triangles = {Eigen::Vector3i(0, 1, 3)};
  s = GroundTruth::Create(ConvexScene{}, {mesh}, &truth);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("meshes[0].triangles[0]: vertex index 3"), std::string::npos)
      << s.message();
  EXPECT_FALSE(truth);
}

// A long item (1000 m/s for 60 s at 1 cm of clearance: millions of advancement steps) stops at
// the first poll after `stop` turns true, rather than running its whole query budget.
TEST(ConservativeAdvancement, StopEndsALongCheckAtTheNextPoll) {
  Trajectory traj;
  traj.initial.velocity = Vec3(1000, 0, 0);
  traj.duration = 60;
  const std::vector<VelocityQuartic> velocities = {VelocityQuartic::Of(traj)};
  const GroupSignedDistance distance = [](size_t, const Vec3&, double) { return 0.01; };
  const GroundTruthResult full =
      CheckByConservativeAdvancement(traj, velocities, distance, 0.0, 1e-6, 100000);
  EXPECT_TRUE(full.query_limit_reached);
  EXPECT_EQ(full.queries, 100000);
  int polls = 0;
  const std::function<bool()> stop = [&polls] { return ++polls >= 3; };
  const GroundTruthResult stopped =
      CheckByConservativeAdvancement(traj, velocities, distance, 0.0, 1e-6, 100000, &stop);
  EXPECT_TRUE(stopped.query_limit_reached);
  EXPECT_EQ(stopped.label, full.label);  // what a spent budget answers
  EXPECT_EQ(polls, 3);
  EXPECT_EQ(stopped.queries, 3 * kStopPollQueries);
}

}  // namespace
}  // namespace rapidplan
