#include "client/check_command.h"

#include <cmath>
#include <cstdio>

#include <grpcpp/grpcpp.h>

#include "client/rpc.h"
#include "rapidplan/v1/planner.grpc.pb.h"
#include "scenes/obj_mesh.h"
#include "scenes/scene_json.h"
#include "scenes/trajectory_json.h"
#include "server/wire.h"

namespace rapidplan {
namespace {

const char* LabelName(v1::Label label) {
  switch (label) {
    case v1::LABEL_FREE: return "FREE";
    case v1::LABEL_COLLIDES: return "COLLIDES";
    case v1::LABEL_UNDECIDED: return "UNDECIDED";
    case v1::LABEL_NOT_CHECKED: return "-";
    default: return "?";
  }
}

const char* FeasibilityName(v1::Feasibility f) {
  switch (f) {
    case v1::FEASIBILITY_FEASIBLE: return "FEASIBLE";
    case v1::FEASIBILITY_INFEASIBLE: return "INFEASIBLE";
    case v1::FEASIBILITY_UNDECIDED: return "UNDECIDED";
    default: return "?";
  }
}

void SetVec3(const Vec3& v, v1::Vec3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

}  // namespace

std::string BuildCheckRequest(const CheckCommandOptions& options, v1::CheckRequest* request) {
  ConvexScene scene;
  v1::DepthScene depth;
  const bool depth_scene = !options.depth.path.empty();
  Status s;
  if (depth_scene) {
    const std::string problem = DepthSceneFromFile(options.depth, &depth);
    if (!problem.empty()) return "--depth: " + problem;
  } else {
    s = LoadConvexSceneFile(options.scene_path, &scene);
    if (!s.ok()) return s.message();
  }
  std::vector<TrajectoryEntry> entries;
  s = LoadTrajectoriesFile(options.trajectories_path, &entries);
  if (!s.ok()) return s.message();
  if (entries.empty()) return options.trajectories_path + ": no trajectories";

  request->Clear();
  SetVec3(options.gravity, request->mutable_gravity());
  v1::VehicleLimits* limits = request->mutable_limits();
  limits->set_thrust_min(options.limits.thrust_min);
  limits->set_thrust_max(options.limits.thrust_max);
  limits->set_body_rate_max(options.limits.body_rate_max);
  limits->set_radius(options.limits.radius);
  limits->set_min_section_time(options.limits.min_section_time);
  if (depth_scene) {
    request->set_state_frame(v1::FRAME_CAMERA);
    *request->mutable_depth() = std::move(depth);
  } else {
    ConvexSceneToProto(scene, request->mutable_convex());
  }
  for (const std::string& path : options.mesh_paths) {
    TriangleMesh mesh;
    s = ReadObjMeshFile(path, &mesh);
    if (!s.ok()) return s.message();
    v1::Mesh* out = request->mutable_convex()->add_obstacles()->mutable_mesh();
    for (const Vec3& v : mesh.vertices_W) SetVec3(v, out->add_vertices());
    for (const Eigen::Vector3i& t : mesh.triangles) {
      for (int k = 0; k < 3; ++k) out->add_indices(static_cast<uint32_t>(t[k]));
    }
  }
  for (const TrajectoryEntry& e : entries) {
    v1::CheckItem* item = request->add_items();
    if (e.generated) {
      v1::GeneratedTrajectory* g = item->mutable_generated();
      SetVec3(e.initial.position, g->mutable_initial()->mutable_position());
      SetVec3(e.initial.velocity, g->mutable_initial()->mutable_velocity());
      SetVec3(e.initial.acceleration, g->mutable_initial()->mutable_acceleration());
      v1::TrajectorySpec* spec = g->mutable_spec();
      SetVec3(e.end.position, spec->mutable_end_position());
      SetVec3(e.end.velocity, spec->mutable_end_velocity());
      SetVec3(e.end.acceleration, spec->mutable_end_acceleration());
      for (auto [flags, out] : {std::pair{&e.end.free_position, spec->mutable_free_position()},
                                std::pair{&e.end.free_velocity, spec->mutable_free_velocity()},
                                std::pair{&e.end.free_acceleration, spec->mutable_free_acceleration()}}) {
        out->set_x((*flags)[0]);
        out->set_y((*flags)[1]);
        out->set_z((*flags)[2]);
      }
      spec->set_duration(e.duration);
    } else {
      *item->mutable_explicit_() = TrajectoryToProto(e.explicit_trajectory);
      item->mutable_explicit_()->set_frame(depth_scene ? v1::FRAME_CAMERA : v1::FRAME_WORLD);
    }
  }
  request->set_skip_fast(options.skip_fast);
  request->set_ground_truth(options.ground_truth);
  request->set_ground_truth_tolerance(options.tolerance);
  return "";
}

int RunCheckCommand(const CheckCommandOptions& options) {
  v1::CheckRequest request;
  const std::string problem = BuildCheckRequest(options, &request);
  if (!problem.empty()) {
    std::fprintf(stderr, "error: %s\n", problem.c_str());
    return 2;
  }
  auto stub = v1::Planner::NewStub(MakeChannel(options.target, /*own_connection=*/false));
  grpc::ClientContext context;
  PrepareCall(&context, options.deadline_ms);
  v1::CheckResponse response;
  const grpc::Status status = stub->Check(&context, request, &response);
  if (!status.ok()) {
    std::fprintf(stderr, "error: %s\n", FormatRpcError(status).c_str());
    return 1;
  }
  int contradicted = 0, fast_free = 0, truth_collides = 0, unsettled = 0;
  for (const v1::CheckResult& r : response.results()) {
    fast_free += r.fast() == v1::LABEL_FREE;
    truth_collides += r.ground_truth() == v1::LABEL_COLLIDES;
    // A COLLIDES from a spent query budget is a "could not settle", not a contact.
    contradicted += r.fast() == v1::LABEL_FREE && r.ground_truth() == v1::LABEL_COLLIDES &&
                    !r.ground_truth_query_limit_reached();
    unsettled += r.ground_truth_query_limit_reached();
  }
  if (options.json) {
    std::printf("{\"results\": [");
    for (int i = 0; i < response.results_size(); ++i) {
      const v1::CheckResult& r = response.results(i);
      std::printf("%s\n  {\"index\": %d, \"feasibility\": \"%s\", \"fast\": \"%s\", "
                  "\"ground_truth\": \"%s\", \"bounds\": \"%s\", \"clearance\": %.9g, "
                  "\"first_contact_time\": %.9g, \"fast_us\": %.3f, \"ground_truth_us\": %.3f}",
                  i ? "," : "", i, FeasibilityName(r.feasibility()), LabelName(r.fast()),
                  LabelName(r.ground_truth()), LabelName(r.bounds()),
                  r.ground_truth() == v1::LABEL_NOT_CHECKED ? 0.0 : r.clearance(),
                  r.first_contact_time(), r.fast_us(), r.ground_truth_us());
    }
    std::printf("\n], \"count\": %d, \"fast_free\": %d, \"ground_truth_collides\": %d, "
                "\"contradicted_free\": %d, \"ground_truth_query_limit_reached\": %d}\n",
                response.results_size(), fast_free, truth_collides, contradicted, unsettled);
  } else {
    std::printf("%5s  %-10s  %-9s  %-12s  %-9s  %12s  %10s  %9s  %9s\n", "item", "inputs", "fast",
                "ground truth", "bounds", "clearance m", "contact s", "fast us", "truth us");
    for (int i = 0; i < response.results_size(); ++i) {
      const v1::CheckResult& r = response.results(i);
      const bool truth = r.ground_truth() != v1::LABEL_NOT_CHECKED;
      char clearance[32] = "-", contact[32] = "-";
      if (truth) std::snprintf(clearance, sizeof clearance, "%.6g", r.clearance());
      if (r.ground_truth() == v1::LABEL_COLLIDES) {
        std::snprintf(contact, sizeof contact, "%.4f", r.first_contact_time());
      }
      std::printf("%5d  %-10s  %-9s  %-12s  %-9s  %12s  %10s  %9.2f  %9.2f%s\n", i,
                  FeasibilityName(r.feasibility()), LabelName(r.fast()), LabelName(r.ground_truth()),
                  LabelName(r.bounds()), clearance, contact, r.fast_us(), r.ground_truth_us(),
                  r.fast() == v1::LABEL_FREE && r.ground_truth() == v1::LABEL_COLLIDES
                      ? "  <- FREE contradicted by the ground truth"
                      : "");
    }
    std::printf("\n%d trajectories: fast FREE %d, ground truth COLLIDES %d, contradicted FREE %d\n",
                response.results_size(), fast_free, truth_collides, contradicted);
    std::printf("%s", FormatDiagnostics(response.diagnostics(), response.has_depth_frame()
                                                                    ? &response.depth_frame()
                                                                    : nullptr).c_str());
    if (unsettled > 0) {
      std::printf("%d ground-truth labels are COLLIDES only because its query budget ran out\n",
                  unsettled);
    }
  }
  return contradicted > 0 ? 1 : 0;
}

}  // namespace rapidplan
