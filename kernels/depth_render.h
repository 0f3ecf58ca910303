// Depth images rendered from a 3-D world by ray casting (Embree for the triangle geometry,
// closed-form intersections for spheres and cylinders), as a depth camera would see it: for
// every pixel the depth along z_C of the first surface on its ray(s), ROS REP 118 float32 metres.
//
// The world is a ConvexScene (spheres, boxes, cylinders, convex polytopes; moving obstacles are
// rendered where they are at `time`; room bounds are not obstacles) plus static triangle meshes
// (e.g. OBJ files, scenes/obj_mesh.h), all in W; the camera is a CameraPose (R_WC, p_WC) and
// pinhole intrinsics, frame C as in kernels/depth_image.h.
//
// Sampling. A sensor measures one ray per pixel: samples_per_axis = 1 casts the ray through the
// pixel centre. With s > 1, s x s rays on a grid spanning the pixel's square, edges and corners
// included, are cast and the nearest depth is kept: the image then under-estimates free space
// less often at depth edges (a pixel whose square partly covers a near surface reads it). Neither
// is exactly the minimum over the pixel's frustum, which is what would make the image's known
// free space a subset of the world's free space; bench/RESULTS.md measures how often the
// difference matters (labels against the image and against the world).
//
// Misses. A ray meeting nothing nearer than max_range reads `background`: max_range itself (a
// valid far depth: free up to it, like the section 6.4 images) or no return (NaN, REP 118).
//
// Noise (optional, applied after sampling, seeded): depth += N(0, sigma(z)^2) with
// sigma(z) = noise_sigma0 + noise_sigma2 z^2 (m; the quadratic growth of stereo and
// structured-light sensors), clamped to [min_depth_after_noise, max_range]; then each pixel is
// dropped (no return) with probability `dropout`. Noise breaks the subset relation on purpose:
// it is how one measures a checker against sensor error, with the world as the ground truth.
//
// Example:
//   RenderOptions options;  // 1 ray per pixel, background at 10 m, no noise
//   std::vector<float> depth;
//   Status s = RenderDepth(world, {}, camera, RappidsIntrinsics(160, 120), options, &depth);
//   DepthImage image;
//   DepthImage::FromFloat32(intrinsics, depth.data(), depth.size(), {}, &image);
#pragma once

#include <cstdint>
#include <vector>

#include "kernels/camera_frame.h"
#include "kernels/convex_obstacle.h"
#include "kernels/depth_image.h"
#include "kernels/ground_truth.h"
#include "kernels/status.h"

namespace rapidplan {

struct RenderOptions {
  enum class Background { kMaxRange, kNoReturn };
  int samples_per_axis = 1;  // >= 1; s x s rays per pixel, nearest kept
  double max_range = 10.0;   // m, > 0
  Background background = Background::kMaxRange;
  double time = 0.0;  // s: where moving obstacles are
  double noise_sigma0 = 0.0, noise_sigma2 = 0.0;  // m, m^-1; >= 0
  double min_depth_after_noise = 0.05;            // m
  double dropout = 0.0;                           // probability in [0, 1]
  uint64_t seed = 1;
};

// Renders `world_W` and `meshes_W` seen from `camera` into `depth_out` (width * height floats,
// row-major). InvalidArgument names a bad option, intrinsics or mesh; Internal carries Embree's
// error. A camera inside a solid reads depth 0 (no return) where its rays start inside it.
Status RenderDepth(const ConvexScene& world_W, const std::vector<TriangleMesh>& meshes_W,
                   const CameraPose& camera, const CameraIntrinsics& intrinsics,
                   const RenderOptions& options, std::vector<float>* depth_out);

}  // namespace rapidplan
