// The kernels' own input validation: what every entry point (Plan, CheckTrajectories, the
// server's wire conversion) refuses, in one place, so that a library caller cannot get an endless
// Plan, a NaN label or a FREE through a shape a checker cannot see. Errors are InvalidArgument and
// name the field with the wire contract's paths (`convex.obstacles[3].sphere.radius must be
// positive, got -1`); the server's conversion words its refusals with the same FieldChecker
// (kernels/field_checker.h), so the two agree. ValidatePlanProblem (kernels/planner.h) and
// ValidateCheckProblem (kernels/check_trajectories.h, with the meshes' rules) are built from these
// pieces.
//
// Example:
//   if (Status s = ValidateConvexScene(scene); !s.ok()) return s;
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "kernels/convex_obstacle.h"
#include "kernels/field_checker.h"
#include "kernels/labels.h"
#include "kernels/min_jerk.h"
#include "kernels/status.h"

namespace rapidplan {

// Each Check* adds its rules to `check` (the first failure is kept); the Validate* wrappers run
// one on a fresh checker.

// position, velocity, acceleration finite (`path`.position.x ...).
void CheckVehicleState(const VehicleState& state, const std::string& path, FieldChecker& check);
// thrust_min >= 0, thrust_max > thrust_min, body_rate_max > 0, radius >= 0,
// min_section_time >= kMinSectionTimeFloor (`limits.*`).
void CheckVehicleLimits(const VehicleLimits& limits, FieldChecker& check);
// Every obstacle's shape and motion (`convex.obstacles[i].sphere.radius` ...) and the room bounds
// (`convex.bounds`). Polls the checker's stop between obstacles (kAborted).
void CheckConvexScene(const ConvexScene& scene, FieldChecker& check);
// A trajectory's coefficients finite and within kMaxMagnitude, its duration in
// (0, kMaxTrajectoryDuration] (`path`.alpha.x ...). A single pass over the 19 numbers when they
// are valid, so that a batch of millions costs little next to its labels.
void CheckTrajectory(const Trajectory& traj, const std::string& path, FieldChecker& check);
// Whether CheckTrajectory would accept `traj` (no message).
bool TrajectoryIsValid(const Trajectory& traj);

Status ValidateVehicleLimits(const VehicleLimits& limits);
Status ValidateConvexScene(const ConvexScene& scene);
Status ValidateTrajectory(const Trajectory& traj, const std::string& path = "trajectory");

}  // namespace rapidplan
