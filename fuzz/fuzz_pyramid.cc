// Fuzz target: depth images and Algorithm 2 (kernels/depth_image.h, kernels/pyramid.h) on a small
// image (up to 16 x 16) built from the bytes: intrinsics, options, float depths (including 0,
// NaN, inf, negative and raw bit patterns), then a few trajectories from the focal point.
//
// Checked:
//  - DepthImage::FromFloat32 validates whatever it is given (mode bit 1 feeds it arbitrary
//    doubles, NaN and inf included: it promises to reject what it cannot use);
//  - the pyramid invariant, independently of pyramid.cc: every sampled point p of every pyramid
//    (whole ones from the apex, frusta from their near plane, to the base) and of every FREE
//    trajectory is at distance >= r from the occupied part of every pixel's
//    frustum, approximated from inside by its centre and corner rays from depth
//    min(OccupiedFrom, max_range) on, and projects into the image (or, outside it, see below);
//  - FREE trajectories lie in the union of the cached pyramids (frusta only beyond their near
//    plane) and the near ball at dense samples (the near ball, pyramid.cc: |p| < R0 - r', R0 the
//    distance from the focal point to the nearest occupied or unknown point, here computed from
//    the image);
//  - outside the field of view (behind the camera included) a point is fine when the whole sphere
//    about it is within l of the focal point (and within max_range): that space is known free.
//    The near ball makes such points FREE (pyramid.h, Options::near_ball); this oracle predates
//    it and called every one a violation (fuzz/regressions/fuzz_pyramid/near-ball-behind-camera:
//    p = (-5e-6, -5e-6, -5e-6) with r = 3.8e-6, a FREE trajectory leaving backwards, in the ball);
//  - Check's own preconditions (start at the focal point, duration > 0, finite coefficients):
//    violated (mode bit 2), the answer must be COLLIDES;
//  - the gallop (Options::gallop) changes nothing: a second checker growing a strip at a time
//    gives every label and builds the same pyramids, bit for bit.
// No time budget or deadline is set, so every run is deterministic.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <vector>

#include "fuzz/fuzz_bytes.h"
#include "kernels/depth_image.h"
#include "kernels/min_jerk.h"
#include "kernels/pyramid.h"

namespace {

using rapidplan::CollisionLabel;
using rapidplan::DepthImage;
using rapidplan::Pyramid;
using rapidplan::Trajectory;
using rapidplan::Vec3;
using rapidplan::fuzz::FuzzBytes;

float ReadDepth(FuzzBytes& in) {
  switch (in.Byte() % 8) {
    case 0: return 0.0f;
    case 1: return std::numeric_limits<float>::quiet_NaN();
    case 2: return std::numeric_limits<float>::infinity();
    case 3: {
      const uint32_t bits = in.U32();
      float f;
      std::memcpy(&f, &bits, sizeof f);
      return f;
    }
    default: return static_cast<float>(in.Real(0.05, 12));
  }
}

struct Reference {
  const DepthImage& image;
  double radius;

  // Distance from p to the half-line {ray * z : z >= z0} (ray has z = 1).
  static double HalfRayDistance(const Vec3& p, const Vec3& ray, double z0) {
    double z = p.dot(ray) / ray.squaredNorm();
    if (z < z0) z = z0;
    return (p - z * ray).norm();
  }

  // Empty when p keeps the sphere clear of what the reference sees as occupied; else a reason.
  const char* Violation(const Vec3& p, double* distance) const {
    const rapidplan::CameraIntrinsics& k = image.intrinsics();
    *distance = 0;
    if (p.norm() < 1e-9) return nullptr;  // the apex: every ray meets there
    const double tolerance = 1e-9 * (1 + p.norm());
    // Outside the field of view, known free space is that within l of the focal point (and
    // within max_range). The field of view is a cone from the focal point, so the sphere about
    // an outside point reaches |p| + r from it along p's own direction, still outside.
    const double outside_reach =
        std::min(image.options().fov_free_within, image.options().max_range);
    const bool sphere_within_l = p.norm() + radius <= outside_reach + tolerance;
    if (!(p.z() > 0)) {
      if (!sphere_within_l) return "a point behind the focal plane";
    } else {
      double u, v;
      image.Project(p, &u, &v);
      const double slack = 1e-9 * (1 + std::fabs(u) + std::fabs(v));
      if ((u < -0.5 - slack || u > k.width - 0.5 + slack || v < -0.5 - slack ||
           v > k.height - 0.5 + slack) && !sphere_within_l) {
        return "a point outside the field of view";
      }
    }
    const double max_range = image.options().max_range;
    for (int row = 0; row < k.height; ++row) {
      for (int col = 0; col < k.width; ++col) {
        const double z0 = std::min<double>(image.OccupiedFrom(col, row), max_range);
        static constexpr double kCorners[5][2] = {{0, 0}, {-0.5, -0.5}, {0.5, -0.5},
                                                  {-0.5, 0.5}, {0.5, 0.5}};
        for (const auto& corner : kCorners) {
          const Vec3 ray = image.Deproject(col + corner[0], row + corner[1], 1.0);
          const double d = HalfRayDistance(p, ray, z0);
          if (d < radius - tolerance) {
            *distance = d;
            return "a point closer than the radius to an occupied pixel frustum";
          }
        }
      }
    }
    return nullptr;
  }
};

[[noreturn]] void Fail(const char* what, const Vec3& p, double distance, double radius) {
  std::fprintf(stderr, "fuzz_pyramid: %s\n  p_C = (%.17g, %.17g, %.17g), distance %.17g, "
               "radius %.17g\n", what, p.x(), p.y(), p.z(), distance, radius);
  std::abort();
}

bool ContainsLoosely(const Pyramid& pyramid, const Vec3& p) {
  const double tolerance = 1e-9 * (1 + p.norm());
  if (p.z() > pyramid.depth + tolerance || p.z() < pyramid.near - tolerance) return false;
  for (const Vec3& n : pyramid.normal) {
    if (n.dot(p) < -tolerance) return false;
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  FuzzBytes in(data, size);
  const uint8_t mode = in.Byte();
  const bool wild_image = (mode & 2) != 0;
  rapidplan::CameraIntrinsics k;
  k.width = in.Int(1, 16);
  k.height = in.Int(1, 16);
  rapidplan::DepthOptions options;
  if (wild_image) {
    k.fx = in.Any(300);
    k.fy = in.Any(300);
    k.cx = in.Any(300);
    k.cy = in.Any(300);
    options.min_range = in.Any(300);
    options.max_range = in.Any(300);
    options.fov_free_within = in.Any(300);
  } else {
    k.fx = in.Real(0.5, 2) * k.width;
    k.fy = in.Real(0.5, 2) * k.height;
    k.cx = in.Real(-1, k.width);
    k.cy = in.Real(-1, k.height);
    options.min_range = in.Real(0.01, 1);
    options.max_range = options.min_range + in.Real(0.01, 15);
    options.fov_free_within = in.Real(0, 3);
  }
  // One byte: bit 0 free to max range, else bit 1 the near field or the strict rule; bit 2 hole
  // filling, bits 3-6 its width - 1.
  const int rules = in.Byte();
  options.no_return = (rules & 1)   ? rapidplan::DepthOptions::NoReturn::kFreeToMaxRange
                      : (rules & 2) ? rapidplan::DepthOptions::NoReturn::kUnknownBeyondNearField
                                    : rapidplan::DepthOptions::NoReturn::kUnknown;
  options.hole_fill = (rules & 4) ? rapidplan::DepthOptions::HoleFill::kNearestRim
                                  : rapidplan::DepthOptions::HoleFill::kNone;
  options.max_hole_width = 1 + ((rules >> 3) & 15);
  std::vector<float> depths(static_cast<size_t>(k.width) * k.height);
  for (float& d : depths) d = ReadDepth(in);
  DepthImage image;
  if (!DepthImage::FromFloat32(k, depths.data(), depths.size(), options, &image).ok()) return 0;

  rapidplan::PyramidChecker::Options opts;
  opts.vehicle_radius = in.Real(0, 0.5);
  opts.max_pyramids = static_cast<size_t>(in.Int(0, 8));
  opts.min_section_time = in.Real(1e-4, 0.05);
  opts.cache_failures = in.Bool();
  rapidplan::PyramidChecker checker(image, opts);
  rapidplan::PyramidChecker::Options strip_opts = opts;
  strip_opts.gallop = false;
  rapidplan::PyramidChecker strips(image, strip_opts);
  const Reference reference{image, opts.vehicle_radius};
  // The near ball's radius, from the image: R0 - r', R0 = min(l, max_range, the distance from
  // the focal point to the nearest occupied point: per pixel, OccupiedFrom times its shortest
  // ray, the one through the point of its square nearest the principal point).
  double nearest = std::min(image.options().fov_free_within, image.options().max_range);
  for (int row = 0; row < k.height; ++row) {
    for (int col = 0; col < k.width; ++col) {
      const double u = std::clamp(k.cx, col - 0.5, col + 0.5);
      const double v = std::clamp(k.cy, row - 0.5, row + 0.5);
      nearest = std::min(nearest, image.Deproject(u, v, image.OccupiedFrom(col, row)).norm());
    }
  }
  const double near_ball =
      nearest - (opts.vehicle_radius + rapidplan::PyramidChecker::kClearanceMargin);

  const int count = in.Int(1, 4);
  for (int i = 0; i < count; ++i) {
    Trajectory traj;
    const uint8_t kind = in.Byte();
    if (kind & 1) {
      // At rest at a pixel, at a depth (mostly inside the image's free space).
      const double u = in.Real(-1, k.width), v = in.Real(-1, k.height), z = in.Real(0.05, 12);
      rapidplan::VehicleState start;
      start.velocity = Vec3(in.Scaled(1), in.Scaled(1), in.Scaled(1));
      traj = rapidplan::MinJerkTrajectory(start, rapidplan::EndState::AtRest(image.Deproject(u, v, z)),
                                          in.Real(0.05, 5));
    } else {
      traj.initial.velocity = Vec3(in.Scaled(1), in.Scaled(1), in.Scaled(1));
      traj.initial.acceleration = Vec3(in.Scaled(1), in.Scaled(1), in.Scaled(1));
      traj.alpha = Vec3(in.Scaled(3), in.Scaled(3), in.Scaled(3));
      traj.beta = Vec3(in.Scaled(2), in.Scaled(2), in.Scaled(2));
      traj.gamma = Vec3(in.Scaled(2), in.Scaled(2), in.Scaled(2));
      traj.duration = in.Real(1e-3, 5);
    }
    bool precondition = true;
    if (kind & 2) {
      // Break a precondition: a start off the focal point, a bad duration, a non-finite value.
      switch (in.Byte() % 4) {
        case 0: traj.initial.position = Vec3(in.Any(3), in.Any(3), in.Any(3)); break;
        case 1: traj.duration = in.Any(3); break;
        case 2: traj.alpha.x() = in.Any(300); break;
        default: traj.initial.velocity.z() = in.Any(300); break;
      }
      Vec3 c[6];
      traj.PositionCoefficients(c);
      bool finite = std::isfinite(traj.duration);
      for (const Vec3& ck : c) finite = finite && ck.allFinite();
      precondition = finite && traj.duration > 0 && c[0].norm() <= 1e-12;
    }
    const CollisionLabel label = checker.Check(traj);
    if (strips.Check(traj) != label) {
      Fail("the gallop changed a label", traj.initial.position, traj.duration,
           opts.vehicle_radius);
    }
    if (!precondition) {
      if (label != CollisionLabel::kCollides) {
        Fail("a trajectory breaking Check's preconditions is not COLLIDES", traj.initial.position,
             traj.duration, opts.vehicle_radius);
      }
      continue;
    }
    if (label != CollisionLabel::kFree) continue;
    constexpr int kSamples = 200;
    for (int s = 1; s <= kSamples; ++s) {
      const Vec3 p = traj.Position(traj.duration * s / kSamples);
      bool inside = false;
      for (const Pyramid& pyramid : checker.pyramids()) inside = inside || ContainsLoosely(pyramid, p);
      inside = inside || p.norm() < near_ball + 1e-9 * (1 + p.norm());
      if (!inside && p.norm() > 1e-9) {
        Fail("FREE, but a sample is in no pyramid and not in the near ball", p, 0,
             opts.vehicle_radius);
      }
      double distance;
      if (const char* why = reference.Violation(p, &distance)) {
        Fail(why, p, distance, opts.vehicle_radius);
      }
    }
  }

  if (strips.pyramids().size() != checker.pyramids().size()) {
    Fail("the gallop changed the number of pyramids", Vec3::Zero(), 0, opts.vehicle_radius);
  }
  for (size_t i = 0; i < checker.pyramids().size(); ++i) {
    const Pyramid &p = checker.pyramids()[i], &q = strips.pyramids()[i];
    const bool same = p.col_min == q.col_min && p.col_max == q.col_max &&
                      p.row_min == q.row_min && p.row_max == q.row_max &&
                      p.expanded_depth == q.expanded_depth && p.u_min == q.u_min &&
                      p.u_max == q.u_max && p.v_min == q.v_min && p.v_max == q.v_max &&
                      p.depth == q.depth && p.near == q.near;
    if (!same) {
      Fail("the gallop changed a pyramid", Vec3(p.u_min, p.v_min, p.depth), q.depth,
           opts.vehicle_radius);
    }
  }

  // The invariant, at a grid of points of every pyramid.
  for (const Pyramid& pyramid : checker.pyramids()) {
    for (int a = 0; a <= 4; ++a) {
      for (int b = 0; b <= 4; ++b) {
        const double u = pyramid.u_min + (pyramid.u_max - pyramid.u_min) * a / 4;
        const double v = pyramid.v_min + (pyramid.v_max - pyramid.v_min) * b / 4;
        for (double f : {1.0, 0.5, 0.1, 0.0}) {
          // Whole pyramids from the apex, frusta from their near plane.
          const double z = pyramid.near > 0 ? pyramid.near + (pyramid.depth - pyramid.near) * f
                                            : pyramid.depth * std::max(f, 0.1);
          const Vec3 p = image.Deproject(u, v, z);
          double distance;
          if (const char* why = reference.Violation(p, &distance)) {
            Fail(why, p, distance, opts.vehicle_radius);
          }
        }
      }
    }
  }
  return 0;
}
