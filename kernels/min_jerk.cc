#include "kernels/min_jerk.h"

namespace rapidplan {
namespace {

// Closed-form (alpha, beta, gamma) for one axis. dp, dv, da are the end values minus what the
// initial state alone would reach: dp = pf - p0 - v0 T - a0 T^2 / 2, dv = vf - v0 - a0 T,
// da = af - a0. A free end value replaces its boundary condition by the optimality condition
// (free position: alpha = 0; free velocity: alpha T + beta = 0; free acceleration: j(T) = 0);
// the eight cases were solved symbolically and checked against a generic 3x3 solve in the tests.
void SolveAxis(double dp, double dv, double da, bool free_p, bool free_v, bool free_a, double T,
               double* alpha, double* beta, double* gamma) {
  const double T2 = T * T;
  const double T3 = T2 * T;
  const double T4 = T3 * T;
  const double T5 = T4 * T;
  const int which = (free_p ? 4 : 0) | (free_v ? 2 : 0) | (free_a ? 1 : 0);
  switch (which) {
    case 0:  // all fixed
      *alpha = 60 * (T2 * da - 6 * T * dv + 12 * dp) / T5;
      *beta = -24 * (T2 * da - 7 * T * dv + 15 * dp) / T4;
      *gamma = 3 * (T2 * da - 8 * T * dv + 20 * dp) / T3;
      return;
    case 1:  // free acceleration
      *alpha = -40 * (3 * T * dv - 8 * dp) / T5;
      *beta = 8 * (9 * T * dv - 25 * dp) / T4;
      *gamma = -4 * (3 * T * dv - 10 * dp) / T3;
      return;
    case 2:  // free velocity
      *alpha = -7.5 * (T2 * da - 6 * dp) / T5;
      *beta = 7.5 * (T2 * da - 6 * dp) / T4;
      *gamma = -1.5 * (T2 * da - 10 * dp) / T3;
      return;
    case 3:  // free velocity and acceleration
      *alpha = 20 * dp / T5;
      *beta = -20 * dp / T4;
      *gamma = 10 * dp / T3;
      return;
    case 4:  // free position
      *alpha = 0;
      *beta = 6 * (T * da - 2 * dv) / T3;
      *gamma = -2 * (T * da - 3 * dv) / T2;
      return;
    case 5:  // free position and acceleration
      *alpha = 0;
      *beta = -3 * dv / T3;
      *gamma = 3 * dv / T2;
      return;
    case 6:  // free position and velocity
      *alpha = 0;
      *beta = 0;
      *gamma = da / T;
      return;
    default:  // everything free: keep the initial acceleration
      *alpha = 0;
      *beta = 0;
      *gamma = 0;
      return;
  }
}

}  // namespace

double Trajectory::Cost() const {
  const double T = duration;
  const Vec3& a = alpha;
  const Vec3& b = beta;
  const Vec3& c = gamma;
  // (1/T) * integral_0^T (a/2 t^2 + b t + c)^2 dt, per axis, summed.
  return (c.squaredNorm() + b.dot(c) * T + b.squaredNorm() * T * T / 3 + a.dot(c) * T * T / 3 +
          a.dot(b) * T * T * T / 4 + a.squaredNorm() * T * T * T * T / 20);
}

Trajectory MinJerkTrajectory(const VehicleState& initial, const EndState& end, double duration) {
  Trajectory traj;
  traj.initial = initial;
  traj.duration = duration;
  const double T = duration;
  for (int i = 0; i < 3; ++i) {
    const double p0 = initial.position[i];
    const double v0 = initial.velocity[i];
    const double a0 = initial.acceleration[i];
    const double dp = end.position[i] - p0 - v0 * T - a0 * T * T / 2;
    const double dv = end.velocity[i] - v0 - a0 * T;
    const double da = end.acceleration[i] - a0;
    SolveAxis(dp, dv, da, end.free_position[i], end.free_velocity[i], end.free_acceleration[i], T,
              &traj.alpha[i], &traj.beta[i], &traj.gamma[i]);
  }
  return traj;
}

}  // namespace rapidplan
