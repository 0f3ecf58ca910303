// Exact closest distances on an Embree scene: Embree's BVH, built on float copies of the
// vertices, only proposes candidate primitives near a point; the caller measures each candidate in
// double precision from its own double vertices (SquaredDistanceToTriangle for a triangle, two of
// them for a planar quad), and the query radius keeps a slack above the best distance so that the
// float traversal never culls the truly closest primitive. Used by both exact checkers
// (kernels/ground_truth.h, kernels/depth_ground_truth.h).
//
// Example (a triangle geometry with double vertices `v`, triangles `tri`, largest vertex norm
// `scale`):
//   const double d = ClosestPrimitiveDistance(
//       scene, p, scale, /*initial_squared=*/kInf, [&](unsigned /*geometry*/, unsigned primitive) {
//         const Eigen::Vector3i& f = tri[primitive];
//         return SquaredDistanceToTriangle(p, v[f[0]], v[f[1]], v[f[2]]);
//       });
#pragma once

#include <cmath>
#include <limits>

#include <embree3/rtcore.h>

#include "kernels/limits.h"
#include "kernels/min_jerk.h"

namespace rapidplan {

// Embree selects candidates with float arithmetic on float copies of the vertices and of the query
// point, each within a relative 2^-24 of its double value: keeping the query radius this much
// (relative to the geometry's and the point's magnitude) above the best double distance found so
// far ensures the float traversal never culls the truly closest primitive.
inline constexpr double kFloatQueryRelativeSlack = 1e-6;

// Exact squared distance from p to the segment ab (a point when a = b).
double SquaredDistanceToSegment(const Vec3& p, const Vec3& a, const Vec3& b);

// Exact squared distance from p to the closed triangle abc. The closest point of a planar convex
// set is p's orthogonal projection when that lies in the set, else a point of its boundary; a
// degenerate (zero-area) triangle is its edges.
double SquaredDistanceToTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

namespace embree_closest_point_internal {

struct Search {
  double (*squared_distance)(const void* measure, unsigned geometry, unsigned primitive);
  const void* measure;
  double slack;
  double best_squared;
};

// Runs the point query with a callback that measures each candidate and shrinks the radius.
double Run(RTCScene scene, const Vec3& p, Search* search);

}  // namespace embree_closest_point_internal

// min(sqrt(initial_squared), distance from p to the nearest primitive of `scene`), where
// `squared_distance(geometry_id, primitive_id)` is the exact squared distance from p to that
// primitive (+inf to leave it out), and `scale` is the largest vertex norm of the scene (for the
// float slack). A finite initial_squared (a distance already known from elsewhere) bounds the
// query from the start.
template <typename SquaredDistance>
double ClosestPrimitiveDistance(RTCScene scene, const Vec3& p, double scale, double initial_squared,
                                const SquaredDistance& squared_distance) {
  embree_closest_point_internal::Search search{
      [](const void* measure, unsigned geometry, unsigned primitive) {
        return (*static_cast<const SquaredDistance*>(measure))(geometry, primitive);
      },
      &squared_distance, kFloatQueryRelativeSlack * (scale + p.norm()) + 1e-12, initial_squared};
  return embree_closest_point_internal::Run(scene, p, &search);
}

}  // namespace rapidplan
