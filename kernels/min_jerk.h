// The minimum-jerk motion primitive (Mueller, Hehn, D'Andrea 2015; dissertation section 5.2).
//
// Convention (every function here): per axis, with initial state (p0, v0, a0) and the primitive's
// coefficients (alpha, beta, gamma), for t in [0, T]
//   jerk         j(t) = alpha/2 t^2 + beta t + gamma
//   acceleration a(t) = alpha/6 t^3 + beta/2 t^2 + gamma t + a0
//   velocity     v(t) = alpha/24 t^4 + beta/6 t^3 + gamma/2 t^2 + a0 t + v0
//   position     p(t) = alpha/120 t^5 + beta/24 t^4 + gamma/6 t^3 + a0/2 t^2 + v0 t + p0
// The axes are independent. Each end value (position, velocity, acceleration, per axis) is either
// fixed or free; a free end value is the one that minimises the cost, the mean squared jerk
// (1/T) * integral_0^T |j(t)|^2 dt. Quantities are in the frame the initial state is given in.
//
// Example:
//   VehicleState start{p_W, v_W, a_W};
//   EndState end = EndState::AtRest(p_goal_W);
//   Trajectory traj = MinJerkTrajectory(start, end, /*duration=*/1.5);
//   double cost = traj.Cost();
#pragma once

#include <Eigen/Core>

namespace rapidplan {

using Vec3 = Eigen::Vector3d;

struct VehicleState {
  Vec3 position = Vec3::Zero();
  Vec3 velocity = Vec3::Zero();
  Vec3 acceleration = Vec3::Zero();
};

// End conditions for the primitive: a value per axis, and per axis whether it is left free (then the
// value is ignored).
struct EndState {
  Vec3 position = Vec3::Zero();
  Vec3 velocity = Vec3::Zero();
  Vec3 acceleration = Vec3::Zero();
  Eigen::Array<bool, 3, 1> free_position = Eigen::Array<bool, 3, 1>::Constant(false);
  Eigen::Array<bool, 3, 1> free_velocity = Eigen::Array<bool, 3, 1>::Constant(false);
  Eigen::Array<bool, 3, 1> free_acceleration = Eigen::Array<bool, 3, 1>::Constant(false);

  static EndState AtRest(const Vec3& position) {
    EndState end;
    end.position = position;
    return end;
  }
};

// A fifth-order polynomial trajectory in the form above, valid on [0, duration].
struct Trajectory {
  VehicleState initial;
  Vec3 alpha = Vec3::Zero();
  Vec3 beta = Vec3::Zero();
  Vec3 gamma = Vec3::Zero();
  double duration = 0.0;

  Vec3 Position(double t) const {
    return initial.position +
           t * (initial.velocity +
                t * (initial.acceleration / 2 + t * (gamma / 6 + t * (beta / 24 + t * alpha / 120))));
  }
  Vec3 Velocity(double t) const {
    return initial.velocity +
           t * (initial.acceleration + t * (gamma / 2 + t * (beta / 6 + t * alpha / 24)));
  }
  Vec3 Acceleration(double t) const {
    return initial.acceleration + t * (gamma + t * (beta / 2 + t * alpha / 6));
  }
  Vec3 Jerk(double t) const { return gamma + t * (beta + t * alpha / 2); }

  // Mean squared jerk over [0, duration], summed over the axes.
  double Cost() const;

  // The straight line from `position` at constant `velocity` (alpha = beta = gamma = 0, no
  // acceleration): handy for tests and for probing a scene.
  static Trajectory ConstantVelocity(const Vec3& position, const Vec3& velocity, double duration) {
    Trajectory traj;
    traj.initial.position = position;
    traj.initial.velocity = velocity;
    traj.duration = duration;
    return traj;
  }

  // Monomial coefficients of the position, c[k] is the coefficient of t^k (k = 0..5).
  void PositionCoefficients(Vec3 c[6]) const {
    c[0] = initial.position;
    c[1] = initial.velocity;
    c[2] = initial.acceleration / 2;
    c[3] = gamma / 6;
    c[4] = beta / 24;
    c[5] = alpha / 120;
  }
};

// The minimum-jerk trajectory from `initial` meeting `end` after `duration` seconds, in closed form.
// Pre-condition: duration > 0 and all inputs finite (the server validates requests before this).
Trajectory MinJerkTrajectory(const VehicleState& initial, const EndState& end, double duration);

}  // namespace rapidplan
