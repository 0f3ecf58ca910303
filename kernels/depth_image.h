// A depth image as the planner sees it (ROS REP 118): for every pixel, the depth along z_C from
// which its viewing frustum is occupied or unknown. Built once per request from the raw buffer.
//
// Camera frame C (z forward into the image, x right, y down; the focal point at the origin): a
// point p_C projects to pixel coordinates (u, v) = (fx x / z + cx, fy y / z + cy). Pixel
// (col, row) is the square u in [col - 0.5, col + 0.5), v in [row - 0.5, row + 0.5) (centres at
// integers, as OpenCV and ROS use), and its frustum is every point with z > 0 projecting into it.
// k(col, row) = max |(x / z, y / z, 1)| over the pixel's rays (at a corner of its square): a
// point of the frustum at depth z is at most z k from the focal point.
//
// What a pixel says (docs/depth-semantics.md states each rule with its assumption):
//  - a reading d (uint16 > 0 times depth_scale; a finite float > 0): a surface at d; what is
//    behind it is unknown. A reading beyond max_range shows at least max_range of free space:
//    the pixel is free to max_range. A reading nearer than min_range is still a surface.
//  - float +inf (REP 118 "no detection within range"): free to max_range.
//  - float -inf (REP 118 "too close to measure"): occupied from the lens, except inside the
//    vehicle's own space (below).
//  - no return (uint16 0, float NaN, a negative float): see NoReturn, after HoleFill.
//  - every pixel's frustum beyond max_range is unknown; outside the field of view, every point
//    farther than fov_free_within (the paper's l, "the near field") from the focal point.
// The vehicle's own space: at the start the vehicle's sphere is where it is, so a ball of
// own_space_radius about the focal point is free wherever the sensor measured nothing (a
// no-return pixel left unfilled, or -inf), applied after the hole rule (a -inf pixel on a hole's
// rim fills it from the lens). A reading inside it is kept: the start is then not free.
// `OccupiedFrom(col, row)` is the depth at which the pixel's occupied-or-unknown part starts,
// always in [0, max_range]; the fast checker and the ground truth both read only it.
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
  // What a no-return pixel that is not a filled hole says about its frustum.
  enum class NoReturn {
    // Free within the near field (the ball of radius fov_free_within, the paper's l, about the
    // focal point: z < max(min_range, l / k)), unknown beyond. The assumption the paper makes
    // for space outside the field of view within l: the vehicle just came through it or saw it.
    kUnknownBeyondNearField,
    kUnknown,         // strict: unknown from min_range (the sensor's blind zone is free)
    kFreeToMaxRange,  // free out to max_range: the sensor's no-returns are far space
  };
  // Sensor holes: no-return pixels in blobs and rims (object edges, dark or shiny surfaces).
  enum class HoleFill {
    kNone,  // every no-return pixel follows NoReturn
    // An 8-connected region of no-return pixels each within ceil(max_hole_width / 2) pixels
    // (8-connected steps) of a pixel that is not no-return (regions up to max_hole_width wide
    // between readings, half that along the image border) is a surface at the nearest depth on
    // its rim: what the hole hides is assumed no nearer than what surrounds it.
    kNearestRim,
  };
  double depth_scale = 0.001;    // m per unit, uint16 images (REP 118: millimetres)
  double min_range = 0.1;        // m; the sensor's minimum range
  double max_range = 10.0;       // m; beyond it everything is unknown
  NoReturn no_return = NoReturn::kUnknownBeyondNearField;
  double fov_free_within = 1.0;  // m; the paper's l, the near field's radius
  HoleFill hole_fill = HoleFill::kNearestRim;
  int max_hole_width = 32;       // pixels, in [1, 4096]
  double own_space_radius = 0;   // m; the vehicle's own space about the focal point, >= 0
};

// What the pixels of one image were, counted once at construction (diagnostics).
struct DepthPixelCounts {
  uint64_t pixels = 0;
  uint64_t readings = 0;                  // finite, positive readings (at any depth)
  uint64_t readings_beyond_max_range = 0; // of those, beyond max_range
  uint64_t readings_below_min_range = 0;  // of those, nearer than min_range
  uint64_t no_detection = 0;              // float +inf
  uint64_t too_close = 0;                 // float -inf
  uint64_t no_return = 0;                 // uint16 0, NaN, negative floats
  uint64_t holes_filled = 0;              // of the no-return pixels, filled as sensor holes
};

class DepthImage {
 public:
  using Vec3 = Eigen::Vector3d;

  // Validate (sizes, intrinsics finite and fx, fy > 0, buffer length = width * height, ranges
  // 0 < min_range < max_range, fov_free_within >= 0, depth_scale > 0, max_hole_width in
  // [1, 4096], own_space_radius >= 0) and convert. Errors name the quantity, e.g. "data has 100
  // pixels; width * height is 19200". O(width * height).
  static Status FromUint16(const CameraIntrinsics& intrinsics, const uint16_t* data, size_t count,
                           const DepthOptions& options, DepthImage* out);
  static Status FromFloat32(const CameraIntrinsics& intrinsics, const float* data, size_t count,
                            const DepthOptions& options, DepthImage* out);

  const CameraIntrinsics& intrinsics() const { return intrinsics_; }
  const DepthOptions& options() const { return options_; }
  // Raises own_space_radius to `radius` (finite, >= 0; a smaller one changes nothing), for callers
  // that learn the vehicle's offset after the image is built. O(width * height).
  void ApplyOwnSpace(double radius);
  const DepthPixelCounts& pixel_counts() const { return counts_; }
  // The radius of the largest ball about the focal point inside the known free space:
  // min(l, max_range, min over pixels of OccupiedFrom * the pixel's shortest ray). A vehicle
  // sphere of radius r about the focal point is in known free space iff r < this.
  double KnownFreeRadius() const { return known_free_radius_; }
  // What bounds KnownFreeRadius: the near field l, max_range, or the nearest pixel's kind.
  enum class PixelKind : uint8_t { kReading, kNoDetection, kTooClose, kNoReturn, kFilledHole };
  enum class KnownFreeBound { kNearField, kMaxRange, kPixel };
  KnownFreeBound known_free_bound() const { return known_free_bound_; }
  // What pixel (col, row) said (a no-return pixel that the hole rule filled is kFilledHole).
  PixelKind kind(int col, int row) const { return kind_[row * intrinsics_.width + col]; }
  // With kPixel: the nearest pixel's kind, column and row.
  PixelKind nearest_pixel_kind() const { return nearest_kind_; }
  int nearest_pixel_col() const { return nearest_col_; }
  int nearest_pixel_row() const { return nearest_row_; }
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
  DepthPixelCounts counts_;
  double known_free_radius_ = 0;
  KnownFreeBound known_free_bound_ = KnownFreeBound::kNearField;
  PixelKind nearest_kind_ = PixelKind::kReading;
  int nearest_col_ = 0, nearest_row_ = 0;
  std::vector<float> occupied_from_;  // row-major
  std::vector<PixelKind> kind_;       // row-major

  // Shared by both pixel types: `reading(i)` is pixel i in metres (NaN: no return; +-inf codes).
  template <typename Reading>
  void Interpret(Reading reading);
  // The own space on the pixels that measured nothing, then KnownFreeRadius.
  void FinishWithOwnSpace();
};

}  // namespace rapidplan
