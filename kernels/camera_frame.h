// The camera frame C of a depth image and the world frame W: how states, vectors and trajectories
// move between them. C is fixed at the instant the image was taken (the paper plans in it); its
// pose in W is R_WC (columns: C's axes in W) and p_WC (the focal point in W).
//
// Example:
//   CameraPose camera{R_WC, p_WC};
//   const VehicleState state_C = ToCamera(state_W, camera);
//   const Trajectory traj_W = ToWorld(traj_C, camera);
#pragma once

#include <Eigen/Core>

#include "kernels/min_jerk.h"

namespace rapidplan {

struct CameraPose {
  Eigen::Matrix3d R_WC = Eigen::Matrix3d::Identity();
  Vec3 p_WC = Vec3::Zero();
};

inline VehicleState ToCamera(const VehicleState& s_W, const CameraPose& camera) {
  const Eigen::Matrix3d R_CW = camera.R_WC.transpose();
  return {R_CW * (s_W.position - camera.p_WC), R_CW * s_W.velocity, R_CW * s_W.acceleration};
}

inline Trajectory ToCamera(const Trajectory& t_W, const CameraPose& camera) {
  const Eigen::Matrix3d R_CW = camera.R_WC.transpose();
  Trajectory t_C;
  t_C.initial = ToCamera(t_W.initial, camera);
  t_C.alpha = R_CW * t_W.alpha;
  t_C.beta = R_CW * t_W.beta;
  t_C.gamma = R_CW * t_W.gamma;
  t_C.duration = t_W.duration;
  return t_C;
}

inline Trajectory ToWorld(const Trajectory& t_C, const CameraPose& camera) {
  const Eigen::Matrix3d& R = camera.R_WC;
  Trajectory t_W;
  t_W.initial = {R * t_C.initial.position + camera.p_WC, R * t_C.initial.velocity,
                 R * t_C.initial.acceleration};
  t_W.alpha = R * t_C.alpha;
  t_W.beta = R * t_C.beta;
  t_W.gamma = R * t_C.gamma;
  t_W.duration = t_C.duration;
  return t_W;
}

// Depth scenes check the vehicle as the camera's focal point (section 6.2): with the orientation
// held fixed, the focal point moves as the centre does, s_C(t) = x_C(t) - x_C(0), and a sphere
// about it of radius r + |x_C(0)| (the centre's offset from the focal point) holds the vehicle's
// sphere of radius r. Every depth check (pyramids, ground truth, the client's verification) goes
// through these two, so that all of them check the same path and radius.
inline Trajectory FocalPointPath(const Trajectory& traj_C) {
  Trajectory s_C = traj_C;
  s_C.initial.position.setZero();
  return s_C;
}
inline double FocalPointRadius(const VehicleState& initial_C, double vehicle_radius) {
  return vehicle_radius + initial_C.position.norm();
}

}  // namespace rapidplan
