#include "kernels/pyramid.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "kernels/batch/batch_kernels.h"
#include "kernels/batch/pyramid_lanes.h"
#include "kernels/min_jerk.h"
#include "kernels/random.h"
#include "scenes/depth_scenarios.h"

namespace rapidplan {
namespace {

using Vec3 = Eigen::Vector3d;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// ---------------------------------------------------------------------------------------------
// Brute force from the definition (docs/depth-semantics.md), sharing no
// code with pyramid.cc: occupied-or-unknown space is the union of every pixel's frustum at
// z >= OccupiedFrom, the outside of the field of view beyond l, and z >= max_range.

// Distance from p to the projection of p onto {a_i . q = b_i, i in idx} when that point satisfies
// every constraint of the polyhedron, else +inf.
template <int K>
double FaceDistance(const Vec3& p, const Vec3* a, const double* b, int n, const int* idx) {
  Eigen::Matrix<double, K, 3> A;
  Eigen::Matrix<double, K, 1> rhs;
  for (int i = 0; i < K; ++i) {
    A.row(i) = a[idx[i]].transpose();
    rhs(i) = b[idx[i]];
  }
  const Eigen::Matrix<double, K, K> gram = A * A.transpose();
  Eigen::FullPivLU<Eigen::Matrix<double, K, K>> lu(gram);
  if (lu.rank() < K) return INFINITY;
  const Vec3 q = p - A.transpose() * lu.solve(A * p - rhs);
  for (int i = 0; i < n; ++i) {
    if (a[i].dot(q) > b[i] + 1e-10 * a[i].norm() * (1 + q.norm())) return INFINITY;
  }
  return (q - p).norm();
}

// Distance from p to the non-empty polyhedron {q : a_i . q <= b_i}: 0 inside; otherwise its
// nearest point is the projection of p onto the affine hull of the face holding it, so the
// minimum over all feasible projections onto 1, 2 or 3 of the planes is exact.
double DistanceToPolyhedron(const Vec3& p, const Vec3* a, const double* b, int n) {
  bool inside = true;
  for (int i = 0; i < n; ++i) inside = inside && a[i].dot(p) <= b[i];
  if (inside) return 0;
  double best = INFINITY;
  int idx[3];
  for (int i = 0; i < n; ++i) {
    idx[0] = i;
    best = std::min(best, FaceDistance<1>(p, a, b, n, idx));
    for (int j = i + 1; j < n; ++j) {
      idx[1] = j;
      best = std::min(best, FaceDistance<2>(p, a, b, n, idx));
      for (int k = j + 1; k < n; ++k) {
        idx[2] = k;
        best = std::min(best, FaceDistance<3>(p, a, b, n, idx));
      }
    }
  }
  return best;
}

class BruteForce {
 public:
  explicit BruteForce(const DepthImage& image) : image_(image), k_(image.intrinsics()) {
    row_min_.assign(image.height(), INFINITY);
    for (int row = 0; row < image.height(); ++row) {
      for (int col = 0; col < image.width(); ++col) {
        row_min_[row] = std::min<double>(row_min_[row], image.OccupiedFrom(col, row));
      }
    }
    const double du = std::max(std::abs(-0.5 - k_.cx), std::abs(k_.width - 0.5 - k_.cx));
    const double dv = std::max(std::abs(-0.5 - k_.cy), std::abs(k_.height - 0.5 - k_.cy));
    norm_max_ = std::max(std::hypot(k_.fx, du), std::hypot(k_.fy, dv));
    fov_[0] = Vec3(k_.fx, 0, -(-0.5 - k_.cx)).normalized();
    fov_[1] = Vec3(-k_.fx, 0, k_.width - 0.5 - k_.cx).normalized();
    fov_[2] = Vec3(0, k_.fy, -(-0.5 - k_.cy)).normalized();
    fov_[3] = Vec3(0, -k_.fy, k_.height - 0.5 - k_.cy).normalized();
  }

  // Distance from p to the outside of the field of view farther than l from the focal point.
  double OutsideFovDistance(const Vec3& p) const {
    const double l = image_.options().fov_free_within;
    bool in_fov = true;
    for (const Vec3& m : fov_) in_fov = in_fov && m.dot(p) >= 0;
    if (!in_fov) return std::max(0.0, l - p.norm());
    double best = INFINITY;
    for (const Vec3& m : fov_) {
      // Nearest point of {m . q <= 0, |q| >= l}: the plane projection, or the circle of radius l.
      const double s = m.dot(p);
      const Vec3 q0 = p - s * m;
      best = std::min(best, q0.norm() >= l ? s : std::hypot(s, l - q0.norm()));
    }
    return best;
  }

  // Distance from p to pixel (col, row)'s occupied part (its frustum at z >= OccupiedFrom).
  double PixelDistance(const Vec3& p, int col, int row) const {
    const double D = image_.OccupiedFrom(col, row);
    const Vec3 a[5] = {
        Vec3(0, 0, -1),
        Vec3(-k_.fx, 0, col - 0.5 - k_.cx),
        Vec3(k_.fx, 0, -(col + 0.5 - k_.cx)),
        Vec3(0, -k_.fy, row - 0.5 - k_.cy),
        Vec3(0, k_.fy, -(row + 0.5 - k_.cy)),
    };
    const double b[5] = {-D, 0, 0, 0, 0};
    return DistanceToPolyhedron(p, a, b, 5);
  }

  // min(cap, distance from p to occupied-or-unknown space).
  double Clearance(const Vec3& p, double cap) const {
    double best = std::min(cap, std::max(0.0, image_.options().max_range - p.z()));
    best = std::min(best, OutsideFovDistance(p));
    if (best <= 0) return 0;
    int col_lo = 0, col_hi = image_.width() - 1, row_lo = 0, row_hi = image_.height() - 1;
    if (p.z() > 0) {
      // A frustum whose side plane is farther than `best` from p cannot matter; the plane through
      // pixel coordinate u = a is p.z |u_p - a| / N(a) >= p.z |u_p - a| / norm_max_ away.
      const double u = k_.fx * p.x() / p.z() + k_.cx, v = k_.fy * p.y() / p.z() + k_.cy;
      const double reach = best * norm_max_ / p.z() + 1;
      col_lo = std::max(col_lo, static_cast<int>(std::floor(u - reach)));
      col_hi = std::min(col_hi, static_cast<int>(std::ceil(u + reach)));
      row_lo = std::max(row_lo, static_cast<int>(std::floor(v - reach)));
      row_hi = std::min(row_hi, static_cast<int>(std::ceil(v + reach)));
    }
    for (int row = row_lo; row <= row_hi; ++row) {
      if (row_min_[row] - p.z() >= best) continue;
      for (int col = col_lo; col <= col_hi; ++col) {
        if (image_.OccupiedFrom(col, row) - p.z() >= best) continue;
        best = std::min(best, PixelDistance(p, col, row));
        if (best <= 0) return 0;
      }
    }
    return best;
  }

  // Smallest clearance over `samples` + 1 evenly spaced points of the trajectory.
  double SampledClearance(const Trajectory& traj, double cap, int samples) const {
    double best = cap;
    for (int i = 0; i <= samples; ++i) {
      best = std::min(best, Clearance(traj.Position(traj.duration * i / samples), best));
      if (best <= 0) return 0;
    }
    return best;
  }

 private:
  const DepthImage& image_;
  CameraIntrinsics k_;
  std::vector<double> row_min_;
  double norm_max_;
  Vec3 fov_[4];
};

// ---------------------------------------------------------------------------------------------
// Scenes.

struct Scene {
  CameraIntrinsics intrinsics;
  std::vector<float> depth;
  DepthOptions options;
  DepthImage image;

  void Build() {
    ASSERT_TRUE(
        DepthImage::FromFloat32(intrinsics, depth.data(), depth.size(), options, &image).ok());
  }
  float& at(int col, int row) { return depth[static_cast<size_t>(row) * intrinsics.width + col]; }
  void Fill(int c0, int c1, int r0, int r1, float value) {
    for (int row = std::max(0, r0); row <= std::min(intrinsics.height - 1, r1); ++row) {
      for (int col = std::max(0, c0); col <= std::min(intrinsics.width - 1, c1); ++col)
        at(col, row) = value;
    }
  }
};

// A 64x48 image whose every pixel is a wall at `depth` m.
void BuildWall(float depth, Scene* scene) {
  scene->intrinsics = RappidsIntrinsics(64, 48);
  scene->depth.assign(64 * 48, depth);
  scene->Build();
}

// A 64x48 camera, sometimes with fx != fy and an off-centre principal point.
CameraIntrinsics RandomCamera(Random& rng) {
  if (rng.Uniform() < 0.5) return RappidsIntrinsics(64, 48);
  return CameraIntrinsics{64, 48, rng.Uniform(30, 60), rng.Uniform(30, 60), rng.Uniform(20, 44),
                rng.Uniform(14, 34)};
}

// kind 0: the section 6.4 strips; 1: random blocks; 2: blocks and no-return holes.
void RandomScene(Random& rng, int kind, Scene* scene) {
  scene->intrinsics = RandomCamera(rng);
  scene->options = DepthOptions{};
  scene->options.max_range = rng.Uniform() < 0.5 ? 10.0 : 5.0;
  scene->options.fov_free_within =
      std::vector<double>{0.5, 1.0, 2.5}[static_cast<int>(rng.Uniform(0, 3))];
  const int W = scene->intrinsics.width, H = scene->intrinsics.height;
  if (kind == 0) {
    const SyntheticDepthImage strips =
        RenderStripScene(scene->intrinsics, rng.Next(), scene->options.max_range);
    scene->depth = strips.depth;
  } else {
    scene->depth.assign(static_cast<size_t>(W) * H, static_cast<float>(scene->options.max_range));
    const int blocks = 1 + static_cast<int>(rng.Uniform(0, 6));
    for (int b = 0; b < blocks; ++b) {
      const int c0 = static_cast<int>(rng.Uniform(0, W)), r0 = static_cast<int>(rng.Uniform(0, H));
      const int w = 1 + static_cast<int>(rng.Uniform(0, 20)),
                h = 1 + static_cast<int>(rng.Uniform(0, 20));
      scene->Fill(c0, c0 + w - 1, r0, r0 + h - 1,
                  static_cast<float>(rng.Uniform(0.3, scene->options.max_range)));
    }
    if (kind == 2) {
      const int holes = 1 + static_cast<int>(rng.Uniform(0, 3));
      for (int b = 0; b < holes; ++b) {
        const int c0 = static_cast<int>(rng.Uniform(0, W)),
                  r0 = static_cast<int>(rng.Uniform(0, H));
        const int w = 1 + static_cast<int>(rng.Uniform(0, 8)),
                  h = 1 + static_cast<int>(rng.Uniform(0, 8));
        scene->Fill(c0, c0 + w - 1, r0, r0 + h - 1, rng.Uniform() < 0.5 ? kNaN : 0.0f);
      }
      if (rng.Uniform() < 0.5) {
        scene->options.no_return = DepthOptions::NoReturn::kFreeToMaxRange;
      } else {
        scene->options.min_range = rng.Uniform(0.3, 0.8);
      }
    }
  }
  scene->Build();
}

// Points of a pyramid: interior, on each lateral face, on the base, on edges and corners, near
// and at the apex.
std::vector<Vec3> SamplePyramid(const Pyramid& p, const DepthImage& image, Random& rng, int n) {
  // Points of the pyramid, or of the frustum z in [near, depth] for a near-cut one.
  std::vector<Vec3> points;
  if (p.near == 0) points.push_back(Vec3::Zero());
  for (int i = 0; i < n; ++i) {
    double u = rng.Uniform(p.u_min, p.u_max), v = rng.Uniform(p.v_min, p.v_max);
    double z = rng.Uniform(p.near, p.depth);
    switch (i % 6) {
      case 0:
        break;
      case 1:
        u = rng.Uniform() < 0.5 ? p.u_min : p.u_max;
        break;
      case 2:
        v = rng.Uniform() < 0.5 ? p.v_min : p.v_max;
        break;
      case 3:
        z = p.depth;
        break;
      case 4:
        u = rng.Uniform() < 0.5 ? p.u_min : p.u_max;
        v = rng.Uniform() < 0.5 ? p.v_min : p.v_max;
        if (rng.Uniform() < 0.3) z = p.depth;
        break;
      default:  // many points near the apex, or the near plane
        z = p.near + (p.depth - p.near) * std::pow(rng.Uniform(), 4);
        break;
    }
    points.push_back(image.Deproject(u, v, z));
  }
  return points;
}

Trajectory StraightTo(const Vec3& end, double duration) {
  return MinJerkTrajectory(VehicleState{}, EndState::AtRest(end), duration);
}

Trajectory Towards(const Vec3& end, const Vec3& v0, const Vec3& a0, double duration) {
  return MinJerkTrajectory(VehicleState{Vec3::Zero(), v0, a0}, EndState::AtRest(end), duration);
}

PyramidChecker::Options RadiusOptions(double r) {
  PyramidChecker::Options o;
  o.vehicle_radius = r;
  return o;
}

struct Counts {
  int free = 0, collides = 0, undecided = 0;
  void Add(CollisionLabel l) {
    (l == CollisionLabel::kFree ? free : l == CollisionLabel::kCollides ? collides : undecided)++;
  }
};

// ---------------------------------------------------------------------------------------------

// Strip, rectangle and global minima against brute force, on random images of every size up to
// 90x70 and one of 640x480 (the builds run in lanes: rows a line at a time, columns all at once).
void ExpectDepthMinimaMatchBruteForce(uint64_t seed) {
  Random rng(seed);
  for (int trial = 0; trial < 21; ++trial) {
    const int W = trial == 20 ? 640 : 1 + static_cast<int>(rng.Uniform(0, 90)),
              H = trial == 20 ? 480 : 1 + static_cast<int>(rng.Uniform(0, 70));
    std::vector<float> data(static_cast<size_t>(W) * H);
    for (float& d : data) d = static_cast<float>(rng.Uniform(0.2, 9.0));
    DepthImage image;
    ASSERT_TRUE(DepthImage::FromFloat32(CameraIntrinsics{W, H, 50, 50, W / 2.0, H / 2.0}, data.data(),
                                        data.size(), {}, &image)
                    .ok());
    const DepthMinima minima(image);
    float global = INFINITY;
    for (float d : data) global = std::min(global, d);
    EXPECT_EQ(minima.GlobalMin(), global);
    for (int q = 0; q < 300; ++q) {
      int c0 = static_cast<int>(rng.Uniform(0, W)), c1 = static_cast<int>(rng.Uniform(0, W));
      int r0 = static_cast<int>(rng.Uniform(0, H)), r1 = static_cast<int>(rng.Uniform(0, H));
      if (c0 > c1) std::swap(c0, c1);
      if (r0 > r1) std::swap(r0, r1);
      float row_min = INFINITY, col_min = INFINITY, rect_min = INFINITY;
      for (int c = c0; c <= c1; ++c) row_min = std::min(row_min, image.OccupiedFrom(c, r0));
      for (int r = r0; r <= r1; ++r) col_min = std::min(col_min, image.OccupiedFrom(c0, r));
      for (int r = r0; r <= r1; ++r) {
        for (int c = c0; c <= c1; ++c) rect_min = std::min(rect_min, image.OccupiedFrom(c, r));
      }
      ASSERT_EQ(minima.RowMin(r0, c0, c1), row_min) << W << "x" << H << " " << c0 << ".." << c1;
      ASSERT_EQ(minima.ColumnMin(c0, r0, r1), col_min) << W << "x" << H << " " << r0 << ".." << r1;
      ASSERT_EQ(minima.RectMin(c0, c1, r0, r1), rect_min);
    }
    // Rectangles that end at the image's last row (its last block of rows may be partial).
    EXPECT_EQ(minima.RectMin(0, W - 1, 0, H - 1), global);
    for (int r0 = std::max(0, H - 40); r0 < H; ++r0) {
      float rect_min = INFINITY;
      for (int r = r0; r < H; ++r) {
        for (int c = 0; c < W; ++c) rect_min = std::min(rect_min, image.OccupiedFrom(c, r));
      }
      ASSERT_EQ(minima.RectMin(0, W - 1, r0, H - 1), rect_min) << W << "x" << H << " " << r0;
    }
  }
}

TEST(DepthMinimaTest, StripAndRectangleMinimaMatchBruteForce) { ExpectDepthMinimaMatchBruteForce(11); }

TEST(PyramidTest, ContainsIsTheIntersectionOfTheHalfSpacesAndTheBase) {
  Pyramid p;
  p.normal[Pyramid::kLeft] = Vec3(1, 0, 1).normalized();    // x >= -z
  p.normal[Pyramid::kRight] = Vec3(-1, 0, 1).normalized();  // x <= z
  p.normal[Pyramid::kTop] = Vec3(0, 1, 1).normalized();
  p.normal[Pyramid::kBottom] = Vec3(0, -1, 1).normalized();
  p.depth = 2;
  EXPECT_TRUE(p.Contains(Vec3::Zero()));
  EXPECT_TRUE(p.Contains(Vec3(0.9, -0.9, 1)));
  EXPECT_TRUE(p.Contains(Vec3(0, 0, 2)));
  EXPECT_FALSE(p.Contains(Vec3(0, 0, 2.001)));
  EXPECT_FALSE(p.Contains(Vec3(1.1, 0, 1)));
  EXPECT_FALSE(p.Contains(Vec3(0, 0, -0.1)));  // behind the apex
}

TEST(PyramidTest, FreeSpaceAheadIsFreeAndAWallIsNot) {
  Scene scene;
  BuildWall(3.0f, &scene);  // a wall at 3 m filling the view
  PyramidChecker checker(scene.image, RadiusOptions(0.2));
  EXPECT_EQ(checker.Check(StraightTo(Vec3(0.1, 0.05, 2.5), 2.0)), CollisionLabel::kFree);
  EXPECT_EQ(checker.Check(StraightTo(Vec3(0.1, 0.05, 2.9), 2.0)),
            CollisionLabel::kCollides);  // within r
  EXPECT_EQ(checker.Check(StraightTo(Vec3(0, 0, 3.5), 2.0)), CollisionLabel::kCollides);
  // Sideways out of the field of view (2 m to the right at 1 m depth): never FREE.
  EXPECT_NE(checker.Check(StraightTo(Vec3(2, 0, 1), 2.0)), CollisionLabel::kFree);
  // Backwards, behind the camera: free within the near ball (l - r = 0.8 m; the wall is farther),
  // never beyond it.
  EXPECT_EQ(checker.Check(StraightTo(Vec3(0, 0, -0.5), 2.0)), CollisionLabel::kFree);
  EXPECT_NE(checker.Check(StraightTo(Vec3(0, 0, -0.85), 2.0)), CollisionLabel::kFree);
  PyramidChecker::Options no_ball = RadiusOptions(0.2);
  no_ball.near_ball = false;
  PyramidChecker pyramids_only(scene.image, no_ball);
  EXPECT_NE(pyramids_only.Check(StraightTo(Vec3(0, 0, -0.5), 2.0)), CollisionLabel::kFree);
  // Pre-condition violated (not starting at the focal point): conservative.
  Trajectory offset = StraightTo(Vec3(0.1, 0.05, 2.5), 2.0);
  offset.initial.position = Vec3(0, 0, 0.1);
  EXPECT_EQ(checker.Check(offset), CollisionLabel::kCollides);
  EXPECT_GE(checker.stats().pyramids_built, 1u);
}

TEST(PyramidTest, InflationFailsFastOnAnOccupiedQueryPixel) {
  Scene scene;
  scene.intrinsics = RappidsIntrinsics(64, 48);
  scene.depth.assign(64 * 48, 2.0f);
  scene.Build();
  PyramidChecker checker(scene.image, RadiusOptions(0.1));
  EXPECT_EQ(checker.Inflate(Vec3(0, 0, 1.95)), InflationStatus::kQueryOccupied);
  EXPECT_EQ(checker.Inflate(Vec3(0, 0, -1)), InflationStatus::kOutsideFieldOfView);
  EXPECT_EQ(checker.Inflate(Vec3(5, 0, 1)), InflationStatus::kOutsideFieldOfView);
  EXPECT_EQ(checker.stats().strip_queries, 0u);
  EXPECT_EQ(checker.stats().inflations_failed, 3u);
  EXPECT_EQ(checker.Inflate(Vec3(0, 0, 1.5)), InflationStatus::kBuilt);
}

// The invariant itself, by brute force: every sampled point of every pyramid is at least r from
// occupied-or-unknown space, over random images (strips, blocks, no-return holes), cameras,
// radii and l. Also: the query point is inside, and the base comes from the whole rectangle.
TEST(PyramidTest, EveryPyramidKeepsTheVehicleRadiusFromOccupiedOrUnknownSpace) {
  Random rng(2024);
  int built = 0, near_cut = 0, checked_points = 0;
  for (int image_index = 0; image_index < 90; ++image_index) {
    Scene scene;
    RandomScene(rng, image_index % 3, &scene);
    const double r = std::vector<double>{0.0, 0.05, 0.15, 0.3}[image_index % 4];
    PyramidChecker::Options options = RadiusOptions(r);
    options.near_cut = image_index % 3 != 0;  // near-cut frusta where whole pyramids fail
    PyramidChecker checker(scene.image, options);
    const BruteForce truth(scene.image);
    for (int q = 0; q < 40; ++q) {
      const double u = rng.Uniform(-0.5, 63.5), v = rng.Uniform(-0.5, 47.5);
      const int col = std::min(63, static_cast<int>(std::floor(u + 0.5)));
      const int row = std::min(47, static_cast<int>(std::floor(v + 0.5)));
      const double z = rng.Uniform(0.02, std::max(0.03, scene.image.OccupiedFrom(col, row) - r));
      const Vec3 s = scene.image.Deproject(u, v, z);
      int index = -1;
      if (checker.Inflate(s, &index) != InflationStatus::kBuilt) continue;
      ++built;
      near_cut += checker.pyramids()[index].near > 0;
      const Pyramid& p = checker.pyramids()[index];
      SCOPED_TRACE(::testing::Message()
                   << "image " << image_index << " query " << s.transpose() << " r " << r
                   << " pyramid u [" << p.u_min << ", " << p.u_max << "] v [" << p.v_min << ", "
                   << p.v_max << "] depth " << p.depth);
      EXPECT_TRUE(p.Contains(s) || (p.normal[0].dot(s) > -1e-12 && p.normal[1].dot(s) > -1e-12 &&
                                    p.normal[2].dot(s) > -1e-12 && p.normal[3].dot(s) > -1e-12));
      float rect_min = INFINITY;
      for (int rr = p.row_min; rr <= p.row_max; ++rr) {
        for (int cc = p.col_min; cc <= p.col_max; ++cc)
          rect_min = std::min(rect_min, scene.image.OccupiedFrom(cc, rr));
      }
      EXPECT_EQ(p.expanded_depth, rect_min);
      EXPECT_LE(p.depth, rect_min - r);
      for (const Vec3& x : SamplePyramid(p, scene.image, rng, 60)) {
        ++checked_points;
        const double clearance = truth.Clearance(x, r + 0.01);
        ASSERT_GE(clearance, r - 1e-9) << "point " << x.transpose();
      }
    }
  }
  std::printf(
      "[ validity ] %d pyramids (%d near-cut), %d sampled points, all >= r from "
      "occupied-or-unknown space\n",
      built, near_cut, checked_points);
  EXPECT_GT(built, 800);
  EXPECT_GT(near_cut, 50);
}

// A frame as real sensors send it: a no-return band along the border and no-return blobs, under
// the near-field rule (unknown beyond l = 1 m: shallower than most queries), plus surfaces. A
// whole pyramid next to such a strip must turn its faces in by more than the image is wide, so
// most pyramids here are frusta cut for the rings (pyramid.cc, Shrink). Every one keeps r from
// occupied-or-unknown space by brute force, and the failure cache changes no label.
void RealisticScene(Random& rng, Scene* scene) {
  scene->intrinsics = CameraIntrinsics{96, 72, 80, 80, 47.5, 35.5};
  scene->options = DepthOptions{};
  scene->options.hole_fill = DepthOptions::HoleFill::kNone;  // keep the blobs unknown
  scene->depth.assign(96 * 72, static_cast<float>(rng.Uniform(2.0, 6.0)));
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const int band = static_cast<int>(rng.Uniform(1, 6));
  scene->Fill(0, 95, 0, band - 1, nan);
  scene->Fill(96 - band, 95, 0, 71, nan);
  for (int b = 0; b < 4; ++b) {  // blobs of no return
    const int c = static_cast<int>(rng.Uniform(0, 90)), r = static_cast<int>(rng.Uniform(0, 66));
    scene->Fill(c, c + static_cast<int>(rng.Uniform(1, 8)), r, r + static_cast<int>(rng.Uniform(1, 8)), nan);
  }
  for (int b = 0; b < 3; ++b) {  // surfaces
    const int c = static_cast<int>(rng.Uniform(0, 90)), r = static_cast<int>(rng.Uniform(0, 66));
    scene->Fill(c, c + static_cast<int>(rng.Uniform(2, 20)), r, r + static_cast<int>(rng.Uniform(2, 20)),
                static_cast<float>(rng.Uniform(0.6, 3.0)));
  }
  scene->Build();
}

TEST(PyramidTest, RingFrustaNextToNearUnknownSpaceKeepTheRadius) {
  Random rng(77);
  int built = 0, frusta = 0, checked_points = 0;
  for (int image_index = 0; image_index < 40; ++image_index) {
    Scene scene;
    RealisticScene(rng, &scene);
    const double r = std::vector<double>{0.1, 0.25}[image_index % 2];
    PyramidChecker checker(scene.image, RadiusOptions(r));
    const BruteForce truth(scene.image);
    for (int q = 0; q < 40; ++q) {
      const double u = rng.Uniform(-0.5, 95.5), v = rng.Uniform(-0.5, 71.5);
      const int col = std::min(95, static_cast<int>(std::floor(u + 0.5)));
      const int row = std::min(71, static_cast<int>(std::floor(v + 0.5)));
      const double z = rng.Uniform(0.5, std::max(0.6, scene.image.OccupiedFrom(col, row) - r));
      const Vec3 s = scene.image.Deproject(u, v, z);
      int index = -1;
      if (checker.Inflate(s, &index) != InflationStatus::kBuilt) continue;
      ++built;
      const Pyramid& p = checker.pyramids()[index];
      frusta += p.near > 0;
      SCOPED_TRACE(::testing::Message() << "image " << image_index << " query " << s.transpose()
                                        << " r " << r << " near " << p.near);
      for (const Vec3& x : SamplePyramid(p, scene.image, rng, 60)) {
        ++checked_points;
        ASSERT_GE(truth.Clearance(x, r + 0.01), r - 1e-9) << "point " << x.transpose();
      }
    }
    // The failure cache: the same labels, pyramids and failures with and without it.
    PyramidChecker::Options without = RadiusOptions(r);
    without.cache_failures = false;
    PyramidChecker cached(scene.image, RadiusOptions(r)), uncached(scene.image, without);
    for (int i = 0; i < 200; ++i) {
      const Vec3 end = scene.image.Deproject(rng.Uniform(-0.5, 95.5), rng.Uniform(-0.5, 71.5),
                                             rng.Uniform(0.6, 2.5));
      const Trajectory t = Towards(end, Vec3(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(0, 2)),
                                   Vec3::Zero(), rng.Uniform(1, 3));
      ASSERT_EQ(cached.Check(t), uncached.Check(t)) << "image " << image_index << " trajectory " << i;
    }
    EXPECT_EQ(cached.pyramids().size(), uncached.pyramids().size());
    EXPECT_EQ(cached.stats().inflations_failed, uncached.stats().inflations_failed);
  }
  std::printf("[ ring frusta ] %d pyramids (%d frusta), %d sampled points, all >= r\n", built,
              frusta, checked_points);
  EXPECT_GT(built, 200);
  EXPECT_GT(frusta, 100);
}

// Mirror images give mirror pyramids: every face gets its own side's shrink.
TEST(PyramidTest, MirroredImagesGiveMirroredPyramids) {
  Random rng(77);
  int compared = 0;
  for (int trial = 0; trial < 60; ++trial) {
    Scene scene;
    RandomScene(rng, trial % 3, &scene);
    scene.intrinsics.cx = 31.5;  // (W - 1) / 2: the mirror maps pixels to pixels exactly
    scene.intrinsics.cy = 23.5;
    scene.Build();
    Scene flipped[2] = {scene, scene};  // [0]: left-right, [1]: up-down
    for (int row = 0; row < 48; ++row) {
      for (int col = 0; col < 64; ++col) {
        flipped[0].at(63 - col, row) = scene.at(col, row);
        flipped[1].at(col, 47 - row) = scene.at(col, row);
      }
    }
    flipped[0].Build();
    flipped[1].Build();
    const double r = rng.Uniform(0, 0.3);
    for (int q = 0; q < 20; ++q) {
      const Vec3 s =
          scene.image.Deproject(rng.Uniform(0, 63), rng.Uniform(0, 47), rng.Uniform(0.1, 4));
      PyramidChecker a(scene.image, RadiusOptions(r));
      PyramidChecker b(flipped[0].image, RadiusOptions(r));
      PyramidChecker c(flipped[1].image, RadiusOptions(r));
      const InflationStatus sa = a.Inflate(s);
      ASSERT_EQ(b.Inflate(Vec3(-s.x(), s.y(), s.z())), sa);
      ASSERT_EQ(c.Inflate(Vec3(s.x(), -s.y(), s.z())), sa);
      if (sa != InflationStatus::kBuilt) continue;
      ++compared;
      const Pyramid &pa = a.pyramids()[0], &pb = b.pyramids()[0], &pc = c.pyramids()[0];
      EXPECT_NEAR(pb.u_min, 63 - pa.u_max, 1e-9);
      EXPECT_NEAR(pb.u_max, 63 - pa.u_min, 1e-9);
      EXPECT_NEAR(pb.v_min, pa.v_min, 1e-9);
      EXPECT_NEAR(pb.v_max, pa.v_max, 1e-9);
      EXPECT_NEAR(pc.v_min, 47 - pa.v_max, 1e-9);
      EXPECT_NEAR(pc.v_max, 47 - pa.v_min, 1e-9);
      EXPECT_NEAR(pc.u_min, pa.u_min, 1e-9);
      EXPECT_NEAR(pb.depth, pa.depth, 1e-12);
      EXPECT_NEAR(pc.depth, pa.depth, 1e-12);
    }
  }
  EXPECT_GT(compared, 200);
}

// Regression, defect (4): one shrink branch assigned the wrong edge. A near obstacle beside one
// face only: that face, and no other, is pulled in by it; the pyramid stays valid.
TEST(PyramidRegressionTest, Defect4_EachShrinkBranchMovesItsOwnEdge) {
  for (int side = 0; side < 4; ++side) {
    SCOPED_TRACE(side);
    Scene scene;
    scene.intrinsics = RappidsIntrinsics(64, 48);
    scene.options.fov_free_within = 5.0;  // keep the field-of-view inset small
    scene.depth.assign(64 * 48, 10.0f);
    // Walls at 1.2 m bounding the free region [16, 47] x [12, 35] on every side, and the one
    // on `side` much nearer (0.6 m).
    scene.Fill(0, 15, 0, 47, side == 0 ? 0.6f : 1.2f);
    scene.Fill(48, 63, 0, 47, side == 1 ? 0.6f : 1.2f);
    scene.Fill(16, 47, 0, 11, side == 2 ? 0.6f : 1.2f);
    scene.Fill(16, 47, 36, 47, side == 3 ? 0.6f : 1.2f);
    scene.Build();
    const double r = 0.1;
    PyramidChecker checker(scene.image, RadiusOptions(r));
    int index;
    ASSERT_EQ(checker.Inflate(scene.image.Deproject(31.5, 23.5, 2.0), &index),
              InflationStatus::kBuilt);
    const Pyramid& p = checker.pyramids()[index];
    EXPECT_EQ(p.col_min, 16);
    EXPECT_EQ(p.col_max, 47);
    EXPECT_EQ(p.row_min, 12);
    EXPECT_EQ(p.row_max, 35);
    const double inset[4] = {p.u_min - (p.col_min - 0.5), (p.col_max + 0.5) - p.u_max,
                             p.v_min - (p.row_min - 0.5), (p.row_max + 0.5) - p.v_max};
    for (int other = 0; other < 4; ++other) {
      if (other != side) {
        EXPECT_GT(inset[side], inset[other] + 1) << "face " << other;
      }
    }
    const BruteForce truth(scene.image);
    Random rng(side);
    for (const Vec3& x : SamplePyramid(p, scene.image, rng, 3000)) {
      ASSERT_GE(truth.Clearance(x, r + 0.01), r - 1e-9) << x.transpose();
    }
  }
}

// Regression, defect (1): pixels inside the initial search rectangle were left out of the base
// depth, so a small block fully inside it was ignored.
TEST(PyramidRegressionTest, Defect1_SmallObstacleInsideTheInitialRectangleBoundsTheBase) {
  Scene scene;
  scene.intrinsics = RappidsIntrinsics(64, 48);
  scene.depth.assign(64 * 48, 10.0f);
  scene.Fill(31, 32, 23, 24, 3.0f);  // a 4-pixel block at 3 m, around the optical axis
  scene.Build();
  const double r = 0.1;
  PyramidChecker checker(scene.image, RadiusOptions(r));
  const BruteForce truth(scene.image);
  // Query at 1.5 m right in front of the block.
  const Vec3 query = scene.image.Deproject(31.5, 23.5, 1.5);
  int index;
  ASSERT_EQ(checker.Inflate(query, &index), InflationStatus::kBuilt);
  const Pyramid& p = checker.pyramids()[index];
  EXPECT_EQ(p.expanded_depth, 3.0);
  EXPECT_LE(p.depth, 3.0 - r);
  EXPECT_FALSE(p.Contains(scene.image.Deproject(31.5, 23.5, 3.2)));  // behind the block
  // A trajectory whose end is beside the block (still in that first pyramid's rectangle) but
  // which flies through the block on its way.
  EXPECT_EQ(checker.Check(StraightTo(query, 2.0)), CollisionLabel::kFree);
  int through = 0;
  for (double speed : {1.0, 2.0, 3.0, 4.0}) {
    for (double du : {-6.0, -4.0, -3.0, -2.0, 2.0, 3.0, 4.0, 6.0}) {
      const Trajectory traj = Towards(scene.image.Deproject(31.5 + du, 23.5, 3.6),
                                      Vec3(0, 0, speed), Vec3::Zero(), 2.0);
      if (truth.SampledClearance(traj, 1.0, 2000) >= r) continue;
      ++through;
      EXPECT_NE(checker.Check(traj), CollisionLabel::kFree) << "speed " << speed << " du " << du;
    }
  }
  EXPECT_GT(through, 4);
}

// Regression, defect (2): no-return pixels were treated as free space.
TEST(PyramidRegressionTest, Defect2_NoReturnPixelsAreUnknownUnlessTheCallerSaysOtherwise) {
  // An 8x8 hole around the optical axis in a wall at 6 m; the vehicle goes 3 m through it.
  auto scene_with = [](float code, DepthOptions options) {
    Scene scene;
    scene.intrinsics = RappidsIntrinsics(64, 48);
    scene.options = options;
    scene.options.max_range = 10;
    scene.options.min_range = 0.5;
    scene.depth.assign(64 * 48, 6.0f);
    scene.Fill(28, 35, 20, 27, code);
    return scene;
  };
  const double r = 0.05;
  const Trajectory through_hole = StraightTo(Vec3(0, 0, 3.0), 2.0);
  for (float code : {0.0f, kNaN, -1.0f}) {  // no return
    SCOPED_TRACE(code);
    DepthOptions strict;
    strict.no_return = DepthOptions::NoReturn::kUnknown;
    strict.hole_fill = DepthOptions::HoleFill::kNone;
    Scene scene = scene_with(code, strict);
    scene.Build();
    const Trajectory beside_hole = StraightTo(scene.image.Deproject(8, 8, 3.0), 2.0);
    {
      PyramidChecker checker(scene.image, RadiusOptions(r));
      EXPECT_EQ(checker.Check(through_hole), CollisionLabel::kCollides);
      EXPECT_EQ(checker.Check(beside_hole), CollisionLabel::kFree);
      EXPECT_EQ(checker.Inflate(Vec3(0, 0, 0.6)), InflationStatus::kQueryOccupied);
      EXPECT_LT(BruteForce(scene.image).SampledClearance(through_hole, 1.0, 500), r);
    }
    // The near field (l = 1 m): free within l, unknown beyond; the trajectory leaves it.
    DepthOptions near_field = strict;
    near_field.no_return = DepthOptions::NoReturn::kUnknownBeyondNearField;
    scene = scene_with(code, near_field);
    scene.Build();
    {
      PyramidChecker checker(scene.image, RadiusOptions(r));
      EXPECT_EQ(checker.Check(through_hole), CollisionLabel::kCollides);
      EXPECT_EQ(checker.Inflate(Vec3(0, 0, 0.6)), InflationStatus::kBuilt);
      EXPECT_LT(BruteForce(scene.image).SampledClearance(through_hole, 1.0, 500), r);
    }
    // The defaults fill the hole at its rim's depth (6 m), as the hole rule assumes.
    scene = scene_with(code, DepthOptions{});
    scene.Build();
    EXPECT_EQ(scene.image.pixel_counts().holes_filled, 64u);
    PyramidChecker checker(scene.image, RadiusOptions(r));
    EXPECT_EQ(checker.Check(through_hole), CollisionLabel::kFree);
    scene.options.no_return = DepthOptions::NoReturn::kFreeToMaxRange;
    scene.options.hole_fill = DepthOptions::HoleFill::kNone;
    scene.Build();
    PyramidChecker free_checker(scene.image, RadiusOptions(r));
    EXPECT_EQ(free_checker.Check(through_hole), CollisionLabel::kFree);
  }
  // REP 118's +inf ("nothing within range") and a reading beyond max_range both show free space
  // to max_range, under every no-return rule.
  for (float code : {std::numeric_limits<float>::infinity(), 12.0f}) {
    SCOPED_TRACE(code);
    DepthOptions strict;
    strict.no_return = DepthOptions::NoReturn::kUnknown;
    strict.hole_fill = DepthOptions::HoleFill::kNone;
    Scene scene = scene_with(code, strict);
    scene.Build();
    EXPECT_EQ(scene.image.OccupiedFrom(30, 22), 10.0f);
    PyramidChecker checker(scene.image, RadiusOptions(r));
    EXPECT_EQ(checker.Check(through_hole), CollisionLabel::kFree);
  }
}

// Regression, defect (5): inflation could not be interrupted. With a clock that jumps 1 ms per
// reading and a 1 ms budget (the reading at the start of the inflation leaves it untouched, the
// first one while growing finds it spent), growing over a large free image stops part-way;
// afterwards inflation is refused without reading a pixel, and Check answers COLLIDES at once.
TEST(PyramidRegressionTest, Defect5_InflationIsInterruptedWhenTheBudgetRunsOut) {
  Scene scene;
  scene.intrinsics = CameraIntrinsics{400, 400, 200, 200, 200, 200};
  scene.options.fov_free_within = 5;
  scene.depth.assign(400 * 400, 10.0f);
  scene.Build();
  PyramidChecker full(scene.image, RadiusOptions(0.1));
  ASSERT_EQ(full.Inflate(Vec3(0, 0, 2)), InflationStatus::kBuilt);
  auto fake_now = std::make_shared<PyramidChecker::Clock::time_point>();
  PyramidChecker::Options options = RadiusOptions(0.1);
  options.inflation_budget = std::chrono::milliseconds(1);
  options.now = [fake_now] { return *fake_now += std::chrono::milliseconds(1); };
  PyramidChecker checker(scene.image, options);
  EXPECT_EQ(checker.Inflate(Vec3(0, 0, 2)), InflationStatus::kInterrupted);
  const uint64_t queries = checker.stats().strip_queries;
  EXPECT_GT(queries, 0u);
  EXPECT_LT(queries, full.stats().strip_queries);  // stopped part-way
  EXPECT_EQ(checker.stats().inflations_interrupted, 1u);
  EXPECT_TRUE(checker.pyramids().empty());
  EXPECT_EQ(checker.Inflate(Vec3(0, 0, 1)), InflationStatus::kBudgetExhausted);
  // (Beyond the near ball, 5 - 0.1 m: only a pyramid could hold it.)
  EXPECT_EQ(checker.Check(StraightTo(Vec3(0, 0, 6), 2)), CollisionLabel::kCollides);
  EXPECT_EQ(checker.stats().strip_queries, queries);

  // The same with a deadline instead of a budget.
  *fake_now = PyramidChecker::Clock::time_point();
  options.inflation_budget = PyramidChecker::Clock::duration::zero();
  options.deadline = *fake_now + std::chrono::microseconds(1500);
  PyramidChecker late(scene.image, options);
  EXPECT_EQ(late.Inflate(Vec3(0, 0, 2)), InflationStatus::kInterrupted);
  EXPECT_EQ(late.Check(StraightTo(Vec3(0, 0, 6), 2)), CollisionLabel::kCollides);
}

struct PaperRun {
  Counts counts;
  int pyramids_max = 0;
  uint64_t refused = 0;
};

// Section 6.4 candidates on `scenes` 160x120 strip images; every FREE answer is checked by dense
// sampling against the brute-force distance.
PaperRun CheckPaperDistribution(uint64_t seed, int scenes, int candidates, double r,
                                const PyramidChecker::Options& base, double l = 1.0) {
  PaperRun run;
  Random rng(seed);
  for (int s = 0; s < scenes; ++s) {
    const SyntheticDepthImage synthetic = RenderStripScene(RappidsIntrinsics(160, 120), rng.Next());
    DepthImage image;
    DepthOptions depth_options;
    depth_options.fov_free_within = l;
    EXPECT_TRUE(DepthImage::FromFloat32(synthetic.intrinsics, synthetic.depth.data(),
                                        synthetic.depth.size(), depth_options, &image)
                    .ok());
    const BruteForce truth(image);
    PyramidChecker::Options options = base;
    options.vehicle_radius = r;
    PyramidChecker checker(image, options);
    const VehicleState start = DrawRappidsInitialState(rng);
    for (int c = 0; c < candidates; ++c) {
      const RappidsCandidate candidate = DrawRappidsCandidate(synthetic.intrinsics, start, rng);
      const CollisionLabel label = checker.Check(candidate.trajectory);
      run.counts.Add(label);
      if (label == CollisionLabel::kFree) {
        EXPECT_GE(truth.SampledClearance(candidate.trajectory, r + 0.01, 1000), r - 1e-9)
            << "scene " << s << " candidate " << c;
      }
    }
    run.pyramids_max = std::max<int>(run.pyramids_max, checker.pyramids().size());
    run.refused += checker.stats().inflations_refused;
  }
  return run;
}

// The central property on the section 6.4 distribution: FREE is never contradicted. (With
// l = 1 m and r = 0.25 m almost nothing is FREE: see the l rule in pyramid.h; hence l = 3 there.)
TEST(PyramidCheckTest, PaperDistributionFreeIsNeverContradicted) {
  const struct { double r, l; bool near_cut; } cases[] = {
      {0.1, 1.0, false}, {0.25, 3.0, false}, {0.2, 1.0, true}};
  for (const auto& c : cases) {
    PyramidChecker::Options options;
    options.near_cut = c.near_cut;
    const PaperRun run =
        CheckPaperDistribution(6 + static_cast<uint64_t>(c.r * 100), 20, 60, c.r, options, c.l);
    std::printf(
        "[ paper r=%.2f l=%.1f near-cut %d ] free %d, collides %d, undecided %d, max pyramids per "
        "scene %d\n",
        c.r, c.l, c.near_cut, run.counts.free, run.counts.collides, run.counts.undecided,
        run.pyramids_max);
    EXPECT_GT(run.counts.free, 150);
    EXPECT_GT(run.counts.collides, 150);
  }
}

// Adversarial trajectories: through small blocks, grazing strip edges, leaving the field of view,
// through no-return holes.
TEST(PyramidCheckTest, AdversarialTrajectoriesFreeIsNeverContradicted) {
  Random rng(99);
  for (int family = 0; family < 4; ++family) {
    Counts counts;
    for (int s = 0; s < 12; ++s) {
      Scene scene;
      scene.intrinsics = RandomCamera(rng);
      scene.options.fov_free_within = 1.5;
      const int W = 64, H = 48;
      double target_u = rng.Uniform(8, 56), target_v = rng.Uniform(8, 40);
      if (family == 0) {  // small blocks (1 to 3 pixels) at 1 to 3 m
        scene.depth.assign(W * H, 10.0f);
        for (int b = 0; b < 6; ++b) {
          const int c = static_cast<int>(rng.Uniform(4, 60)),
                    rr = static_cast<int>(rng.Uniform(4, 44));
          const int w = 1 + static_cast<int>(rng.Uniform(0, 3));
          scene.Fill(c, c + w - 1, rr, rr + w - 1, static_cast<float>(rng.Uniform(1, 3)));
          if (b == 0) target_u = c, target_v = rr;
        }
      } else if (family == 1) {  // strips; aim at their edges
        scene.depth = RenderStripScene(scene.intrinsics, rng.Next()).depth;
        for (int tries = 0; tries < 1000; ++tries) {
          const int c = static_cast<int>(rng.Uniform(1, 63)),
                    rr = static_cast<int>(rng.Uniform(1, 47));
          if (scene.at(c, rr) != scene.at(c - 1, rr) || scene.at(c, rr) != scene.at(c, rr - 1)) {
            target_u = c, target_v = rr;
            break;
          }
        }
      } else if (family == 2) {  // leaving the field of view: aim at the border, fly sideways
        scene.depth.assign(W * H, 10.0f);
        scene.Fill(static_cast<int>(rng.Uniform(0, 50)), 63, 10, 20,
                   static_cast<float>(rng.Uniform(1.5, 4)));
        target_u = rng.Uniform() < 0.5 ? rng.Uniform(-0.5, 3) : rng.Uniform(60, 63.5);
        target_v = rng.Uniform(-0.5, 47.5);
      } else {  // no-return holes
        scene.depth.assign(W * H, 8.0f);
        const int c = static_cast<int>(rng.Uniform(5, 50)),
                  rr = static_cast<int>(rng.Uniform(5, 35));
        scene.Fill(c, c + 7, rr, rr + 7, kNaN);
        target_u = c + 3.5, target_v = rr + 3.5;
        if (s % 2) {
          scene.options.no_return = DepthOptions::NoReturn::kFreeToMaxRange;
        } else {
          scene.options.min_range = 0.6;
        }
      }
      scene.Build();
      const double r = rng.Uniform(0.02, 0.2);
      PyramidChecker checker(scene.image, RadiusOptions(r));
      const BruteForce truth(scene.image);
      for (int c = 0; c < 60; ++c) {
        const double depth = rng.Uniform(0.5, 4.5);
        const Vec3 end = scene.image.Deproject(target_u + rng.Uniform(-4, 4),
                                               target_v + rng.Uniform(-4, 4), depth);
        Vec3 v0(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(0, 3));
        if (family == 2) v0.x() = rng.Uniform(-3, 3);
        const Trajectory traj =
            Towards(end, v0, Vec3(0, rng.Uniform(-3, 3), 0), rng.Uniform(1.5, 3));
        const CollisionLabel label = checker.Check(traj);
        counts.Add(label);
        if (label == CollisionLabel::kFree) {
          ASSERT_GE(truth.SampledClearance(traj, r + 0.01, 2000), r - 1e-9)
              << "family " << family << " scene " << s << " candidate " << c;
        }
      }
    }
    std::printf("[ adversarial family %d ] free %d, collides %d, undecided %d\n", family,
                counts.free, counts.collides, counts.undecided);
    EXPECT_GT(counts.free, family == 2 ? 5 : 20) << "family " << family;
  }
}

// GETMONOTONICSECTIONS without roots: whenever DepthMonotoneOn says z is monotone on [0, T], z
// never moves against that direction by more than kMonotoneDip (dense samples of z, on random
// quartics with up to four roots in [0, T], on double roots lowered by about the tolerance, and
// on Bernstein coefficients placed at 0 and lowered by up to 2 or 20 times the tolerance, which
// it must judge on the dip: some pass, some do not); every rest-to-rest
// straight line (z' = z'' = 0 at both ends, so its end coefficients are rounding noise) passes;
// a z-velocity that changes sign, or NaN, does not.
TEST(PyramidCheckTest, DepthMonotoneOnHoldsDepthWithinTheDip) {
  Random rng(77);
  int said_monotone = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const double T = rng.Uniform(0.05, 5.0);
    double dz[5];
    if (trial % 4 == 3) {  // Bernstein coefficients at the tolerance: some at 0, all lowered
      double beta[5];
      // Sometimes negative (-lower) over the first half of the control polygon and rising at the
      // end: both directions are contradicted by a sizeable fraction of lower T.
      const bool late = rng.Uniform() < 0.3;
      const double lower = rng.Uniform(0, rng.Uniform() < 0.5 ? 2 : 20) * kMonotoneDip / T;
      for (double& b : beta) b = late || rng.Uniform() < 0.4 ? 0.0 : rng.Uniform(0, 1);
      if (late) beta[3] = beta[4] = (1 + rng.Uniform(1.2, 3)) * lower;
      for (double& b : beta) b -= lower;
      const double sign = rng.Uniform() < 0.5 ? 1 : -1;
      // z'(T w) = sum_i beta_i C(4, i) w^i (1 - w)^(4 - i); its w^k coefficient, then t = T w.
      constexpr double kChoose[5][5] = {
          {1, 0, 0, 0, 0}, {1, 1, 0, 0, 0}, {1, 2, 1, 0, 0}, {1, 3, 3, 1, 0}, {1, 4, 6, 4, 1}};
      for (int k = 0; k < 5; ++k) {
        double e = 0;
        for (int i = 0; i <= k; ++i) {
          e += beta[i] * kChoose[4][i] * kChoose[4 - i][k - i] * ((k - i) % 2 ? -1 : 1);
        }
        dz[k] = sign * e / std::pow(T, k);
      }
    } else if (trial % 3 == 0) {  // random coefficients
      for (double& d : dz) d = rng.Uniform(-2, 2);
    } else if (trial % 3 == 1) {  // k (t - a)^2 (t - b)^2 - delta: dips below 0 by about the tolerance
      const double a = rng.Uniform(0, T), b = rng.Uniform(0, T), k = rng.Uniform(0.01, 2);
      const double q[3] = {a * b, -(a + b), 1};  // (t - a)(t - b)
      for (double& d : dz) d = 0;
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) dz[i + j] += k * q[i] * q[j];
      }
      dz[0] -= rng.Uniform(0, 3) * kMonotoneDip / T;
      if (rng.Uniform() < 0.5) {
        for (double& d : dz) d = -d;
      }
    } else {  // (t - a)(t - b)(t - c)(t - d) scaled: roots placed in, near or just outside [0, T]
      double root[4];
      for (double& r : root) r = T * (rng.Uniform() < 0.5 ? rng.Uniform(-0.01, 1.01) : rng.Uniform(-1, 2));
      const double k = rng.Uniform(-3, 3);
      double poly[5] = {1, 0, 0, 0, 0};
      for (int i = 0; i < 4; ++i) {
        for (int j = 4; j >= 1; --j) poly[j] = poly[j - 1] - root[i] * poly[j];
        poly[0] = -root[i] * poly[0];
      }
      for (int j = 0; j < 5; ++j) dz[j] = k * poly[j];
    }
    if (!DepthMonotoneOn(dz, T)) continue;
    ++said_monotone;
    auto z = [&](long double t) {  // the depth, integrating dz from 0 (extended precision)
      long double v = static_cast<long double>(dz[4]) / 5;
      for (int j = 3; j >= 0; --j) v = v * t + static_cast<long double>(dz[j]) / (j + 1);
      return v * t;
    };
    // The claim: one of the two directions is never contradicted by more than the dip.
    long double running_max = 0, running_min = 0, fall = 0, rise = 0;
    double scale = 0;  // the rounding of DepthMonotoneOn's coefficients, as a depth
    for (int j = 0; j < 5; ++j) scale += std::abs(dz[j]) * std::pow(T, j + 1);
    for (int i = 1; i <= 2000; ++i) {
      const long double value = z(T * i / 2000.0L);
      fall = std::max(fall, running_max - value);
      rise = std::max(rise, value - running_min);
      running_max = std::max(running_max, value);
      running_min = std::min(running_min, value);
    }
    ASSERT_LE(static_cast<double>(std::min(fall, rise)), kMonotoneDip + 1e-15 * scale)
        << "trial " << trial << " T " << T;
  }
  std::printf("[ monotone ] %d of 20000 random z-velocities (many within about the tolerance of a sign change) shown monotone without roots\n",
              said_monotone);
  EXPECT_GT(said_monotone, 1000);
  for (int trial = 0; trial < 10000; ++trial) {
    const Vec3 end(rng.Uniform(-3, 3), rng.Uniform(-3, 3), rng.Uniform(-3, 3));
    const Trajectory traj = StraightTo(end, rng.Uniform(0.1, 4.0));
    Vec3 c[6];
    traj.PositionCoefficients(c);
    const double dz[5] = {c[1].z(), 2 * c[2].z(), 3 * c[3].z(), 4 * c[4].z(), 5 * c[5].z()};
    ASSERT_TRUE(DepthMonotoneOn(dz, traj.duration)) << "end " << end.transpose();
  }
  const Trajectory back_then_forward =
      Towards(Vec3(0, 0, 2), Vec3(0, 0, -2), Vec3::Zero(), 2.0);  // starts backwards
  Vec3 c[6];
  back_then_forward.PositionCoefficients(c);
  const double dz[5] = {c[1].z(), 2 * c[2].z(), 3 * c[3].z(), 4 * c[4].z(), 5 * c[5].z()};
  EXPECT_FALSE(DepthMonotoneOn(dz, back_then_forward.duration));
  const double nan[5] = {1, std::nan(""), 0, 0, 0};
  EXPECT_FALSE(DepthMonotoneOn(nan, 1.0));
}

// A trajectory that runs into the field of view's floor (z a = r', where the sphere about a
// point reaches out of the image) can never be held there. Each near-cut frustum used to reach
// only half of its query's gap to the floor deeper, so such a check built frusta until the
// 64-section limit (a Zeno staircase, pyramid.cc "The minimum gap"). With the minimum gap it is
// refused a few frusta from the floor: far fewer pyramids, and the same FREE answers.
TEST(PyramidCheckTest, NearCutFrustaDoNotStaircaseTowardsTheFloor) {
  Scene scene;
  scene.intrinsics = RappidsIntrinsics(160, 120);
  scene.depth.assign(160 * 120, 10.0f);  // nothing nearer than 10 m
  scene.Build();
  PyramidChecker::Options with_gap = RadiusOptions(0.2);
  PyramidChecker::Options without_gap = with_gap;
  without_gap.near_cut_min_gap = 0;
  int cases = 0;
  uint64_t built_with = 0, built_without = 0;
  for (double v : {98.0, 102.0, 106.0, 110.0}) {
    for (double u : {20.0, 80.0, 140.0}) {
      // Straight along one ray (the floor is at one depth on it), and curving towards the
      // bottom border as it comes nearer (the floor rises to meet it).
      for (const Vec3& v0 : {Vec3(0, 0, 0), Vec3(0, -1.5, 0.5), Vec3(0.5, -1, 1)}) {
        const Trajectory traj = Towards(scene.image.Deproject(u, v, 2.5), v0, Vec3::Zero(), 2.0);
        PyramidChecker checker(scene.image, with_gap), zeno(scene.image, without_gap);
        const CollisionLabel label = checker.Check(traj);
        const CollisionLabel zeno_label = zeno.Check(traj);
        SCOPED_TRACE(::testing::Message() << "end pixel (" << u << ", " << v << "), v0 "
                                          << v0.transpose() << ": " << checker.pyramids().size()
                                          << " pyramids with the gap, "
                                          << zeno.pyramids().size() << " without");
        EXPECT_EQ(label == CollisionLabel::kFree, zeno_label == CollisionLabel::kFree);
        EXPECT_LE(checker.pyramids().size(), 16u);  // 2-11 here; without the gap 2-42
        built_with += checker.pyramids().size();
        built_without += zeno.pyramids().size();
        ++cases;
      }
    }
  }
  std::printf("[ staircase ] %d trajectories towards the floor: %llu pyramids with the minimum gap, "
              "%llu without\n",
              cases, static_cast<unsigned long long>(built_with),
              static_cast<unsigned long long>(built_without));
  EXPECT_GT(built_without, 3 * built_with);
}

// "The end point first" and "The end point before the turns" (kernels/pyramid.cc): a trajectory
// that turns back in depth and stops where no pyramid reaches, and where none can be inflated, is
// refused in one section, instead of after walking the section from its deepest point; a turning
// trajectory whose end point is covered walks its sections as before and stays FREE.
TEST(PyramidCheckTest, TheEndPointOfATrajectoryTurningBackIsCheckedFirst) {
  Scene scene;
  BuildWall(6.0f, &scene);  // a wall at 6 m filling the view
  PyramidChecker checker(scene.image, RadiusOptions(0.2));
  ASSERT_EQ(checker.Check(StraightTo(Vec3(0, 0, 3.0), 2.0)), CollisionLabel::kFree);
  checker.StopInflating();
  auto deepest = [](const Trajectory& t) {
    double z = 0;
    for (int i = 0; i <= 1000; ++i) z = std::max(z, t.Position(t.duration * i / 1000).z());
    return z;
  };
  // Overshoots to ~2 m deep, then comes back to rest 1.5 m to the side at 0.5 m depth: out of the
  // field of view and of the near ball.
  const Trajectory refused = Towards(Vec3(1.5, 0, 0.5), Vec3(0, 0, 4), Vec3::Zero(), 2.0);
  ASSERT_GT(deepest(refused), 1.5);
  uint64_t before = checker.stats().sections;
  const uint64_t refused_before = checker.stats().inflations_refused;
  EXPECT_EQ(checker.Check(refused), CollisionLabel::kCollides);
  EXPECT_EQ(checker.stats().sections - before, 1u);
  EXPECT_EQ(checker.stats().inflations_refused - refused_before, 1u);
  EXPECT_EQ(checker.stats().end_points_first, 1u);  // its depth turns were not solved
  // While inflating: its end point fails Inflate's one-pixel test (out of view), also in one
  // section, before the z-velocity's turns are solved, and no pyramid is built for it.
  PyramidChecker inflating(scene.image, RadiusOptions(0.2));
  EXPECT_EQ(inflating.Check(refused), CollisionLabel::kCollides);
  EXPECT_EQ(inflating.stats().sections, 1u);
  EXPECT_EQ(inflating.stats().inflations_failed, 1u);
  EXPECT_EQ(inflating.stats().pyramids_built, 0u);
  EXPECT_EQ(inflating.stats().end_points_first, 1u);
  // The same turn back to a point in view: FREE, every section walked.
  const Trajectory kept = Towards(Vec3(0.1, 0, 1.0), Vec3(0, 0, 4), Vec3::Zero(), 2.0);
  ASSERT_GT(deepest(kept), 1.5);
  before = checker.stats().sections;
  EXPECT_EQ(checker.Check(kept), CollisionLabel::kFree);
  EXPECT_GE(checker.stats().sections - before, 2u);
  EXPECT_EQ(checker.stats().end_points_first, 1u);  // the refused one only
  // While inflating, an end point in no pyramid yet that Inflate would grow one for is not
  // answered early: the check goes the usual way, inflates there, and stays FREE.
  PyramidChecker fresh(scene.image, RadiusOptions(0.2));
  EXPECT_EQ(fresh.Check(kept), CollisionLabel::kFree);
  EXPECT_EQ(fresh.stats().end_points_first, 0u);
  EXPECT_GE(fresh.stats().pyramids_built, 1u);
}

// Caps: with a cap of 1 the checker never holds a second pyramid and stays sound; with 0 (none)
// it builds as many as it needs.
TEST(PyramidCheckTest, PyramidCapIsHonouredAndSound) {
  PyramidChecker::Options capped;
  capped.max_pyramids = 1;
  const PaperRun one = CheckPaperDistribution(5, 6, 60, 0.1, capped);
  EXPECT_LE(one.pyramids_max, 1);
  EXPECT_GT(one.refused, 0u);
  const PaperRun none = CheckPaperDistribution(5, 6, 60, 0.1, {});
  EXPECT_GT(none.pyramids_max, 1);
  EXPECT_EQ(none.refused, 0u);

  // A start one pyramid can hold (heading into the image): with the cap of 1 some candidates
  // are FREE, all of them confirmed by sampling.
  const SyntheticDepthImage synthetic = RenderStripScene(RappidsIntrinsics(160, 120), 21);
  DepthImage image;
  ASSERT_TRUE(DepthImage::FromFloat32(synthetic.intrinsics, synthetic.depth.data(),
                                      synthetic.depth.size(), {}, &image)
                  .ok());
  PyramidChecker::Options options = capped;
  options.vehicle_radius = 0.1;
  PyramidChecker checker(image, options);
  const BruteForce truth(image);
  Random rng(21);
  const VehicleState start{Vec3::Zero(), Vec3(0, 0, 2), Vec3::Zero()};
  Counts counts;
  for (int c = 0; c < 100; ++c) {
    const Trajectory traj = DrawRappidsCandidate(synthetic.intrinsics, start, rng).trajectory;
    const CollisionLabel label = checker.Check(traj);
    counts.Add(label);
    if (label == CollisionLabel::kFree) {
      EXPECT_GE(truth.SampledClearance(traj, 0.11, 1000), 0.1 - 1e-9);
    }
  }
  EXPECT_EQ(checker.pyramids().size(), 1u);
  EXPECT_GT(counts.free, 5);
  EXPECT_GT(checker.stats().inflations_refused, 0u);
  std::printf("[ cap ] cap 1: free %d; no cap: free %d, up to %d pyramids\n", one.counts.free,
              none.counts.free, none.pyramids_max);
}

// A tiny inflation budget (real clock): at most one inflation runs, later checks read no pixels,
// and nothing unverified is FREE.
TEST(PyramidCheckTest, TinyInflationBudgetAnswersPromptlyAndNeverFreeUnverified) {
  PyramidChecker::Options tiny;
  tiny.inflation_budget = std::chrono::nanoseconds(1);
  const PaperRun run = CheckPaperDistribution(8, 6, 60, 0.1, tiny);
  EXPECT_LE(run.pyramids_max, 1);
  EXPECT_GT(run.refused, 0u);

  const SyntheticDepthImage synthetic = RenderStripScene(RappidsIntrinsics(160, 120), 3);
  DepthImage image;
  ASSERT_TRUE(DepthImage::FromFloat32(synthetic.intrinsics, synthetic.depth.data(),
                                      synthetic.depth.size(), {}, &image)
                  .ok());
  PyramidChecker::Options past;
  past.vehicle_radius = 0.1;
  past.deadline = PyramidChecker::Clock::now() - std::chrono::seconds(1);
  PyramidChecker checker(image, past);
  Random rng(4);
  const VehicleState start = DrawRappidsInitialState(rng);
  for (int c = 0; c < 100; ++c) {
    EXPECT_NE(checker.Check(DrawRappidsCandidate(synthetic.intrinsics, start, rng).trajectory),
              CollisionLabel::kFree);
  }
  EXPECT_EQ(checker.stats().strip_queries, 0u);
  EXPECT_TRUE(checker.pyramids().empty());
}

// Pyramids are reused across candidates: far fewer are built than candidates checked, and a
// second pass over the same candidates builds fewer still.
TEST(PyramidCheckTest, PyramidsAreReusedAcrossCandidates) {
  const SyntheticDepthImage synthetic = RenderStripScene(RappidsIntrinsics(160, 120), 12);
  DepthImage image;
  ASSERT_TRUE(DepthImage::FromFloat32(synthetic.intrinsics, synthetic.depth.data(),
                                      synthetic.depth.size(), {}, &image)
                  .ok());
  // Whole pyramids (the paper's): near-cut frusta are smaller, so more of them are built (about
  // 0.4 per candidate here), which the budget figures in bench/RESULTS.md account for.
  PyramidChecker::Options options = RadiusOptions(0.1);
  options.near_cut = false;
  PyramidChecker checker(image, options);
  Random rng(5);
  const VehicleState start{Vec3::Zero(), Vec3(0.2, -0.1, 2.5), Vec3(0, 1, 0)};
  std::vector<Trajectory> candidates;
  for (int c = 0; c < 300; ++c)
    candidates.push_back(DrawRappidsCandidate(synthetic.intrinsics, start, rng).trajectory);
  Counts first, second;
  for (const Trajectory& t : candidates) first.Add(checker.Check(t));
  const uint64_t built = checker.stats().pyramids_built;
  for (const Trajectory& t : candidates) second.Add(checker.Check(t));
  std::printf(
      "[ reuse ] %d candidates: %d free, %llu pyramids; second pass %d free, %llu more pyramids\n",
      static_cast<int>(candidates.size()), first.free, static_cast<unsigned long long>(built),
      second.free, static_cast<unsigned long long>(checker.stats().pyramids_built - built));
  EXPECT_LT(built, candidates.size() / 3);
  EXPECT_LT(checker.stats().pyramids_built - built, built);
  EXPECT_GT(first.free, 30);
}

// A section 6.4 scene at width x 3/4 width (the strips image, default depth options) and
// `candidates` trajectories from one initial state.
struct PaperScene {
  DepthImage image;
  std::vector<Trajectory> candidates;
};
PaperScene DrawPaperScene(int width, int candidates, Random& rng) {
  PaperScene scene;
  const SyntheticDepthImage synthetic =
      RenderStripScene(RappidsIntrinsics(width, width * 3 / 4), rng.Next());
  EXPECT_TRUE(DepthImage::FromFloat32(synthetic.intrinsics, synthetic.depth.data(),
                                      synthetic.depth.size(), {}, &scene.image)
                  .ok());
  const VehicleState start = DrawRappidsInitialState(rng);
  for (int c = 0; c < candidates; ++c)
    scene.candidates.push_back(DrawRappidsCandidate(synthetic.intrinsics, start, rng).trajectory);
  return scene;
}

// The gallop (Options::gallop) grows the same rectangles as a strip at a time, so every
// inflation gives the same status and the same pyramid, bit for bit: random 64x48 scenes of
// every kind and section 6.4 scenes at 640x480 (whose rectangles are hundreds of pixels across),
// at random query points and at the deepest points of the candidates' checks.
TEST(PyramidGallopTest, GrowsTheSameRectanglesAsAStripAtATime) {
  Random rng(71);
  uint64_t inflations = 0, built = 0, queries_gallop = 0, queries_strips = 0;
  auto expect_same = [&](const DepthImage& image, PyramidChecker::Options options,
                         const std::vector<Vec3>& queries, const std::vector<Trajectory>& checks) {
    options.gallop = true;
    PyramidChecker gallop(image, options);
    options.gallop = false;
    PyramidChecker strips(image, options);
    for (const Vec3& s : queries) {
      ASSERT_EQ(gallop.Inflate(s), strips.Inflate(s)) << s.transpose();
    }
    for (const Trajectory& t : checks) ASSERT_EQ(gallop.Check(t), strips.Check(t));
    ASSERT_EQ(gallop.pyramids().size(), strips.pyramids().size());
    for (size_t i = 0; i < gallop.pyramids().size(); ++i) {
      const Pyramid &p = gallop.pyramids()[i], &q = strips.pyramids()[i];
      ASSERT_TRUE(p.col_min == q.col_min && p.col_max == q.col_max && p.row_min == q.row_min &&
                  p.row_max == q.row_max && p.expanded_depth == q.expanded_depth &&
                  p.u_min == q.u_min && p.u_max == q.u_max && p.v_min == q.v_min &&
                  p.v_max == q.v_max && p.depth == q.depth && p.near == q.near)
          << "pyramid " << i;
      for (int f = 0; f < 4; ++f) ASSERT_EQ(p.normal[f], q.normal[f]);
    }
    inflations += queries.size();
    built += gallop.pyramids().size();
    queries_gallop += gallop.stats().strip_queries;
    queries_strips += strips.stats().strip_queries;
  };
  auto random_queries = [&](const DepthImage& image, int n) {
    std::vector<Vec3> queries;
    for (int i = 0; i < n; ++i) {
      const double u = rng.Uniform(-0.5, image.width() - 0.5),
                   v = rng.Uniform(-0.5, image.height() - 0.5);
      queries.push_back(image.Deproject(u, v, rng.Uniform(0.3, 6.0)));
    }
    return queries;
  };
  for (int s = 0; s < 60; ++s) {
    Scene scene;
    RandomScene(rng, s % 3, &scene);
    PyramidChecker::Options options = RadiusOptions(rng.Uniform(0.05, 0.3));
    options.near_cut = s % 2 == 0;
    expect_same(scene.image, options, random_queries(scene.image, 100), {});
  }
  for (int s = 0; s < 4; ++s) {
    const PaperScene scene = DrawPaperScene(640, 200, rng);
    PyramidChecker::Options options = RadiusOptions(0.2);
    options.near_cut = s % 2 == 0;
    expect_same(scene.image, options, random_queries(scene.image, 100), scene.candidates);
  }
  std::printf("[ gallop ] %llu inflations, %llu pyramids: %llu queries with the gallop, %llu a "
              "strip at a time\n",
              static_cast<unsigned long long>(inflations), static_cast<unsigned long long>(built),
              static_cast<unsigned long long>(queries_gallop),
              static_cast<unsigned long long>(queries_strips));
  EXPECT_GT(built, inflations / 10);
  EXPECT_LT(queries_gallop, queries_strips / 4);
}

// The failure cache only short-cuts inflations that would fail again: on section 6.4 trajectories
// (no budget, no deadline, so nothing depends on time) every label and every pyramid is the same
// with and without it, and it never costs strip queries.
TEST(PyramidFailureCacheTest, LabelsAndPyramidsAreIdenticalWithAndWithoutTheCache) {
  Random rng(64);
  uint64_t hits = 0, queries_cached = 0, queries_uncached = 0, checks = 0;
  double seconds_cached = 0, seconds_uncached = 0;
  for (int s = 0; s < 12; ++s) {
    const PaperScene scene = DrawPaperScene(160, 300, rng);
    const DepthImage& image = scene.image;
    const std::vector<Trajectory>& candidates = scene.candidates;
    PyramidChecker::Options with = RadiusOptions(0.2), without = RadiusOptions(0.2);
    without.cache_failures = false;
    PyramidChecker cached(image, with), uncached(image, without);
    std::vector<CollisionLabel> a, b;
    auto t0 = std::chrono::steady_clock::now();
    for (const Trajectory& t : candidates) a.push_back(cached.Check(t));
    auto t1 = std::chrono::steady_clock::now();
    for (const Trajectory& t : candidates) b.push_back(uncached.Check(t));
    auto t2 = std::chrono::steady_clock::now();
    seconds_cached += std::chrono::duration<double>(t1 - t0).count();
    seconds_uncached += std::chrono::duration<double>(t2 - t1).count();
    for (size_t i = 0; i < candidates.size(); ++i) {
      ASSERT_EQ(a[i], b[i]) << "scene " << s << " candidate " << i;
    }
    ASSERT_EQ(cached.pyramids().size(), uncached.pyramids().size()) << "scene " << s;
    for (size_t i = 0; i < cached.pyramids().size(); ++i) {
      const Pyramid &p = cached.pyramids()[i], &q = uncached.pyramids()[i];
      ASSERT_TRUE(p.u_min == q.u_min && p.u_max == q.u_max && p.v_min == q.v_min &&
                  p.v_max == q.v_max && p.depth == q.depth)
          << "scene " << s << " pyramid " << i;
    }
    EXPECT_EQ(cached.stats().inflations_failed, uncached.stats().inflations_failed);
    EXPECT_EQ(cached.stats().sections, uncached.stats().sections);
    EXPECT_EQ(uncached.stats().failure_cache_hits, 0u);
    hits += cached.stats().failure_cache_hits;
    queries_cached += cached.stats().strip_queries;
    queries_uncached += uncached.stats().strip_queries;
    checks += candidates.size();
  }
  std::printf(
      "[ failure cache ] %llu checks: %llu hits; strip queries %llu with, %llu without "
      "(%.2f / %.2f us per check, one noisy run each)\n",
      static_cast<unsigned long long>(checks), static_cast<unsigned long long>(hits),
      static_cast<unsigned long long>(queries_cached),
      static_cast<unsigned long long>(queries_uncached), 1e6 * seconds_cached / checks,
      1e6 * seconds_uncached / checks);
  // Few hits here: the deepest points of section 6.4 candidates rarely fall in a pixel that
  // already failed (the next test hits the cache on purpose).
  EXPECT_LE(queries_cached, queries_uncached);
}

// A failure that went through growth is cached: the same query, and deeper ones in the same
// pixel, fail again in O(1) (no strip query), and a checker without the cache agrees on each.
TEST(PyramidFailureCacheTest, DeeperQueriesInAFailedPixelHitTheCacheAndReallyFail) {
  Random rng(65);
  int cached_failures = 0, deeper_hits = 0;
  for (int s = 0; s < 6; ++s) {
    const SyntheticDepthImage synthetic = RenderStripScene(RappidsIntrinsics(160, 120), rng.Next());
    DepthImage image;
    ASSERT_TRUE(DepthImage::FromFloat32(synthetic.intrinsics, synthetic.depth.data(),
                                        synthetic.depth.size(), {}, &image)
                    .ok());
    PyramidChecker::Options without = RadiusOptions(0.2);
    without.cache_failures = false;
    PyramidChecker checker(image, RadiusOptions(0.2)), reference(image, without);
    for (int q = 0; q < 400; ++q) {
      const double u = rng.Uniform(-0.5, 159.5), v = rng.Uniform(-0.5, 119.5);
      const Vec3 p = image.Deproject(u, v, rng.Uniform(0.3, 6));
      const uint64_t queries = checker.stats().strip_queries;
      if (checker.Inflate(p) != InflationStatus::kNoValidPyramid) continue;
      if (checker.stats().strip_queries == queries) continue;  // failed fast, nothing to cache
      const uint64_t hits = checker.stats().failure_cache_hits;
      const uint64_t after = checker.stats().strip_queries;
      EXPECT_EQ(checker.Inflate(p), InflationStatus::kNoValidPyramid);
      if (checker.stats().failure_cache_hits == hits) continue;  // not provably repeated
      ++cached_failures;
      EXPECT_EQ(checker.stats().strip_queries, after);
      // Deeper points anywhere in the same pixel: a hit must be a real failure.
      const double col = std::floor(u + 0.5), row = std::floor(v + 0.5);
      for (int k = 0; k < 20; ++k) {
        const Vec3 deeper = image.Deproject(
            std::clamp(col + rng.Uniform(-0.5, 0.5), -0.5, 159.49),
            std::clamp(row + rng.Uniform(-0.5, 0.5), -0.5, 119.49), p.z() * rng.Uniform(1, 1.5));
        const uint64_t before_hits = checker.stats().failure_cache_hits;
        const InflationStatus status = checker.Inflate(deeper);
        if (checker.stats().failure_cache_hits == before_hits) continue;
        ++deeper_hits;
        EXPECT_EQ(status, InflationStatus::kNoValidPyramid);
        EXPECT_EQ(reference.Inflate(deeper), InflationStatus::kNoValidPyramid)
            << "scene " << s << " query " << q << " deeper " << k;
      }
    }
  }
  std::printf("[ failure cache ] %d cached failures, %d deeper queries answered by the cache\n",
              cached_failures, deeper_hits);
  EXPECT_GT(cached_failures, 10);
  EXPECT_GT(deeper_hits, 10);
}


// ---------------------------------------------------------------------------------------------
// The batched containment scan (kernels/batch/pyramid_lanes.h) on every SIMD target the machine
// has and the scalar fallback: the same pyramid as the scalar scan, and so the same labels.

class PyramidTableTest : public ::testing::TestWithParam<int64_t> {
 protected:
  void SetUp() override { ForceSimdTargetForTest(GetParam()); }
  void TearDown() override { ForceSimdTargetForTest(0); }
};

std::string PyramidTargetName(const ::testing::TestParamInfo<int64_t>& info) {
  return SimdTargetName(info.param);
}

INSTANTIATE_TEST_SUITE_P(EveryTarget, PyramidTableTest,
                         ::testing::ValuesIn(AvailableSimdTargets()), PyramidTargetName);

// DepthMinima's builds in lanes, on this target: the lanes' minima equal the scalar ones for
// every length (tails included), and the strip and rectangle minima built from them match brute
// force.
TEST_P(PyramidTableTest, DepthMinimaBuildsAreTheScalarMinima) {
  Random rng(23);
  for (int trial = 0; trial < 400; ++trial) {
    const size_t n = static_cast<size_t>(rng.Uniform(0, 100));
    std::vector<float> v(n), acc(n);
    for (float& x : v) x = static_cast<float>(rng.Uniform(0.1, 10));
    for (float& x : acc) x = static_cast<float>(rng.Uniform(0.1, 10));
    float scalar_min = INFINITY;
    for (float x : v) scalar_min = std::min(scalar_min, x);
    ASSERT_EQ(MinOfFloats(v.data(), n), scalar_min) << n;
    std::vector<float> expected(n), out(n);
    for (size_t i = 0; i < n; ++i) expected[i] = std::min(acc[i], v[i]);
    LaneMin(acc.data(), v.data(), out.data(), n);
    ASSERT_EQ(out, expected) << n;
    LaneMin(acc.data(), v.data(), acc.data(), n);  // in place
    ASSERT_EQ(acc, expected) << n;
    const size_t block = 1 + static_cast<size_t>(rng.Uniform(0, 20));
    std::vector<float> blocks((n + block - 1) / block, -1.0f);
    BlockMinima(v.data(), n, block, blocks.data());
    for (size_t b = 0; b < blocks.size(); ++b) {
      float m = INFINITY;
      for (size_t i = b * block; i < std::min(n, (b + 1) * block); ++i) m = std::min(m, v[i]);
      ASSERT_EQ(blocks[b], m) << "n " << n << " block " << block << " b " << b;
    }
    // A rectangle of a row-major image: rows x cols at an offset, the row stride wider.
    if (n > 0) {
      const size_t stride = n, offset = static_cast<size_t>(rng.Uniform(0, n));
      const size_t cols = static_cast<size_t>(rng.Uniform(0, n - offset + 1));
      const size_t rows = static_cast<size_t>(rng.Uniform(0, 6));
      std::vector<float> image(stride * std::max<size_t>(rows, 1));
      for (float& x : image) x = static_cast<float>(rng.Uniform(0.1, 10));
      float m = INFINITY;
      for (size_t r = 0; r < rows; ++r) {
        for (size_t j = 0; j < cols; ++j) m = std::min(m, image[r * stride + offset + j]);
      }
      ASSERT_EQ(MinOfRows(image.data() + offset, stride, rows, cols), m)
          << rows << " x " << cols << " at " << offset << " of " << stride;
    }
  }
  ExpectDepthMinimaMatchBruteForce(29);
}

// The pyramids a checker (r = 0.2 m, at most `cap` pyramids) builds while checking the scene's
// candidates once: real inflations, near-cut ones included.
std::vector<Pyramid> CachedPyramids(const PaperScene& scene, size_t cap) {
  PyramidChecker::Options options = RadiusOptions(0.2);
  options.max_pyramids = cap;
  PyramidChecker checker(scene.image, options);
  for (const Trajectory& t : scene.candidates) checker.Check(t);
  return checker.pyramids();
}

// Pyramids from real inflations (near-cut ones included), then points inside, outside, exactly
// on the lateral planes and on the base and near planes (rounding decides those: the lanes must
// decide them as Contains does), the apex and points behind it; every `from`.
TEST_P(PyramidTableTest, LastContainingIsTheScalarScan) {
  Random rng(91);
  uint64_t points = 0, found = 0, boundary = 0;
  for (int s = 0; s < 6; ++s) {
    const PaperScene scene = DrawPaperScene(160, 400, rng);
    const std::vector<Pyramid> pyramids = CachedPyramids(scene, 60);
    ASSERT_GE(pyramids.size(), 10u) << "scene " << s;
    PyramidTable table;
    for (const Pyramid& q : pyramids) table.Add(q.normal, q.depth, q.near);
    ASSERT_EQ(table.size(), static_cast<int>(pyramids.size()));
    const CameraIntrinsics& k = scene.image.intrinsics();
    for (int i = 0; i < 3000; ++i) {
      const Pyramid& q = pyramids[rng.Next() % pyramids.size()];
      Vec3 p;
      const int kind = static_cast<int>(rng.Next() % 6);
      const double z = kind == 4 ? (rng.Uniform(0, 1) < 0.5 ? q.depth : q.near)
                                 : rng.Uniform(std::max(0.0, q.near - 0.5), q.depth + 0.5);
      double u = rng.Uniform(q.u_min - 2, q.u_max + 2), v = rng.Uniform(q.v_min - 2, q.v_max + 2);
      if (kind == 1) u = rng.Uniform(0, 1) < 0.5 ? q.u_min : q.u_max;  // on a lateral plane
      if (kind == 2) v = rng.Uniform(0, 1) < 0.5 ? q.v_min : q.v_max;
      boundary += kind == 1 || kind == 2 || kind == 4;
      p = Vec3((u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z);
      if (kind == 5) p = rng.Uniform(0, 1) < 0.3 ? Vec3(0, 0, 0) : Vec3(rng.Uniform(-1, 1), rng.Uniform(-1, 1), -rng.Uniform(0, 1));
      for (int from = table.size() - 1; from >= -1; from -= 1 + static_cast<int>(rng.Next() % 7)) {
        int expected = from;
        while (expected >= 0 && !pyramids[expected].Contains(p)) --expected;
        ASSERT_EQ(table.LastContaining(p, from), expected)
            << "scene " << s << " point " << p.transpose() << " from " << from;
        found += expected >= 0;
        ++points;
      }
    }
  }
  std::printf("[ pyramid table ] %s: %llu scans (%llu found one), %llu boundary points\n",
              SimdTargetName(), static_cast<unsigned long long>(points),
              static_cast<unsigned long long>(found), static_cast<unsigned long long>(boundary));
  EXPECT_GT(found, points / 10);
}

// The four faces' Bernstein test in lanes against QuarticPositiveOn, face by face: the faces of
// real pyramids against real candidates' coefficients on random sub-intervals, plus planes
// through the apex tangent to the path (q with a root near an interval end, where the decision
// hangs on the margin) and random normals.
TEST_P(PyramidTableTest, PositiveFacesIsTheScalarTestFaceByFace) {
  Random rng(93);
  uint64_t faces = 0, positive = 0;
  const PaperScene scene = DrawPaperScene(160, 300, rng);
  const std::vector<Pyramid> pyramids = CachedPyramids(scene, 40);
  ASSERT_GE(pyramids.size(), 10u);
  for (int i = 0; i < 20000; ++i) {
    const Trajectory& traj = scene.candidates[rng.Next() % scene.candidates.size()];
    Vec3 c[6];
    traj.PositionCoefficients(c);
    Vec3 normal[4];
    const int kind = static_cast<int>(rng.Next() % 3);
    if (kind == 0) {
      for (int f = 0; f < 4; ++f) normal[f] = pyramids[rng.Next() % pyramids.size()].normal[f];
    } else {
      for (int f = 0; f < 4; ++f) {
        normal[f] = Vec3(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1)).normalized();
        if (kind == 2) {  // a plane through the apex and the path's point at some time: q(t_k) ~ 0
          const double tk = rng.Uniform(0, traj.duration);
          Vec3 p = c[5];
          for (int k = 4; k >= 1; --k) p = p * tk + c[k];
          p *= tk;
          normal[f] = (normal[f] - normal[f].dot(p.normalized()) * p.normalized()).normalized();
        }
      }
    }
    double lo = rng.Uniform(0, traj.duration), hi = rng.Uniform(0, traj.duration);
    if (lo > hi) std::swap(lo, hi);
    if (rng.Next() % 4 == 0) hi = std::nextafter(lo, traj.duration + 1);  // a sliver
    const int bits = PositiveFaces(normal, c, lo, hi);
    for (int f = 0; f < 4; ++f) {
      const double q[5] = {PlaneDot(normal[f], c[1]), PlaneDot(normal[f], c[2]),
                           PlaneDot(normal[f], c[3]), PlaneDot(normal[f], c[4]),
                           PlaneDot(normal[f], c[5])};
      const bool expected = QuarticPositiveOn(q, lo, hi);
      ASSERT_EQ((bits >> f & 1) != 0, expected)
          << "case " << i << " face " << f << " on [" << lo << ", " << hi << "]";
      positive += expected;
      ++faces;
    }
  }
  std::printf("[ pyramid faces ] %s: %llu faces, %llu positive\n", SimdTargetName(),
              static_cast<unsigned long long>(faces), static_cast<unsigned long long>(positive));
  EXPECT_GT(positive, faces / 10);
  EXPECT_LT(positive, faces - faces / 10);
}

// The checker with the batched scan and with the scalar one: every label, every pyramid and the
// statistics, on section 6.4 scenes (no budget, no deadline: nothing depends on time), near-cut
// and whole pyramids.
// 64 scenes x 800 candidates x 2 passes: 102,400 labels on each target (the 10^5 in
// ctest; `rapidplan-bench-batch --verify-cases N` runs more, with the planner's own options).
TEST_P(PyramidTableTest, CheckerLabelsAreTheSameWithTheScalarScan) {
  Random rng(92);
  uint64_t labels = 0, free = 0;
  for (int s = 0; s < 64; ++s) {
    const PaperScene scene = DrawPaperScene(160, 800, rng);
    PyramidChecker::Options batched = RadiusOptions(0.2);
    batched.near_cut = s % 2 == 0;
    PyramidChecker::Options scalar = batched;
    scalar.batched_scan = false;
    PyramidChecker a(scene.image, batched), b(scene.image, scalar);
    for (size_t i = 0; i < scene.candidates.size(); ++i) {
      const CollisionLabel label = a.Check(scene.candidates[i]);
      ASSERT_EQ(label, b.Check(scene.candidates[i])) << "scene " << s << " candidate " << i;
      ++labels;
      free += label == CollisionLabel::kFree;
    }
    // Then with the pyramids fixed (Table 6.1's checking phase).
    a.StopInflating();
    b.StopInflating();
    for (size_t i = 0; i < scene.candidates.size(); ++i) {
      const CollisionLabel label = a.Check(scene.candidates[i]);
      ASSERT_EQ(label, b.Check(scene.candidates[i]))
          << "scene " << s << " candidate " << i << " (no inflation)";
      ++labels;
      free += label == CollisionLabel::kFree;
    }
    ASSERT_EQ(a.pyramids().size(), b.pyramids().size());
    EXPECT_EQ(a.stats().sections, b.stats().sections);
    EXPECT_EQ(a.stats().near_ball_sections, b.stats().near_ball_sections);
    EXPECT_EQ(a.stats().end_points_first, b.stats().end_points_first);
    EXPECT_EQ(a.stats().inflations_failed, b.stats().inflations_failed);
    EXPECT_EQ(a.stats().inflations_refused, b.stats().inflations_refused);
  }
  std::printf("[ %s ] %llu labels the same, %.1f %% FREE\n", SimdTargetName(GetParam()).c_str(),
              static_cast<unsigned long long>(labels), 100.0 * free / labels);
  EXPECT_GE(labels, 100000u);
  EXPECT_GT(free, labels / 50);  // the labels are not all COLLIDES
}

}  // namespace
}  // namespace rapidplan
