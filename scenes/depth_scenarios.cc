#include "scenes/depth_scenarios.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace rapidplan {
namespace {

constexpr double kPi = 3.14159265358979323846;

// The largest float not above `depth`, so a background written at max_range stays a valid pixel.
float FloatNotAbove(double depth) {
  float f = static_cast<float>(depth);
  if (static_cast<double>(f) > depth) f = std::nextafter(f, 0.0f);
  return f;
}

}  // namespace

CameraIntrinsics RappidsIntrinsics(int width, int height) {
  CameraIntrinsics k;
  k.width = width;
  k.height = height;
  if (width == 640 && height == 480) {
    k.fx = k.fy = 386.0;
  } else {
    k.fx = k.fy = 96.66 * width / 160.0;
  }
  k.cx = width / 2.0;
  k.cy = height / 2.0;
  return k;
}

double StripDepth(const SyntheticDepthImage& scene, double u, double v, double max_range) {
  const CameraIntrinsics& k = scene.intrinsics;
  double depth = max_range;
  for (const StripObstacle& s : scene.strips) {
    const Eigen::Vector2d hit((u - k.cx) * s.depth / k.fx, (v - k.cy) * s.depth / k.fy);
    const Eigen::Vector2d normal(-s.direction.y(), s.direction.x());
    if (std::abs(normal.dot(hit - s.point)) <= s.half_width) depth = std::min(depth, s.depth);
  }
  return depth;
}

SyntheticDepthImage RenderStripScene(const CameraIntrinsics& intrinsics, uint64_t seed,
                                     double max_range) {
  Random rng(seed);
  SyntheticDepthImage scene;
  scene.intrinsics = intrinsics;
  const CameraIntrinsics& k = intrinsics;
  for (int i = 0; i < 2; ++i) {
    StripObstacle s;
    s.depth = rng.Uniform(1.5, 3.0);
    const double u = rng.Uniform(-0.5, k.width - 0.5), v = rng.Uniform(-0.5, k.height - 0.5);
    s.point = Eigen::Vector2d((u - k.cx) * s.depth / k.fx, (v - k.cy) * s.depth / k.fy);
    const double angle = rng.Uniform(0, kPi);
    s.direction = Eigen::Vector2d(std::cos(angle), std::sin(angle));
    s.half_width = 0.1;
    scene.strips.push_back(s);
  }
  scene.depth.resize(static_cast<size_t>(k.width) * k.height);
  for (int row = 0; row < k.height; ++row) {
    for (int col = 0; col < k.width; ++col) {
      scene.depth[static_cast<size_t>(row) * k.width + col] =
          FloatNotAbove(StripDepth(scene, col, row, max_range));
    }
  }
  return scene;
}

VehicleState DrawRappidsInitialState(Random& rng) {
  VehicleState s;
  s.position = Vec3::Zero();
  s.velocity.x() = rng.Uniform(-1, 1);
  s.velocity.y() = rng.Uniform(-1, 1);
  s.velocity.z() = rng.Uniform(0, 4);
  s.acceleration = Vec3(0, rng.Uniform(-5, 5), 0);
  return s;
}

PixelTarget DrawPixelTarget(const CameraIntrinsics& k, Random& rng, double depth_min,
                            double depth_max) {
  PixelTarget t;
  t.u = rng.Uniform(-0.5, k.width - 0.5);
  t.v = rng.Uniform(-0.5, k.height - 0.5);
  t.depth = rng.Uniform(depth_min, depth_max);
  t.position_C = Vec3((t.u - k.cx) * t.depth / k.fx, (t.v - k.cy) * t.depth / k.fy, t.depth);
  return t;
}

RappidsCandidate DrawRappidsCandidate(const CameraIntrinsics& intrinsics,
                                      const VehicleState& initial_C, Random& rng) {
  RappidsCandidate c;
  c.end = DrawPixelTarget(intrinsics, rng);
  c.duration = rng.Uniform(2, 3);
  c.trajectory = MinJerkTrajectory(initial_C, EndState::AtRest(c.end.position_C), c.duration);
  return c;
}

CameraPose ForwardCamera(const Vec3& p_WC) {
  CameraPose camera;
  camera.R_WC.col(0) = -Vec3::UnitY();  // x_C: right
  camera.R_WC.col(1) = -Vec3::UnitZ();  // y_C: down
  camera.R_WC.col(2) = Vec3::UnitX();   // z_C: forward
  camera.p_WC = p_WC;
  return camera;
}

RenderedWorld RenderForestWorld(const CameraIntrinsics& intrinsics, uint64_t seed,
                                const RenderOptions& options) {
  Random rng(seed);
  RenderedWorld out;
  out.camera = ForwardCamera(Vec3::Zero());
  out.intrinsics = intrinsics;
  while (out.world_W.obstacles.size() < 25) {
    const Vec3 base(rng.Uniform(1.2, 10), rng.Uniform(-6, 6), -3);
    const double radius = rng.Uniform(0.1, 0.3);
    if (base.head<2>().norm() - radius < 1.2) continue;
    out.world_W.obstacles.push_back(ConvexObstacle::MakeCylinder(base, Vec3::UnitZ(), radius, 6));
  }
  while (out.world_W.obstacles.size() < 29) {
    const Vec3 center(rng.Uniform(1.5, 6), rng.Uniform(-2, 2), rng.Uniform(-1, 1));
    const Vec3 half(rng.Uniform(0.1, 0.5), rng.Uniform(0.1, 0.5), rng.Uniform(0.1, 0.5));
    if (center.norm() - half.norm() < 1.2) continue;
    const Eigen::Matrix3d R_WB =
        Eigen::AngleAxisd(rng.Uniform(0, M_PI), Vec3::UnitZ()).toRotationMatrix();
    out.world_W.obstacles.push_back(ConvexObstacle::MakeBox(center, half, R_WB));
  }
  const Status s = RenderDepth(out.world_W, {}, out.camera, intrinsics, options, &out.depth);
  if (!s.ok()) std::abort();  // the generator's own worlds and cameras are always valid
  return out;
}

}  // namespace rapidplan
