// A convex polytope given both ways: half-spaces (n_i . p <= o_i) and vertices. The two must
// describe the same solid (Create checks it, down to rebuilding the corners from the planes:
// O(planes^4), so keep planes to a few dozen). Both are kept because the exact closest point needs
// them: the half-spaces give the inside test and the face projections, the vertices give the edges
// (pairs of vertices that share two faces), the corners and each face's polygon (which decides
// whether a face projection lies on the face).
//
// Example: the unit cube
//   std::vector<Vec3> normals = {{1,0,0}, {-1,0,0}, {0,1,0}, {0,-1,0}, {0,0,1}, {0,0,-1}};
//   std::vector<double> offsets(6, 1.0);
//   std::vector<Vec3> vertices = ...8 corners...;
//   Polytope cube;
//   Status s = Polytope::Create(normals, offsets, vertices, &cube);
#pragma once

#include <utility>
#include <vector>

#include <Eigen/Core>

#include "kernels/status.h"

namespace rapidplan {

class Polytope {
 public:
  using Vec3 = Eigen::Vector3d;

  // Validates and builds. Errors say which plane or vertex is wrong (indices as given), e.g.
  // "vertices[4] is outside planes[2] by 0.3 m", "planes[1] touches 2 vertices; a face needs 3".
  static Status Create(const std::vector<Vec3>& normals, const std::vector<double>& offsets,
                       const std::vector<Vec3>& vertices, Polytope* out);

  // Exact closest point of the solid to x (x itself when inside). No allocation.
  Vec3 ClosestPoint(const Vec3& x) const;
  bool Contains(const Vec3& x) const;

  const std::vector<Vec3>& normals() const { return normals_; }  // unit length
  const std::vector<double>& offsets() const { return offsets_; }
  const std::vector<Vec3>& vertices() const { return vertices_; }
  const std::vector<std::pair<int, int>>& edges() const { return edges_; }
  Vec3 Centroid() const;

 private:
  // Whether p, a point on face f's plane, lies on the face's polygon (to within tolerance_ in the
  // plane).
  bool OnFace(size_t f, const Vec3& p) const;

  std::vector<Vec3> normals_;
  std::vector<double> offsets_;
  std::vector<Vec3> vertices_;
  std::vector<std::pair<int, int>> edges_;
  // Per face, the vertices on its plane in counter-clockwise order about its outward normal (a
  // fan from the first covers the face's polygon).
  std::vector<std::vector<int>> face_vertices_;
  double tolerance_ = 0;  // for "on a plane", scaled to the polytope's size
};

}  // namespace rapidplan
