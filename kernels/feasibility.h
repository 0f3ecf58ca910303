// Input feasibility of a minimum-jerk trajectory (Mueller, Hehn, D'Andrea 2015), and the position
// box check of the experiments' room limits.
//
// The vehicle's mass-normalised thrust is f(t) = |a(t) - g| and its body rate (roll and pitch; yaw
// rate is taken as zero) is |omega(t)| = |j(t) x (a(t) - g)| / f(t)^2 <= |j(t)| / f(t). The check
// bounds both over sections of [0, T] by interval arithmetic on the per-axis extrema of a (a cubic)
// and j (a quadratic), splitting sections at their midpoint until each is settled or shorter than
// the minimum section time:
//   FEASIBLE   - f in [thrust_min, thrust_max] and |omega| <= body_rate_max on all of [0, T];
//   INFEASIBLE - some point breaks a limit;
//   UNDECIDED  - neither could be shown before sections got shorter than min_section_time.
// FEASIBLE is never wrong (tests compare it with dense sampling).
//
// Example:
//   Feasibility f = CheckInputFeasibility(traj, g_W, limits);
#pragma once

#include <Eigen/Core>

#include "kernels/labels.h"
#include "kernels/min_jerk.h"

namespace rapidplan {

// `traj` and `gravity` in the same frame. Pre-condition: finite inputs, duration > 0.
Feasibility CheckInputFeasibility(const Trajectory& traj, const Vec3& gravity,
                                  const VehicleLimits& limits);

// A box with centre, half extents and orientation R_WB (columns: the box axes in W).
struct OrientedBox {
  Vec3 center = Vec3::Zero();
  Vec3 half_extents = Vec3::Zero();
  Eigen::Matrix3d R_WB = Eigen::Matrix3d::Identity();
};

// True when the trajectory's position stays inside `box` (shrunk by `margin` on every side) over
// all of [0, T]. Exact up to rounding: per box axis the position's extrema are the roots of the
// velocity (a quartic) and the end points.
bool StaysInBox(const Trajectory& traj, const OrientedBox& box, double margin);

}  // namespace rapidplan
