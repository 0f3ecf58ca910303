#include "kernels/convex_obstacle.h"

#include <cmath>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "kernels/random.h"
#include "scenes/scenarios.h"
#include "tests/kernels/shapes.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

Eigen::Matrix3d DrawRotation(Random& rng) {
  return Eigen::Quaterniond(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1),
                            rng.Uniform(-1, 1))
      .normalized()
      .toRotationMatrix();
}

// Smallest clearance (distance to the obstacle's surface minus the vehicle radius) over dense
// samples, with the exact point-to-shape distance.
double SampledClearance(const Trajectory& traj, const ConvexObstacle& o, double radius,
                        int samples) {
  double clearance = INFINITY;
  for (int k = 0; k <= samples; ++k) {
    const double t = traj.duration * k / samples;
    clearance = std::min(clearance, o.Distance(traj.Position(t) - o.Displacement(t)) - radius);
  }
  return clearance;
}

Vec3 DisplacementRate(const ConvexObstacle& o, double t) {
  if (!o.moving) return Vec3::Zero();
  Vec3 rate = Vec3::Zero();
  for (int k = 0; k < 5; ++k) rate += (k + 1) * o.motion[k] * std::pow(t, k);
  return rate;
}

struct LabelCounts {
  int free = 0, collides = 0, undecided = 0;
  void Add(CollisionLabel l) {
    (l == CollisionLabel::kFree ? free : l == CollisionLabel::kCollides ? collides : undecided)++;
  }
};

// The central property: FREE is never contradicted by sampling. COLLIDES is checked the other way
// on a finer grid: the check only says COLLIDES where a point is inside (up to its 1e-6 margin).
void ExpectSound(const Trajectory& traj, const ConvexObstacle& o, double radius, int trial,
                 LabelCounts* counts) {
  const CollisionLabel label = CheckCollision(traj, o, radius, 0.002);
  counts->Add(label);
  if (label == CollisionLabel::kFree) {
    ASSERT_GT(SampledClearance(traj, o, radius, 2000), 0) << "trial " << trial;
  } else if (label == CollisionLabel::kCollides) {
    // The check found a point inside, at a time the grid need not contain: within half a grid
    // step of travel (relative speed bounded by sampling, with headroom) of a sampled point.
    const int samples = 1 << 14;
    double speed = 0;
    for (int k = 0; k <= 64; ++k) {
      const double t = traj.duration * k / 64;
      speed = std::max(speed, (traj.Velocity(t) - DisplacementRate(o, t)).norm());
    }
    const double step_travel = 2 * speed * traj.duration / samples;
    ASSERT_LE(SampledClearance(traj, o, radius, samples), step_travel + 2 * kContactMargin)
        << "trial " << trial;
  }
}

TEST(ConvexObstacle, RandomSpheresFreeNeverContradicted) {
  Random rng(21);
  LabelCounts counts, feasible;
  for (int trial = 0; trial < 100000; ++trial) {
    const Trajectory traj = DrawRandomSphereTrajectory(rng);
    const ConvexObstacle sphere = ConvexObstacle::MakeSphere(UniformIn(rng, -4, 4), rng.Uniform(0.1, 1.5));
    ExpectSound(traj, sphere, 0.0, trial, &counts);
    if (CheckInputFeasibility(traj, Vec3(0, 0, -9.81), VehicleLimits{}) == Feasibility::kFeasible) {
      feasible.Add(CheckCollision(traj, sphere, 0.0, 0.002));
    }
  }
  // Table 5.1 (over input-feasible trajectories): 95.99 % free, 4.01 % colliding, < 0.01 %
  // undecided.
  const double n = feasible.free + feasible.collides + feasible.undecided;
  EXPECT_NEAR(feasible.free / n, 0.96, 0.01);
  EXPECT_LT(feasible.undecided / n, 1e-3);
}

TEST(ConvexObstacle, RandomOrientedBoxesWithVehicleRadiusFreeNeverContradicted) {
  Random rng(22);
  LabelCounts counts;
  for (int trial = 0; trial < 30000; ++trial) {
    const Trajectory traj = DrawRandomSphereTrajectory(rng);
    const ConvexObstacle box =
        ConvexObstacle::MakeBox(UniformIn(rng, -3, 3), UniformIn(rng, 0.05, 1.5), DrawRotation(rng));
    ExpectSound(traj, box, rng.Uniform(0, 0.5), trial, &counts);
  }
  EXPECT_GT(counts.free, 1000);
  EXPECT_GT(counts.collides, 1000);
}

// The rounded corner of an inflated box: a path past a corner at a distance between r and
// r * sqrt(3) from the corner is free (a boxed, not rounded, inflation would call it colliding).
TEST(ConvexObstacle, BoxInflationIsRoundedAtCorners) {
  const ConvexObstacle box = ConvexObstacle::MakeBox(Vec3::Zero(), Vec3::Ones());
  const double r = 0.3;
  // Straight line through the point at distance 0.32 from the corner (1, 1, 1) along the diagonal.
  const Vec3 through = Vec3::Ones() + 0.32 * Vec3::Ones().normalized();
  const Vec3 direction = Vec3(1, -1, 0).normalized();
  Trajectory line;
  line.duration = 2;
  line.initial.position = through - direction * 2;
  line.initial.velocity = direction * 2;
  EXPECT_EQ(CheckCollision(line, box, r, 1e-4), CollisionLabel::kFree);
  EXPECT_EQ(CheckCollision(line, box, 0.33, 1e-4), CollisionLabel::kCollides);
}

// Constant-velocity lines have no critical points: the plane tests rest on the section end points
// alone (a public implementation once stopped checking them after a root-solver change).
TEST(ConvexObstacle, StraightLinesRelyOnSectionEndPoints) {
  Random rng(23);
  LabelCounts counts;
  for (int trial = 0; trial < 30000; ++trial) {
    Trajectory line;
    line.duration = rng.Uniform(0.2, 4);
    line.initial.position = UniformIn(rng, -4, 4);
    line.initial.velocity = UniformIn(rng, -4, 4);
    const ConvexObstacle o =
        trial % 2 ? ConvexObstacle::MakeSphere(UniformIn(rng, -2, 2), rng.Uniform(0.1, 1.5))
                  : ConvexObstacle::MakeBox(UniformIn(rng, -2, 2), UniformIn(rng, 0.05, 1.5), DrawRotation(rng));
    ExpectSound(line, o, rng.Uniform(0, 0.3), trial, &counts);
  }
  EXPECT_GT(counts.free, 1000);
  EXPECT_GT(counts.collides, 1000);
}

TEST(ConvexObstacle, EndPointsInsideCollide) {
  const ConvexObstacle sphere = ConvexObstacle::MakeSphere(Vec3(1, 0, 0), 0.5);
  Trajectory traj;
  traj.duration = 1;
  traj.initial.position = Vec3(1, 0, 0.4);  // starts inside
  traj.initial.velocity = Vec3(0, 0, 3);
  EXPECT_EQ(CheckCollision(traj, sphere, 0, 0.002), CollisionLabel::kCollides);
  traj.initial.position = Vec3(1, 0, -3.4);  // ends inside
  EXPECT_EQ(CheckCollision(traj, sphere, 0, 0.002), CollisionLabel::kCollides);
  // Ends exactly on the surface: touching counts as colliding.
  traj.initial.position = Vec3(1, 0, -3.5);
  EXPECT_EQ(CheckCollision(traj, sphere, 0, 0.002), CollisionLabel::kCollides);
}

// Grazing passes: a straight path at clearances around the 1e-6 m margin and through the sphere.
// FREE needs a clearance above the margin; anything closer is not FREE.
TEST(ConvexObstacle, GrazingContacts) {
  const ConvexObstacle sphere = ConvexObstacle::MakeSphere(Vec3::Zero(), 1.0);
  for (double clearance : {1e-5, 2e-6, 5e-7, 1e-7, -1e-7, -1e-6}) {
    for (double radius : {0.0, 0.25}) {
      Trajectory line;
      line.duration = 2;
      line.initial.position = Vec3(-2, 1 + radius + clearance, 0);
      line.initial.velocity = Vec3(2, 0, 0);
      const CollisionLabel label = CheckCollision(line, sphere, radius, 1e-6);
      if (clearance <= kContactMargin) EXPECT_NE(label, CollisionLabel::kFree) << clearance;
      else EXPECT_EQ(label, CollisionLabel::kFree) << clearance;
    }
  }
}

// Found by rapidplan-bench-paper (stopping-prisms, seed 1, batch ~65000): a stopping trajectory
// that passes 3.84e-7 m from prism 3. With a 1e-9 m margin the fast checker called it FREE while
// the ground truth (tolerance 1e-6 m) called it COLLIDES; both were right by their own definitions.
// The margin is now the ground truth's tolerance, so the labels compare strictly.
TEST(ConvexObstacle, GrazeInsideTheGroundTruthToleranceIsNotFree) {
  Trajectory t;
  t.duration = 1.4002924636367924;
  t.initial.position = Vec3(-2.5, 0, 0);
  t.initial.velocity = Vec3(5.6743235614875758, -1.989423640321212, -0.03499966116218145);
  t.initial.acceleration = Vec3(7.4232857754656028, -1.174710259226285, 0.20970978151946396);
  t.alpha = Vec3(-417.78288494632807, 394.56160110159959, -152.04919198309332);
  t.beta = Vec3(340.0232463702468, -288.54002130500766, 106.94540554406775);
  t.gamma = Vec3(-106.83446557067886, 73.915132538605022, -25.337027100933902);
  const ConvexObstacle prism = ConvexObstacle::MakeBox(Vec3(0.25, 0, 0), Vec3(0.25, 0.25, 2.5));
  EXPECT_NEAR(SampledClearance(t, prism, 0, 1 << 20), 3.84e-7, 2e-8);
  EXPECT_NE(CheckCollision(t, prism, 0, 0.002), CollisionLabel::kFree);
}

// A graze closer than the section time can resolve answers UNDECIDED, never FREE.
TEST(ConvexObstacle, UnresolvableGrazeIsUndecided) {
  const ConvexObstacle box = ConvexObstacle::MakeBox(Vec3::Zero(), Vec3::Ones());
  Trajectory curve;  // a parabola touching the top face from above at t = 1, clearance 1e-12
  curve.duration = 2;
  curve.initial.position = Vec3(-1, 0, 1 + 1e-12 + 1.0);
  curve.initial.velocity = Vec3(1, 0, -2);
  curve.initial.acceleration = Vec3(0, 0, 2);
  const CollisionLabel label = CheckCollision(curve, box, 0, 0.5);
  EXPECT_NE(label, CollisionLabel::kFree);
}

// Section 5.5: a ball thrown across the vehicle's path, in the relative frame.
TEST(ConvexObstacle, MovingSpheresFreeNeverContradicted) {
  Random rng(24);
  LabelCounts counts;
  for (int trial = 0; trial < 20000; ++trial) {
    const Trajectory traj = DrawRandomSphereTrajectory(rng);
    ConvexObstacle ball = ConvexObstacle::MakeSphere(UniformIn(rng, -4, 4), rng.Uniform(0.2, 1.2));
    ball.moving = true;
    ball.motion[0] = UniformIn(rng, -5, 5);        // throw velocity
    ball.motion[1] = Vec3(0, 0, -9.81 / 2);  // g t^2 / 2
    ExpectSound(traj, ball, rng.Uniform(0, 0.3), trial, &counts);
  }
  EXPECT_GT(counts.free, 1000);
  EXPECT_GT(counts.collides, 500);
}

TEST(ConvexObstacle, RandomCylindersFreeNeverContradicted) {
  Random rng(25);
  LabelCounts counts;
  for (int trial = 0; trial < 20000; ++trial) {
    const Trajectory traj = DrawRandomSphereTrajectory(rng);
    const Vec3 axis = trial % 3 ? Vec3::UnitZ() : UniformIn(rng, -1, 1);  // mostly vertical, as trees
    const ConvexObstacle cylinder = ConvexObstacle::MakeCylinder(
        UniformIn(rng, -3, 3), axis, rng.Uniform(0.05, 1.0), rng.Uniform(0.1, 4));
    ExpectSound(traj, cylinder, rng.Uniform(0, 0.5), trial, &counts);
  }
  EXPECT_GT(counts.free, 1000);
  EXPECT_GT(counts.collides, 1000);
}

TEST(ConvexObstacle, CylinderClosestPointIsExact) {
  const ConvexObstacle c = ConvexObstacle::MakeCylinder(Vec3(0, 0, 1), Vec3(0, 0, 3), 0.5, 2);
  EXPECT_NEAR(c.Distance(Vec3(2, 0, 2)), 1.5, 1e-12);                       // beside
  EXPECT_NEAR(c.Distance(Vec3(0, 0.2, 4)), 1.0, 1e-12);                     // above the top disk
  EXPECT_NEAR(c.Distance(Vec3(1.5, 0, -1)), std::hypot(1.0, 2.0), 1e-12);   // off the bottom rim
  EXPECT_EQ(c.Distance(Vec3(0.3, 0.3, 1.5)), 0.0);                          // inside
}

TEST(ConvexObstacle, RandomPolytopesFreeNeverContradicted) {
  Random rng(26);
  LabelCounts counts;
  for (int trial = 0; trial < 8000; ++trial) {
    const Trajectory traj = DrawRandomSphereTrajectory(rng);
    const testing::PolytopeSpec spec = testing::RandomPolytope(rng);
    auto polytope = std::make_shared<Polytope>();
    ASSERT_OK(Polytope::Create(spec.normals, spec.offsets, spec.vertices, polytope.get()));
    const ConvexObstacle o = ConvexObstacle::MakePolytope(polytope);
    ExpectSound(traj, o, rng.Uniform(0, 0.5), trial, &counts);
  }
  EXPECT_GT(counts.free, 1000);
  EXPECT_GT(counts.collides, 1000);
}

TEST(ConvexObstacle, SceneCombinesLabels) {
  Trajectory line;
  line.duration = 1;
  line.initial.position = Vec3(-2, 0, 0);
  line.initial.velocity = Vec3(4, 0, 0);
  ConvexScene scene;
  EXPECT_EQ(CheckCollision(line, scene, 0, 0.002), CollisionLabel::kFree);
  scene.obstacles.push_back(ConvexObstacle::MakeSphere(Vec3(0, 3, 0), 0.5));
  EXPECT_EQ(CheckCollision(line, scene, 0, 0.002), CollisionLabel::kFree);
  scene.obstacles.push_back(ConvexObstacle::MakeBox(Vec3(0, 0, 0), Vec3(0.1, 0.1, 0.1)));
  EXPECT_EQ(CheckCollision(line, scene, 0, 0.002), CollisionLabel::kCollides);
}

}  // namespace
}  // namespace rapidplan
