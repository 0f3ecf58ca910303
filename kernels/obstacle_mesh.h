// Triangle meshes of the flat-faced convex obstacles, for Embree: a box as 12 triangles, a
// polytope as its faces fanned. Exact (the solids' own surfaces); spheres and cylinders have no
// exact mesh and are handled analytically by their users (ground_truth.cc, depth_render.cc).
#pragma once

#include <vector>

#include <Eigen/Core>

#include "kernels/convex_obstacle.h"

namespace rapidplan {

struct ObstacleMesh {
  std::vector<Vec3> vertices_W;
  std::vector<Eigen::Vector3i> triangles;  // 0-based indices into vertices_W
};

// The box's 8 corners and 12 triangles at rest (t = 0).
ObstacleMesh BoxMesh(const ConvexObstacle& box);
// Each face's vertices (those on its plane to 1e-9 of the polytope's scale), ordered by angle
// about their centroid and fanned (a convex polygon, so the fan covers it exactly).
ObstacleMesh PolytopeMesh(const Polytope& polytope);

}  // namespace rapidplan
