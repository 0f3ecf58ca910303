// `rapidplan-client plan`: one Plan query on a convex scene file, printed for a reader or as JSON.
//
// The request is built from the kernel types (PlanProblem) and converted with the server's own
// wire helpers (server/wire.h), so the client cannot drift from the contract. The cost is always
// the mean squared jerk.
//
// Example:
//   PlanOptions options;
//   options.target = "127.0.0.1:50051";
//   options.scene_path = "scenes/examples/stopping-prisms.json";
//   options.velocity = Vec3(4, 0, 0);
//   return RunPlanCommand(options);   // the process exit code
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "kernels/planner.h"
#include "rapidplan/v1/planner.pb.h"

namespace rapidplan {

// A depth image given on the command line (instead of a convex scene): a 16-bit PNG (millimetres,
// --depth-scale) or an RPDEPTH1 float file (scenes/depth_io.h), its intrinsics and ranges. The
// state is then in the camera frame C (focal point at the origin).
struct DepthImageOptions {
  std::string path;
  std::vector<double> intrinsics;  // width height fx fy cx cy
  DepthOptions options;
  double target_depth_min = 1.5, target_depth_max = 3.0;
};

// Loads it; a usage message on failure.
std::string LoadDepthScene(const DepthImageOptions& depth, DepthPlanScene* scene);

// The DepthScene for it as the camera wrote it, for the server to interpret: a PNG file's bytes
// (PNG16: the server's pixel limit applies, not a float copy's message size) or an RPDEPTH1
// file's floats (FLOAT32), with the intrinsics and every depth option. A usage message on failure.
std::string DepthSceneFromFile(const DepthImageOptions& depth, v1::DepthScene* out);
// The depth options as DepthScene fields (depth_scale in out->image).
void DepthOptionsToProto(const DepthOptions& options, v1::DepthScene* out);

struct PlanOptions {
  std::string target;
  std::string scene_path;        // a convex scene, or
  DepthImageOptions depth;       // a depth image (depth.path set)
  VehicleState initial;
  Vec3 gravity = Vec3(0, 0, -9.81);
  VehicleLimits limits;  // thrust 5..30 m/s^2, body rate 20 rad/s, radius 0, t_min 2 ms
  // The cost: mean squared jerk unless one of these is set (cost.exploration or cost.goal).
  std::optional<Vec3> exploration_direction, goal;
  double goal_jerk_weight = 0;
  // End-position box; when absent, the scene's bounds (their axis-aligned hull) or
  // [-2.5, 2.5] per axis.
  std::optional<Vec3> end_min, end_max;
  double duration_min = 0.5, duration_max = 2.0;
  EndCondition end = EndCondition::kAtRest;
  double budget_ms = 10.0;
  uint64_t candidates = 0;  // 0: no count limit
  uint64_t seed = 1;
  uint32_t samples = 0;
  double deadline_ms = 1000.0;
  bool json = false;
};

// The end-position box used when none is given: see PlanOptions::end_min.
void DefaultEndBox(const ConvexScene& scene, Vec3* end_min, Vec3* end_max);

// Checks that do not need the scene; returns a usage message, or "" when the options are fine.
std::string ValidatePlanOptions(const PlanOptions& options);

// The Plan request for `options` on `scene`, or on `depth` (a DepthScene from
// DepthSceneFromFile, with candidates ending at options.depth's target depths) when given.
v1::PlanRequest BuildPlanRequest(const PlanOptions& options, const ConvexScene& scene,
                                 const v1::DepthScene* depth = nullptr);

// A reply's diagnostics and depth-frame summary (null: none) as text lines ("" when none).
std::string FormatDiagnostics(const google::protobuf::RepeatedPtrField<v1::Diagnostic>& diagnostics,
                              const v1::DepthFrameSummary* depth_frame);

// Loads the scene, sends the query, prints the answer on stdout. Returns 0 on success, 1 on an
// RPC error (printed as `error: CODE: message` on stderr), 2 on a usage error (bad options or an
// unreadable scene file).
int RunPlanCommand(const PlanOptions& options);

}  // namespace rapidplan
