// Depth rendering by ray casting; see depth_render.h.
//
// Each ray is cast with the unnormalised direction d_W = R_WC (x, y, 1) for its pixel
// coordinates, so the ray parameter of a hit is its depth z_C directly. Triangle geometry (boxes,
// polytopes, the caller's meshes) is one Embree scene (float precision: a relative error of about
// 1e-7 of the distance); spheres and cylinders are intersected in closed form in double.
#include "kernels/depth_render.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <embree3/rtcore.h>

#include "kernels/embree_device.h"
#include "kernels/obstacle_mesh.h"
#include "kernels/random.h"
#include "kernels/text.h"

namespace rapidplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Entry parameter t >= 0 of the ray o + t d into the solid sphere, 0 if o is inside, +inf if it
// misses.
double SphereEntry(const Vec3& o, const Vec3& d, const Vec3& center, double radius) {
  const Vec3 m = o - center;
  const double c = m.squaredNorm() - radius * radius;
  if (c <= 0) return 0;
  const double a = d.squaredNorm(), b = d.dot(m);
  if (b >= 0) return kInf;  // outside and moving away
  const double disc = b * b - a * c;
  if (disc < 0) return kInf;
  return c / (-b + std::sqrt(disc));  // the smaller root, in the stable form
}

// The same for the solid cylinder of `radius` about B's z axis, 0 <= z_B <= height.
double CylinderEntry(const Vec3& o_B, const Vec3& d_B, double radius, double height) {
  double enter = -kInf, exit = kInf;
  const double A = d_B.x() * d_B.x() + d_B.y() * d_B.y();
  const double B = o_B.x() * d_B.x() + o_B.y() * d_B.y();
  const double C = o_B.x() * o_B.x() + o_B.y() * o_B.y() - radius * radius;
  if (A == 0) {
    if (C > 0) return kInf;
  } else {
    const double disc = B * B - A * C;
    if (disc < 0) return kInf;
    const double root = std::sqrt(disc);
    enter = (-B - root) / A;
    exit = (-B + root) / A;
  }
  if (d_B.z() == 0) {
    if (o_B.z() < 0 || o_B.z() > height) return kInf;
  } else {
    double t0 = -o_B.z() / d_B.z(), t1 = (height - o_B.z()) / d_B.z();
    if (t0 > t1) std::swap(t0, t1);
    enter = std::max(enter, t0);
    exit = std::min(exit, t1);
  }
  if (enter > exit || exit < 0) return kInf;
  return std::max(enter, 0.0);
}

double Gaussian(Random& rng) {
  double u1 = rng.Uniform();
  while (u1 <= 0) u1 = rng.Uniform();
  return std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * rng.Uniform());
}

Status Validate(const CameraPose& camera, const CameraIntrinsics& k, const RenderOptions& o) {
  if (k.width <= 0 || k.height <= 0) {
    return Status::InvalidArgument("intrinsics: width and height must be > 0, got " +
                                   std::to_string(k.width) + " x " + std::to_string(k.height));
  }
  if (static_cast<int64_t>(k.width) * k.height > (int64_t{1} << 26)) {
    return Status::InvalidArgument("intrinsics: " + std::to_string(k.width) + " x " +
                                   std::to_string(k.height) + " pixels is over 2^26");
  }
  if (!(std::isfinite(k.fx) && k.fx > 0 && std::isfinite(k.fy) && k.fy > 0)) {
    return Status::InvalidArgument("intrinsics: fx and fy must be finite and > 0, got " +
                                   FormatG(k.fx) + ", " + FormatG(k.fy));
  }
  if (!(std::isfinite(k.cx) && std::isfinite(k.cy))) {
    return Status::InvalidArgument("intrinsics: cx and cy must be finite");
  }
  if (!camera.R_WC.allFinite() || !camera.p_WC.allFinite() ||
      !(camera.R_WC.transpose() * camera.R_WC).isIdentity(1e-6) || !(camera.R_WC.determinant() > 0)) {
    return Status::InvalidArgument("camera: R_WC must be a rotation and p_WC finite");
  }
  if (o.samples_per_axis < 1 || o.samples_per_axis > 16) {
    return Status::InvalidArgument("samples_per_axis: " + std::to_string(o.samples_per_axis) +
                                   " is not in [1, 16]");
  }
  if (!(std::isfinite(o.max_range) && o.max_range > 0)) {
    return Status::InvalidArgument("max_range: " + FormatG(o.max_range) +
                                   " must be finite and > 0");
  }
  if (!(std::isfinite(o.time))) return Status::InvalidArgument("time must be finite");
  if (!(std::isfinite(o.noise_sigma0) && o.noise_sigma0 >= 0 && std::isfinite(o.noise_sigma2) &&
        o.noise_sigma2 >= 0)) {
    return Status::InvalidArgument("noise_sigma0, noise_sigma2 must be finite and >= 0");
  }
  if (!(std::isfinite(o.min_depth_after_noise) && o.min_depth_after_noise > 0 &&
        o.min_depth_after_noise < o.max_range)) {
    return Status::InvalidArgument("min_depth_after_noise must be in (0, max_range)");
  }
  if (!(o.dropout >= 0 && o.dropout <= 1)) {
    return Status::InvalidArgument("dropout: " + FormatG(o.dropout) + " is not in [0, 1]");
  }
  return Status::Ok();
}

}  // namespace

namespace {

// The world as the renderer casts rays into it: triangle sets (boxes, polytopes, meshes, for
// Embree) and round shapes (spheres, cylinders, intersected in closed form), at `time`.
struct RenderWorld {
  struct Round {
    bool cylinder;
    Vec3 center;  // sphere centre / cylinder base centre
    Eigen::Matrix3d R_WB;
    double radius, height;
  };
  std::vector<ObstacleMesh> triangle_sets;
  std::vector<Round> rounds;
  bool camera_inside = false;  // inside a box, cylinder or polytope: every pixel reads 0
  EmbreeDevice device;
  EmbreeScene scene;  // null when there are no triangles
};

Status GatherWorld(const ConvexScene& world_W, const std::vector<TriangleMesh>& meshes_W,
                   const CameraPose& camera, double time, RenderWorld* out) {
  for (const ConvexObstacle& o : world_W.obstacles) {
    const Vec3 shift = o.Displacement(time);
    ConvexObstacle at = o;
    at.moving = false;
    at.center += shift;
    switch (o.kind) {
      case ConvexObstacle::Kind::kSphere:
        out->rounds.push_back({false, at.center, o.R_WB, o.radius, 0});
        break;
      case ConvexObstacle::Kind::kCylinder:
        out->rounds.push_back({true, at.center, o.R_WB, o.radius, o.height});
        break;
      case ConvexObstacle::Kind::kBox:
        out->triangle_sets.push_back(BoxMesh(at));
        break;
      case ConvexObstacle::Kind::kPolytope: {
        ObstacleMesh mesh = PolytopeMesh(*o.polytope);
        for (Vec3& v : mesh.vertices_W) v += shift;
        out->triangle_sets.push_back(std::move(mesh));
        break;
      }
    }
    if (o.kind != ConvexObstacle::Kind::kSphere && o.Distance(camera.p_WC - shift) == 0) {
      out->camera_inside = true;
    }
  }
  for (size_t m = 0; m < meshes_W.size(); ++m) {
    const TriangleMesh& mesh = meshes_W[m];
    for (size_t f = 0; f < mesh.triangles.size(); ++f) {
      for (int c = 0; c < 3; ++c) {
        const int index = mesh.triangles[f][c];
        if (index < 0 || index >= static_cast<int>(mesh.vertices_W.size())) {
          return Status::InvalidArgument("meshes[" + std::to_string(m) + "].triangles[" +
                                         std::to_string(f) + "]: vertex index " +
                                         std::to_string(index) + " is out of range");
        }
      }
    }
    for (const Vec3& v : mesh.vertices_W) {
      if (!v.allFinite()) {
        return Status::InvalidArgument("meshes[" + std::to_string(m) + "]: a vertex is not finite");
      }
    }
    out->triangle_sets.push_back({mesh.vertices_W, mesh.triangles});
  }
  return Status::Ok();
}

// The Embree scene of the world's triangle sets (none when there are no triangles).
Status BuildTriangleScene(RenderWorld* world) {
  if (world->triangle_sets.empty()) return Status::Ok();
  if (Status s = CreateEmbreeDevice(&world->device); !s.ok()) return s;
  EmbreeErrorScope errors(world->device.get());
  world->scene.reset(rtcNewScene(world->device.get()));
  if (Status s = errors.Check("rtcNewScene"); !s.ok()) return s;
  rtcSetSceneFlags(world->scene.get(), RTC_SCENE_FLAG_ROBUST);
  for (const ObstacleMesh& g : world->triangle_sets) {
    if (g.triangles.empty()) continue;
    RTCGeometry geometry = rtcNewGeometry(world->device.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
        geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float),
        g.vertices_W.size()));
    auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
        geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned),
        g.triangles.size()));
    if (vertices != nullptr && indices != nullptr) {
      for (size_t i = 0; i < g.vertices_W.size(); ++i) {
        for (int c = 0; c < 3; ++c) vertices[3 * i + c] = static_cast<float>(g.vertices_W[i][c]);
      }
      for (size_t i = 0; i < g.triangles.size(); ++i) {
        for (int c = 0; c < 3; ++c) indices[3 * i + c] = static_cast<unsigned>(g.triangles[i][c]);
      }
      rtcCommitGeometry(geometry);
      rtcAttachGeometry(world->scene.get(), geometry);
    }
    rtcReleaseGeometry(geometry);
    if (Status s = errors.Check("render geometry set-up"); !s.ok()) return s;
  }
  rtcCommitScene(world->scene.get());
  return errors.Check("rtcCommitScene");
}

// Depth along the ray through pixel coordinates (u, v) to the first surface, or +inf; Embree
// is asked only for hits nearer than the round shapes' and max_range (slightly beyond).
double CastRay(const RenderWorld& world, const CameraPose& camera, const CameraIntrinsics& k,
               double max_range, double u, double v) {
  const Vec3& o = camera.p_WC;
  const Vec3 d = camera.R_WC * Vec3((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
  double best = kInf;
  for (const RenderWorld::Round& r : world.rounds) {
    const double t = r.cylinder ? CylinderEntry(r.R_WB.transpose() * (o - r.center),
                                                r.R_WB.transpose() * d, r.radius, r.height)
                                : SphereEntry(o, d, r.center, r.radius);
    best = std::min(best, t);
  }
  if (world.scene.get() != nullptr) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRayHit hit;
    hit.ray.org_x = static_cast<float>(o.x());
    hit.ray.org_y = static_cast<float>(o.y());
    hit.ray.org_z = static_cast<float>(o.z());
    hit.ray.dir_x = static_cast<float>(d.x());
    hit.ray.dir_y = static_cast<float>(d.y());
    hit.ray.dir_z = static_cast<float>(d.z());
    hit.ray.tnear = 0.0f;
    hit.ray.tfar = static_cast<float>(std::min(best, max_range * 1.001));
    hit.ray.mask = 0xFFFFFFFFu;
    hit.ray.flags = 0;
    hit.ray.time = 0.0f;
    hit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    hit.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(world.scene.get(), &context, &hit);
    if (hit.hit.geomID != RTC_INVALID_GEOMETRY_ID) best = std::min(best, double(hit.ray.tfar));
  }
  return best;
}

}  // namespace

Status RenderDepth(const ConvexScene& world_W, const std::vector<TriangleMesh>& meshes_W,
                   const CameraPose& camera, const CameraIntrinsics& k,
                   const RenderOptions& options, std::vector<float>* depth_out) {
  if (Status s = Validate(camera, k, options); !s.ok()) return s;
  RenderWorld world;
  if (Status s = GatherWorld(world_W, meshes_W, camera, options.time, &world); !s.ok()) return s;
  if (Status s = BuildTriangleScene(&world); !s.ok()) return s;
  auto cast = [&](double u, double v) { return CastRay(world, camera, k, options.max_range, u, v); };

  const int s = options.samples_per_axis;
  // REP 118: NaN is "no return" (+inf would say "nothing within range", which a dropped pixel
  // does not know).
  const float no_return = std::numeric_limits<float>::quiet_NaN();
  depth_out->assign(static_cast<size_t>(k.width) * k.height, no_return);
  Random rng(options.seed);
  for (int row = 0; row < k.height; ++row) {
    for (int col = 0; col < k.width; ++col) {
      float& out = (*depth_out)[static_cast<size_t>(row) * k.width + col];
      if (world.camera_inside) {
        out = 0.0f;
        continue;
      }
      double z = kInf;
      if (s == 1) {
        z = cast(col, row);
      } else {
        for (int i = 0; i < s; ++i) {
          for (int j = 0; j < s; ++j) {
            z = std::min(z, cast(col - 0.5 + double(i) / (s - 1), row - 0.5 + double(j) / (s - 1)));
          }
        }
      }
      if (z > options.max_range) {
        out = options.background == RenderOptions::Background::kMaxRange
                  ? static_cast<float>(options.max_range)
                  : no_return;
        continue;
      }
      if (z <= 0) {  // the camera is inside a sphere or cylinder
        out = 0.0f;
        continue;
      }
      if (options.noise_sigma0 > 0 || options.noise_sigma2 > 0) {
        z += (options.noise_sigma0 + options.noise_sigma2 * z * z) * Gaussian(rng);
        z = std::clamp(z, options.min_depth_after_noise, options.max_range);
      }
      out = static_cast<float>(z);
      if (options.dropout > 0 && rng.Uniform() < options.dropout) out = no_return;
    }
  }
  return Status::Ok();
}

}  // namespace rapidplan
