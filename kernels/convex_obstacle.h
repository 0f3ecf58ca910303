// Collision checking of polynomial trajectories against convex obstacles: Algorithm 1 of chapter 5.
//
// A trajectory section is free of an obstacle when it stays on the free side of a plane separating
// the section's midpoint from the obstacle; the plane test needs only the critical points of the
// trajectory's distance to the plane (roots of a quartic) and the section's end points. Sections
// that cross the plane are split and checked again with a new plane, down to `min_section_time`.
//
// Shapes are given un-inflated and inflated here by the vehicle radius r exactly (a Minkowski sum
// with a ball): the separating plane passes through q0 + r n, where q0 is the true closest point of
// the un-inflated shape and n points from q0 to the query point, so a box's corners are rounded,
// not boxed. A sphere is its centre point inflated by (radius + r). Shapes: spheres, oriented boxes,
// finite cylinders of any orientation, convex polytopes.
//
// Moving obstacles (section 5.5): the obstacle's reference point follows
// centre(t) = centre + sum_k motion[k] t^(k+1), k = 0..4, without rotating; the check runs on the
// relative trajectory x(t) - (centre(t) - centre) against the obstacle at rest.
//
// Touching counts as colliding, and every obstacle is inflated by a further kContactMargin: FREE
// means the vehicle sphere keeps a clearance above kContactMargin the whole way. That is also the
// ground truth's default contact tolerance, so the two labels compare strictly (a FREE the ground
// truth calls COLLIDES is a real contradiction, not a graze inside its tolerance), and rounding in
// the plane test can never turn a graze into FREE.
//
// Example:
//   ConvexScene scene;
//   scene.obstacles.push_back(ConvexObstacle::MakeSphere({1, 0, 0}, 0.5));
//   CollisionLabel label = CheckCollision(traj, scene, limits.radius, limits.min_section_time);
#pragma once

#include <algorithm>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "kernels/feasibility.h"
#include "kernels/labels.h"
#include "kernels/min_jerk.h"
#include "kernels/polytope.h"

namespace rapidplan {

// Extra inflation (m) applied to every obstacle: the ground truth's default contact tolerance
// (kernels/ground_truth.h), far above the rounding error of the plane test at room scale.
inline constexpr double kContactMargin = 1e-6;

struct ConvexObstacle {
  enum class Kind { kSphere, kBox, kCylinder, kPolytope };

  Kind kind = Kind::kSphere;
  // Reference point at t = 0: sphere or box centre, the centre of a cylinder's base disk, a
  // polytope's vertex centroid. Motion moves it (and the whole shape).
  Vec3 center = Vec3::Zero();
  double radius = 0.0;                // sphere, cylinder
  Vec3 half_extents = Vec3::Zero();   // box, along its own axes
  double height = 0.0;                // cylinder, along R_WB.col(2) from the base
  Eigen::Matrix3d R_WB = Eigen::Matrix3d::Identity();  // box axes / cylinder frame in W
  std::shared_ptr<const Polytope> polytope;            // polytope, in W at t = 0
  bool moving = false;
  Vec3 motion[5] = {Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};

  static ConvexObstacle MakeSphere(const Vec3& center, double radius);
  static ConvexObstacle MakeBox(const Vec3& center, const Vec3& half_extents,
                                const Eigen::Matrix3d& R_WB = Eigen::Matrix3d::Identity());
  // A solid finite cylinder from base_center along `axis` (any non-zero length) for `height`.
  static ConvexObstacle MakeCylinder(const Vec3& base_center, const Vec3& axis, double radius,
                                     double height);
  static ConvexObstacle MakePolytope(std::shared_ptr<const Polytope> polytope);

  // Closest point of the un-inflated shape (at rest) to x: for a sphere its centre, otherwise the
  // true closest point of the solid. x itself when x is inside.
  Vec3 CoreClosestPoint(const Vec3& x) const;
  // How far the core is inflated before the vehicle radius: the sphere's radius, else 0.
  double CoreInflation() const { return kind == Kind::kSphere ? radius : 0.0; }
  // Distance from x to the un-inflated shape (0 inside), at rest.
  double Distance(const Vec3& x) const {
    return std::max(0.0, (x - CoreClosestPoint(x)).norm() - CoreInflation());
  }
  // Offset of the obstacle from its t = 0 position at time t.
  Vec3 Displacement(double t) const;
};

struct ConvexScene {
  std::vector<ConvexObstacle> obstacles;
  bool has_bounds = false;
  OrientedBox bounds;  // when has_bounds: the room the vehicle's centre must stay inside
};

// Algorithm 1 for one (trajectory, obstacle) pair, a section at a time: CheckCollision below is
// Start() and then Check(0, T); the batched kernels (kernels/batch/) follow most sections in SIMD
// lanes and hand the others to Expand, which takes exactly the scalar steps, so labels agree.
class CollisionSections {
 public:
  CollisionSections(const Trajectory& traj, const ConvexObstacle& obstacle, double vehicle_radius,
                    double min_section_time);

  // Lines 4-5: COLLIDES when an end point is inside the inflated obstacle, else FREE (go on with
  // Check(0, duration)).
  CollisionLabel EndPoints() const;

  // One CHECKSECTION(ts, tf) without its recursion: a label when the section decides itself
  // (count = 0), else the sections it recurses into, in order; its result is the first of theirs
  // that is not FREE (FREE when all are).
  struct Step {
    CollisionLabel label = CollisionLabel::kFree;
    int count = 0;
    double ts[2] = {0, 0}, tf[2] = {0, 0};
  };
  Step Expand(double ts, double tf) const;

  // CHECKSECTION(ts, tf) with its recursion.
  CollisionLabel Check(double ts, double tf) const;

 private:
  struct Path {
    Vec3 c[6];  // x(t) = sum_k c[k] t^k: the trajectory minus the obstacle's displacement
    Vec3 At(double t) const {
      Vec3 x = c[5];
      for (int k = 4; k >= 0; --k) x = x * t + c[k];
      return x;
    }
  };
  bool Inside(const Vec3& x) const;

  Path path_;
  const ConvexObstacle& obstacle_;
  double duration_;
  double inflation_;  // core inflation + vehicle radius + margin
  double min_section_time_;
};

// Algorithm 1 against one obstacle.
CollisionLabel CheckCollision(const Trajectory& traj, const ConvexObstacle& obstacle,
                              double vehicle_radius, double min_section_time);

// The broad-phase test, part of the scene check below (and the same in ObstacleIndex and the
// batched kernels, so all three give one label): the trajectory is cut into kBroadPhaseSections
// equal sections, each bounded by an axis-aligned box from its Taylor expansion about the
// section's midpoint, x(m + s) = sum_k b_k s^k, |s| <= h: each axis stays within
// b_0 +- sum_{k>=1} |b_k| h^k (widened by a relative and absolute 1e-12 against rounding). A static
// obstacle whose bounds (InflatedBounds) miss every section box cannot be touched.
inline constexpr int kBroadPhaseSections = 8;
struct SectionBounds {
  Eigen::Array3d lo[kBroadPhaseSections], hi[kBroadPhaseSections];
};
SectionBounds TrajectorySectionBounds(const Trajectory& traj);
// The obstacle's axis-aligned bounds at rest, inflated by r and kContactMargin.
void InflatedBounds(const ConvexObstacle& obstacle, double r, Eigen::Array3d* lo,
                    Eigen::Array3d* hi);
inline bool BoxesOverlap(const Eigen::Array3d& lo_a, const Eigen::Array3d& hi_a,
                         const Eigen::Array3d& lo_b, const Eigen::Array3d& hi_b) {
  return (lo_a <= hi_b).all() && (lo_b <= hi_a).all();
}
inline bool TouchesAnySection(const SectionBounds& sections, const Eigen::Array3d& lo,
                              const Eigen::Array3d& hi) {
  for (int k = 0; k < kBroadPhaseSections; ++k) {
    if (BoxesOverlap(sections.lo[k], sections.hi[k], lo, hi)) return true;
  }
  return false;
}

// Against every obstacle of the scene: COLLIDES if any obstacle collides, FREE if all are free,
// UNDECIDED otherwise, where a static obstacle the broad-phase test shows untouched counts as free
// without running Algorithm 1 (sound: it cannot be touched; and it spares the work, and the
// UNDECIDED a far-away obstacle's recursion could still end in). (Room bounds are not obstacles;
// see StaysInBox.)
CollisionLabel CheckCollision(const Trajectory& traj, const ConvexScene& scene,
                              double vehicle_radius, double min_section_time);

}  // namespace rapidplan
