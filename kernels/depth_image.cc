#include "kernels/depth_image.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "kernels/text.h"

namespace rapidplan {
namespace {

Status Validate(const CameraIntrinsics& k, size_t count, const DepthOptions& o) {
  if (k.width <= 0) {
    return Status::InvalidArgument("width: " + std::to_string(k.width) + " is not a positive size");
  }
  if (k.height <= 0) {
    return Status::InvalidArgument("height: " + std::to_string(k.height) +
                                   " is not a positive size");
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
      return Status::InvalidArgument(std::string(f.name) + ": " + FormatG(f.value) +
                                     " is not a positive finite focal length");
    }
  }
  const struct {
    const char* name;
    double value;
  } centre[] = {{"cx", k.cx}, {"cy", k.cy}};
  for (const auto& c : centre) {
    if (!std::isfinite(c.value)) {
      return Status::InvalidArgument(std::string(c.name) + ": " + FormatG(c.value) +
                                     " is not finite");
    }
  }
  if (!(std::isfinite(o.depth_scale) && o.depth_scale > 0)) {
    return Status::InvalidArgument("depth_scale: " + FormatG(o.depth_scale) +
                                   " is not positive and finite");
  }
  if (!(std::isfinite(o.min_range) && o.min_range > 0)) {
    return Status::InvalidArgument("min_range: " + FormatG(o.min_range) +
                                   " is not positive and finite");
  }
  if (!(std::isfinite(o.max_range) && o.max_range > o.min_range)) {
    return Status::InvalidArgument("max_range: " + FormatG(o.max_range) +
                                   " must be finite and greater than min_range (" +
                                   FormatG(o.min_range) + ")");
  }
  if (!(std::isfinite(o.fov_free_within) && o.fov_free_within >= 0)) {
    return Status::InvalidArgument("fov_free_within: " + FormatG(o.fov_free_within) +
                                   " is not non-negative and finite");
  }
  if (o.hole_fill == DepthOptions::HoleFill::kNearestRim &&
      !(o.max_hole_width >= 1 && o.max_hole_width <= 4096)) {
    return Status::InvalidArgument("max_hole_width: " + std::to_string(o.max_hole_width) +
                                   " is not in [1, 4096] pixels");
  }
  if (!(std::isfinite(o.own_space_radius) && o.own_space_radius >= 0)) {
    return Status::InvalidArgument("own_space_radius: " + FormatG(o.own_space_radius) +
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
      return Status::InvalidArgument(std::string(a.focal_name) + ": " + FormatG(a.focal) +
                                     " with " + a.centre_name + " " + FormatG(a.centre) +
                                     " makes the field of view at max_range " + FormatG(extent) +
                                     " m wide, beyond " + FormatG(kMaxFieldOfViewExtent) +
                                     " m (intrinsics too wide for the image size)");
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

// Per column (row), the largest and smallest squared ray slope (x / z)^2 over the pixel's
// extent [col - 0.5, col + 0.5]: k^2 = 1 + slope_x^2 + slope_y^2 is separable.
void SquaredSlopes(int size, double focal, double centre, std::vector<double>* most,
                   std::vector<double>* least) {
  most->resize(size);
  least->resize(size);
  for (int i = 0; i < size; ++i) {
    const double lo = (i - 0.5 - centre) / focal, hi = (i + 0.5 - centre) / focal;
    (*most)[i] = std::max(lo * lo, hi * hi);
    (*least)[i] = lo <= 0 && hi >= 0 ? 0.0 : std::min(lo * lo, hi * hi);
  }
}

// kNearestRim: fills each qualifying region of no-return pixels (marked by `hole`, whose
// occupied_from entries are not yet set) with the least occupied_from on its rim, and unmarks
// it; returns how many pixels it filled. Regions are maximal, so no region's rim touches another
// region: filling one leaves the others' rims as they were. Chessboard distance to the nearest pixel that is not a hole, by the
// two-pass chamfer transform; then one flood fill per region.
uint64_t FillHoles(int width, int height, int max_width, std::vector<uint8_t>* hole_mask,
                   std::vector<float>* occupied_from) {
  std::vector<uint8_t>& hole = *hole_mask;  // 1: a hole pixel; 2: one already flooded
  const size_t n = static_cast<size_t>(width) * height;
  // Distances saturate: only whether they exceed the reach (<= 2048) matters.
  constexpr uint16_t kFar = std::numeric_limits<uint16_t>::max();
  auto step = [](uint16_t d) { return static_cast<uint16_t>(d == kFar ? kFar : d + 1); };
  std::vector<uint16_t> distance(n);
  for (int row = 0; row < height; ++row) {
    for (int col = 0; col < width; ++col) {
      const size_t i = static_cast<size_t>(row) * width + col;
      if (!hole[i]) {
        distance[i] = 0;
        continue;
      }
      uint16_t d = kFar;
      if (col > 0) d = std::min(d, step(distance[i - 1]));
      if (row > 0) {
        const size_t up = i - width;
        d = std::min(d, step(distance[up]));
        if (col > 0) d = std::min(d, step(distance[up - 1]));
        if (col + 1 < width) d = std::min(d, step(distance[up + 1]));
      }
      distance[i] = d;
    }
  }
  for (int row = height - 1; row >= 0; --row) {
    for (int col = width - 1; col >= 0; --col) {
      const size_t i = static_cast<size_t>(row) * width + col;
      if (!hole[i]) continue;
      uint16_t d = distance[i];
      if (col + 1 < width) d = std::min(d, step(distance[i + 1]));
      if (row + 1 < height) {
        const size_t down = i + width;
        d = std::min(d, step(distance[down]));
        if (col > 0) d = std::min(d, step(distance[down - 1]));
        if (col + 1 < width) d = std::min(d, step(distance[down + 1]));
      }
      distance[i] = d;
    }
  }
  const uint32_t reach = static_cast<uint32_t>((max_width + 1) / 2);
  std::vector<uint32_t> region, stack;
  uint64_t filled = 0;
  for (size_t seed = 0; seed < n; ++seed) {
    if (hole[seed] != 1) continue;
    region.clear();
    stack.assign(1, static_cast<uint32_t>(seed));
    hole[seed] = 2;
    uint32_t farthest = 0;
    float rim = std::numeric_limits<float>::infinity();
    while (!stack.empty()) {
      const size_t i = stack.back();
      stack.pop_back();
      region.push_back(static_cast<uint32_t>(i));
      farthest = std::max<uint32_t>(farthest, distance[i]);
      const int row = static_cast<int>(i / width), col = static_cast<int>(i % width);
      for (int dr = -1; dr <= 1; ++dr) {
        const int r = row + dr;
        if (r < 0 || r >= height) continue;
        for (int dc = -1; dc <= 1; ++dc) {
          const int c = col + dc;
          if ((dr == 0 && dc == 0) || c < 0 || c >= width) continue;
          const size_t j = static_cast<size_t>(r) * width + c;
          if (!hole[j]) {
            rim = std::min(rim, (*occupied_from)[j]);
          } else if (hole[j] == 1) {
            hole[j] = 2;
            stack.push_back(static_cast<uint32_t>(j));
          }
        }
      }
    }
    if (farthest > reach || !std::isfinite(rim)) continue;
    for (uint32_t i : region) {
      (*occupied_from)[i] = rim;
      hole[i] = 0;
    }
    filled += region.size();
  }
  for (uint8_t& h : hole) h = h ? 1 : 0;  // the regions left unfilled
  return filled;
}

}  // namespace

template <typename Reading>
void DepthImage::Interpret(Reading reading) {
  const CameraIntrinsics& k = intrinsics_;
  const DepthOptions& o = options_;
  const size_t n = static_cast<size_t>(k.width) * k.height;
  occupied_from_.assign(n, 0.0f);
  counts_ = DepthPixelCounts();
  counts_.pixels = n;
  std::vector<double> most_x, least_x, most_y, least_y;
  SquaredSlopes(k.width, k.fx, k.cx, &most_x, &least_x);
  SquaredSlopes(k.height, k.fy, k.cy, &most_y, &least_y);
  auto longest_ray = [&](int col, int row) { return std::sqrt(1 + most_x[col] + most_y[row]); };

  std::vector<uint8_t> no_return(n, 0);
  kind_.assign(n, PixelKind::kReading);
  std::vector<PixelKind>& kind = kind_;
  for (int row = 0, i = 0; row < k.height; ++row) {
    for (int col = 0; col < k.width; ++col, ++i) {
      const double d = reading(i);
      double from;
      if (std::isnan(d) || d == 0 || (std::isfinite(d) && d < 0)) {
        no_return[i] = 1;
        kind[i] = PixelKind::kNoReturn;
        ++counts_.no_return;
        continue;
      } else if (d == std::numeric_limits<double>::infinity()) {
        ++counts_.no_detection;
        kind[i] = PixelKind::kNoDetection;
        from = o.max_range;
      } else if (d == -std::numeric_limits<double>::infinity()) {
        ++counts_.too_close;
        kind[i] = PixelKind::kTooClose;
        from = 0;
      } else {
        ++counts_.readings;
        counts_.readings_beyond_max_range += d > o.max_range;
        counts_.readings_below_min_range += d < o.min_range;
        from = d;
      }
      occupied_from_[i] = FloatNotAbove(std::min(from, o.max_range));
    }
  }
  if (counts_.no_return > 0 && counts_.no_return < n &&
      o.hole_fill == DepthOptions::HoleFill::kNearestRim) {
    counts_.holes_filled =
        FillHoles(k.width, k.height, o.max_hole_width, &no_return, &occupied_from_);
    for (size_t i = 0; i < n; ++i) {
      if (kind[i] == PixelKind::kNoReturn && !no_return[i]) kind[i] = PixelKind::kFilledHole;
    }
  }
  if (counts_.no_return > counts_.holes_filled) {
    for (int row = 0, i = 0; row < k.height; ++row) {
      for (int col = 0; col < k.width; ++col, ++i) {
        if (!no_return[i]) continue;
        double from = o.max_range;
        if (o.no_return != DepthOptions::NoReturn::kFreeToMaxRange) {
          from = o.min_range;
          if (o.no_return == DepthOptions::NoReturn::kUnknownBeyondNearField) {
            from = std::max(from, o.fov_free_within / longest_ray(col, row));
          }
        }
        occupied_from_[i] = FloatNotAbove(std::min(from, o.max_range));
      }
    }
  }
  FinishWithOwnSpace();
}

void DepthImage::ApplyOwnSpace(double radius) {
  if (!(radius > options_.own_space_radius) || !std::isfinite(radius)) return;
  options_.own_space_radius = radius;
  FinishWithOwnSpace();
}

void DepthImage::FinishWithOwnSpace() {
  const CameraIntrinsics& k = intrinsics_;
  const DepthOptions& o = options_;
  std::vector<double> most_x, least_x, most_y, least_y;
  SquaredSlopes(k.width, k.fx, k.cx, &most_x, &least_x);
  SquaredSlopes(k.height, k.fy, k.cy, &most_y, &least_y);
  const std::vector<PixelKind>& kind = kind_;
  if (o.own_space_radius > 0) {
    for (int row = 0, i = 0; row < k.height; ++row) {
      for (int col = 0; col < k.width; ++col, ++i) {
        if (kind[i] != PixelKind::kNoReturn && kind[i] != PixelKind::kTooClose) continue;
        const double own = o.own_space_radius / std::sqrt(1 + most_x[col] + most_y[row]);
        occupied_from_[i] =
            std::max(occupied_from_[i], FloatNotAbove(std::min(own, o.max_range)));
      }
    }
  }
  // The nearest occupied-or-unknown point of pixel j is at depth D_j on its shortest ray.
  double nearest_squared = std::numeric_limits<double>::infinity();
  int nearest = 0;
  for (int row = 0, i = 0; row < k.height; ++row) {
    for (int col = 0; col < k.width; ++col, ++i) {
      const double d = occupied_from_[i];
      const double squared = d * d * (1 + least_x[col] + least_y[row]);
      if (squared < nearest_squared) {
        nearest_squared = squared;
        nearest = i;
      }
    }
  }
  nearest_col_ = nearest % k.width;
  nearest_row_ = nearest / k.width;
  nearest_kind_ = kind[nearest];
  const double nearest_pixel = std::sqrt(nearest_squared);
  known_free_radius_ = std::min({o.fov_free_within, o.max_range, nearest_pixel});
  known_free_bound_ = known_free_radius_ == nearest_pixel ? KnownFreeBound::kPixel
                      : known_free_radius_ == o.fov_free_within ? KnownFreeBound::kNearField
                                                                : KnownFreeBound::kMaxRange;
}

Status DepthImage::FromUint16(const CameraIntrinsics& intrinsics, const uint16_t* data,
                              size_t count, const DepthOptions& options, DepthImage* out) {
  const Status status = Validate(intrinsics, count, options);
  if (!status.ok()) return status;
  out->intrinsics_ = intrinsics;
  out->options_ = options;
  // A raw 0 is the REP 118 "no return" code, not a surface at the lens.
  out->Interpret([&](size_t i) {
    return data[i] == 0 ? std::numeric_limits<double>::quiet_NaN() : data[i] * options.depth_scale;
  });
  return Status::Ok();
}

Status DepthImage::FromFloat32(const CameraIntrinsics& intrinsics, const float* data, size_t count,
                               const DepthOptions& options, DepthImage* out) {
  const Status status = Validate(intrinsics, count, options);
  if (!status.ok()) return status;
  out->intrinsics_ = intrinsics;
  out->options_ = options;
  out->Interpret([&](size_t i) { return static_cast<double>(data[i]); });
  return Status::Ok();
}

void DepthImage::Project(const Vec3& p_C, double* u, double* v) const {
  *u = intrinsics_.fx * p_C.x() / p_C.z() + intrinsics_.cx;
  *v = intrinsics_.fy * p_C.y() / p_C.z() + intrinsics_.cy;
}

}  // namespace rapidplan
