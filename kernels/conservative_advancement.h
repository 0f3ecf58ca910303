// Conservative advancement: the time stepping both exact checkers share (GroundTruth for convex
// scenes, DepthGroundTruth for depth images). Given a trajectory, each obstacle group's relative
// velocity and a signed distance per group, it labels the trajectory FREE or COLLIDES with no
// fixed sampling step and fills a GroundTruthResult: speed bound per section, step schedule,
// refinement of a FREE answer's clearance bracket, query budget, invalid-input answer. The method
// and the meaning of every result field are stated in kernels/ground_truth.h
// (the continuous ground truth: no fixed sampling step).
//
// Example (one static obstacle group, so the relative velocity is the trajectory's own):
//   GroundTruthResult r = CheckByConservativeAdvancement(
//       traj, {VelocityQuartic::Of(traj)},
//       [&](size_t /*group*/, const Vec3& p, double /*t*/) { return SignedDistance(p); },
//       vehicle_radius, /*tolerance=*/1e-6, kGroundTruthMaxQueries);
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "kernels/ground_truth_result.h"
#include "kernels/min_jerk.h"

namespace rapidplan {

// Sections of [0, T] with their own speed bound: enough that the bound follows the speed profile
// of a minimum-jerk trajectory closely, few enough to cost nothing per check.
inline constexpr int kSpeedSections = 32;

// A velocity as a degree-4 vector polynomial in t, c[k] multiplying t^k.
struct VelocityQuartic {
  Vec3 c[5];

  // The velocity x'(t) of `traj`; subtract an obstacle's own velocity for the relative one.
  static VelocityQuartic Of(const Trajectory& traj);
};

// Signed distance from the trajectory point p = x(t) to obstacle group `group` (an index into the
// velocities given with it) at time t; negative inside.
using GroupSignedDistance = std::function<double(size_t group, const Vec3& p, double t)>;

// Labels `traj` (t in [0, duration]) for a vehicle sphere of radius `vehicle_radius` >= 0 against
// the obstacle groups, group g moving at `group_velocities[g]` relative to the trajectory and at
// signed distance `signed_distance(g, x(t), t)`: contact means signed distance - vehicle_radius <=
// `tolerance` (> 0). Each call of signed_distance counts as one query; at most `max_queries` (> 0)
// are spent. No groups: FREE with infinite clearance. `stop`, when given, is asked every
// kStopPollQueries queries; true ends the check as if the query budget were spent (COLLIDES with
// query_limit_reached): a caller's deadline inside one long item.
inline constexpr int64_t kStopPollQueries = 1024;
GroundTruthResult CheckByConservativeAdvancement(
    const Trajectory& traj, const std::vector<VelocityQuartic>& group_velocities,
    const GroupSignedDistance& signed_distance, double vehicle_radius, double tolerance,
    int64_t max_queries, const std::function<bool()>* stop = nullptr);

}  // namespace rapidplan
