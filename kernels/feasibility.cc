#include "kernels/feasibility.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "kernels/polynomial_roots.h"

namespace rapidplan {
namespace {

// Roots of the jerk q2 t^2 + q1 t + q0 strictly inside (t1, t2): where one axis's acceleration
// has its extrema. Inline closed form (the general solver's polishing buys nothing here: a root
// off by e moves the extremum's value by O(e^2)).
inline int JerkRoots(double q2, double q1, double q0, double t1, double t2, double roots[2]) {
  int count = 0;
  auto keep = [&](double t) {
    if (t > t1 && t < t2) roots[count++] = t;
  };
  if (q2 == 0) {
    if (q1 != 0) keep(-q0 / q1);
    return count;
  }
  const double disc = q1 * q1 - 4 * q2 * q0;
  if (disc < 0) return 0;
  // Cancellation-free form: q = -(q1 + sign(q1) sqrt(disc)) / 2, roots q / q2 and q0 / q.
  const double q = -0.5 * (q1 + std::copysign(std::sqrt(disc), q1));
  keep(q / q2);
  if (q != 0) keep(q0 / q);
  return count;
}

struct ThrustLimits {
  double f_min_sq, f_max_sq, rate_max;
};

// Thrust and body rate at one instant, exactly; false if either breaks a limit.
bool PointFeasible(const Trajectory& traj, const Vec3& gravity, const ThrustLimits& lim, double t) {
  const Vec3 thrust = traj.Acceleration(t) - gravity;
  const double f_sq = thrust.squaredNorm();
  if (f_sq < lim.f_min_sq || f_sq > lim.f_max_sq) return false;
  if (f_sq == 0) return true;  // only when thrust_min = 0; the rate is then bounded by the sections
  const Vec3 jerk = traj.Jerk(t);
  // |omega| = |j x thrust| / f^2, compared squared: |j x thrust|^2 <= rate^2 f^4.
  return jerk.cross(thrust).squaredNorm() <= lim.rate_max * lim.rate_max * f_sq * f_sq;
}

Feasibility CheckSection(const Trajectory& traj, const Vec3& gravity, const ThrustLimits& lim,
                         double min_section, double t1, double t2) {
  // Per axis bounds of thrust = a - g (a cubic: extrema at the end points and the jerk's roots)
  // and of |jerk| (a quadratic: extrema at the end points and its vertex).
  const Vec3 thrust1 = traj.Acceleration(t1) - gravity;
  const Vec3 thrust2 = traj.Acceleration(t2) - gravity;
  const Vec3 jerk1 = traj.Jerk(t1);
  const Vec3 jerk2 = traj.Jerk(t2);
  double f_hi_sq = 0, f_lo_sq = 0, j_hi_sq = 0;
  for (int i = 0; i < 3; ++i) {
    double lo = std::min(thrust1[i], thrust2[i]);
    double hi = std::max(thrust1[i], thrust2[i]);
    double j_abs = std::max(std::abs(jerk1[i]), std::abs(jerk2[i]));
    const double a = traj.alpha[i], b = traj.beta[i], c = traj.gamma[i];
    double roots[2];
    const int count = JerkRoots(a / 2, b, c, t1, t2, roots);
    for (int k = 0; k < count; ++k) {
      const double t = roots[k];
      const double value = traj.initial.acceleration[i] + t * (c + t * (b / 2 + t * a / 6)) - gravity[i];
      lo = std::min(lo, value);
      hi = std::max(hi, value);
    }
    if (a != 0) {
      const double t_vertex = -b / a;
      if (t_vertex > t1 && t_vertex < t2) {
        j_abs = std::max(j_abs, std::abs(c + t_vertex * (b + t_vertex * a / 2)));
      }
    }
    f_hi_sq += std::max(lo * lo, hi * hi);
    if (lo > 0) f_lo_sq += lo * lo;
    else if (hi < 0) f_lo_sq += hi * hi;
    j_hi_sq += j_abs * j_abs;
  }
  if (f_lo_sq > lim.f_max_sq || f_hi_sq < lim.f_min_sq) return Feasibility::kInfeasible;
  // omega <= J_hi / F_lo, compared squared.
  if (f_hi_sq <= lim.f_max_sq && f_lo_sq >= lim.f_min_sq && f_lo_sq > 0 &&
      j_hi_sq <= lim.rate_max * lim.rate_max * f_lo_sq) {
    return Feasibility::kFeasible;
  }
  const double t_mid = 0.5 * (t1 + t2);
  if (!PointFeasible(traj, gravity, lim, t_mid)) return Feasibility::kInfeasible;
  if (t2 - t1 < min_section) return Feasibility::kUndecided;
  const Feasibility first = CheckSection(traj, gravity, lim, min_section, t1, t_mid);
  if (first == Feasibility::kInfeasible) return first;
  const Feasibility second = CheckSection(traj, gravity, lim, min_section, t_mid, t2);
  if (second == Feasibility::kInfeasible) return second;
  return (first == Feasibility::kFeasible && second == Feasibility::kFeasible)
             ? Feasibility::kFeasible
             : Feasibility::kUndecided;
}

}  // namespace

Feasibility CheckInputFeasibility(const Trajectory& traj, const Vec3& gravity,
                                  const VehicleLimits& limits) {
  const ThrustLimits lim{limits.thrust_min * limits.thrust_min,
                         limits.thrust_max * limits.thrust_max, limits.body_rate_max};
  // Most infeasible candidates already break a limit at an end point.
  if (!PointFeasible(traj, gravity, lim, 0) || !PointFeasible(traj, gravity, lim, traj.duration)) {
    return Feasibility::kInfeasible;
  }
  return CheckSection(traj, gravity, lim, limits.min_section_time, 0, traj.duration);
}

bool StaysInBox(const Trajectory& traj, const OrientedBox& box, double margin) {
  Vec3 c_W[6];
  traj.PositionCoefficients(c_W);
  c_W[0] -= box.center;
  const double T = traj.duration;
  for (int i = 0; i < 3; ++i) {
    const Vec3 axis_W = box.R_WB.col(i);
    double p[6];
    for (int k = 0; k < 6; ++k) p[k] = axis_W.dot(c_W[k]);
    const double limit = box.half_extents[i] - margin;
    auto outside = [&](double t) { return std::abs(EvaluatePolynomial(p, 5, t)) > limit; };
    if (outside(0) || outside(T)) return false;
    const double dp[5] = {p[1], 2 * p[2], 3 * p[3], 4 * p[4], 5 * p[5]};
    const RealRoots roots = RealRootsInInterval(dp, 4, 0, T);
    for (int k = 0; k < roots.count; ++k) {
      if (outside(roots.t[k])) return false;
    }
  }
  return true;
}

}  // namespace rapidplan

