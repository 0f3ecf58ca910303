// A depth image as the planner sees it (ROS REP 118): for every pixel, the depth along z_C from
// which its viewing frustum is occupied or unknown. Built once per request from the raw buffer.
//
// Camera frame C (../shared/DESIGN.md): z forward into the image, x right, y down; a point p_C
// projects to pixel coordinates (u, v) = (fx x / z + cx, fy y / z + cy). Pixel (col, row) is the
// square u in [col - 0.5, col + 0.5), v in [row - 0.5, row + 0.5) (centres at integers, as OpenCV
// and ROS use), and its frustum is every point with z > 0 projecting into that square.
//
// Occupied-or-unknown space (../shared/METHOD-NOTES.md, "Pyramid validity"):
//  - a valid pixel with depth d: its frustum at z >= d (what is behind a surface is unknown);
//  - a no-return pixel (0, NaN or +inf for float; 0 for uint16; or beyond max_range): its frustum
//    at z >= min_range when no_return = kUnknown (the default), at z >= max_range when
//    kFreeToMaxRange;
//  - every pixel's frustum beyond max_range;
//  - outside the field of view: every point farther than fov_free_within (the paper's l) from the
//    camera's focal point.
// `OccupiedFrom(col, row)` is the depth at which the first two rules start for that pixel.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "kernels/status.h"

namespace rapidplan {

struct CameraIntrinsics {
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
};

// The largest distance from the optical axis the field of view may reach at max_range (m).
constexpr double kMaxFieldOfViewExtent = 1e9;

struct DepthOptions {
  enum class NoReturn { kUnknown, kFreeToMaxRange };
  double depth_scale = 0.001;    // m per unit, uint16 images (REP 118: millimetres)
  double min_range = 0.1;        // m; no-return pixels are unknown from here on
  double max_range = 10.0;       // m; beyond it everything is unknown
  NoReturn no_return = NoReturn::kUnknown;
  double fov_free_within = 1.0;  // m; the paper's l
};

class DepthImage {
 public:
  using Vec3 = Eigen::Vector3d;

  // Validate (sizes, intrinsics finite and fx, fy > 0, buffer length = width * height, ranges
  // 0 < min_range < max_range, fov_free_within >= 0, depth_scale > 0) and convert. Errors name
  // the quantity, e.g. "data has 100 pixels; width * height is 19200".
  static Status FromUint16(const CameraIntrinsics& intrinsics, const uint16_t* data, size_t count,
                           const DepthOptions& options, DepthImage* out);
  static Status FromFloat32(const CameraIntrinsics& intrinsics, const float* data, size_t count,
                            const DepthOptions& options, DepthImage* out);

  const CameraIntrinsics& intrinsics() const { return intrinsics_; }
  const DepthOptions& options() const { return options_; }
  int width() const { return intrinsics_.width; }
  int height() const { return intrinsics_.height; }

  // Depth (m, along z_C) from which pixel (col, row)'s frustum is occupied or unknown.
  float OccupiedFrom(int col, int row) const { return occupied_from_[row * intrinsics_.width + col]; }
  // The OccupiedFrom values of one row, width() of them, contiguous.
  const float* OccupiedFromRow(int row) const {
    return occupied_from_.data() + static_cast<size_t>(row) * intrinsics_.width;
  }

  // Pixel coordinates of p_C (z > 0 required); and the point at pixel coordinates (u, v), depth z.
  void Project(const Vec3& p_C, double* u, double* v) const;
  Vec3 Deproject(double u, double v, double z) const {
    return Vec3((u - intrinsics_.cx) * z / intrinsics_.fx, (v - intrinsics_.cy) * z / intrinsics_.fy,
                z);
  }

 private:
  CameraIntrinsics intrinsics_;
  DepthOptions options_;
  std::vector<float> occupied_from_;  // row-major
};

}  // namespace rapidplan
