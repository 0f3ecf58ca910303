#include "scenes/obj_mesh.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>

#include "kernels/random.h"
#include "tests/support/temp_files.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

// The cube [-1, 1]^3 as six quads, with the clutter real exporters write: comments, object and
// group names, texture coordinates and normals, v/t/n references, and negative indices.
const char kCubeObj[] =
    "# a unit cube\n"
    "mtllib cube.mtl\n"
    "o Cube\n"
    "v -1 -1 -1\n"
    "v  1 -1 -1\n"
    "v -1  1 -1\n"
    "v  1  1 -1\n"
    "v -1 -1  1\n"
    "v  1 -1  1\n"
    "v -1  1  1\n"
    "v  1  1  1 1.0\n"
    "vt 0 0\n"
    "vn 0 0 -1\n"
    "g sides\n"
    "usemtl grey\n"
    "s off\n"
    "f 1/1/1 3/1/1 4/1/1 2/1/1\n"   // z = -1
    "f 5//1 6//1 8//1 7//1\n"       // z = +1
    "f -8/1 -7/1 -3/1 -4/1\n"       // y = -1: vertices 1 2 6 5
    "f -6 -5 -1 -2\r\n"             // y = +1: vertices 3 4 8 7 (CRLF line)
    "f 1 5 7 3 # x = -1\n"
    "f 2 4 8 6\n";                  // x = +1

TEST(ObjMesh, ParsesQuadsNegativeIndicesAndIgnoresTheRest) {
  TriangleMesh mesh;
  const Status s = ParseObjMesh(kCubeObj, "cube.obj", &mesh);
  ASSERT_OK(s);
  ASSERT_EQ(mesh.vertices_W.size(), 8u);
  ASSERT_EQ(mesh.triangles.size(), 12u);
  EXPECT_EQ(mesh.vertices_W[7], Vec3(1, 1, 1));
  // Fans from each quad's first vertex: f 1 3 4 2 -> (0 2 3), (0 3 1).
  EXPECT_EQ(mesh.triangles[0], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(mesh.triangles[1], Eigen::Vector3i(0, 3, 1));
  // f -8 -7 -3 -4 after 8 vertices is f 1 2 6 5.
  EXPECT_EQ(mesh.triangles[4], Eigen::Vector3i(0, 1, 5));
  EXPECT_EQ(mesh.triangles[5], Eigen::Vector3i(0, 5, 4));
  EXPECT_EQ(mesh.triangles[6], Eigen::Vector3i(2, 3, 7));
}

TEST(ObjMesh, ErrorsNameTheLine) {
  struct Case {
    const char* text;
    const char* expected;
  };
  const Case cases[] = {
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "bad.obj:4: vertex index 4 is out of range (3 vertices"},
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 -4\n", "bad.obj:5: vertex index -4 is out of range"},
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "bad.obj:4: vertex index 0 is invalid"},
      {"v 0 0 0\nv 1 0 0\nf 1 2\n", "bad.obj:3: a face needs at least 3 vertices, found 2"},
      {"# header\nv 0 zero 0\n", "bad.obj:2: vertex coordinate 'zero' is not a finite number"},
      {"v 0 0\n", "bad.obj:1: a vertex needs 3 coordinates, found 2"},
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x/1\n", "bad.obj:4: face vertex 'x/1' is not an index"},
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nv nan 0 0\n", "bad.obj:5: vertex coordinate 'nan'"},
      {"v 0 0 0\nvn 0 0 1\n", "bad.obj: no faces"},
  };
  for (const Case& c : cases) {
    TriangleMesh mesh;
    const Status s = ParseObjMesh(c.text, "bad.obj", &mesh);
    EXPECT_EQ(s.code(), Status::Code::kInvalidArgument) << c.text;
    EXPECT_EQ(s.message().rfind(c.expected, 0), 0u) << "got: " << s.message();
  }
}

TEST(ObjMesh, ReadsAFile) {
  const std::string path = testing::TempPath("cube.obj");
  ASSERT_TRUE(testing::WriteFile(path, kCubeObj));
  TriangleMesh mesh;
  const Status s = ReadObjMeshFile(path, &mesh);
  std::remove(path.c_str());
  ASSERT_OK(s);
  EXPECT_EQ(mesh.triangles.size(), 12u);

  const Status missing = ReadObjMeshFile(path, &mesh);
  EXPECT_EQ(missing.code(), Status::Code::kNotFound);
  EXPECT_NE(missing.message().find(path), std::string::npos);
}

// The OBJ cube as a ground-truth obstacle, moved to (3, 0, 0) and scaled to half-size 0.5.
TriangleMesh PlacedCube() {
  TriangleMesh mesh;
  EXPECT_OK(ParseObjMesh(kCubeObj, "cube.obj", &mesh));
  for (Vec3& v : mesh.vertices_W) v = Vec3(3, 0, 0) + 0.5 * v;
  return mesh;
}

TEST(ObjMeshGroundTruth, DistancesEqualTheBoxItMeshes) {
  const ConvexObstacle box = ConvexObstacle::MakeBox(Vec3(3, 0, 0), Vec3(0.5, 0.5, 0.5));
  std::unique_ptr<GroundTruth> truth;
  ASSERT_OK(GroundTruth::Create(ConvexScene{}, {PlacedCube()}, &truth));
  EXPECT_TRUE(truth->MeshIsClosed(0));
  Random rng(7);
  for (int k = 0; k < 2000; ++k) {
    const Vec3 p(rng.Uniform(1, 5), rng.Uniform(-2, 2), rng.Uniform(-2, 2));
    const double d = truth->SignedDistance(p, 0);
    ASSERT_NEAR(std::max(0.0, d), box.Distance(p), 1e-9);
    // Inside by ray parity: minus the depth.
    if (box.Distance(p) == 0) {
      const Vec3 q = (p - box.center).cwiseAbs();
      ASSERT_NEAR(d, -(box.half_extents - q).minCoeff(), 1e-9);
    }
  }
}

TEST(ObjMeshGroundTruth, TrajectoryThroughTheCubeCollidesAndPastItIsFree) {
  std::unique_ptr<GroundTruth> truth;
  ASSERT_OK(GroundTruth::Create(ConvexScene{}, {PlacedCube()}, &truth));
  const double radius = 0.1;

  const GroundTruthResult through =
      truth->Check(Trajectory::ConstantVelocity(Vec3(0, 0.2, 0.1), Vec3(3, 0, 0), 2), radius, 1e-6);
  EXPECT_EQ(through.label, CollisionLabel::kCollides);
  EXPECT_NEAR(through.first_contact_time, (2.5 - radius) / 3, 1e-6);

  const GroundTruthResult past =
      truth->Check(Trajectory::ConstantVelocity(Vec3(0, 1.0, 0.1), Vec3(3, 0, 0), 2), radius, 1e-6);
  EXPECT_EQ(past.label, CollisionLabel::kFree);
  EXPECT_NEAR(past.clearance, 0.5 - radius, 1e-9);

  const GroundTruthResult from_inside =
      truth->Check(Trajectory::ConstantVelocity(Vec3(3.1, 0, 0), Vec3(0, 0, 1), 1), radius, 1e-6);
  EXPECT_EQ(from_inside.label, CollisionLabel::kCollides);
  EXPECT_EQ(from_inside.first_contact_time, 0);
  EXPECT_NEAR(from_inside.clearance, -0.4 - radius, 1e-9);
}

// Without its top face the cube is an open surface: only its walls are obstacles, and a point in
// the middle of the box is not in contact with anything.
TEST(ObjMeshGroundTruth, OpenMeshesAreSurfacesOnly) {
  TriangleMesh open = PlacedCube();
  open.triangles.erase(open.triangles.begin() + 2, open.triangles.begin() + 4);  // z = +1 quad
  std::unique_ptr<GroundTruth> truth;
  ASSERT_OK(GroundTruth::Create(ConvexScene{}, {open}, &truth));
  EXPECT_FALSE(truth->MeshIsClosed(0));
  const double radius = 0.1;
  const GroundTruthResult inside =
      truth->Check(Trajectory::ConstantVelocity(Vec3(3, 0, -0.2), Vec3(0, 0, 0.5), 1), radius, 1e-6);
  EXPECT_EQ(inside.label, CollisionLabel::kFree);
  EXPECT_NEAR(inside.clearance, 0.3 - radius, 1e-9);  // at t = 0, 0.3 m above the floor
  const GroundTruthResult out_the_top =
      truth->Check(Trajectory::ConstantVelocity(Vec3(3, 0, 0), Vec3(0, 0, 2), 1), radius, 1e-6);
  EXPECT_EQ(out_the_top.label, CollisionLabel::kFree);
  const GroundTruthResult through_a_wall =
      truth->Check(Trajectory::ConstantVelocity(Vec3(3, 0, 0), Vec3(2, 0, 0), 1), radius, 1e-6);
  EXPECT_EQ(through_a_wall.label, CollisionLabel::kCollides);
}

}  // namespace
}  // namespace rapidplan
