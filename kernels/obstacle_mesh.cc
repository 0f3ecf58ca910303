#include "kernels/obstacle_mesh.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "kernels/polytope.h"

namespace rapidplan {

ObstacleMesh BoxMesh(const ConvexObstacle& box) {
  ObstacleMesh g;
  for (int corner = 0; corner < 8; ++corner) {
    const Vec3 sign((corner & 1) ? 1 : -1, (corner & 2) ? 1 : -1, (corner & 4) ? 1 : -1);
    g.vertices_W.push_back(box.center + box.R_WB * sign.cwiseProduct(box.half_extents));
  }
  // Two triangles per face; faces are the corner sets with one sign bit fixed.
  const int faces[6][4] = {{0, 2, 6, 4}, {1, 5, 7, 3}, {0, 4, 5, 1},
                           {2, 3, 7, 6}, {0, 1, 3, 2}, {4, 6, 7, 5}};
  for (const auto& f : faces) {
    g.triangles.emplace_back(f[0], f[1], f[2]);
    g.triangles.emplace_back(f[0], f[2], f[3]);
  }
  return g;
}

ObstacleMesh PolytopeMesh(const Polytope& polytope) {
  ObstacleMesh g;
  g.vertices_W = polytope.vertices();
  double scale = 0;
  for (const Vec3& v : g.vertices_W) scale = std::max(scale, v.cwiseAbs().maxCoeff());
  const double on_plane = 1e-9 * std::max(1.0, scale);
  for (size_t f = 0; f < polytope.normals().size(); ++f) {
    const Vec3& n = polytope.normals()[f];
    std::vector<int> face;
    Vec3 centroid = Vec3::Zero();
    for (size_t v = 0; v < g.vertices_W.size(); ++v) {
      if (std::abs(n.dot(g.vertices_W[v]) - polytope.offsets()[f]) <= on_plane) {
        face.push_back(static_cast<int>(v));
        centroid += g.vertices_W[v];
      }
    }
    if (face.size() < 3) continue;
    centroid /= static_cast<double>(face.size());
    const Vec3 u = n.unitOrthogonal();
    const Vec3 w = n.cross(u);
    auto angle = [&](int v) {
      const Vec3 d = g.vertices_W[v] - centroid;
      return std::atan2(d.dot(w), d.dot(u));
    };
    std::sort(face.begin(), face.end(), [&](int a, int b) { return angle(a) < angle(b); });
    for (size_t k = 1; k + 1 < face.size(); ++k) {
      g.triangles.emplace_back(face[0], face[k], face[k + 1]);
    }
  }
  return g;
}

}  // namespace rapidplan
