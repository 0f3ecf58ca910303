// The real depth frames of scenes/examples/real/ (README there: cameras, attribution), and the
// planning problem the tests and the paper bench pose on each: a vehicle of radius 0.25 m at the
// focal point, hovering or moving along z_C, candidates coming to rest at a pixel deprojected to
// the frame's target depths, gravity along +y_C (the camera level, y down).
//
// Example:
//   for (const RealDepthFrame& frame : RealDepthFrames()) {
//     PlanProblem problem;
//     Status s = RealFrameProblem(frame, RAPIDPLAN_SOURCE_DIR "/scenes/examples/real", {},
//                                 Vec3(0, 0, 1), &problem);
//     if (s.ok()) PlanResult r = Plan(problem);
//   }
#pragma once

#include <string>
#include <vector>

#include "kernels/depth_image.h"
#include "kernels/planner.h"
#include "kernels/status.h"

namespace rapidplan {

struct RealDepthFrame {
  std::string name;  // e.g. "tum-desk"
  std::string file;  // in scenes/examples/real/
  CameraIntrinsics intrinsics;
  double depth_scale = 0.001;  // m per unit
  double target_depth_min = 1, target_depth_max = 2;  // m: where candidates come to rest
};

const std::vector<RealDepthFrame>& RealDepthFrames();

// The vehicle the problems use (radius 0.25 m; thrust 5-30 m/s^2, 20 rad/s, sections 2 ms).
VehicleLimits RealFrameVehicle();

// Loads `frame` from `directory` with `options` (its depth_scale replaced by the frame's) and
// poses the problem: state at the focal point with velocity `velocity_C`, a 20 ms budget, seed 1
// (callers set budget and seed as they need), durations U(1, 3) s.
Status RealFrameProblem(const RealDepthFrame& frame, const std::string& directory,
                        DepthOptions options, const Vec3& velocity_C, PlanProblem* out);

}  // namespace rapidplan
