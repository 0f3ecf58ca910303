#include "kernels/depth_image.h"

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
  ASSERT_TRUE(DepthImage::FromUint16(Intrinsics(2, 2), data.data(), data.size(), {}, &image).ok());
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
  ASSERT_TRUE(DepthImage::FromUint16(Intrinsics(1, 1), data.data(), 1, options, &image).ok());
  EXPECT_FLOAT_EQ(image.OccupiedFrom(0, 0), 2.5f);
}

TEST(DepthImageTest, DecodedDepthIsNeverRoundedUp) {
  // 0.1 and 2.3 are not floats; the float kept must not start the occupied space behind them.
  const std::vector<float> data = {0.1f, 2.3f};
  const std::vector<uint16_t> raw = {100, 2300};
  DepthImage f, u;
  ASSERT_TRUE(DepthImage::FromFloat32(Intrinsics(2, 1), data.data(), 2, {}, &f).ok());
  ASSERT_TRUE(DepthImage::FromUint16(Intrinsics(2, 1), raw.data(), 2, {}, &u).ok());
  EXPECT_LE(static_cast<double>(u.OccupiedFrom(0, 0)), 0.1);
  EXPECT_LE(static_cast<double>(u.OccupiedFrom(1, 0)), 2.3);
  EXPECT_EQ(f.OccupiedFrom(1, 0), 2.3f);
}

TEST(DepthImageTest, Float32NoReturnRulesUnderBothPolicies) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  const std::vector<float> data = {0.0f, nan, inf, 10.5f, -1.0f, 3.0f};
  DepthOptions options;
  options.min_range = 0.2;
  options.max_range = 10.0;
  DepthImage unknown, free;
  ASSERT_TRUE(
      DepthImage::FromFloat32(Intrinsics(6, 1), data.data(), data.size(), options, &unknown).ok());
  options.no_return = DepthOptions::NoReturn::kFreeToMaxRange;
  ASSERT_TRUE(
      DepthImage::FromFloat32(Intrinsics(6, 1), data.data(), data.size(), options, &free).ok());
  for (int col = 0; col < 5; ++col) {
    SCOPED_TRACE(col);
    EXPECT_FLOAT_EQ(unknown.OccupiedFrom(col, 0), 0.2f);
    EXPECT_FLOAT_EQ(free.OccupiedFrom(col, 0), 10.0f);
  }
  EXPECT_FLOAT_EQ(unknown.OccupiedFrom(5, 0), 3.0f);
  EXPECT_FLOAT_EQ(free.OccupiedFrom(5, 0), 3.0f);
}

TEST(DepthImageTest, Uint16NoReturnRulesUnderBothPolicies) {
  const std::vector<uint16_t> data = {0, 12000, 5000};  // no return, beyond max range, 5 m
  DepthOptions options;
  options.min_range = 0.3;
  options.max_range = 8.0;
  DepthImage unknown, free;
  ASSERT_TRUE(DepthImage::FromUint16(Intrinsics(3, 1), data.data(), 3, options, &unknown).ok());
  options.no_return = DepthOptions::NoReturn::kFreeToMaxRange;
  ASSERT_TRUE(DepthImage::FromUint16(Intrinsics(3, 1), data.data(), 3, options, &free).ok());
  EXPECT_FLOAT_EQ(unknown.OccupiedFrom(0, 0), 0.3f);
  EXPECT_FLOAT_EQ(unknown.OccupiedFrom(1, 0), 0.3f);
  EXPECT_FLOAT_EQ(free.OccupiedFrom(0, 0), 8.0f);
  EXPECT_FLOAT_EQ(free.OccupiedFrom(1, 0), 8.0f);
  EXPECT_FLOAT_EQ(unknown.OccupiedFrom(2, 0), 5.0f);
  EXPECT_FLOAT_EQ(free.OccupiedFrom(2, 0), 5.0f);
}

TEST(DepthImageTest, RowMajorLayout) {
  const std::vector<float> data = {1, 2, 3, 4, 5, 6};  // 3 wide, 2 high
  DepthImage image;
  ASSERT_TRUE(DepthImage::FromFloat32(Intrinsics(3, 2), data.data(), 6, {}, &image).ok());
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
  ASSERT_TRUE(DepthImage::FromFloat32(k, data.data(), data.size(), {}, &image).ok());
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
