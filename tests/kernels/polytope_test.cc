#include "kernels/polytope.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "kernels/random.h"
#include "tests/kernels/shapes.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

using Vec3 = Eigen::Vector3d;

TEST(Polytope, CreateRejectsInconsistentDescriptions) {
  const testing::PolytopeSpec cube = testing::Cube();
  Polytope p;
  EXPECT_OK(Polytope::Create(cube.normals, cube.offsets, cube.vertices, &p));

  std::vector<Vec3> moved = cube.vertices;
  moved[4].x() += 2.5;
  Status s = Polytope::Create(cube.normals, cube.offsets, moved, &p);
  EXPECT_NE(s.message().find("vertices[4] is outside planes[0]"), std::string::npos) << s.message();

  std::vector<Vec3> zero_normal = cube.normals;
  zero_normal[2] = Vec3::Zero();
  s = Polytope::Create(zero_normal, cube.offsets, cube.vertices, &p);
  EXPECT_NE(s.message().find("planes[2].normal must be non-zero"), std::string::npos) << s.message();

  std::vector<double> loose = cube.offsets;
  loose[5] = 2;  // a plane no vertex lies on
  s = Polytope::Create(cube.normals, loose, cube.vertices, &p);
  EXPECT_FALSE(s.ok());

  s = Polytope::Create({cube.normals.begin(), cube.normals.begin() + 3}, {1, 1, 1}, cube.vertices, &p);
  EXPECT_NE(s.message().find("at least 4"), std::string::npos) << s.message();

  // Found in review: the cube's planes with the corners (1, 1, 1) and (-1, -1, -1) left out. Every
  // face still has 3 vertices and every vertex 3 planes, but the closest point from the vertices'
  // edges was wrong by 1.6 m and the fast checker said FREE through the missing corner.
  std::vector<Vec3> two_missing;
  for (const Vec3& v : cube.vertices) {
    if (v != Vec3(1, 1, 1) && v != Vec3(-1, -1, -1)) two_missing.push_back(v);
  }
  s = Polytope::Create(cube.normals, cube.offsets, two_missing, &p);
  EXPECT_NE(s.message().find("that is not among the vertices"), std::string::npos) << s.message();
  // An extra vertex inside a face is not a corner.
  std::vector<Vec3> extra = cube.vertices;
  extra.push_back(Vec3(1, 0, 0));
  s = Polytope::Create(cube.normals, cube.offsets, extra, &p);
  EXPECT_FALSE(s.ok());
}

// q is the closest point of a convex set to x iff q is in the set and (x - q).(v - q) <= 0 for
// every point v of the set, which for a polytope it suffices to check at the vertices.
TEST(Polytope, ClosestPointSatisfiesTheOptimalityCondition) {
  Random rng(31);
  int outside = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const testing::PolytopeSpec spec = testing::RandomPolytope(rng);
    Polytope p;
    ASSERT_OK(Polytope::Create(spec.normals, spec.offsets, spec.vertices, &p));
    for (int k = 0; k < 20; ++k) {
      const Vec3 x(rng.Uniform(-4, 4), rng.Uniform(-4, 4), rng.Uniform(-4, 4));
      const Vec3 q = p.ClosestPoint(x);
      if (p.Contains(x)) {
        EXPECT_EQ(q, x);
        continue;
      }
      ++outside;
      for (size_t f = 0; f < p.normals().size(); ++f) {
        ASSERT_LE(p.normals()[f].dot(q) - p.offsets()[f], 1e-8) << "trial " << trial;
      }
      for (const Vec3& v : p.vertices()) {
        ASSERT_LE((x - q).dot(v - q), 1e-8 * (1 + (x - q).norm())) << "trial " << trial;
      }
    }
  }
  EXPECT_GT(outside, 10000);
}

// From fuzz/regressions/fuzz_convex/sliver-tetrahedron-closest-point: corners 2 and 3 are 6e-8 m
// apart, so faces 2 (corners 3, 0, 1) and 3 (corners 0, 1, 2) meet at edge 0-1 at an angle of
// about 1e-7 rad. The projection of x onto face 2's plane is 9 mm past edge 0-1, yet within
// 1e-9 m of face 3's plane; ClosestPoint took it, and the distance came out 0.17191 m. The exact
// distance (in rational arithmetic, from the corners as given) is that to edge 0-1.
TEST(Polytope, SliverTetrahedronClosestPointIsOnTheEdge) {
  const Vec3 corners[4] = {{0.020000004982575773, 0.34117642146096938, 8.2189217209815989e-09},
                           {-0.22218759565665097, 0.60682559074061571, -0.9999999324092641},
                           {-0.97999993564561005, -0.65882354943520016, -0.9999999324092641},
                           {-0.97999993564561005, -0.65882360903984494, -0.99999999201390888}};
  const Vec3 x(0.14565637989734226, 0.28540948251621473, -0.13175409765338983);
  const double exact = 0.17213803116204357;
  // The planes as fuzz_convex builds them: face f has the three corners other than f.
  const Vec3 centroid = (corners[0] + corners[1] + corners[2] + corners[3]) / 4;
  std::vector<Vec3> normals, vertices(corners, corners + 4);
  std::vector<double> offsets;
  for (int f = 0; f < 4; ++f) {
    const Vec3& a = corners[(f + 1) % 4];
    Vec3 n = (corners[(f + 2) % 4] - a).cross(corners[(f + 3) % 4] - a);
    if (n.dot(centroid - a) > 0) n = -n;
    normals.push_back(n);
    offsets.push_back(n.dot(a));
  }
  Polytope p;
  ASSERT_OK(Polytope::Create(normals, offsets, vertices, &p));
  ASSERT_FALSE(p.Contains(x));
  const Vec3 q = p.ClosestPoint(x);
  EXPECT_NEAR((x - q).norm(), exact, 1e-12);
  // q is on edge 0-1.
  const Vec3 d = corners[1] - corners[0];
  EXPECT_LT(d.cross(q - corners[0]).norm() / d.norm(), 1e-12);

  // Points about the sliver, against the distance to its four triangles (each triangle's plane
  // when the projection is inside it, otherwise its nearest side).
  auto segment = [](const Vec3& y, const Vec3& a, const Vec3& b) {
    const Vec3 ab = b - a;
    const double s = std::clamp((y - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    return (y - (a + s * ab)).norm();
  };
  auto triangle = [&](const Vec3& y, const Vec3& a, const Vec3& b, const Vec3& c) {
    const Vec3 n = (b - a).cross(c - a);
    const double along = (y - a).dot(n) / n.squaredNorm();
    const Vec3 r = y - along * n;
    if ((b - r).cross(c - r).dot(n) >= 0 && (c - r).cross(a - r).dot(n) >= 0 &&
        (a - r).cross(b - r).dot(n) >= 0) {
      return std::fabs(along) * n.norm();
    }
    return std::min({segment(y, a, b), segment(y, b, c), segment(y, c, a)});
  };
  Random rng(7);
  for (int k = 0; k < 20000; ++k) {
    const Vec3 y = centroid + Vec3(rng.Uniform(-1.5, 1.5), rng.Uniform(-1.5, 1.5),
                                   rng.Uniform(-1.5, 1.5));
    if (p.Contains(y)) continue;
    double reference = HUGE_VAL;
    for (int f = 0; f < 4; ++f) {
      reference = std::min(reference, triangle(y, corners[(f + 1) % 4], corners[(f + 2) % 4],
                                               corners[(f + 3) % 4]));
    }
    ASSERT_NEAR((y - p.ClosestPoint(y)).norm(), reference, 1e-9) << "point " << k;
  }
}

}  // namespace
}  // namespace rapidplan
