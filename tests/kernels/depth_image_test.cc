#include "kernels/depth_image.h"
#include "tests/support/status_matchers.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

namespace rapidplan {
namespace {

CameraIntrinsics Intrinsics(int width, int height) {
  CameraIntrinsics k;
  k.width = width;
  k.height = height;
  k.fx = 50;
  k.fy = 40;
  k.cx = 1.25;
  k.cy = 0.75;
  return k;
}

TEST(DepthImageTest, Uint16IsMillimetresByDefault) {
  const std::vector<uint16_t> data = {1500, 2000, 10000, 1};
  DepthImage image;
  ASSERT_OK(DepthImage::FromUint16(Intrinsics(2, 2), data.data(), data.size(), {}, &image));
  EXPECT_FLOAT_EQ(image.OccupiedFrom(0, 0), 1.5f);
  EXPECT_FLOAT_EQ(image.OccupiedFrom(1, 0), 2.0f);
  EXPECT_FLOAT_EQ(image.OccupiedFrom(0, 1), 10.0f);   // exactly max_range: still a return
  EXPECT_FLOAT_EQ(image.OccupiedFrom(1, 1), 0.001f);  // a return closer than min_range is a surface
}

TEST(DepthImageTest, Uint16HonoursTheScale) {
  const std::vector<uint16_t> data = {250};
  DepthOptions options;
  options.depth_scale = 0.01;
  DepthImage image;
  ASSERT_OK(DepthImage::FromUint16(Intrinsics(1, 1), data.data(), 1, options, &image));
  EXPECT_FLOAT_EQ(image.OccupiedFrom(0, 0), 2.5f);
}

TEST(DepthImageTest, DecodedDepthIsNeverRoundedUp) {
  // 0.1 and 2.3 are not floats; the float kept must not start the occupied space behind them.
  const std::vector<float> data = {0.1f, 2.3f};
  const std::vector<uint16_t> raw = {100, 2300};
  DepthImage f, u;
  ASSERT_OK(DepthImage::FromFloat32(Intrinsics(2, 1), data.data(), 2, {}, &f));
  ASSERT_OK(DepthImage::FromUint16(Intrinsics(2, 1), raw.data(), 2, {}, &u));
  EXPECT_LE(static_cast<double>(u.OccupiedFrom(0, 0)), 0.1);
  EXPECT_LE(static_cast<double>(u.OccupiedFrom(1, 0)), 2.3);
  EXPECT_EQ(f.OccupiedFrom(1, 0), 2.3f);
}

// The longest ray of pixel (col, row) in Intrinsics(): |(x / z, y / z, 1)| at its farthest corner.
double LongestRay(int col, int row) {
  const CameraIntrinsics k = Intrinsics(1, 1);
  const double x = std::max(std::abs(col - 0.5 - k.cx), std::abs(col + 0.5 - k.cx)) / k.fx;
  const double y = std::max(std::abs(row - 0.5 - k.cy), std::abs(row + 0.5 - k.cy)) / k.fy;
  return std::sqrt(1 + x * x + y * y);
}

DepthOptions Strict() {
  DepthOptions options;
  options.no_return = DepthOptions::NoReturn::kUnknown;
  options.hole_fill = DepthOptions::HoleFill::kNone;
  return options;
}

// REP 118: NaN, 0 and (not a REP 118 code, but no reading either) negative floats are no return;
// +inf is "nothing within range": free to max_range; -inf is "too close": occupied from the
// lens, outside the vehicle's own space; a reading beyond max_range is free to max_range.
TEST(DepthImageTest, Float32Rep118CodesUnderEachPolicy) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  const std::vector<float> data = {0.0f, nan, -1.0f, inf, 10.5f, -inf, 3.0f, 0.05f};
  DepthOptions options = Strict();
  options.min_range = 0.2;
  options.max_range = 10.0;
  DepthImage strict, free, near_field;
  ASSERT_TRUE(
      DepthImage::FromFloat32(Intrinsics(8, 1), data.data(), data.size(), options, &strict).ok());
  options.no_return = DepthOptions::NoReturn::kFreeToMaxRange;
  ASSERT_TRUE(
      DepthImage::FromFloat32(Intrinsics(8, 1), data.data(), data.size(), options, &free).ok());
  options.no_return = DepthOptions::NoReturn::kUnknownBeyondNearField;
  options.fov_free_within = 1.5;
  ASSERT_TRUE(DepthImage::FromFloat32(Intrinsics(8, 1), data.data(), data.size(), options,
                                      &near_field).ok());
  for (int col = 0; col < 3; ++col) {  // no return
    SCOPED_TRACE(col);
    EXPECT_FLOAT_EQ(strict.OccupiedFrom(col, 0), 0.2f);
    EXPECT_FLOAT_EQ(free.OccupiedFrom(col, 0), 10.0f);
    // Free within l of the focal point on every ray of the pixel: z < l / (longest ray).
    EXPECT_FLOAT_EQ(near_field.OccupiedFrom(col, 0), static_cast<float>(1.5 / LongestRay(col, 0)));
    EXPECT_LE(near_field.OccupiedFrom(col, 0) * LongestRay(col, 0), 1.5);
  }
  for (const DepthImage* image : {&strict, &free, &near_field}) {
    EXPECT_FLOAT_EQ(image->OccupiedFrom(3, 0), 10.0f);  // +inf: free to max_range
    EXPECT_FLOAT_EQ(image->OccupiedFrom(4, 0), 10.0f);  // beyond max_range: free to max_range
    EXPECT_FLOAT_EQ(image->OccupiedFrom(5, 0), 0.0f);   // -inf: from the lens (no own space)
    EXPECT_FLOAT_EQ(image->OccupiedFrom(6, 0), 3.0f);
    EXPECT_FLOAT_EQ(image->OccupiedFrom(7, 0), 0.05f);  // nearer than min_range: a surface
    const DepthPixelCounts& n = image->pixel_counts();
    EXPECT_EQ(n.pixels, 8u);
    EXPECT_EQ(n.no_return, 3u);
    EXPECT_EQ(n.no_detection, 1u);
    EXPECT_EQ(n.too_close, 1u);
    EXPECT_EQ(n.readings, 3u);
    EXPECT_EQ(n.readings_beyond_max_range, 1u);
    EXPECT_EQ(n.readings_below_min_range, 1u);
  }
}

TEST(DepthImageTest, Uint16NoReturnRulesUnderEachPolicy) {
  const std::vector<uint16_t> data = {0, 12000, 5000};  // no return, beyond max range, 5 m
  DepthOptions options = Strict();
  options.min_range = 0.3;
  options.max_range = 8.0;
  DepthImage unknown, free;
  ASSERT_OK(DepthImage::FromUint16(Intrinsics(3, 1), data.data(), 3, options, &unknown));
  options.no_return = DepthOptions::NoReturn::kFreeToMaxRange;
  ASSERT_OK(DepthImage::FromUint16(Intrinsics(3, 1), data.data(), 3, options, &free));
  EXPECT_FLOAT_EQ(unknown.OccupiedFrom(0, 0), 0.3f);
  EXPECT_FLOAT_EQ(unknown.OccupiedFrom(1, 0), 8.0f);
  EXPECT_FLOAT_EQ(free.OccupiedFrom(0, 0), 8.0f);
  EXPECT_FLOAT_EQ(free.OccupiedFrom(1, 0), 8.0f);
  EXPECT_FLOAT_EQ(unknown.OccupiedFrom(2, 0), 5.0f);
  EXPECT_FLOAT_EQ(free.OccupiedFrom(2, 0), 5.0f);
}

// The vehicle's own space: a ball of own_space_radius about the focal point is free wherever
// the sensor measured nothing (no return, -inf); readings inside it are kept.
TEST(DepthImageTest, OwnSpaceFreesWhatTheSensorCouldNotSee) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<float> data = {nan, -std::numeric_limits<float>::infinity(), 0.1f};
  DepthOptions options = Strict();
  options.min_range = 0.1;
  options.own_space_radius = 0.3;
  DepthImage image;
  ASSERT_OK(DepthImage::FromFloat32(Intrinsics(3, 1), data.data(), 3, options, &image));
  EXPECT_FLOAT_EQ(image.OccupiedFrom(0, 0), static_cast<float>(0.3 / LongestRay(0, 0)));
  EXPECT_FLOAT_EQ(image.OccupiedFrom(1, 0), static_cast<float>(0.3 / LongestRay(1, 0)));
  EXPECT_FLOAT_EQ(image.OccupiedFrom(2, 0), 0.1f);
  // The reading at 0.1 m bounds the known free ball (its pixel's shortest ray is the axis).
  EXPECT_EQ(image.known_free_bound(), DepthImage::KnownFreeBound::kPixel);
  EXPECT_EQ(image.nearest_pixel_col(), 2);
  EXPECT_EQ(image.nearest_pixel_kind(), DepthImage::PixelKind::kReading);
  EXPECT_NEAR(image.KnownFreeRadius(), 0.1 * std::sqrt(1 + std::pow(0.25 / 50, 2) + std::pow(0.25 / 40, 2)), 1e-7);
}

// KnownFreeRadius is exactly the distance from the focal point to the nearest occupied or
// unknown point: checked against a brute-force minimum over points of every pixel's square.
TEST(DepthImageTest, KnownFreeRadiusIsTheDistanceToTheNearestOccupiedPoint) {
  std::vector<float> data(20 * 10, 4.0f);
  data[3 * 20 + 17] = 2.0f;  // off axis
  data[9 * 20 + 0] = 2.2f;   // in a corner
  CameraIntrinsics k = Intrinsics(20, 10);
  k.cx = 9.5;
  k.cy = 4.5;
  DepthOptions options = Strict();
  options.fov_free_within = 5;
  DepthImage image;
  ASSERT_OK(DepthImage::FromFloat32(k, data.data(), data.size(), options, &image));
  double nearest = 1e9;
  for (int row = 0; row < 10; ++row) {
    for (int col = 0; col < 20; ++col) {
      for (double du = -0.5; du <= 0.5; du += 0.05) {
        for (double dv = -0.5; dv <= 0.5; dv += 0.05) {
          nearest = std::min(nearest, image.Deproject(col + du, row + dv, image.OccupiedFrom(col, row)).norm());
        }
      }
    }
  }
  EXPECT_LE(image.KnownFreeRadius(), nearest + 1e-12);
  EXPECT_NEAR(image.KnownFreeRadius(), nearest, 1e-6);
  EXPECT_EQ(image.nearest_pixel_col(), 17);
  EXPECT_EQ(image.nearest_pixel_row(), 3);
}

// Sensor holes: a region of no-return pixels no wider than max_hole_width between readings (half
// of it along the image border) becomes a surface at the nearest depth on its rim; wider regions,
// and regions without a rim, keep the no-return rule.
TEST(DepthImageTest, SmallHolesBecomeSurfacesAtTheirRimsNearestDepth) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const int W = 40, H = 20;
  std::vector<float> data(W * H, 5.0f);
  auto fill = [&](int c0, int c1, int r0, int r1, float value) {
    for (int r = r0; r <= r1; ++r) {
      for (int c = c0; c <= c1; ++c) data[r * W + c] = value;
    }
  };
  fill(5, 8, 5, 12, nan);     // a 4-wide hole
  data[4 * W + 6] = 3.0f;     // on its rim: the nearest depth there
  fill(20, 29, 3, 16, nan);   // a 10-wide hole
  fill(0, 1, 0, 19, nan);     // a 2-wide strip along the left border
  fill(36, 39, 0, 19, nan);   // a 4-wide strip along the right border
  DepthOptions options = Strict();
  options.hole_fill = DepthOptions::HoleFill::kNearestRim;
  options.max_hole_width = 6;  // interior holes up to 6 wide, border strips up to 3
  DepthImage image;
  ASSERT_OK(DepthImage::FromFloat32(Intrinsics(W, H), data.data(), data.size(), options, &image));
  EXPECT_FLOAT_EQ(image.OccupiedFrom(6, 8), 3.0f);   // filled at the rim's nearest depth
  EXPECT_FLOAT_EQ(image.OccupiedFrom(24, 9), 0.1f);  // too wide: unknown from min_range
  EXPECT_FLOAT_EQ(image.OccupiedFrom(20, 3), 0.1f);  // the whole region, rim pixels included
  EXPECT_FLOAT_EQ(image.OccupiedFrom(0, 10), 5.0f);  // a border strip within half the width
  EXPECT_FLOAT_EQ(image.OccupiedFrom(39, 10), 0.1f); // wider than half: not filled
  EXPECT_EQ(image.pixel_counts().holes_filled, 4u * 8 + 2 * 20);
  EXPECT_EQ(image.pixel_counts().no_return, 4u * 8 + 10 * 14 + 2 * 20 + 4 * 20);
  options.max_hole_width = 10;
  ASSERT_OK(DepthImage::FromFloat32(Intrinsics(W, H), data.data(), data.size(), options, &image));
  EXPECT_FLOAT_EQ(image.OccupiedFrom(24, 9), 5.0f);
  EXPECT_FLOAT_EQ(image.OccupiedFrom(39, 10), 5.0f);
  // An image of nothing but no-return pixels has no rim: nothing is filled.
  std::vector<float> empty(W * H, nan);
  ASSERT_OK(DepthImage::FromFloat32(Intrinsics(W, H), empty.data(), empty.size(), options, &image));
  EXPECT_EQ(image.pixel_counts().holes_filled, 0u);
  EXPECT_FLOAT_EQ(image.OccupiedFrom(20, 10), 0.1f);
}

// The defaults are the ones docs/depth-semantics.md states and the real frames plan with.
TEST(DepthImageTest, DefaultsAreTheNearFieldAndHolesUpTo32Pixels) {
  const DepthOptions d;
  EXPECT_EQ(d.no_return, DepthOptions::NoReturn::kUnknownBeyondNearField);
  EXPECT_EQ(d.hole_fill, DepthOptions::HoleFill::kNearestRim);
  EXPECT_EQ(d.max_hole_width, 32);
  EXPECT_EQ(d.fov_free_within, 1.0);
  EXPECT_EQ(d.own_space_radius, 0.0);
}

TEST(DepthImageTest, RowMajorLayout) {
  const std::vector<float> data = {1, 2, 3, 4, 5, 6};  // 3 wide, 2 high
  DepthImage image;
  ASSERT_OK(DepthImage::FromFloat32(Intrinsics(3, 2), data.data(), 6, {}, &image));
  EXPECT_EQ(image.width(), 3);
  EXPECT_EQ(image.height(), 2);
  EXPECT_FLOAT_EQ(image.OccupiedFrom(2, 0), 3.0f);
  EXPECT_FLOAT_EQ(image.OccupiedFrom(0, 1), 4.0f);
}

struct BadCase {
  const char* what;
  CameraIntrinsics intrinsics;
  size_t count;
  DepthOptions options;
  const char* message_part;
};

TEST(DepthImageTest, ValidationErrorsNameTheQuantity) {
  const CameraIntrinsics good = Intrinsics(4, 3);
  std::vector<BadCase> cases;
  auto add = [&](const char* what, auto edit, size_t count, const char* part) {
    BadCase c{what, good, count, DepthOptions{}, part};
    edit(c);
    cases.push_back(c);
  };
  add(
      "size mismatch", [](BadCase&) {}, 11, "data has 11 pixels; width * height is 12");
  add(
      "zero width", [](BadCase& c) { c.intrinsics.width = 0; }, 0,
      "width: 0 is not a positive size");
  add(
      "negative height", [](BadCase& c) { c.intrinsics.height = -2; }, 12, "height: -2");
  add(
      "NaN fx", [](BadCase& c) { c.intrinsics.fx = std::nan(""); }, 12, "fx: nan");
  add(
      "zero fy", [](BadCase& c) { c.intrinsics.fy = 0; }, 12, "fy: 0");
  add(
      "infinite cx", [](BadCase& c) { c.intrinsics.cx = INFINITY; }, 12, "cx: inf");
  add(
      "min_range >= max_range",
      [](BadCase& c) { c.options.min_range = 5, c.options.max_range = 5; }, 12, "max_range: 5");
  add(
      "zero min_range", [](BadCase& c) { c.options.min_range = 0; }, 12, "min_range: 0");
  add(
      "negative l", [](BadCase& c) { c.options.fov_free_within = -1; }, 12, "fov_free_within: -1");
  add(
      "zero scale", [](BadCase& c) { c.options.depth_scale = 0; }, 12, "depth_scale: 0");
  add(
      "field of view beyond 1e9 m (fuzz: fy = 1.76e-38)",
      [](BadCase& c) { c.intrinsics.fy = 1.76e-38; }, 12, "fy: 1.76e-38 with cy");
  add(
      "field of view beyond 1e9 m, x", [](BadCase& c) { c.intrinsics.fx = 1e-9; }, 12,
      "makes the field of view at max_range");
  add(
      "hole width 0", [](BadCase& c) { c.options.max_hole_width = 0; }, 12, "max_hole_width: 0");
  add(
      "hole width 5000", [](BadCase& c) { c.options.max_hole_width = 5000; }, 12,
      "max_hole_width: 5000 is not in [1, 4096]");
  add(
      "negative own space", [](BadCase& c) { c.options.own_space_radius = -0.1; }, 12,
      "own_space_radius: -0.1");
  add(
      "NaN own space", [](BadCase& c) { c.options.own_space_radius = std::nan(""); }, 12,
      "own_space_radius: nan");
  const std::vector<float> f(12, 1.0f);
  const std::vector<uint16_t> u(12, 1000);
  for (const BadCase& c : cases) {
    SCOPED_TRACE(c.what);
    DepthImage image;
    const Status sf = DepthImage::FromFloat32(c.intrinsics, f.data(), c.count, c.options, &image);
    const Status su = DepthImage::FromUint16(c.intrinsics, u.data(), c.count, c.options, &image);
    for (const Status& s : {sf, su}) {
      EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
      EXPECT_NE(s.message().find(c.message_part), std::string::npos) << s.message();
    }
  }
}

TEST(DepthImageTest, ProjectDeprojectRoundTripWithUnequalFocalLengthsAndOffCentrePrincipalPoint) {
  CameraIntrinsics k;
  k.width = 64;
  k.height = 48;
  k.fx = 41.5;
  k.fy = 57.25;
  k.cx = 20.3;
  k.cy = 30.9;
  const std::vector<float> data(64 * 48, 5.0f);
  DepthImage image;
  ASSERT_OK(DepthImage::FromFloat32(k, data.data(), data.size(), {}, &image));
  // The definition: (u, v) = (fx x / z + cx, fy y / z + cy).
  double u, v;
  image.Project(Eigen::Vector3d(1.0, -0.5, 2.0), &u, &v);
  EXPECT_DOUBLE_EQ(u, 41.5 * 0.5 + 20.3);
  EXPECT_DOUBLE_EQ(v, 57.25 * -0.25 + 30.9);
  for (double uu : {-0.5, 0.0, 13.7, 63.49}) {
    for (double vv : {-0.5, 7.25, 47.49}) {
      for (double z : {0.01, 1.0, 9.5}) {
        const Eigen::Vector3d p = image.Deproject(uu, vv, z);
        EXPECT_DOUBLE_EQ(p.z(), z);
        image.Project(p, &u, &v);
        EXPECT_NEAR(u, uu, 1e-12);
        EXPECT_NEAR(v, vv, 1e-12);
      }
    }
  }
}

}  // namespace
}  // namespace rapidplan
