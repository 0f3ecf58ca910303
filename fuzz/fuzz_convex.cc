// Fuzz target: Algorithm 1 (kernels/convex_obstacle.h) against one obstacle and against a small
// scene (the broad phase), for spheres, oriented boxes, cylinders and tetrahedra (polytopes),
// static or moving.
//
// Within the preconditions (finite input at room scale, where a 1e-6 m margin is meaningful in
// double precision) the soundness contract is checked: a FREE trajectory keeps the vehicle sphere
// more than kContactMargin / 2 away from every obstacle at dense samples, with distances computed
// here independently of the kernel (for a tetrahedron: the distance to its four triangles). The
// kernel's own Distance() is compared with that too, and the batched kernels (CheckCollisionBlock
// against each obstacle and against the scene) give the scalar labels on every SIMD target
// (fuzz/batched_oracle.h). Outside (mode bit 1: values up to 1e300,
// NaN, inf; the wire layer rejects them) only crashes, hangs and sanitizer reports count.
// Input: a mode byte, the trajectory, radius and min_section_time, then up to 4 obstacles.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <vector>

#include <Eigen/Geometry>

#include "fuzz/batched_oracle.h"
#include "fuzz/fuzz_bytes.h"
#include "kernels/convex_obstacle.h"
#include "kernels/obstacle_index.h"
#include "kernels/polytope.h"

namespace {

using rapidplan::CollisionLabel;
using rapidplan::ConvexObstacle;
using rapidplan::Trajectory;
using rapidplan::Vec3;
using rapidplan::fuzz::FuzzBytes;

struct Reader {
  FuzzBytes& in;
  bool wild;  // outside the preconditions
  double Number(int max_exp) { return wild ? in.Any(300) : in.Scaled(max_exp); }
  double Positive(double lo, double hi) { return wild ? in.Any(300) : in.Real(lo, hi); }
  Vec3 Vector(int max_exp) {
    const double x = Number(max_exp), y = Number(max_exp), z = Number(max_exp);
    return {x, y, z};
  }
};

// Distance from x to the segment [a, b].
double SegmentDistance(const Vec3& x, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double s = len2 > 0 ? std::clamp((x - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (x - (a + s * ab)).norm();
}

// Distance from x to the triangle (a, b, c): the plane distance when x projects inside it,
// otherwise the nearest edge.
double TriangleDistance(const Vec3& x, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 n = (b - a).cross(c - a);
  const double n2 = n.squaredNorm();
  if (n2 > 0) {
    const double along = (x - a).dot(n) / n2;
    const Vec3 p = x - along * n;  // projection onto the plane
    const double wa = (b - p).cross(c - p).dot(n), wb = (c - p).cross(a - p).dot(n),
                 wc = (a - p).cross(b - p).dot(n);
    if (wa >= 0 && wb >= 0 && wc >= 0) return std::fabs(along) * std::sqrt(n2);
  }
  return std::min({SegmentDistance(x, a, b), SegmentDistance(x, b, c), SegmentDistance(x, c, a)});
}

struct Shape {
  ConvexObstacle obstacle;
  Vec3 corners[4];  // tetrahedra
  double size = 0;  // for tolerances

  // Distance from x (a point relative to the obstacle at rest) to the un-inflated solid.
  double Distance(const Vec3& x) const {
    const ConvexObstacle& o = obstacle;
    switch (o.kind) {
      case ConvexObstacle::Kind::kSphere:
        return std::max(0.0, (x - o.center).norm() - o.radius);
      case ConvexObstacle::Kind::kBox: {
        const Vec3 x_B = o.R_WB.transpose() * (x - o.center);
        return (x_B.cwiseAbs() - o.half_extents).cwiseMax(0.0).norm();
      }
      case ConvexObstacle::Kind::kCylinder: {
        const Vec3 axis = o.R_WB.col(2);
        const double along = (x - o.center).dot(axis);
        const double radial = ((x - o.center) - along * axis).norm();
        const double dz = std::max({0.0, -along, along - o.height});
        const double dr = std::max(0.0, radial - o.radius);
        return std::hypot(dz, dr);
      }
      case ConvexObstacle::Kind::kPolytope: {
        if (o.polytope->Contains(x)) {
          // Contains() is the kernel's; confirm with our own face test (inside all four).
          bool inside = true;
          const Vec3 centroid = (corners[0] + corners[1] + corners[2] + corners[3]) / 4;
          for (int f = 0; f < 4; ++f) {
            const Vec3& a = corners[(f + 1) % 4];
            const Vec3& b = corners[(f + 2) % 4];
            const Vec3& c = corners[(f + 3) % 4];
            Vec3 n = (b - a).cross(c - a);
            if (n.dot(centroid - a) > 0) n = -n;
            inside = inside && n.dot(x - a) <= 1e-9 * n.norm() * size;
          }
          if (inside) return 0.0;
        }
        double d = HUGE_VAL;
        for (int f = 0; f < 4; ++f) {
          d = std::min(d, TriangleDistance(x, corners[(f + 1) % 4], corners[(f + 2) % 4],
                                           corners[(f + 3) % 4]));
        }
        return d;
      }
    }
    return 0;
  }
};

bool ReadShape(Reader& r, Shape* shape) {
  const int kind = r.in.Int(0, 3);
  const Vec3 center = r.Vector(1);
  switch (kind) {
    case 0:
      shape->obstacle = ConvexObstacle::MakeSphere(center, r.Positive(1e-3, 3));
      shape->size = shape->obstacle.radius;
      break;
    case 1: {
      const double w = r.Number(0), x = r.Number(0), y = r.Number(0), z = r.Number(0);
      Eigen::Quaterniond q(w, x, y, z);
      if (!(q.norm() > 1e-3)) q = Eigen::Quaterniond::Identity();
      const Vec3 half(r.Positive(1e-3, 3), r.Positive(1e-3, 3), r.Positive(1e-3, 3));
      shape->obstacle = ConvexObstacle::MakeBox(center, half, q.normalized().toRotationMatrix());
      shape->size = half.norm();
      break;
    }
    case 2: {
      Vec3 axis = r.Vector(0);
      if (!r.wild && !(axis.norm() > 1e-3)) axis = Vec3::UnitZ();
      const double radius = r.Positive(1e-3, 3), height = r.Positive(1e-3, 3);
      shape->obstacle = ConvexObstacle::MakeCylinder(center, axis, radius, height);
      shape->size = radius + height;
      break;
    }
    default: {
      // A tetrahedron: four corners, its four face planes computed here.
      for (Vec3& c : shape->corners) c = center + r.Vector(0);
      const Vec3 centroid =
          (shape->corners[0] + shape->corners[1] + shape->corners[2] + shape->corners[3]) / 4;
      std::vector<Vec3> normals, vertices(shape->corners, shape->corners + 4);
      std::vector<double> offsets;
      for (int f = 0; f < 4; ++f) {
        const Vec3& a = shape->corners[(f + 1) % 4];
        Vec3 n = (shape->corners[(f + 2) % 4] - a).cross(shape->corners[(f + 3) % 4] - a);
        if (n.dot(centroid - a) > 0) n = -n;
        normals.push_back(n);
        offsets.push_back(n.dot(a));
      }
      auto polytope = std::make_shared<rapidplan::Polytope>();
      if (!rapidplan::Polytope::Create(normals, offsets, vertices, polytope.get()).ok()) return false;
      shape->obstacle = ConvexObstacle::MakePolytope(polytope);
      for (const Vec3& c : shape->corners) shape->size = std::max(shape->size, (c - centroid).norm());
      break;
    }
  }
  if (r.in.Bool()) {
    shape->obstacle.moving = true;
    for (Vec3& m : shape->obstacle.motion) m = r.Vector(1);
  }
  return true;
}

[[noreturn]] void Fail(const char* what, const Trajectory& t, double time, double distance,
                       double radius) {
  std::fprintf(stderr, "fuzz_convex: %s\n  at t = %.17g of T = %.17g: distance %.17g, radius "
               "%.17g\n", what, time, t.duration, distance, radius);
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  FuzzBytes in(data, size);
  const uint8_t mode = in.Byte();
  Reader r{in, (mode & 2) != 0};
  Trajectory traj;
  traj.initial.position = r.Vector(1);
  traj.initial.velocity = r.Vector(1);
  traj.initial.acceleration = r.Vector(1);
  traj.alpha = r.Vector(3);
  traj.beta = r.Vector(2);
  traj.gamma = r.Vector(2);
  traj.duration = r.Positive(1e-3, 10);
  const double radius = r.wild ? in.Any(300) : in.Real(0, 1);
  const double min_section_time = r.wild ? in.Any(300) : in.Real(1e-4, 0.05);

  std::vector<Shape> shapes;
  const int count = in.Int(1, 4);
  for (int i = 0; i < count; ++i) {
    Shape shape;
    if (ReadShape(r, &shape)) shapes.push_back(shape);
  }
  if (shapes.empty()) return 0;
  rapidplan::ConvexScene scene;
  for (const Shape& s : shapes) scene.obstacles.push_back(s.obstacle);

  if (r.wild) {
    // Outside the preconditions: for crashes, hangs and sanitizer reports only. Durations and
    // section times that make the recursion unbounded in work (T / t_min > 2^20) are skipped:
    // the kernels' depth bound is log2(T / t_min), the work is not.
    if (!(traj.duration > 0) || !(min_section_time > 0) ||
        !(traj.duration / min_section_time < 1048576.0)) {
      return 0;
    }
    for (const Shape& s : shapes) (void)CheckCollision(traj, s.obstacle, radius, min_section_time);
    (void)CheckCollision(traj, scene, radius, min_section_time);
    rapidplan::ObstacleIndex index(scene, radius);
    (void)index.Check(traj, min_section_time);
    return 0;
  }

  std::vector<CollisionLabel> labels;
  for (const Shape& s : shapes) labels.push_back(CheckCollision(traj, s.obstacle, radius, min_section_time));
  const CollisionLabel scene_label = CheckCollision(traj, scene, radius, min_section_time);
  // The broad phase skips the obstacles the scene check's own broad-phase test shows untouched
  // and runs the same Algorithm 1 on the rest: the same label. Against the obstacles one by one,
  // that test can only turn UNDECIDED into FREE.
  rapidplan::ObstacleIndex index(scene, radius);
  const CollisionLabel index_label = index.Check(traj, min_section_time);
  if (index_label != scene_label) {
    Fail("the broad phase's label is not the scene check's", traj, 0, 0, radius);
  }
  bool any_collides = false, all_free = true;
  for (CollisionLabel l : labels) {
    any_collides |= l == CollisionLabel::kCollides;
    all_free &= l == CollisionLabel::kFree;
  }
  if (all_free && scene_label != CollisionLabel::kFree) {
    Fail("the scene check says not FREE where every obstacle is FREE", traj, 0, 0, radius);
  }
  if (scene_label == CollisionLabel::kCollides && !any_collides) {
    Fail("the scene check says COLLIDES where no obstacle does", traj, 0, 0, radius);
  }

  {
    const uint8_t active_low = in.Byte(), active_high = in.Byte(), count_byte = in.Byte();
    const rapidplan::fuzz::BatchedBlock batch(traj, active_low, active_high, count_byte);
    constexpr int kLanes = rapidplan::kBatchBlock;
    // expected[j][k]: obstacle j (j == shapes.size(): the scene) in lane k.
    std::vector<std::vector<CollisionLabel>> expected(shapes.size() + 1,
                                                      std::vector<CollisionLabel>(kLanes));
    for (int k = 0; k < kLanes; ++k) {
      if (!batch.Labelled(k)) continue;
      for (size_t j = 0; j < shapes.size(); ++j) {
        expected[j][k] = CheckCollision(batch.lanes[k], shapes[j].obstacle, radius, min_section_time);
      }
      expected[shapes.size()][k] = CheckCollision(batch.lanes[k], scene, radius, min_section_time);
    }
    batch.OnEveryTarget([&](const std::string& target) {
      for (size_t j = 0; j <= shapes.size(); ++j) {
        CollisionLabel got[kLanes];
        std::memset(got, 0x5a, sizeof got);  // an out-of-range value in the lanes not labelled
        if (j < shapes.size()) {
          rapidplan::CheckCollisionBlock(batch.block, shapes[j].obstacle, radius, min_section_time,
                                         batch.active, got, nullptr);
        } else {
          rapidplan::CheckCollisionBlock(batch.block, scene, radius, min_section_time,
                                         batch.active, got, nullptr);
        }
        for (int k = 0; k < kLanes; ++k) {
          if (!batch.Labelled(k)) {
            CollisionLabel sentinel;
            std::memset(&sentinel, 0x5a, sizeof sentinel);
            if (std::memcmp(&got[k], &sentinel, sizeof sentinel) != 0) {
              rapidplan::fuzz::UntouchedLaneWritten("fuzz_convex", target, k);
            }
            continue;
          }
          if (got[k] != expected[j][k]) {
            rapidplan::fuzz::BatchedMismatch("fuzz_convex",
                                             j < shapes.size() ? "obstacle label" : "scene label",
                                             target, k, rapidplan::ToString(got[k]),
                                             rapidplan::ToString(expected[j][k]),
                                             batch.lanes[k].duration);
          }
        }
      }
    });
  }

  // Soundness first (every sample), then the kernel's distance against the reference.
  constexpr int kSamples = 400;
  bool distance_mismatch = false;
  double mismatch_t = 0, mismatch_kernel = 0, mismatch_reference = 0;
  Vec3 mismatch_point = Vec3::Zero();
  size_t mismatch_obstacle = 0;
  for (int i = 0; i <= kSamples; ++i) {
    const double t = traj.duration * i / kSamples;
    const Vec3 x = traj.Position(t);
    for (size_t k = 0; k < shapes.size(); ++k) {
      const Shape& s = shapes[k];
      const Vec3 rel = x - s.obstacle.Displacement(t);
      const double distance = s.Distance(rel);
      const double scale = rel.norm() + s.obstacle.center.norm() + s.size + 1;
      const double tolerance = 1e-11 * scale;
      const double kernel_distance = s.obstacle.Distance(rel);
      // Longer than the truth is never allowed (it is the unsafe direction). Shorter is
      // conservative; up to 1e-4 of the scale it is accepted: for polytopes thinner than ~1e-7 m
      // (fuzz/regressions/fuzz_convex/thin-sliver-distance-short: 48 nm thick) the kernel's
      // closest point still comes out short by ~1e-5 m, an open inaccuracy that can only
      // over-report COLLIDES.
      const double error = kernel_distance - distance;
      if (!distance_mismatch && (error > 1e-9 * scale || error < -1e-4 * scale)) {
        distance_mismatch = true;
        mismatch_t = t;
        mismatch_kernel = kernel_distance;
        mismatch_reference = distance;
        mismatch_point = rel;
        mismatch_obstacle = k;
      }
      const double needed = radius + 0.5 * rapidplan::kContactMargin - tolerance;
      if (labels[k] == CollisionLabel::kFree && distance < needed) {
        Fail("FREE against one obstacle, but a sample is within the vehicle radius", traj, t,
             distance, radius);
      }
      if (scene_label == CollisionLabel::kFree && distance < needed) {
        Fail("FREE against the scene, but a sample is within the vehicle radius", traj, t,
             distance, radius);
      }
      if (index_label == CollisionLabel::kFree && distance < needed) {
        Fail("FREE from the broad phase, but a sample is within the vehicle radius", traj, t,
             distance, radius);
      }
    }
  }
  if (distance_mismatch) {
    const Shape& s = shapes[mismatch_obstacle];
    std::fprintf(stderr, "fuzz_convex: ConvexObstacle::Distance differs from the reference "
                 "distance\n  obstacle %zu (kind %d) at t = %.17g, point (%.17g, %.17g, %.17g): "
                 "kernel %.17g, reference %.17g\n", mismatch_obstacle,
                 static_cast<int>(s.obstacle.kind), mismatch_t, mismatch_point.x(),
                 mismatch_point.y(), mismatch_point.z(), mismatch_kernel, mismatch_reference);
    if (s.obstacle.kind == ConvexObstacle::Kind::kPolytope) {
      for (const Vec3& c : s.corners) {
        std::fprintf(stderr, "  corner (%.17g, %.17g, %.17g)\n", c.x(), c.y(), c.z());
      }
    }
    std::abort();
  }
  return 0;
}
