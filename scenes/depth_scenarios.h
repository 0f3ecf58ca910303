// The synthetic depth-image scenes of section 6.4 (RAPPIDS benchmarks), drawn from a seed.
//
// Scene: two 20 cm wide strips ("rectangles") across the image, each in a plane perpendicular to
// z_C at a depth ~ U(1.5, 3) m, through the deprojection of a pixel drawn uniformly over the
// image, at an orientation ~ U(0, pi) within that plane, long enough to cross the whole image.
// The paper's background is free space at infinite depth; the image holds it as a valid far depth
// (the largest float not above max_range), which is not a no-return pixel: with the default
// DepthOptions it is free to max_range either way, and no no-return rule is exercised.
// Rendering is exact per pixel centre: the centre's ray meets the strip's plane at
// ((u - cx) z / fx, (v - cy) z / fy, z), inside the strip iff within 10 cm of its centre line;
// the nearer strip wins where they overlap.
//
// Vehicle and candidates (frame C, the trajectory s_C starting at the focal point):
//   initial velocity x, y ~ U(-1, 1), z ~ U(0, 4) m/s; initial acceleration x = z = 0,
//   y ~ U(-5, 5) m/s^2; candidates end at rest at a pixel position drawn uniformly over the image
//   (continuous pixel coordinates over [-0.5, W - 0.5) x [-0.5, H - 0.5)) deprojected to a depth
//   ~ U(1.5, 3) m, after T ~ U(2, 3) s.
// Cameras: 160x120 with f = 96.66 and 640x480 with f = 386 (cx = W / 2, cy = H / 2 for both; the
// paper gives the principal point only for 640x480); other sizes scale 160x120's focal length
// with the width (same field of view).
//
// Example:
//   SyntheticDepthImage scene = RenderStripScene(RappidsIntrinsics(160, 120), seed);
//   DepthImage image;
//   DepthImage::FromFloat32(scene.intrinsics, scene.depth.data(), scene.depth.size(), {}, &image);
//   Random rng(seed);
//   VehicleState start = DrawRappidsInitialState(rng);
//   Trajectory s_C = DrawRappidsCandidate(scene.intrinsics, start, rng).trajectory;
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "kernels/camera_frame.h"
#include "kernels/convex_obstacle.h"
#include "kernels/depth_image.h"
#include "kernels/depth_render.h"
#include "kernels/min_jerk.h"
#include "kernels/random.h"

namespace rapidplan {

// One strip: in the plane z = depth, the points within half_width of the line through `point`
// (x, y in metres) along the unit `direction`.
struct StripObstacle {
  double depth = 0;
  Eigen::Vector2d point = Eigen::Vector2d::Zero();
  Eigen::Vector2d direction = Eigen::Vector2d::UnitX();
  double half_width = 0.1;
};

struct SyntheticDepthImage {
  CameraIntrinsics intrinsics;
  std::vector<float> depth;  // metres, row-major, float32 as REP 118
  std::vector<StripObstacle> strips;
};

// The cameras of section 6.4 (see above). Pre-condition: width, height > 0.
CameraIntrinsics RappidsIntrinsics(int width, int height);

// Two strips as above, background at max_range (m, > 1.5); the same seed gives the same image.
SyntheticDepthImage RenderStripScene(const CameraIntrinsics& intrinsics, uint64_t seed,
                                     double max_range = 10.0);

// The depth (m) the strips give the ray through pixel coordinates (u, v), or max_range.
double StripDepth(const SyntheticDepthImage& scene, double u, double v, double max_range);

// The initial state in C (position 0: s_C starts at the focal point).
VehicleState DrawRappidsInitialState(Random& rng);

// A candidate's end: pixel coordinates, depth and the deprojected point in C.
struct PixelTarget {
  double u = 0, v = 0, depth = 0;
  Vec3 position_C = Vec3::Zero();
};
PixelTarget DrawPixelTarget(const CameraIntrinsics& intrinsics, Random& rng, double depth_min = 1.5,
                            double depth_max = 3.0);

struct RappidsCandidate {
  PixelTarget end;
  double duration = 0;
  Trajectory trajectory;  // s_C(t), at rest at end.position_C after duration
};
RappidsCandidate DrawRappidsCandidate(const CameraIntrinsics& intrinsics,
                                      const VehicleState& initial_C, Random& rng);

// A rendered world (kernels/depth_render.h) for the depth planner, with the world kept as its
// ground truth. "Forest": 25 vertical trunks (radius U(0.1, 0.3) m, from z = -3 m, 6 m tall) at
// x ~ U(1.2, 10), y ~ U(-6, 6) m and 4 boxes (half extents U(0.1, 0.5) m, yaw U(0, pi)) at
// x ~ U(1.5, 6), y ~ U(-2, 2), z ~ U(-1, 1) m, none within 1.2 m of the camera, which sits at the
// origin of W looking along +x_W (ForwardCamera). Rendered with `options` (one ray per pixel,
// background at 10 m: free to max range, as in section 6.4, unless the options say otherwise).
struct RenderedWorld {
  ConvexScene world_W;
  CameraPose camera;
  CameraIntrinsics intrinsics;
  std::vector<float> depth;  // metres, row-major, float32 as REP 118
};
RenderedWorld RenderForestWorld(const CameraIntrinsics& intrinsics, uint64_t seed,
                                const RenderOptions& options = {});

// A camera at p_WC looking along +x_W, image right along -y_W and down along -z_W.
CameraPose ForwardCamera(const Vec3& p_WC);

}  // namespace rapidplan
