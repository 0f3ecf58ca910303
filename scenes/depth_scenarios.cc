#include "scenes/depth_scenarios.h"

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

}  // namespace rapidplan
