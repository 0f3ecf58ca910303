#include "kernels/polytope.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "kernels/random.h"
#include "tests/kernels/shapes.h"

namespace rapidplan {
namespace {

using Vec3 = Eigen::Vector3d;

TEST(Polytope, CreateRejectsInconsistentDescriptions) {
  const testing::PolytopeSpec cube = testing::Cube();
  Polytope p;
  EXPECT_TRUE(Polytope::Create(cube.normals, cube.offsets, cube.vertices, &p).ok());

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
    ASSERT_TRUE(Polytope::Create(spec.normals, spec.offsets, spec.vertices, &p).ok());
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

}  // namespace
}  // namespace rapidplan
