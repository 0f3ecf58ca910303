// The exact reference checker (the "ground truth"): for a trajectory and a scene, the label
// (FREE / COLLIDES), the clearance and the first contact time, with no fixed sampling step.
//
// Geometry. Boxes and convex polytopes are Embree triangle meshes (a box as 12 triangles, a
// polytope as its faces fanned), as are the static triangle meshes a caller adds (e.g. read from
// OBJ files by scenes/obj_mesh.h; ground truth only: the fast checker needs convex pieces). Spheres
// and cylinders use their exact analytic distance: a cylinder mesh would be either not
// conservative or, circumscribed with N sides, off by up to R (1 / cos(pi / N) - 1) (1.2 mm for
// R = 1 m, N = 64), far above the tolerances a reference must resolve. All static triangle
// geometry shares one Embree scene; each moving polyhedron has its own, in the obstacle's frame at
// t = 0, queried at x(t) - displacement(t) (obstacles translate without rotating, as in
// convex_obstacle.h). Distances to triangles are computed in double precision from the double
// vertices; Embree's float BVH only selects the candidate triangles (with a slack covering its
// float rounding).
//
// Signed distance. Inside a solid obstacle the distance is negative: minus the distance to the
// nearest surface of that obstacle's group (the static triangle geometry as a whole, or the
// obstacle itself). A caller's triangle mesh is a solid only when it is closed (every edge shared
// by exactly two triangles): then a point inside it, by the parity of ray crossings (three rays,
// majority vote), counts as inside. An open mesh is a surface only: a point is in contact with it
// only when it is within the vehicle radius (plus tolerance) of a triangle.
//
// Clearance c(t) = signed distance from the trajectory point x(t) to the nearest obstacle surface
// minus the vehicle radius r.
//
// Conservative advancement. The distance to
// a set is 1-Lipschitz, so for any obstacle group (the static triangle geometry, one sphere or
// cylinder, one moving polyhedron) with relative speed s(t) = |x'(t) - displacement'(t)|:
//     c(t') >= c(t) - integral_t^t' s(tau) dtau.
// [0, T] is cut into 32 equal sections (kSpeedSections in kernels/conservative_advancement.h, which
// implements this schedule for both ground truths); on section k, s <= V_k, where per axis i the
// relative velocity (a quartic) Taylor-expanded about the section's midpoint m gives
//     |w_i(m + u)| <= sum_j |b_ij| h^j  for |u| <= h (h = half the section),
// and V_k is the norm of those per-axis bounds. After a query at t with c(t) > tolerance, the group
// is certainly not in contact (c > 0) until the first t' where the integral of the piecewise-constant
// V_k from t reaches c(t); that is its next query time (and at most T: t = T is always queried).
// Each step is therefore at least tolerance / max V, so a contact, however thin the obstacle (a 1 cm
// plate at 20 m/s included), is never stepped over, and the number of queries is bounded.
// The speed bound deliberately does not use polynomial_roots.h: the reference must not share the
// root finder with the checker it validates.
//
// Answers:
//   FREE      - c(t) > 0 on all of [0, T] (every query found c > tolerance);
//   COLLIDES  - a query found c(t) <= tolerance at first_contact_time, and c > 0 on
//               [0, first_contact_time): first_contact_time lies between the first time c reaches
//               the tolerance and the first time it reaches 0. Also the conservative answer when
//               the query budget runs out (query_limit_reached) or an input is invalid.
// The clearance is exact at every query time (up to double rounding). For FREE the reported
// minimum comes with a certificate: the true minimum over [0, T] lies in
// [clearance_lower_bound, clearance], where clearance is the smallest value found and the lower
// bound follows from the speed bound between consecutive queries. After the label is settled,
// branch and bound on that bound refines the queries until the bracket is narrower than
// max(1% of the clearance, tolerance), spending at most as many queries again as the advancement
// did (plus 64); the bracket is valid either way, and at worst [clearance / 2, clearance] (a path
// parallel to a face at a small clearance, where certifying needs ~8x the queries). It never
// changes the
// label: a FREE path that passes within the tolerance without touching may report
// clearance < tolerance. For COLLIDES the clearance is the value at first_contact_time (the check
// stops there).
//
// Example:
//   std::unique_ptr<GroundTruth> truth;
//   Status status = GroundTruth::Create(scene, /*meshes=*/{}, &truth);
//   if (!status.ok()) return status;
//   GroundTruthResult r = truth->Check(traj, limits.radius, /*tolerance=*/1e-6);
//   if (r.label == CollisionLabel::kCollides) report(r.first_contact_time, r.clearance);
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "kernels/convex_obstacle.h"
#include "kernels/ground_truth_result.h"
#include "kernels/labels.h"
#include "kernels/min_jerk.h"
#include "kernels/status.h"

namespace rapidplan {

// A static triangle mesh in the world frame: vertex positions and, per triangle, three 0-based
// indices into vertices_W. Orientation (winding) does not matter.
struct TriangleMesh {
  std::vector<Vec3> vertices_W;
  std::vector<Eigen::Vector3i> triangles;
};

// Built once per scene; Check may then be called concurrently from several threads.
class GroundTruth {
 public:
  // Builds the Embree scenes for `scene`'s obstacles (room bounds are not obstacles: see
  // StaysInBox) and the static `meshes`. InvalidArgument names the offending field (e.g.
  // `obstacles[2].R_WB is not a rotation`, `meshes[0].triangles[5]: vertex index 9 is out of range
  // (8 vertices)`); Internal carries Embree's error code and message. *out is untouched on error.
  static Status Create(const ConvexScene& scene, const std::vector<TriangleMesh>& meshes,
                       std::unique_ptr<GroundTruth>* out);

  ~GroundTruth();
  GroundTruth(const GroundTruth&) = delete;
  GroundTruth& operator=(const GroundTruth&) = delete;

  // Labels `traj` (world frame, t in [0, duration]) for a vehicle sphere of radius
  // `vehicle_radius` >= 0; contact means clearance <= `tolerance` (> 0, e.g. 1e-6 m). Spends at
  // most `max_queries` (> 0) distance evaluations. `stop`: as CheckByConservativeAdvancement's.
  GroundTruthResult Check(const Trajectory& traj, double vehicle_radius, double tolerance,
                          int64_t max_queries = kGroundTruthMaxQueries,
                          const std::function<bool()>* stop = nullptr) const;

  // Signed distance from p_W to the nearest obstacle surface with the obstacles at time t
  // (negative inside a solid obstacle or a closed mesh; +inf with no obstacles).
  double SignedDistance(const Vec3& p_W, double t) const;

  // Whether meshes[mesh_index] given to Create is closed, i.e. has an inside.
  bool MeshIsClosed(int mesh_index) const;

 private:
  struct Impl;
  explicit GroundTruth(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace rapidplan
