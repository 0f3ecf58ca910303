#include "kernels/depth_image.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

namespace rapidplan {
namespace {

std::string Format(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

Status Validate(const CameraIntrinsics& k, size_t count, const DepthOptions& o) {
  if (k.width <= 0)
    return Status::InvalidArgument("width: " + Format(k.width) + " is not a positive size");
  if (k.height <= 0) {
    return Status::InvalidArgument("height: " + Format(k.height) + " is not a positive size");
  }
  const uint64_t pixels = static_cast<uint64_t>(k.width) * static_cast<uint64_t>(k.height);
  if (count != pixels) {
    return Status::InvalidArgument("data has " + std::to_string(count) +
                                   " pixels; width * height is " + std::to_string(pixels));
  }
  const struct {
    const char* name;
    double value;
  } focal[] = {{"fx", k.fx}, {"fy", k.fy}};
  for (const auto& f : focal) {
    if (!(std::isfinite(f.value) && f.value > 0)) {
      return Status::InvalidArgument(std::string(f.name) + ": " + Format(f.value) +
                                     " is not a positive finite focal length");
    }
  }
  const struct {
    const char* name;
    double value;
  } centre[] = {{"cx", k.cx}, {"cy", k.cy}};
  for (const auto& c : centre) {
    if (!std::isfinite(c.value)) {
      return Status::InvalidArgument(std::string(c.name) + ": " + Format(c.value) +
                                     " is not finite");
    }
  }
  if (!(std::isfinite(o.depth_scale) && o.depth_scale > 0)) {
    return Status::InvalidArgument("depth_scale: " + Format(o.depth_scale) +
                                   " is not positive and finite");
  }
  if (!(std::isfinite(o.min_range) && o.min_range > 0)) {
    return Status::InvalidArgument("min_range: " + Format(o.min_range) +
                                   " is not positive and finite");
  }
  if (!(std::isfinite(o.max_range) && o.max_range > o.min_range)) {
    return Status::InvalidArgument("max_range: " + Format(o.max_range) +
                                   " must be finite and greater than min_range (" +
                                   Format(o.min_range) + ")");
  }
  if (!(std::isfinite(o.fov_free_within) && o.fov_free_within >= 0)) {
    return Status::InvalidArgument("fov_free_within: " + Format(o.fov_free_within) +
                                   " is not non-negative and finite");
  }
  // The field of view at max_range must stay within kMaxFieldOfViewExtent of the axis: the
  // ground truth builds it as geometry, and no real camera comes near (a focal length of a few
  // 1e-38 pixels does).
  const struct {
    const char* focal_name;
    const char* centre_name;
    double focal, centre;
    int size;
  } axes[] = {{"fx", "cx", k.fx, k.cx, k.width}, {"fy", "cy", k.fy, k.cy, k.height}};
  for (const auto& a : axes) {
    const double extent =
        std::max(std::abs(-0.5 - a.centre), std::abs(a.size - 0.5 - a.centre)) / a.focal *
        o.max_range;
    if (!(extent <= kMaxFieldOfViewExtent)) {
      return Status::InvalidArgument(
          std::string(a.focal_name) + ": " + Format(a.focal) + " with " + a.centre_name + " " +
          Format(a.centre) + " makes the field of view at max_range " + Format(extent) +
          " m wide, beyond " + Format(kMaxFieldOfViewExtent) + " m (intrinsics too wide for the "
          "image size)");
    }
  }
  return Status::Ok();
}

// The float nearest to `depth` from below: rounding a depth up would start the occupied space
// behind the surface the sensor saw.
float FloatNotAbove(double depth) {
  float f = static_cast<float>(depth);
  if (static_cast<double>(f) > depth) f = std::nextafter(f, 0.0f);
  return f;
}

// OccupiedFrom for one decoded depth (metres; NaN for "no return").
float OccupiedFromDepth(double depth, const DepthOptions& o) {
  const bool valid = std::isfinite(depth) && depth > 0 && depth <= o.max_range;
  if (valid) return FloatNotAbove(depth);
  return FloatNotAbove(o.no_return == DepthOptions::NoReturn::kUnknown ? o.min_range : o.max_range);
}

}  // namespace

Status DepthImage::FromUint16(const CameraIntrinsics& intrinsics, const uint16_t* data,
                              size_t count, const DepthOptions& options, DepthImage* out) {
  const Status status = Validate(intrinsics, count, options);
  if (!status.ok()) return status;
  out->intrinsics_ = intrinsics;
  out->options_ = options;
  out->occupied_from_.resize(count);
  for (size_t i = 0; i < count; ++i) {
    // A raw 0 is the REP 118 "no return" code, not a surface at the lens.
    const double depth =
        data[i] == 0 ? std::numeric_limits<double>::quiet_NaN() : data[i] * options.depth_scale;
    out->occupied_from_[i] = OccupiedFromDepth(depth, options);
  }
  return Status::Ok();
}

Status DepthImage::FromFloat32(const CameraIntrinsics& intrinsics, const float* data, size_t count,
                               const DepthOptions& options, DepthImage* out) {
  const Status status = Validate(intrinsics, count, options);
  if (!status.ok()) return status;
  out->intrinsics_ = intrinsics;
  out->options_ = options;
  out->occupied_from_.resize(count);
  for (size_t i = 0; i < count; ++i) out->occupied_from_[i] = OccupiedFromDepth(data[i], options);
  return Status::Ok();
}

void DepthImage::Project(const Vec3& p_C, double* u, double* v) const {
  *u = intrinsics_.fx * p_C.x() / p_C.z() + intrinsics_.cx;
  *v = intrinsics_.fy * p_C.y() / p_C.z() + intrinsics_.cy;
}

}  // namespace rapidplan
