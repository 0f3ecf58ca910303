// Conversion between the wire contract (proto/rapidplan/v1/planner.proto) and kernel types, with
// the validation every request passes before any work. The server and the client both use it;
// kernels never see protobuf types.
//
// Validation errors name the field path, e.g. `state.velocity.x is NaN`,
// `limits.thrust_max must exceed limits.thrust_min`,
// `convex.obstacles[3].sphere.radius must be positive`. Every shape and scene kind of the contract
// is converted: nothing answers UNIMPLEMENTED.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "kernels/camera_frame.h"
#include "kernels/check_trajectories.h"
#include "kernels/limits.h"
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
  uint64_t max_mesh_vertices = 3000000;   // over all meshes of one scene (3 per triangle)
  double max_duration_s = kMaxTrajectoryDuration;  // of a trajectory: Check items, Plan's sampler.duration.max
  uint64_t max_image_pixels = 1u << 22;   // of a depth image (2048 x 2048)
  // Budget.threads, CheckRequest.threads: more is an error rather than a team (the server gives at
  // most its free planning slots anyway; a value this large is a client's mistake).
  uint32_t max_threads = 256;
};

// How answers go back to the request's state frame. Convex scenes plan in W; depth scenes plan in
// the camera frame C, and a request whose state is in W gets its trajectories back in W.
struct ReplyFrame {
  v1::Frame frame = v1::FRAME_WORLD;
  bool to_world = false;
  CameraPose camera;

  Trajectory Apply(const Trajectory& t) const { return to_world ? ToWorld(t, camera) : t; }
};

// problem->threads is Budget.threads as asked, 0 for the server's default (the server sizes the
// team); likewise CheckProblem::threads from CheckRequest.threads. `stop`, when given, is asked
// between obstacles and Check items: true ends the validation with kAborted (the server's deadline
// and cancellation).
Status PlanProblemFromProto(const v1::PlanRequest& request, const WireLimits& limits,
                            PlanProblem* problem, ReplyFrame* reply_frame = nullptr,
                            const std::function<bool()>* stop = nullptr);

// The SIMD target a server reports (ServerInfo.simd_target, PlanStats.simd_target): the Highway
// target the batched kernels dispatch to on this machine (SimdTargetName(), e.g. "AVX3_ZEN4"), or
// "scalar (forced)" when the scalar reference path is forced (rapidplan-server --scalar-path).
inline constexpr char kForcedScalarSimdTarget[] = "scalar (forced)";
std::string ServedSimdTarget(bool scalar_path);

// Fills `response` (found, trajectory, cost, stats, `sample_points` samples) from a result.
// stats.simd_target is the target the search ran on (PlanStats::simd_target), "scalar (forced)"
// for the scalar path.
void PlanResultToProto(const PlanResult& result, uint32_t sample_points, const ReplyFrame& frame,
                       v1::PlanResponse* response);

Status CheckProblemFromProto(const v1::CheckRequest& request, const WireLimits& limits,
                             CheckProblem* problem, ReplyFrame* reply_frame = nullptr,
                             const std::function<bool()>* stop = nullptr);
void CheckResultsToProto(const v1::CheckRequest& request, const CheckProblem& problem,
                         const ReplyFrame& frame, const std::vector<TrajectoryCheck>& results,
                         v1::CheckResponse* response);
v1::Trajectory TrajectoryToProto(const Trajectory& traj);
v1::Vec3 ToProto(const Vec3& v);

// Label / LabelStream (the columnar Check). The setup as a CheckProblem without trajectories
// (errors name the field as CheckProblemFromProto's do), and for a depth scene its image before
// the vehicle's own space is applied (null for convex scenes), which LabelRowsFromProto takes.
Status LabelSetupFromProto(const v1::LabelSetup& setup, const WireLimits& limits,
                           CheckProblem* problem, std::shared_ptr<const DepthImage>* base_image);
// The rows a Label request or chunk carries, from the byte lengths alone (before any row is read,
// for the reply estimate and admission): exactly one of trajectories and end_states set (neither:
// empty trajectories), a whole number of 152-byte rows, 1 to limits.max_check_items of them.
Status LabelRowCount(const v1::LabelRequest& request, const WireLimits& limits, size_t* rows);
Status LabelRowCount(const v1::LabelChunk& chunk, const WireLimits& limits, size_t* rows);
// Replaces problem->trajectories (a LabelSetupFromProto problem) with the rows (19 float64
// columns, scenes/trajectory_rows.h), validated as Check's explicit items are (errors name the
// row and column: `row 17.alpha.y (column 10) is NaN`); at most limits.max_check_items rows. A
// depth scene's frame is set from the first row as Check sets it from the first item
// (problem->gravity then in C), and its image is `base_image` with these rows' own space applied
// (a copy when that changes it), as Check applies its items'.
Status LabelRowsFromProto(const v1::TrajectoryRows& rows, const v1::LabelSetup& setup,
                          const WireLimits& limits,
                          const std::shared_ptr<const DepthImage>& base_image,
                          CheckProblem* problem, ReplyFrame* reply_frame = nullptr);
// The request's or chunk's rows, whichever of trajectories and end_states is set (LabelRowCount's
// rules). End states become the trajectories Check generates from the same GeneratedTrajectory
// items (MinJerkTrajectory, the same validation, errors `end_states row 3.end_velocity.x (column
// 12) is NaN`, a generated trajectory outside the limits named as Check names it).
Status LabelRowsFromProto(const v1::LabelRequest& request, const WireLimits& limits,
                          const std::shared_ptr<const DepthImage>& base_image,
                          CheckProblem* problem, ReplyFrame* reply_frame = nullptr);
Status LabelRowsFromProto(const v1::LabelChunk& chunk, const v1::LabelSetup& setup,
                          const WireLimits& limits,
                          const std::shared_ptr<const DepthImage>& base_image,
                          CheckProblem* problem, ReplyFrame* reply_frame = nullptr);
// A depth check's radius: the fast checker's (the vehicle's, enlarged by the largest start
// offset of `problem`'s trajectories, section 6.2) plus its clearance margin.
double DepthCheckerRadius(const CheckProblem& problem);
// A depth image's warnings and pixel summary for a checker sphere of `checker_radius`, as a
// CheckResponse, LabelResponse or LabelChunkResult carries them.
void DepthSceneReportToProto(const DepthImage& image, double checker_radius,
                             google::protobuf::RepeatedPtrField<v1::Diagnostic>* diagnostics,
                             v1::DepthFrameSummary* summary);
// The results as columns (item timings only when asked). Rows: scenes/trajectory_rows.h.
void LabelResultsToProto(const CheckProblem& problem, const std::vector<TrajectoryCheck>& results,
                         bool item_timings, v1::LabelColumns* out);

// The other direction, for clients: a kernel problem as a request.
void PlanProblemToProto(const PlanProblem& problem, v1::PlanRequest* request);
void ConvexSceneToProto(const ConvexScene& scene, v1::ConvexScene* out);
// A depth image as a FLOAT32 DepthScene describing the same known free space.
void DepthSceneToProto(const DepthImage& image, v1::DepthScene* out);
Trajectory TrajectoryFromProto(const v1::Trajectory& traj);

}  // namespace rapidplan
