#include "kernels/convex_obstacle.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "kernels/bernstein.h"
#include "kernels/polynomial_roots.h"

namespace rapidplan {

ConvexObstacle ConvexObstacle::MakeSphere(const Vec3& center, double radius) {
  ConvexObstacle o;
  o.kind = Kind::kSphere;
  o.center = center;
  o.radius = radius;
  return o;
}

ConvexObstacle ConvexObstacle::MakeBox(const Vec3& center, const Vec3& half_extents,
                                       const Eigen::Matrix3d& R_WB) {
  ConvexObstacle o;
  o.kind = Kind::kBox;
  o.center = center;
  o.half_extents = half_extents;
  o.R_WB = R_WB;
  return o;
}

ConvexObstacle ConvexObstacle::MakeCylinder(const Vec3& base_center, const Vec3& axis,
                                            double radius, double height) {
  ConvexObstacle o;
  o.kind = Kind::kCylinder;
  o.center = base_center;
  o.radius = radius;
  o.height = height;
  // Any orthonormal frame whose z is the axis; the cylinder is symmetric about it.
  const Vec3 z = axis.normalized();
  const Vec3 helper = std::abs(z.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  const Vec3 x = z.cross(helper).normalized();
  o.R_WB.col(0) = x;
  o.R_WB.col(1) = z.cross(x);
  o.R_WB.col(2) = z;
  return o;
}

ConvexObstacle ConvexObstacle::MakePolytope(std::shared_ptr<const Polytope> polytope) {
  ConvexObstacle o;
  o.kind = Kind::kPolytope;
  o.center = polytope->Centroid();
  o.polytope = std::move(polytope);
  return o;
}

Vec3 ConvexObstacle::CoreClosestPoint(const Vec3& x) const {
  switch (kind) {
    case Kind::kSphere:
      return center;
    case Kind::kBox: {
      const Vec3 x_B = R_WB.transpose() * (x - center);
      const Vec3 q_B = x_B.cwiseMax(-half_extents).cwiseMin(half_extents);
      return center + R_WB * q_B;
    }
    case Kind::kCylinder: {
      // The solid is a disk times a segment in orthogonal coordinates: clamp each separately.
      const Vec3 x_B = R_WB.transpose() * (x - center);
      Vec3 q_B(x_B.x(), x_B.y(), std::clamp(x_B.z(), 0.0, height));
      const double radial = std::hypot(x_B.x(), x_B.y());
      if (radial > radius) {
        q_B.x() *= radius / radial;
        q_B.y() *= radius / radial;
      }
      return center + R_WB * q_B;
    }
    case Kind::kPolytope:
      return polytope->ClosestPoint(x);
  }
  return center;
}

Vec3 ConvexObstacle::Displacement(double t) const {
  if (!moving) return Vec3::Zero();
  Vec3 d = motion[4];
  for (int k = 3; k >= 0; --k) d = d * t + motion[k];
  return d * t;
}

namespace {

// True when d(s) = sum_k d[k] s^k (degree 5) is positive on all of [-h, h], shown by its Bernstein
// coefficients there (the curve lies in their convex hull). About 40 flops; it settles most
// sections the Taylor bound cannot, and a section it settles is one Algorithm 1's scans would
// also find wholly on the free side, so labels do not change.
bool PositiveOnSection(const double d[6], double h) {
  // e(u) = d(-h + 2 h u), u in [0, 1]: shift the origin to -h, then scale.
  double e[6];
  for (int k = 0; k < 6; ++k) e[k] = d[k];
  for (int i = 0; i < 5; ++i) {
    for (int j = 4; j >= i; --j) e[j] -= h * e[j + 1];
  }
  double scale = 1, magnitude = 0;
  for (int k = 0; k < 6; ++k) {
    e[k] *= scale;
    magnitude += std::abs(e[k]);
    scale *= 2 * h;
  }
  // beta_i = sum_{k <= i} C(i, k) / C(5, k) e_k.
  constexpr const auto& kWeight = kBernsteinWeight5;
  // Margin against the rounding of the shift and the sums.
  const double margin = 1e-12 * magnitude;
  for (int i = 0; i < 6; ++i) {
    double beta = 0;
    for (int k = 0; k <= i; ++k) beta += kWeight[i][k] * e[k];
    if (!(beta > margin)) return false;
  }
  return true;
}

}  // namespace

CollisionSections::CollisionSections(const Trajectory& traj, const ConvexObstacle& obstacle,
                                     double vehicle_radius, double min_section_time)
    : obstacle_(obstacle),
      duration_(traj.duration),
      inflation_(obstacle.CoreInflation() + vehicle_radius + kContactMargin),
      min_section_time_(min_section_time) {
  traj.PositionCoefficients(path_.c);
  if (obstacle.moving) {
    for (int k = 0; k < 5; ++k) path_.c[k + 1] -= obstacle.motion[k];
  }
}

bool CollisionSections::Inside(const Vec3& x) const {
  return (x - obstacle_.CoreClosestPoint(x)).squaredNorm() <= inflation_ * inflation_;
}

CollisionLabel CollisionSections::EndPoints() const {
  return Inside(path_.At(0)) || Inside(path_.At(duration_)) ? CollisionLabel::kCollides
                                                              : CollisionLabel::kFree;
}

// Recursion depth is bounded by log2(T / min_section_time) since every recursive section lies on
// one side of the midpoint.
CollisionLabel CollisionSections::Check(double ts, double tf) const {
  const Step step = Expand(ts, tf);
  for (int i = 0; i < step.count; ++i) {
    const CollisionLabel result = Check(step.ts[i], step.tf[i]);
    if (result != CollisionLabel::kFree) return result;
  }
  return step.label;
}

CollisionSections::Step CollisionSections::Expand(double ts, double tf) const {
  Step step;
  const double t_split = 0.5 * (ts + tf);
  const double h = 0.5 * (tf - ts);
  // The path about the midpoint, x(t_split + s) = sum_k b[k] s^k for s in [-h, h]: one Taylor
  // shift (15 vector multiply-adds) gives the midpoint, a cheap bound, and a better-conditioned
  // quartic than the original time origin would.
  Vec3 b[6];
  for (int k = 0; k < 6; ++k) b[k] = path_.c[k];
  for (int i = 0; i < 5; ++i) {
    for (int j = 4; j >= i; --j) b[j] += t_split * b[j + 1];
  }
  const Vec3& x_split = b[0];
  const Vec3 q0 = obstacle_.CoreClosestPoint(x_split);
  const Vec3 diff = x_split - q0;
  const double dist = diff.norm();
  if (dist <= inflation_) {
    step.label = CollisionLabel::kCollides;
    return step;
  }
  if (tf - ts < min_section_time_) {
    step.label = CollisionLabel::kUndecided;
    return step;
  }

  // Separating plane through q = q0 + inflation n with normal n: d(s) = n.(x(t_split + s) - q).
  const Vec3 n = diff / dist;
  double d[6];
  d[0] = dist - inflation_;
  for (int k = 1; k < 6; ++k) d[k] = n.dot(b[k]);
  // Cheap decision first: d(s) >= d(0) - sum_k |d_k| h^k on the whole section; when that is
  // positive the section stays on the free side and no roots are needed. The bound is inflated
  // by a relative 1e-12 so rounding in it cannot claim a crossing-free section that is not.
  double excursion = 0, h_power = 1;
  for (int k = 1; k < 6; ++k) {
    h_power *= h;
    excursion += std::abs(d[k]) * h_power;
  }
  if (d[0] > excursion * (1 + 1e-12)) return step;
  // Tighter, still without roots: d's Bernstein coefficients on the section bound it below.
  if (PositiveOnSection(d, h)) return step;

  const double dd[5] = {d[1], 2 * d[2], 3 * d[3], 4 * d[4], 5 * d[5]};
  // Critical points on the whole section at once; the scans below take the halves.
  const RealRoots crit = RealRootsInInterval(dd, 4, -h, h);
  auto on_obstacle_side = [&](double s) { return EvaluatePolynomial(d, 5, s) <= 0; };

  // Forward over (t_split, tf], ending with tf itself (s = h): the first point on the obstacle's
  // side means the section from the previous (free) one to tf is checked again.
  double previous = 0;
  int k = 0;
  while (k < crit.count && crit.t[k] <= 0) ++k;
  const int first_after_split = k;
  for (;; ++k) {
    const bool at_end = k >= crit.count;
    const double s = at_end ? h : crit.t[k];
    if (on_obstacle_side(s)) {
      step.ts[step.count] = t_split + previous;
      step.tf[step.count] = tf;
      ++step.count;
      break;
    }
    previous = s;
    if (at_end) break;
  }
  // Backward over [ts, t_split), ending with ts itself (s = -h).
  previous = 0;
  for (k = first_after_split - 1;; --k) {
    while (k >= 0 && crit.t[k] >= 0) --k;
    const bool at_start = k < 0;
    const double s = at_start ? -h : crit.t[k];
    if (on_obstacle_side(s)) {
      step.ts[step.count] = ts;
      step.tf[step.count] = t_split + previous;
      ++step.count;
      break;
    }
    previous = s;
    if (at_start) break;
  }
  return step;
}

CollisionLabel CheckCollision(const Trajectory& traj, const ConvexObstacle& obstacle,
                              double vehicle_radius, double min_section_time) {
  const CollisionSections sections(traj, obstacle, vehicle_radius, min_section_time);
  if (sections.EndPoints() == CollisionLabel::kCollides) return CollisionLabel::kCollides;
  return sections.Check(0, traj.duration);
}

SectionBounds TrajectorySectionBounds(const Trajectory& traj) {
  SectionBounds out;
  Vec3 c[6];
  traj.PositionCoefficients(c);
  const double h = traj.duration / (2 * kBroadPhaseSections);
  for (int section = 0; section < kBroadPhaseSections; ++section) {
    const double mid = (2 * section + 1) * h;
    Vec3 b[6];
    for (int k = 0; k < 6; ++k) b[k] = c[k];
    for (int i = 0; i < 5; ++i) {
      for (int j = 4; j >= i; --j) b[j] += mid * b[j + 1];
    }
    Eigen::Array3d reach = Eigen::Array3d::Zero();
    double h_power = 1;
    for (int k = 1; k < 6; ++k) {
      h_power *= h;
      reach += b[k].array().abs() * h_power;
    }
    reach = reach * (1 + 1e-12) + 1e-12;  // rounding in the bound itself
    out.lo[section] = b[0].array() - reach;
    out.hi[section] = b[0].array() + reach;
  }
  return out;
}

void InflatedBounds(const ConvexObstacle& o, double r, Eigen::Array3d* lo, Eigen::Array3d* hi) {
  Eigen::Array3d extent;
  Eigen::Array3d center = o.center.array();
  switch (o.kind) {
    case ConvexObstacle::Kind::kSphere:
      extent.setConstant(o.radius);
      break;
    case ConvexObstacle::Kind::kBox:
      extent = o.R_WB.cwiseAbs() * o.half_extents;
      break;
    case ConvexObstacle::Kind::kCylinder: {
      // Disk of radius R perpendicular to a: its extent along axis i is R sqrt(1 - a_i^2).
      const Vec3 a = o.R_WB.col(2);
      const Vec3 mid = o.center + a * (o.height / 2);
      center = mid.array();
      for (int i = 0; i < 3; ++i) {
        extent[i] = std::abs(a[i]) * o.height / 2 + o.radius * std::sqrt(std::max(0.0, 1 - a[i] * a[i]));
      }
      break;
    }
    case ConvexObstacle::Kind::kPolytope: {
      Eigen::Array3d vlo = Eigen::Array3d::Constant(INFINITY), vhi = -vlo;
      for (const Vec3& v : o.polytope->vertices()) {
        vlo = vlo.min(v.array());
        vhi = vhi.max(v.array());
      }
      center = (vlo + vhi) / 2;
      extent = (vhi - vlo) / 2;
      break;
    }
  }
  // The contact margin too, so the broad phase never drops what Algorithm 1 would flag.
  const double inflate = r + kContactMargin;
  *lo = center - extent - inflate;
  *hi = center + extent + inflate;
}

CollisionLabel CheckCollision(const Trajectory& traj, const ConvexScene& scene,
                              double vehicle_radius, double min_section_time) {
  bool undecided = false;
  bool have_sections = false;
  SectionBounds sections;
  for (const ConvexObstacle& obstacle : scene.obstacles) {
    if (!obstacle.moving) {
      if (!have_sections) {
        sections = TrajectorySectionBounds(traj);
        have_sections = true;
      }
      Eigen::Array3d lo, hi;
      InflatedBounds(obstacle, vehicle_radius, &lo, &hi);
      if (!TouchesAnySection(sections, lo, hi)) continue;
    }
    const CollisionLabel label = CheckCollision(traj, obstacle, vehicle_radius, min_section_time);
    if (label == CollisionLabel::kCollides) return label;
    undecided |= label == CollisionLabel::kUndecided;
  }
  return undecided ? CollisionLabel::kUndecided : CollisionLabel::kFree;
}

}  // namespace rapidplan
