// The exact reference checker for depth-image scenes (chapter 6): for a trajectory in the camera
// frame C and one depth image, the label (FREE / COLLIDES), the clearance and the first contact
// time, aware of occlusions and of the field of view, with no fixed sampling step. It is the
// depth-image counterpart of kernels/ground_truth.h and answers with the same GroundTruthResult.
//
// Known free space F (kernels/depth_image.h, docs/depth-semantics.md), with
// D(col, row) = min(OccupiedFrom(col, row), max_range) and l = fov_free_within:
//  - in the field of view (z > 0, projecting into the image's pixel squares): p is free iff
//    z < D of the pixel it projects into (what is behind a surface, and a no-return pixel from
//    min_range or max_range on, is unknown);
//  - outside the field of view: p is free iff |p| < l and z < max_range (nothing is known beyond
//    max_range; with l <= max_range, the usual case, the second condition is implied).
// Everything else is occupied-or-unknown space O.
//
// Geometry. The boundary of F is built once, in double precision, from planar convex quads (each
// two triangles; Embree holds them as one quad geometry with float vertices, and its BVH only
// selects the candidates):
//  - front patches: each pixel's square at z = D (the cap at max_range and the walls of unknown
//    pixels at min_range included); neighbouring pixels of equal depth are merged into rectangles;
//  - occlusion-shadow walls: where neighbouring pixels' depths differ, the part of their shared
//    frustum plane (u = col + 1/2 or v = row + 1/2) between the nearer and the farther depth, merged
//    along the plane where consecutive walls span the same depths;
//  - the four field-of-view planes at the image border, per border pixel split at its depth: from
//    the focal point to D the wall bounds F's pixel part (only distances from occupied points use
//    it), from D to max_range it bounds the pixel's occupied part (only free points use it).
// The rest is analytic and exact: the field-of-view planes beyond l (each a planar sector minus the
// disk of radius l, a closed-form 2-D closest point), the sphere |p| = l outside the field of view
// and the half-space z >= max_range.
// Size (depth_ground_truth_test prints it; Release): an image of
// all-distinct depths below max_range (a slanted floor: every pixel its own patch and both its
// walls, the worst case) gives W H + (W - 1) H + W (H - 1) + 4 (W + H) quads: 58k quads at 160x120 (~40 ms,
// ~10 MB), 925k at 640x480 (~0.6 s, ~125 MB: 40 bytes per quad here, Embree's float vertices and
// BVH the rest); the two-strip scenes of section 6.4 merge to about 1.1k quads at 160x120 and 4.4k
// at 640x480 (< 3 ms).
//
// Signed distance (SignedDistance). Membership in F is decided from the definition above
// (projection into a pixel and a depth comparison, or |p| < l outside the field of view), never by
// ray parity. For p in F the value is the exact distance to O: the minimum of the distance to the
// front patches, the walls and the border walls beyond each pixel's depth, to the field-of-view
// planes beyond l, to the sphere of radius l outside the field of view, and to z = max_range; each
// piece lies in the closure of O and together they contain the boundary of O, so the minimum is
// exact. For p in O the value is minus the distance to F, computed the same way from the pieces
// bounding F (front patches, walls, border walls up to each pixel's depth, field-of-view planes
// within l, the sphere outside the field of view); exact when l <= max_range, otherwise its
// magnitude may be smaller than the true one (still <= 0). Points on a pixel boundary plane between
// two depths or on the field of view's border belong to one side by the half-open pixel squares;
// their distance is 0 either way.
//
// Clearance c(t) = SignedDistance(x(t)) - r for the vehicle sphere of radius r centred at x(t).
//
// Conservative advancement, as in kernels/ground_truth.h and by the same code
// (kernels/conservative_advancement.h); the depth image is static, so there is one group: [0, T]
// is cut into 32 sections with a speed bound V_k each (the velocity quartic Taylor-expanded about
// the section midpoint, per axis); after a query at t with c(t) > tolerance the next query is at
// the first t' where the integral of V from t reaches c(t), and t = T is always queried. Each step
// is at least tolerance / max V, so no contact is stepped over however thin the obstacle (a
// 1-pixel strip or a plate at close range crossed at 20 m/s). The labels, the clearance
// certificate of a FREE answer (branch and bound on the speed bound, within max(1% of the
// clearance, tolerance)), the query budget and the invalid-input answer are exactly those of
// GroundTruth::Check.
//
// Example:
//   DepthImage image;
//   Status s = DepthImage::FromUint16(intrinsics, pixels.data(), pixels.size(), options, &image);
//   std::unique_ptr<DepthGroundTruth> truth;
//   if (s.ok()) s = DepthGroundTruth::Create(image, &truth);
//   if (!s.ok()) return s;
//   GroundTruthResult r = truth->Check(s_c, /*vehicle_radius=*/0.26, /*tolerance=*/1e-6);
//   if (r.label == CollisionLabel::kCollides) report(r.first_contact_time, r.clearance);
#pragma once

#include <cstdint>
#include <functional>
#include <memory>

#include "kernels/depth_image.h"
#include "kernels/ground_truth.h"
#include "kernels/min_jerk.h"
#include "kernels/status.h"

namespace rapidplan {

// Built once per depth image; Check and SignedDistance may then be called concurrently.
class DepthGroundTruth {
 public:
  // Builds the boundary geometry of `image`'s known free space (the image is copied: it need not
  // outlive the result). InvalidArgument names the offending quantity (e.g. an image whose field
  // of view reaches beyond 1e9 m at max_range); Internal carries Embree's error code and message.
  // *out is untouched on error.
  static Status Create(const DepthImage& image, std::unique_ptr<DepthGroundTruth>* out);

  ~DepthGroundTruth();
  DepthGroundTruth(const DepthGroundTruth&) = delete;
  DepthGroundTruth& operator=(const DepthGroundTruth&) = delete;

  // Labels `s_c` (camera frame C, t in [0, duration]; usually starting at the focal point) for a
  // vehicle sphere of radius `vehicle_radius` >= 0; contact means clearance <= `tolerance` (> 0,
  // e.g. 1e-6 m). Spends at most `max_queries` (> 0) distance evaluations. `stop`: as
  // CheckByConservativeAdvancement's (asked every kStopPollQueries queries; true answers as a spent
  // budget would), so a caller's deadline ends even one long item.
  GroundTruthResult Check(const Trajectory& s_c, double vehicle_radius, double tolerance,
                          int64_t max_queries = kGroundTruthMaxQueries,
                          const std::function<bool()>* stop = nullptr) const;

  // Signed distance from p_C to the boundary of the known free space: > 0 inside it (the distance
  // to occupied-or-unknown space), <= 0 outside (see the header comment).
  double SignedDistance(const Vec3& p_C) const;

  // Whether p_C is in the known free space, from the definition (what SignedDistance's sign uses).
  bool IsKnownFree(const Vec3& p_C) const;

  // Size of the boundary geometry: planar quads (two triangles each) handed to Embree.
  int64_t quad_count() const;

 private:
  struct Impl;
  explicit DepthGroundTruth(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace rapidplan
