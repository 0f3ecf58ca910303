// Polytopes for tests: a few solids with known faces and corners, and random rigid placements of
// them, given as the half-spaces and vertices Polytope::Create takes.
#pragma once

#include <vector>

#include <Eigen/Geometry>

#include "kernels/random.h"

namespace rapidplan::testing {

struct PolytopeSpec {
  std::vector<Eigen::Vector3d> normals;
  std::vector<double> offsets;
  std::vector<Eigen::Vector3d> vertices;
};

inline PolytopeSpec Cube() {
  PolytopeSpec s;
  for (int axis = 0; axis < 3; ++axis) {
    for (double sign : {1.0, -1.0}) {
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      n[axis] = sign;
      s.normals.push_back(n);
      s.offsets.push_back(1);
    }
  }
  for (int i = 0; i < 8; ++i) {
    s.vertices.emplace_back(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1);
  }
  return s;
}

inline PolytopeSpec Tetrahedron() {
  PolytopeSpec s;
  s.vertices = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
  for (const auto& v : s.vertices) {
    s.normals.push_back(-v);  // the face opposite v
    s.offsets.push_back(1);
  }
  return s;
}

inline PolytopeSpec Octahedron() {
  PolytopeSpec s;
  for (int axis = 0; axis < 3; ++axis) {
    for (double sign : {1.0, -1.0}) {
      Eigen::Vector3d v = Eigen::Vector3d::Zero();
      v[axis] = sign;
      s.vertices.push_back(v);
    }
  }
  for (int i = 0; i < 8; ++i) {
    s.normals.emplace_back(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1);
    s.offsets.push_back(1);
  }
  return s;
}

// One of the solids above, scaled, rotated and moved: x -> s R x + c.
inline PolytopeSpec RandomPolytope(Random& rng) {
  const int which = static_cast<int>(rng.Next() % 3);
  PolytopeSpec s = which == 0 ? Cube() : which == 1 ? Tetrahedron() : Octahedron();
  const Eigen::Matrix3d R = Eigen::Quaterniond(rng.Uniform(-1, 1), rng.Uniform(-1, 1),
                                               rng.Uniform(-1, 1), rng.Uniform(-1, 1))
                                .normalized()
                                .toRotationMatrix();
  const double scale = rng.Uniform(0.1, 1.5);
  const Eigen::Vector3d c(rng.Uniform(-2, 2), rng.Uniform(-2, 2), rng.Uniform(-2, 2));
  for (size_t i = 0; i < s.normals.size(); ++i) {
    s.normals[i] = R * s.normals[i];
    s.offsets[i] = scale * s.offsets[i] + s.normals[i].dot(c);
  }
  for (auto& v : s.vertices) v = scale * (R * v) + c;
  return s;
}

}  // namespace rapidplan::testing
