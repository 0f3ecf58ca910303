// `rapidplan-client check`: labels the trajectories of a file against a convex scene with the
// server's Check RPC (fast checker and/or the Embree ground truth), and prints one row per
// trajectory plus a summary that counts, above all, FREE labels the ground truth contradicts.
//
// Example:
//   CheckOptions options;
//   options.target = "127.0.0.1:50051";
//   options.scene_path = "scenes/examples/room.json";
//   options.trajectories_path = "scenes/examples/room-trajectories.json";
//   options.ground_truth = true;
//   return RunCheckCommand(options);   // the process exit code
#pragma once

#include <string>
#include <vector>

#include "kernels/labels.h"
#include "client/plan_command.h"
#include "kernels/min_jerk.h"
#include "rapidplan/v1/planner.pb.h"

namespace rapidplan {

struct CheckCommandOptions {
  std::string target;
  std::string scene_path;
  std::string trajectories_path;
  std::vector<std::string> mesh_paths;  // OBJ files, static obstacles for the ground truth only
  DepthImageOptions depth;              // instead of scene_path: a depth image (depth.path set)
  Vec3 gravity = Vec3(0, 0, -9.81);
  VehicleLimits limits;
  bool ground_truth = false;
  bool skip_fast = false;
  double tolerance = 1e-6;
  double deadline_ms = 60000.0;
  bool json = false;
};

// Reads the files and builds the request; a usage message on failure.
std::string BuildCheckRequest(const CheckCommandOptions& options, v1::CheckRequest* request);

// Sends it and prints the answer. Returns 0 on success, 1 on an RPC error or when a FREE label
// is contradicted by the ground truth, 2 on a usage error (bad options or unreadable files).
int RunCheckCommand(const CheckCommandOptions& options);

}  // namespace rapidplan
