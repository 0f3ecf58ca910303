// Conversion between the wire contract (proto/rapidplan/v1/planner.proto) and kernel types, with
// the validation every request passes before any work. The server and the client both use it;
// kernels never see protobuf types.
//
// Validation errors name the field path, e.g. `state.velocity.x is NaN`,
// `limits.thrust_max must exceed limits.thrust_min`,
// `convex.obstacles[3].sphere.radius must be positive`. Shapes and scenes the kernels do not check
// yet answer UNIMPLEMENTED with a message naming the field.
#pragma once

#include <cstdint>
#include <vector>

#include "kernels/check_trajectories.h"
#include "kernels/planner.h"
#include "kernels/status.h"
#include "rapidplan/v1/planner.pb.h"

namespace rapidplan {

// Limits enforced on every request before any work (GetServerInfo reports them).
struct WireLimits {
  uint32_t max_obstacles = 10000;
  double max_budget_ms = 10000.0;
  uint64_t max_candidates = 100000000;
  uint32_t max_sample_points = 10000;
  uint32_t max_check_items = 100000;
  uint64_t max_mesh_triangles = 1000000;  // over all meshes of one scene
  double max_duration_s = 60.0;           // of a trajectory given to Check
};

Status PlanProblemFromProto(const v1::PlanRequest& request, const WireLimits& limits,
                            PlanProblem* problem);

// Fills `response` (found, trajectory, cost, stats, `sample_points` samples) from a result.
void PlanResultToProto(const PlanResult& result, uint32_t sample_points, v1::PlanResponse* response);

Status CheckProblemFromProto(const v1::CheckRequest& request, const WireLimits& limits,
                             CheckProblem* problem);
void CheckResultsToProto(const v1::CheckRequest& request, const CheckProblem& problem,
                         const std::vector<TrajectoryCheck>& results, v1::CheckResponse* response);
v1::Trajectory TrajectoryToProto(const Trajectory& traj);

// The other direction, for clients: a kernel problem as a request.
void PlanProblemToProto(const PlanProblem& problem, v1::PlanRequest* request);
void ConvexSceneToProto(const ConvexScene& scene, v1::ConvexScene* out);
Trajectory TrajectoryFromProto(const v1::Trajectory& traj);

}  // namespace rapidplan
