#include "kernels/depth_ground_truth.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "kernels/conservative_advancement.h"
#include "kernels/random.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

constexpr double kTolerance = 1e-6;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// A centred 64 x 48 camera, about 77 x 62 degrees.
CameraIntrinsics SmallCamera() { return CameraIntrinsics{64, 48, 40, 40, 31.5, 23.5}; }

DepthImage MakeImage(const CameraIntrinsics& in, const std::vector<float>& metres,
                     const DepthOptions& options) {
  DepthImage image;
  const Status s = DepthImage::FromFloat32(in, metres.data(), metres.size(), options, &image);
  EXPECT_OK(s);
  return image;
}

std::unique_ptr<DepthGroundTruth> MakeTruth(const DepthImage& image) {
  std::unique_ptr<DepthGroundTruth> truth;
  const Status s = DepthGroundTruth::Create(image, &truth);
  EXPECT_OK(s);
  return truth;
}

// Fills columns [col0, col1] x rows [row0, row1] with `depth`.
void FillBlock(const CameraIntrinsics& in, int col0, int col1, int row0, int row1, float depth,
               std::vector<float>* metres) {
  for (int row = std::max(0, row0); row <= std::min(in.height - 1, row1); ++row) {
    for (int col = std::max(0, col0); col <= std::min(in.width - 1, col1); ++col) {
      (*metres)[static_cast<size_t>(row) * in.width + col] = depth;
    }
  }
}

Trajectory StraightLine(const Vec3& start, const Vec3& end, double duration) {
  Trajectory traj;
  traj.initial.position = start;
  traj.initial.velocity = (end - start) / duration;
  traj.duration = duration;
  return traj;
}

// ---------------------------------------------------------------------------------------------
// The brute force: distances computed from the definition of occupied-or-unknown space in
// kernels/depth_image.h, pixel by pixel, with none of the geometry the ground truth builds (no
// merged patches, no walls, no closed-form field-of-view pieces).

double SegmentDistance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double ll = ab.squaredNorm();
  const double s = ll > 0 ? std::clamp((p - a).dot(ab) / ll, 0.0, 1.0) : 0.0;
  return (p - a - s * ab).norm();
}

// Distance from p to a convex planar polygon given by its vertices in order (repeats allowed).
double PolygonDistance(const Vec3& p, const Vec3* v, int n) {
  Vec3 normal = Vec3::Zero();
  for (int i = 0; i < n; ++i) normal += v[i].cross(v[(i + 1) % n]);
  double best = kInf;
  for (int i = 0; i < n; ++i) best = std::min(best, SegmentDistance(p, v[i], v[(i + 1) % n]));
  if (normal.norm() < 1e-300) return best;
  normal.normalize();
  const double height = normal.dot(p - v[0]);
  const Vec3 q = p - height * normal;
  for (int i = 0; i < n; ++i) {
    if ((v[(i + 1) % n] - v[i]).cross(q - v[i]).dot(normal) < 0) return best;
  }
  return std::abs(height);
}

// Minimises a function of s in [0, 1] that is unimodal up to plateaus: coarse samples, then golden
// section between the best sample's neighbours.
template <typename F>
double MinimiseOnUnitInterval(const F& f) {
  constexpr int kSamples = 200;
  int best = 0;
  double best_value = kInf;
  for (int i = 0; i <= kSamples; ++i) {
    const double value = f(static_cast<double>(i) / kSamples);
    if (value < best_value) best_value = value, best = i;
  }
  double a = std::max(0, best - 1) / static_cast<double>(kSamples);
  double b = std::min(kSamples, best + 1) / static_cast<double>(kSamples);
  const double g = (std::sqrt(5.0) - 1) / 2;
  for (int k = 0; k < 100; ++k) {
    const double x1 = b - g * (b - a), x2 = a + g * (b - a);
    if (f(x1) < f(x2)) {
      b = x2;
    } else {
      a = x1;
    }
  }
  return std::min(best_value, f(0.5 * (a + b)));
}

struct Definition {
  CameraIntrinsics in;
  double max_range, l;
  std::vector<double> depth;  // min(OccupiedFrom, max_range)

  explicit Definition(const DepthImage& image)
      : in(image.intrinsics()),
        max_range(image.options().max_range),
        l(image.options().fov_free_within) {
    for (int row = 0; row < in.height; ++row) {
      for (int col = 0; col < in.width; ++col) {
        depth.push_back(std::min<double>(image.OccupiedFrom(col, row), max_range));
      }
    }
  }

  Vec3 At(double u, double v, double z) const {
    return Vec3((u - in.cx) / in.fx * z, (v - in.cy) / in.fy * z, z);
  }
  double D(int col, int row) const { return depth[static_cast<size_t>(row) * in.width + col]; }

  bool InFov(const Vec3& p, int* col = nullptr, int* row = nullptr) const {
    if (!(p.z() > 0)) return false;
    const double u = in.fx * p.x() / p.z() + in.cx, v = in.fy * p.y() / p.z() + in.cy;
    if (!(u >= -0.5 && u < in.width - 0.5 && v >= -0.5 && v < in.height - 0.5)) return false;
    if (col != nullptr) *col = std::min(in.width - 1, static_cast<int>(std::floor(u + 0.5)));
    if (row != nullptr) *row = std::min(in.height - 1, static_cast<int>(std::floor(v + 0.5)));
    return true;
  }

  bool Free(const Vec3& p) const {
    int col, row;
    if (InFov(p, &col, &row)) return p.z() < D(col, row);
    return p.norm() < l && p.z() < max_range;
  }

  // The image border's corner rays (at z = 1), in order around the image.
  Vec3 Corner(int k) const {
    const double right = in.width - 0.5, bottom = in.height - 0.5;
    const Vec3 corners[4] = {At(-0.5, -0.5, 1), At(right, -0.5, 1), At(right, bottom, 1),
                             At(-0.5, bottom, 1)};
    return corners[k];
  }

  // Distance to the points of the field-of-view planes at distance >= l (beyond) or <= l from
  // the focal point, ray by ray.
  double FovPlanesDistance(const Vec3& p, bool beyond) const {
    double best = kInf;
    for (int k = 0; k < 4; ++k) {
      const Vec3 c1 = Corner(k), c2 = Corner((k + 1) % 4);
      best = std::min(best, MinimiseOnUnitInterval([&](double s) {
        const Vec3 e = ((1 - s) * c1 + s * c2).normalized();
        const double along = beyond ? std::max(p.dot(e), l) : std::clamp(p.dot(e), 0.0, l);
        return (p - along * e).norm();
      }));
    }
    return best;
  }

  static double BoxDistance(const Vec3& p, const Vec3& lo, const Vec3& hi) {
    return (p.cwiseMax(lo).cwiseMin(hi) - p).norm();
  }

  // For p in F: the distance to occupied-or-unknown space, the minimum over every pixel's
  // occupied frustum part (its faces up to max_range), the half-space beyond max_range, the
  // field-of-view planes beyond l and the sphere of radius l outside the field of view.
  double DistanceToOccupied(const Vec3& p) const {
    double best = max_range - p.z();
    if (!InFov(p)) best = std::min(best, l - p.norm());
    best = std::min(best, FovPlanesDistance(p, /*beyond=*/true));
    for (int row = 0; row < in.height; ++row) {
      for (int col = 0; col < in.width; ++col) {
        const double d = D(col, row);
        if (d >= max_range) continue;
        const double us[4] = {col - 0.5, col + 0.5, col + 0.5, col - 0.5};
        const double vs[4] = {row - 0.5, row - 0.5, row + 0.5, row + 0.5};
        Vec3 near[4], far[4];
        Vec3 lo = Vec3::Constant(kInf), hi = -lo;
        for (int k = 0; k < 4; ++k) {
          near[k] = At(us[k], vs[k], d);
          far[k] = At(us[k], vs[k], max_range);
          lo = lo.cwiseMin(near[k]).cwiseMin(far[k]);
          hi = hi.cwiseMax(near[k]).cwiseMax(far[k]);
        }
        if (BoxDistance(p, lo, hi) >= best) continue;
        best = std::min(best, PolygonDistance(p, near, 4));
        for (int k = 0; k < 4; ++k) {
          const Vec3 side[4] = {near[k], near[(k + 1) % 4], far[(k + 1) % 4], far[k]};
          best = std::min(best, PolygonDistance(p, side, 4));
        }
      }
    }
    return best;
  }

  // For p outside F (l <= max_range): the distance to F, the minimum over every pixel's free
  // frustum part (a pyramid from the focal point to its depth) and the ball of radius l outside
  // the field of view (its sphere, and its flat sides on the field-of-view planes).
  double DistanceToFree(const Vec3& p) const {
    double best = kInf;
    if (l > 0) {
      if (!InFov(p)) best = std::max(0.0, p.norm() - l);
      best = std::min(best, FovPlanesDistance(p, /*beyond=*/false));
    }
    const Vec3 origin = Vec3::Zero();
    for (int row = 0; row < in.height; ++row) {
      for (int col = 0; col < in.width; ++col) {
        const double d = D(col, row);
        if (d <= 0) continue;
        const double us[4] = {col - 0.5, col + 0.5, col + 0.5, col - 0.5};
        const double vs[4] = {row - 0.5, row - 0.5, row + 0.5, row + 0.5};
        Vec3 cap[4];
        Vec3 lo = origin, hi = origin;
        for (int k = 0; k < 4; ++k) {
          cap[k] = At(us[k], vs[k], d);
          lo = lo.cwiseMin(cap[k]);
          hi = hi.cwiseMax(cap[k]);
        }
        if (BoxDistance(p, lo, hi) >= best) continue;
        best = std::min(best, PolygonDistance(p, cap, 4));
        for (int k = 0; k < 4; ++k) {
          const Vec3 side[3] = {origin, cap[k], cap[(k + 1) % 4]};
          best = std::min(best, PolygonDistance(p, side, 3));
        }
      }
    }
    return best;
  }

  double SignedDistance(const Vec3& p) const {
    return Free(p) ? DistanceToOccupied(p) : -DistanceToFree(p);
  }
};

// Random test images: a background, blocks nearer than it, no-return holes (0, NaN, +inf, beyond
// max_range).
std::vector<float> RandomBlocks(const CameraIntrinsics& in, Random& rng, int blocks, int holes) {
  std::vector<float> metres(static_cast<size_t>(in.width) * in.height,
                            static_cast<float>(rng.Uniform(3, 8)));
  auto block = [&](float depth) {
    const int col0 = static_cast<int>(rng.Uniform(-2, in.width)), row0 = static_cast<int>(rng.Uniform(-2, in.height));
    const int w = static_cast<int>(rng.Uniform(1, in.width / 3.0)), h = static_cast<int>(rng.Uniform(1, in.height / 3.0));
    FillBlock(in, col0, col0 + w - 1, row0, row0 + h - 1, depth, &metres);
  };
  for (int i = 0; i < blocks; ++i) block(static_cast<float>(rng.Uniform(0.4, 3)));
  const float no_return[4] = {0.0f, kNaN, std::numeric_limits<float>::infinity(), 50.0f};
  for (int i = 0; i < holes; ++i) block(no_return[i % 4]);
  return metres;
}

// Points that probe every piece: near pixel frusta at and around their depth (walls, patches, the
// image border), around the focal point (the l-sphere, inside and outside the field of view) and
// anywhere.
Vec3 DrawProbe(const Definition& def, Random& rng) {
  const double kind = rng.Uniform();
  if (kind < 0.45) {
    const double u = rng.Uniform(-4, def.in.width + 3), v = rng.Uniform(-4, def.in.height + 3);
    const int col = std::clamp(static_cast<int>(std::floor(u + 0.5)), 0, def.in.width - 1);
    const int row = std::clamp(static_cast<int>(std::floor(v + 0.5)), 0, def.in.height - 1);
    const double z = rng.Uniform(0.02, 1.3) * std::max(0.2, def.D(col, row));
    return def.At(u, v, z);
  }
  if (kind < 0.75) {
    const Vec3 direction =
        Vec3(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1)).normalized();
    const double radius = def.l > 0 && rng.Uniform() < 0.5 ? def.l + rng.Uniform(-1e-3, 1e-3)
                                                           : rng.Uniform(0, 2 * def.l + 0.5);
    return radius * direction;
  }
  return Vec3(rng.Uniform(-3, 3), rng.Uniform(-3, 3), rng.Uniform(-1.5, def.max_range + 1));
}

void ExpectMatchesBruteForce(const DepthImage& image, uint64_t seed, int probes) {
  const Definition def(image);
  const auto truth = MakeTruth(image);
  ASSERT_NE(truth, nullptr);
  Random rng(seed);
  int free = 0;
  for (int i = 0; i < probes; ++i) {
    const Vec3 p = DrawProbe(def, rng);
    const double expected = def.SignedDistance(p);
    const double actual = truth->SignedDistance(p);
    ASSERT_EQ(truth->IsKnownFree(p), def.Free(p)) << "p = " << p.transpose();
    ASSERT_NEAR(actual, expected, 1e-7 * (1 + std::abs(expected)))
        << "p = " << p.transpose() << (def.Free(p) ? " (free)" : " (occupied)");
    free += def.Free(p);
  }
  // Both sides were probed.
  EXPECT_GT(free, probes / 10);
  EXPECT_LT(free, probes - probes / 10);
}

// ---------------------------------------------------------------------------------------------
// 1. SignedDistance against the brute force.

TEST(DepthGroundTruthSignedDistance, MatchesBruteForceOnStrips) {
  const CameraIntrinsics in = SmallCamera();
  std::vector<float> metres(64 * 48, 6.0f);
  FillBlock(in, 20, 20, 0, 47, 1.5f, &metres);   // a 1-pixel vertical strip
  FillBlock(in, 0, 63, 30, 33, 2.5f, &metres);   // a horizontal strip across the image
  FillBlock(in, 40, 45, 5, 9, 2.5f, &metres);    // a block at the strip's depth
  DepthOptions options;
  ExpectMatchesBruteForce(MakeImage(in, metres, options), 1, 500);
}

TEST(DepthGroundTruthSignedDistance, MatchesBruteForceWithNoReturnHolesUnknown) {
  const CameraIntrinsics in = SmallCamera();
  for (uint64_t seed = 10; seed < 13; ++seed) {
    Random rng(seed);
    DepthOptions options;
    options.min_range = 0.3;
    options.no_return = DepthOptions::NoReturn::kUnknown;
    ExpectMatchesBruteForce(MakeImage(in, RandomBlocks(in, rng, 5, 4), options), seed, 300);
  }
}

TEST(DepthGroundTruthSignedDistance, MatchesBruteForceWithNoReturnHolesFreeToMaxRange) {
  const CameraIntrinsics in = SmallCamera();
  for (uint64_t seed = 20; seed < 23; ++seed) {
    Random rng(seed);
    DepthOptions options;
    options.max_range = 8;
    options.fov_free_within = 0.5;
    options.no_return = DepthOptions::NoReturn::kFreeToMaxRange;
    ExpectMatchesBruteForce(MakeImage(in, RandomBlocks(in, rng, 5, 4), options), seed, 300);
  }
}

TEST(DepthGroundTruthSignedDistance, MatchesBruteForceWithoutFreeSpaceOutsideTheFieldOfView) {
  const CameraIntrinsics in = SmallCamera();
  Random rng(30);
  DepthOptions options;
  options.fov_free_within = 0;
  ExpectMatchesBruteForce(MakeImage(in, RandomBlocks(in, rng, 6, 2), options), 30, 300);
}

TEST(DepthGroundTruthSignedDistance, MatchesBruteForceWithAnOffCentreCamera) {
  // fx != fy and the principal point off centre: the field-of-view planes are not symmetric.
  const CameraIntrinsics in = CameraIntrinsics{40, 30, 30, 45, 12.25, 20.5};
  Random rng(40);
  DepthOptions options;
  options.fov_free_within = 1.5;
  options.max_range = 6;
  ExpectMatchesBruteForce(MakeImage(in, RandomBlocks(in, rng, 6, 3), options), 40, 300);
}

TEST(DepthGroundTruthSignedDistance, MatchesBruteForceWhenEveryPixelDiffers) {
  // No merging possible: every pixel its own patch and both its walls.
  const CameraIntrinsics in = CameraIntrinsics{16, 12, 10, 10, 7.5, 5.5};
  Random rng(50);
  std::vector<float> metres(16 * 12);
  for (float& d : metres) d = static_cast<float>(rng.Uniform(0.5, 4));
  DepthOptions options;
  ExpectMatchesBruteForce(MakeImage(in, metres, options), 50, 600);
}

TEST(DepthGroundTruthSignedDistance, OutsideTheFieldOfViewNearAndBeyondL) {
  const CameraIntrinsics in = SmallCamera();
  const std::vector<float> metres(64 * 48, 5.0f);
  DepthOptions options;
  options.fov_free_within = 1.0;
  const auto truth = MakeTruth(MakeImage(in, metres, options));
  // Straight behind the camera and to the side (x / z = 2 is outside the 0.8 half-width).
  for (const Vec3& direction : {Vec3(0, 0, -1), Vec3(2, 0, 1).normalized(), Vec3(0, -1, 0)}) {
    EXPECT_NEAR(truth->SignedDistance(0.9 * direction), 0.1, 1e-12);
    EXPECT_NEAR(truth->SignedDistance(1.2 * direction), -0.2, 1e-12);
    EXPECT_TRUE(truth->IsKnownFree((1.0 - 1e-9) * direction));
    EXPECT_FALSE(truth->IsKnownFree((1.0 + 1e-9) * direction));
  }
  // Inside the field of view, near its border plane beyond l: the plane is the nearest unknown.
  const Vec3 p(0.8 * 3 - 0.05, 0, 3);  // the border plane x = 0.8 z, 5 cm in x
  EXPECT_NEAR(truth->SignedDistance(p), 0.05 / std::sqrt(1 + 0.8 * 0.8), 1e-12);
  // At the focal point: l, or the nearest depth.
  EXPECT_NEAR(truth->SignedDistance(Vec3::Zero()), 1.0, 1e-12);
}

TEST(DepthGroundTruthSignedDistance, ExactInFreeSpaceAndNonPositiveOutsideWhenLExceedsMaxRange) {
  // l > max_range: outside the field of view the free ball is cut at z < max_range (see the
  // header); inside free space the distance is still exact.
  const CameraIntrinsics in = SmallCamera();
  Random rng(45);
  DepthOptions options;
  options.max_range = 2.0;
  options.fov_free_within = 3.0;
  const DepthImage image = MakeImage(in, RandomBlocks(in, rng, 5, 2), options);
  const Definition def(image);
  const auto truth = MakeTruth(image);
  for (int i = 0; i < 300; ++i) {
    const Vec3 p = DrawProbe(def, rng);
    ASSERT_EQ(truth->IsKnownFree(p), def.Free(p)) << p.transpose();
    if (def.Free(p)) {
      ASSERT_NEAR(truth->SignedDistance(p), def.DistanceToOccupied(p), 1e-7) << p.transpose();
    } else {
      ASSERT_LE(truth->SignedDistance(p), 0.0) << p.transpose();
    }
  }
}

// ---------------------------------------------------------------------------------------------
// 2. Trajectories.

// A 20 m/s pass across a 1-pixel strip at 1 m (a 2.5 cm wide shadow at 1.2 m depth): COLLIDES.
// Sampling the clearance every 0.1 s (the defect of a public implementation) sees only free
// samples.
TEST(DepthGroundTruthCheck, ThinStripAtHighSpeedCollidesWhereSamplingEvery100MsMissesIt) {
  const CameraIntrinsics in = SmallCamera();
  std::vector<float> metres(64 * 48, 9.0f);
  FillBlock(in, 40, 40, 0, 47, 1.0f, &metres);  // x / z in [0.2, 0.225]
  DepthOptions options;
  const auto truth = MakeTruth(MakeImage(in, metres, options));
  const double radius = 0.01;
  const double z = 3.0;  // the strip's shadow is 7.5 cm wide here, crossed in 3.75 ms
  const Trajectory traj = StraightLine(Vec3(-2.2, 0, z), Vec3(2.2, 0, z), 4.4 / 20);
  int samples = 0;
  bool sampled_contact = false;
  for (double t = 0; t <= traj.duration; t += 0.1, ++samples) {
    sampled_contact |= truth->SignedDistance(traj.Position(t)) - radius <= kTolerance;
  }
  EXPECT_EQ(samples, 3);
  EXPECT_FALSE(sampled_contact);
  const GroundTruthResult r = truth->Check(traj, radius, kTolerance);
  EXPECT_EQ(r.label, CollisionLabel::kCollides);
  // Contact when the sphere reaches the shadow wall u = 39.5, i.e. x = 0.2 z, from the left.
  const double k = 0.2;
  const double x_contact = k * z - radius * std::sqrt(1 + k * k);
  EXPECT_NEAR(r.first_contact_time, (x_contact + 2.2) / 20, 1e-6);
  EXPECT_LE(r.clearance, kTolerance);
  EXPECT_GT(r.clearance, -1e-6);
}

TEST(DepthGroundTruthCheck, ThinPlateAtCloseRangeCollides) {
  // A one-row plate 0.3 m ahead, crossed vertically at 20 m/s just behind it.
  const CameraIntrinsics in = SmallCamera();
  std::vector<float> metres(64 * 48, 9.0f);
  FillBlock(in, 0, 63, 30, 30, 0.3f, &metres);
  DepthOptions options;
  const auto truth = MakeTruth(MakeImage(in, metres, options));
  const Trajectory traj = StraightLine(Vec3(0, -0.5, 0.35), Vec3(0, 0.8, 0.35), 1.3 / 20);
  const GroundTruthResult r = truth->Check(traj, 0.0, kTolerance);
  EXPECT_EQ(r.label, CollisionLabel::kCollides);
  // The plate's shadow starts at v = 29.5, y = 6 / 40 z.
  EXPECT_NEAR(r.first_contact_time, (6.0 / 40 * 0.35 + 0.5) / 20, 1e-6);
}

// The strip of columns 30..33 at 2 m in front of a 9 m background: its front patch spans
// x in [-0.1, 0.1] at z = 2, its right shadow wall is the plane x = z / 20.
class GrazingStrip : public ::testing::Test {
 protected:
  void SetUp() override {
    const CameraIntrinsics in = SmallCamera();
    std::vector<float> metres(64 * 48, 9.0f);
    FillBlock(in, 30, 33, 0, 47, 2.0f, &metres);
    image_ = MakeImage(in, metres, DepthOptions());
    truth_ = MakeTruth(image_);
  }
  DepthImage image_;
  std::unique_ptr<DepthGroundTruth> truth_;
  static constexpr double kRadius = 0.2;
};

TEST_F(GrazingStrip, FrontPatchAtPlusMinus10Microns) {
  for (const double gap : {1e-5, -1e-5}) {
    const double z = 2.0 - kRadius - gap;
    const GroundTruthResult r =
        truth_->Check(StraightLine(Vec3(-0.4, 0.05, z), Vec3(0.4, -0.05, z), 0.8), kRadius, kTolerance);
    if (gap > 0) {
      EXPECT_EQ(r.label, CollisionLabel::kFree);
      EXPECT_NEAR(r.clearance, gap, 1e-9);
      EXPECT_LE(r.clearance_lower_bound, gap);
    } else {
      EXPECT_EQ(r.label, CollisionLabel::kCollides);
      // The sphere reaches the patch's edge x = -0.1 when x = -0.1 - sqrt(r^2 - (r - 1e-5)^2).
      const double reach = std::sqrt(kRadius * kRadius - (kRadius - 1e-5) * (kRadius - 1e-5));
      const double x = -0.1 - reach;
      EXPECT_NEAR(r.first_contact_time, x + 0.4, 2e-4);
    }
  }
}

TEST_F(GrazingStrip, ShadowWallAtPlusMinus10Microns) {
  // Parallel to the wall plane x = z / 20 on its free side, from depth 3 to 4.
  const Vec3 along = Vec3(1.0 / 20, 0, 1).normalized();
  const Vec3 normal = Vec3(1, 0, -1.0 / 20).normalized();  // towards the free side
  for (const double gap : {1e-5, -1e-5}) {
    const Vec3 start = Vec3(3.0 / 20, 0.1, 3) + (kRadius + gap) * normal;
    const GroundTruthResult r =
        truth_->Check(StraightLine(start, start + along, 1.0), kRadius, kTolerance);
    if (gap > 0) {
      EXPECT_EQ(r.label, CollisionLabel::kFree);
      EXPECT_NEAR(r.clearance, gap, 1e-9);
    } else {
      EXPECT_EQ(r.label, CollisionLabel::kCollides);
      EXPECT_EQ(r.first_contact_time, 0.0);
      EXPECT_NEAR(r.clearance, gap, 1e-9);
    }
  }
}

TEST(DepthGroundTruthCheck, LeavingTheFieldOfViewBeyondLCollides) {
  const CameraIntrinsics in = SmallCamera();
  const std::vector<float> metres(64 * 48, 9.0f);
  DepthOptions options;
  options.fov_free_within = 1.0;
  const auto truth = MakeTruth(MakeImage(in, metres, options));
  const double radius = 0.2;
  // Sideways at z = 0.2: out of the field of view at x = 0.16, beyond l - r at |p| = 0.8.
  const GroundTruthResult out = truth->Check(StraightLine(Vec3::Zero(), Vec3(2, 0, 0.2), 1.0), radius, kTolerance);
  EXPECT_EQ(out.label, CollisionLabel::kCollides);
  // |p(t)| = t |(2, 0, 0.2)| reaches 0.8.
  EXPECT_NEAR(out.first_contact_time, 0.8 / std::hypot(2.0, 0.2), 1e-6);
  // Staying within l - r outside the field of view is free.
  const GroundTruthResult within =
      truth->Check(StraightLine(Vec3::Zero(), Vec3(0.5, 0.2, 0.1), 1.0), radius, kTolerance);
  EXPECT_EQ(within.label, CollisionLabel::kFree);
  EXPECT_NEAR(within.clearance, 1.0 - radius - Vec3(0.5, 0.2, 0.1).norm(), 1e-9);
}

TEST(DepthGroundTruthCheck, PassingBehindAnObstacleCollides) {
  // A block at 1.5 m over columns 21..42 (x / z in [-0.275, 0.275]); the path at 2.2 m moves
  // into its shadow from the side.
  const CameraIntrinsics in = SmallCamera();
  std::vector<float> metres(64 * 48, 9.0f);
  FillBlock(in, 21, 42, 10, 37, 1.5f, &metres);
  const auto truth = MakeTruth(MakeImage(in, metres, DepthOptions()));
  const double radius = 0.05, z = 2.2, k = 11.0 / 40;
  const GroundTruthResult r =
      truth->Check(StraightLine(Vec3(0.9, 0, z), Vec3(0, 0, z), 1.0), radius, kTolerance);
  EXPECT_EQ(r.label, CollisionLabel::kCollides);
  // Contact with the shadow wall x = k z at distance r, moving at 0.9 m/s.
  const double x_contact = k * z + radius * std::sqrt(1 + k * k);
  EXPECT_NEAR(r.first_contact_time, (0.9 - x_contact) / 0.9, 1e-6);
}

TEST(DepthGroundTruthCheck, StayingInFrontOfEverythingIsFreeWithTheBruteForceClearance) {
  const CameraIntrinsics in = SmallCamera();
  Random rng(60);
  std::vector<float> metres = RandomBlocks(in, rng, 6, 0);
  FillBlock(in, 0, 63, 0, 47, 4.0f, &metres);
  FillBlock(in, 26, 37, 18, 29, 2.0f, &metres);
  FillBlock(in, 36, 40, 20, 22, 1.4f, &metres);
  const DepthImage image = MakeImage(in, metres, DepthOptions());
  const auto truth = MakeTruth(image);
  const Definition def(image);
  const double radius = 0.2;
  const VehicleState start{Vec3::Zero(), Vec3(0.3, 0, 1.5), Vec3(0, 1, 0)};
  const Trajectory traj = MinJerkTrajectory(start, EndState::AtRest(Vec3(0.25, 0.05, 1.0)), 1.5);
  const GroundTruthResult r = truth->Check(traj, radius, kTolerance);
  ASSERT_EQ(r.label, CollisionLabel::kFree);
  double brute_min = kInf;
  for (int i = 0; i <= 600; ++i) {
    brute_min = std::min(brute_min, def.SignedDistance(traj.Position(traj.duration * i / 600)) - radius);
  }
  EXPECT_GT(brute_min, 0.05);  // a real margin, not a graze
  EXPECT_LE(r.clearance_lower_bound, brute_min + 1e-9);
  EXPECT_NEAR(r.clearance, brute_min, 0.01 * brute_min + 1e-6);
}

// The section 6.4 distribution on a small image, against dense brute-force samples: a FREE answer
// has no sample in contact and its certified lower bound is below every sample; a COLLIDES answer
// is in contact at first_contact_time and no sample before it is.
TEST(DepthGroundTruthCheck, RandomTrajectoriesAgreeWithDenseBruteForceSamples) {
  const CameraIntrinsics in = CameraIntrinsics{64, 48, 38.66, 38.66, 31.5, 23.5};
  Random rng(90);
  DepthOptions options;
  options.min_range = 0.5;
  std::vector<float> metres(64 * 48, 9.99f);
  FillBlock(in, 10, 14, 0, 47, 2.0f, &metres);
  FillBlock(in, 0, 63, 30, 32, 2.5f, &metres);
  FillBlock(in, 40, 44, 8, 12, 0.0f, &metres);  // a no-return hole
  const DepthImage image = MakeImage(in, metres, options);
  const Definition def(image);
  const auto truth = MakeTruth(image);
  const double radius = 0.15;
  int free = 0, collides = 0;
  for (int i = 0; i < 100; ++i) {
    const VehicleState initial{Vec3::Zero(),
                               Vec3(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(0, 4)),
                               Vec3(0, rng.Uniform(-5, 5), 0)};
    const double depth = rng.Uniform(1.5, 3);
    const Vec3 end((rng.Uniform(-0.5, in.width - 0.5) - in.cx) / in.fx * depth,
                   (rng.Uniform(-0.5, in.height - 0.5) - in.cy) / in.fy * depth, depth);
    const Trajectory traj = MinJerkTrajectory(initial, EndState::AtRest(end), rng.Uniform(2, 3));
    const GroundTruthResult r = truth->Check(traj, radius, kTolerance);
    const double horizon = r.label == CollisionLabel::kFree ? traj.duration : r.first_contact_time;
    for (int k = 0; k <= 150; ++k) {
      const double t = horizon * k / 150;
      const double c = def.SignedDistance(traj.Position(t)) - radius;
      if (r.label == CollisionLabel::kFree) {
        ASSERT_GE(c, r.clearance_lower_bound - 1e-9) << "trajectory " << i << " t = " << t;
      } else if (t < horizon) {
        ASSERT_GT(c, 0.0) << "trajectory " << i << " t = " << t;
      }
    }
    if (r.label == CollisionLabel::kFree) {
      ++free;
      EXPECT_GT(r.clearance_lower_bound, 0.0);
    } else {
      ++collides;
      EXPECT_LE(def.SignedDistance(traj.Position(r.first_contact_time)) - radius, kTolerance + 1e-9);
    }
  }
  std::printf("[ labels ] %d FREE, %d COLLIDES\n", free, collides);
  EXPECT_GT(free, 10);
  EXPECT_GT(collides, 10);
}

TEST(DepthGroundTruthCheck, RejectsInvalidInputAndHonoursTheQueryBudget) {
  const CameraIntrinsics in = SmallCamera();
  const auto truth = MakeTruth(MakeImage(in, std::vector<float>(64 * 48, 5.0f), DepthOptions()));
  Trajectory traj = StraightLine(Vec3::Zero(), Vec3(0, 0, 2), 1.0);
  traj.alpha.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(truth->Check(traj, 0.1, kTolerance).invalid_input);
  EXPECT_TRUE(truth->Check(StraightLine(Vec3::Zero(), Vec3(0, 0, 2), 1.0), -1, kTolerance).invalid_input);
  const GroundTruthResult r =
      truth->Check(StraightLine(Vec3::Zero(), Vec3(0, 0, 2), 1.0), 0.1, kTolerance, 3);
  EXPECT_EQ(r.label, CollisionLabel::kCollides);
  EXPECT_TRUE(r.query_limit_reached);
  EXPECT_EQ(r.queries, 3);
}

// A path from the focal point 1.5e-6 rad off the shadow wall x = 0 (near pixels on the left at
// 1 m, far ones on the right at 8 m): its clearance grows from 1.5 um at z = 1 to 9 um at z = 6,
// so conservative advancement needs ~10^6 queries, the longest item the default budget allows.
struct GrazingShadowWall {
  GrazingShadowWall() {
    std::vector<float> metres(64 * 48, 8.0f);
    FillBlock(in, 0, 31, 0, 47, 1.0f, &metres);  // the plane u = 31.5 = cx is x = 0
    truth = MakeTruth(MakeImage(in, metres, DepthOptions()));
    path = StraightLine(Vec3::Zero(), Vec3(6 * 1.5e-6, 0, 6), 1.0);
  }
  CameraIntrinsics in = SmallCamera();
  std::unique_ptr<DepthGroundTruth> truth;
  Trajectory path;
};

// `stop` is asked every kStopPollQueries queries inside one item, and ends it as a spent budget.
TEST(DepthGroundTruthCheck, StopEndsALongCheckAtTheNextPoll) {
  const GrazingShadowWall scene;
  const GroundTruthResult full = scene.truth->Check(scene.path, 0.0, kTolerance, 100000);
  EXPECT_TRUE(full.query_limit_reached);
  EXPECT_EQ(full.queries, 100000);
  int polls = 0;
  const std::function<bool()> stop = [&polls] { return ++polls >= 3; };
  const GroundTruthResult stopped =
      scene.truth->Check(scene.path, 0.0, kTolerance, kGroundTruthMaxQueries, &stop);
  EXPECT_TRUE(stopped.query_limit_reached);
  EXPECT_EQ(stopped.label, CollisionLabel::kCollides);  // what a spent budget answers
  EXPECT_EQ(polls, 3);
  EXPECT_EQ(stopped.queries, 3 * kStopPollQueries);
  // Not stopped, the same item answers the same: the stop only ends it sooner.
  const std::function<bool()> never = [] { return false; };
  const GroundTruthResult unstopped = scene.truth->Check(scene.path, 0.0, kTolerance, 100000, &never);
  EXPECT_EQ(unstopped.queries, full.queries);
  EXPECT_EQ(unstopped.label, full.label);
}

TEST(DepthGroundTruthCreate, RejectsAnEmptyImage) {
  std::unique_ptr<DepthGroundTruth> truth;
  const Status s = DepthGroundTruth::Create(DepthImage(), &truth);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("empty"), std::string::npos) << s.message();
  EXPECT_EQ(truth, nullptr);
}

// ---------------------------------------------------------------------------------------------
// Size and speed (printed, not asserted: tests assert correctness only).

// A slanted floor: every pixel a different depth, nothing merges (the worst case).
std::vector<float> SlantedFloor(const CameraIntrinsics& in) {
  std::vector<float> metres(static_cast<size_t>(in.width) * in.height);
  for (int row = 0; row < in.height; ++row) {
    for (int col = 0; col < in.width; ++col) {
      metres[static_cast<size_t>(row) * in.width + col] =
          static_cast<float>(2 + 0.002 * col + 0.005 * row);
    }
  }
  return metres;
}

// The section 6.4 scene: two 20 cm strips at random orientation and depth U(1.5, 3) m in front of
// a max-range background.
std::vector<float> TwoStrips(const CameraIntrinsics& in, Random& rng, double max_range) {
  std::vector<float> metres(static_cast<size_t>(in.width) * in.height,
                            static_cast<float>(max_range - 0.01));
  for (int strip = 0; strip < 2; ++strip) {
    const double depth = rng.Uniform(1.5, 3);
    const double angle = rng.Uniform(0, M_PI);
    const Vec3 centre(rng.Uniform(-0.5, 0.5), rng.Uniform(-0.5, 0.5), depth);
    const Vec3 across(-std::sin(angle), std::cos(angle), 0);
    for (int row = 0; row < in.height; ++row) {
      for (int col = 0; col < in.width; ++col) {
        const Vec3 ray((col - in.cx) / in.fx, (row - in.cy) / in.fy, 1);
        if (std::abs((depth * ray - centre).dot(across)) <= 0.1) {
          float& d = metres[static_cast<size_t>(row) * in.width + col];
          d = std::min(d, static_cast<float>(depth));
        }
      }
    }
  }
  return metres;
}

TEST(DepthGroundTruthSize, CountsTheQuads) {
  struct Case {
    const char* name;
    CameraIntrinsics in;
    bool floor;
  };
  const Case cases[] = {{"160x120 slanted floor", CameraIntrinsics{160, 120, 96.66, 96.66, 79.5, 59.5}, true},
                        {"160x120 two strips", CameraIntrinsics{160, 120, 96.66, 96.66, 79.5, 59.5}, false},
                        {"640x480 slanted floor", CameraIntrinsics{640, 480, 386, 386, 320, 240}, true},
                        {"640x480 two strips", CameraIntrinsics{640, 480, 386, 386, 320, 240}, false}};
  for (const Case& c : cases) {
    Random rng(70);
    const DepthImage image = MakeImage(c.in, c.floor ? SlantedFloor(c.in) : TwoStrips(c.in, rng, 10), DepthOptions());
    const auto truth = MakeTruth(image);
    ASSERT_NE(truth, nullptr);
    const int64_t pixels = static_cast<int64_t>(c.in.width) * c.in.height;
    if (c.floor) {
      // Every pixel's patch, every interior wall, every border wall in two parts.
      const int64_t walls = (c.in.width - 1) * c.in.height + c.in.width * (c.in.height - 1);
      EXPECT_EQ(truth->quad_count(), pixels + walls + 2 * 2 * (c.in.width + c.in.height));
    }
    std::printf("[ size ] %s: %lld quads (%lld triangles)\n", c.name,
                static_cast<long long>(truth->quad_count()),
                static_cast<long long>(2 * truth->quad_count()));
  }
}

TEST(DepthGroundTruthCheck, TwoStripsAt160x120HaveFreeAndCollidingTrajectories) {
  const CameraIntrinsics in = CameraIntrinsics{160, 120, 96.66, 96.66, 79.5, 59.5};
  Random rng(80);
  const auto truth = MakeTruth(MakeImage(in, TwoStrips(in, rng, 10), DepthOptions()));
  constexpr int kTrajectories = 200;
  int free = 0;
  int64_t queries = 0;
  for (int i = 0; i < kTrajectories; ++i) {
    const VehicleState initial{Vec3::Zero(),
                               Vec3(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(0, 4)),
                               Vec3(0, rng.Uniform(-5, 5), 0)};
    const double depth = rng.Uniform(1.5, 3);
    const Vec3 end((rng.Uniform(-0.5, in.width - 0.5) - in.cx) / in.fx * depth,
                   (rng.Uniform(-0.5, in.height - 0.5) - in.cy) / in.fy * depth, depth);
    const Trajectory traj = MinJerkTrajectory(initial, EndState::AtRest(end), rng.Uniform(2, 3));
    const GroundTruthResult r = truth->Check(traj, 0.2, kTolerance);
    free += r.label == CollisionLabel::kFree;
    queries += r.queries;
  }
  std::printf("[ labels ] 160x120 two strips: %.0f queries per Check, %d of %d FREE\n",
              static_cast<double>(queries) / kTrajectories, free, kTrajectories);
  EXPECT_GT(free, 0);
  EXPECT_LT(free, kTrajectories);
}

}  // namespace
}  // namespace rapidplan
