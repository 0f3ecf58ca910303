#include "kernels/embree_closest_point.h"

#include <algorithm>

#include <Eigen/Geometry>

namespace rapidplan {

double SquaredDistanceToSegment(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double length_squared = ab.squaredNorm();
  const double s = length_squared > 0 ? std::clamp((p - a).dot(ab) / length_squared, 0.0, 1.0) : 0.0;
  return (p - (a + s * ab)).squaredNorm();
}

double SquaredDistanceToTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 n = (b - a).cross(c - a);
  const double n_squared = n.squaredNorm();
  if (n_squared > 0 && (b - a).cross(p - a).dot(n) >= 0 && (c - b).cross(p - b).dot(n) >= 0 &&
      (a - c).cross(p - c).dot(n) >= 0) {
    const double height = n.dot(p - a);
    return height * height / n_squared;
  }
  return std::min({SquaredDistanceToSegment(p, a, b), SquaredDistanceToSegment(p, b, c),
                   SquaredDistanceToSegment(p, c, a)});
}

namespace embree_closest_point_internal {
namespace {

// Point-query callback: exact distance to the candidate; shrinks the query radius to the best
// distance found (plus the float slack) so traversal culls everything farther.
bool ShrinkToClosest(RTCPointQueryFunctionArguments* args) {
  auto* search = static_cast<Search*>(args->userPtr);
  const double d_squared = search->squared_distance(search->measure, args->geomID, args->primID);
  if (!(d_squared < search->best_squared)) return false;
  search->best_squared = d_squared;
  const float radius = static_cast<float>(std::sqrt(d_squared) + search->slack);
  if (!(radius < args->query->radius)) return false;
  args->query->radius = radius;
  return true;
}

}  // namespace

double Run(RTCScene scene, const Vec3& p, Search* search) {
  RTCPointQuery query;
  query.x = static_cast<float>(p.x());
  query.y = static_cast<float>(p.y());
  query.z = static_cast<float>(p.z());
  query.time = 0.0f;
  query.radius = static_cast<float>(std::sqrt(search->best_squared) + search->slack);
  RTCPointQueryContext context;
  rtcInitPointQueryContext(&context);
  rtcPointQuery(scene, &query, &context, ShrinkToClosest, search);
  return std::sqrt(search->best_squared);
}

}  // namespace embree_closest_point_internal
}  // namespace rapidplan
