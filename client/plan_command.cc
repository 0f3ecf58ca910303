#include "client/plan_command.h"

#include <algorithm>
#include <cstdio>
#include <memory>
#include <optional>

#include <grpcpp/grpcpp.h>

#include "client/json_output.h"
#include "client/rpc.h"
#include "kernels/text.h"
#include "rapidplan/v1/planner.grpc.pb.h"
#include "scenes/depth_io.h"
#include "scenes/scene_json.h"
#include "server/wire.h"

namespace rapidplan {
namespace {

constexpr double kDefaultEndHalfWidth = 2.5;

void PrintVec(const char* label, const Vec3& v) {
  std::printf("  %-14s [% .6g, % .6g, % .6g]\n", label, v.x(), v.y(), v.z());
}

void PrintResponse(const v1::PlanResponse& response) {
  if (response.found()) {
    const Trajectory t = TrajectoryFromProto(response.trajectory());
    std::printf("found: yes\n");
    std::printf("cost: %.6g (mean squared jerk, m^2/s^6)\n", response.cost());
    std::printf("duration: %.6g s\n", t.duration);
    std::printf("coefficients (p(t) = alpha/120 t^5 + beta/24 t^4 + gamma/6 t^3 + a0/2 t^2 "
                "+ v0 t + p0):\n");
    PrintVec("alpha", t.alpha);
    PrintVec("beta", t.beta);
    PrintVec("gamma", t.gamma);
    std::printf("end state (t = T):\n");
    PrintVec("position", t.Position(t.duration));
    PrintVec("velocity", t.Velocity(t.duration));
    PrintVec("acceleration", t.Acceleration(t.duration));
  } else {
    std::printf("found: no (no candidate was input-feasible, inside the bounds and collision-free)\n");
  }
  const v1::PlanStats& s = response.stats();
  const auto n = [](uint64_t v) { return static_cast<unsigned long long>(v); };
  std::printf("statistics:\n");
  std::printf("  candidates            %llu\n", n(s.candidates()));
  std::printf("  rejected by cost      %llu\n", n(s.rejected_by_cost()));
  std::printf("  infeasible            %llu (undecided %llu)\n", n(s.infeasible()),
              n(s.feasibility_undecided()));
  std::printf("  out of bounds         %llu\n", n(s.out_of_bounds()));
  std::printf("  colliding             %llu (undecided %llu)\n", n(s.colliding()),
              n(s.collision_undecided()));
  std::printf("  free                  %llu\n", n(s.collision_free()));
  if (s.pyramids() > 0) {
    std::printf("  pyramids              %u (%.3f ms inflating)\n", s.pyramids(), s.pyramid_ms());
  }
  if (s.colliding_occupied() + s.colliding_left_field_of_view() + s.colliding_no_pyramid() +
          s.colliding_refused() > 0) {
    std::printf("  colliding by cause    occupied or unknown %llu, left the field of view %llu, "
                "no pyramid %llu, pyramid cap or budget %llu\n",
                n(s.colliding_occupied()), n(s.colliding_left_field_of_view()),
                n(s.colliding_no_pyramid()), n(s.colliding_refused()));
  }
  std::printf("  time                  %.3f ms (generate %.3f, feasibility %.3f, collision %.3f)\n",
              s.time_ms(), s.generate_ms(), s.feasibility_ms(), s.collision_ms());
  if (response.samples_size() > 0) {
    std::printf("samples (%d positions along the trajectory, from t = 0 to T):\n",
                response.samples_size());
    for (int i = 0; i < response.samples_size(); ++i) {
      const v1::Vec3& p = response.samples(i);
      std::printf("  %5d  % .6f % .6f % .6f\n", i, p.x(), p.y(), p.z());
    }
  }
}

}  // namespace

void DefaultEndBox(const ConvexScene& scene, Vec3* end_min, Vec3* end_max) {
  if (!scene.has_bounds) {
    *end_min = Vec3::Constant(-kDefaultEndHalfWidth);
    *end_max = Vec3::Constant(kDefaultEndHalfWidth);
    return;
  }
  // The axis-aligned hull of the (possibly rotated) room.
  const OrientedBox& b = scene.bounds;
  const Vec3 reach = b.R_WB.cwiseAbs() * b.half_extents;
  *end_min = b.center - reach;
  *end_max = b.center + reach;
}

std::string ValidatePlanOptions(const PlanOptions& o) {
  if (!(o.duration_min > 0) || o.duration_min > o.duration_max) {
    return "--duration-min and --duration-max must satisfy 0 < min <= max";
  }
  if (o.budget_ms == 0 && o.candidates == 0) {
    return "--budget-ms 0 with --candidates 0 would plan forever: set one of them above 0";
  }
  if (!(o.deadline_ms > 0)) return "--deadline-ms must be positive";
  return "";
}

std::string LoadDepthScene(const DepthImageOptions& depth, DepthPlanScene* scene) {
  if (depth.intrinsics.size() != 6) return "--intrinsics needs 6 numbers: width height fx fy cx cy";
  CameraIntrinsics intrinsics;
  intrinsics.width = static_cast<int>(depth.intrinsics[0]);
  intrinsics.height = static_cast<int>(depth.intrinsics[1]);
  intrinsics.fx = depth.intrinsics[2];
  intrinsics.fy = depth.intrinsics[3];
  intrinsics.cx = depth.intrinsics[4];
  intrinsics.cy = depth.intrinsics[5];
  auto image = std::make_shared<DepthImage>();
  const Status s = LoadDepthImage(depth.path, intrinsics, depth.options, image.get());
  if (!s.ok()) return s.message();
  scene->image = image;
  scene->target_depth_min = depth.target_depth_min;
  scene->target_depth_max = depth.target_depth_max;
  return "";
}

void DepthOptionsToProto(const DepthOptions& o, v1::DepthScene* out) {
  out->mutable_image()->set_depth_scale(o.depth_scale);
  out->set_min_range(o.min_range);
  out->set_max_range(o.max_range);
  out->set_fov_free_within(o.fov_free_within);
  switch (o.no_return) {
    case DepthOptions::NoReturn::kUnknownBeyondNearField:
      out->set_no_return(v1::NO_RETURN_UNKNOWN_BEYOND_NEAR_FIELD);
      break;
    case DepthOptions::NoReturn::kUnknown: out->set_no_return(v1::NO_RETURN_UNKNOWN); break;
    case DepthOptions::NoReturn::kFreeToMaxRange:
      out->set_no_return(v1::NO_RETURN_FREE_TO_MAX_RANGE);
      break;
  }
  out->set_hole_fill(o.hole_fill == DepthOptions::HoleFill::kNone ? v1::HOLE_FILL_NONE
                                                                  : v1::HOLE_FILL_NEAREST_RIM);
  out->set_max_hole_width(static_cast<uint32_t>(std::max(0, o.max_hole_width)));
}

std::string DepthSceneFromFile(const DepthImageOptions& depth, v1::DepthScene* out) {
  if (depth.intrinsics.size() != 6) return "--intrinsics needs 6 numbers: width height fx fy cx cy";
  std::string data;
  if (!ReadFile(depth.path, &data).ok()) return depth.path + ": cannot be opened";
  out->Clear();
  v1::DepthImage* image = out->mutable_image();
  v1::CameraIntrinsics* k = image->mutable_intrinsics();
  if (!(depth.intrinsics[0] >= 1 && depth.intrinsics[1] >= 1 && depth.intrinsics[0] <= 1e9 &&
        depth.intrinsics[1] <= 1e9)) {
    return "--intrinsics: width and height must be positive sizes";
  }
  k->set_width(static_cast<uint32_t>(depth.intrinsics[0]));
  k->set_height(static_cast<uint32_t>(depth.intrinsics[1]));
  k->set_fx(depth.intrinsics[2]);
  k->set_fy(depth.intrinsics[3]);
  k->set_cx(depth.intrinsics[4]);
  k->set_cy(depth.intrinsics[5]);
  static const char kPngSignature[] = "\x89PNG\r\n\x1a\n";
  if (data.compare(0, 8, kPngSignature, 8) == 0) {
    image->set_encoding(v1::DEPTH_ENCODING_PNG16);
    image->set_data(std::move(data));
  } else {
    DepthPixels32 pixels;
    const Status s = DecodeDepthFloat(data, depth.path, &pixels);
    if (!s.ok()) return s.message();
    image->set_encoding(v1::DEPTH_ENCODING_FLOAT32);
    image->set_data(std::string(reinterpret_cast<const char*>(pixels.values.data()),
                                pixels.values.size() * sizeof(float)));
  }
  DepthOptionsToProto(depth.options, out);
  return "";
}

v1::PlanRequest BuildPlanRequest(const PlanOptions& o, const ConvexScene& scene,
                                 const v1::DepthScene* depth) {
  PlanProblem problem;
  problem.initial = o.initial;
  problem.gravity = o.gravity;
  problem.limits = o.limits;
  problem.scene = scene;
  if (o.exploration_direction) {
    problem.cost.kind = CostFunction::Kind::kExploration;
    problem.cost.direction = *o.exploration_direction;
  } else if (o.goal) {
    problem.cost.kind = CostFunction::Kind::kGoalDistance;
    problem.cost.goal = *o.goal;
    problem.cost.jerk_weight = o.goal_jerk_weight;
  }
  Vec3 end_min, end_max;
  DefaultEndBox(scene, &end_min, &end_max);
  problem.sampler.end_position_min = o.end_min.value_or(end_min);
  problem.sampler.end_position_max = o.end_max.value_or(end_max);
  problem.sampler.duration_min = o.duration_min;
  problem.sampler.duration_max = o.duration_max;
  problem.sampler.end = o.end;
  problem.budget.time_ms = o.budget_ms;
  problem.budget.max_candidates = o.candidates;
  problem.budget.seed = o.seed;
  v1::PlanRequest request;
  PlanProblemToProto(problem, &request);
  if (depth) {
    request.set_state_frame(v1::FRAME_CAMERA);
    *request.mutable_depth() = *depth;
    v1::CandidateSampler* sampler = request.mutable_sampler();
    sampler->mutable_pixel()->mutable_depth()->set_min(o.depth.target_depth_min);
    sampler->mutable_pixel()->mutable_depth()->set_max(o.depth.target_depth_max);
  }
  request.set_sample_points(o.samples);
  return request;
}

std::string FormatDiagnostics(const google::protobuf::RepeatedPtrField<v1::Diagnostic>& diagnostics,
                              const v1::DepthFrameSummary* depth_frame) {
  std::string out;
  char line[512];
  if (depth_frame) {
    const v1::DepthFrameSummary& d = *depth_frame;
    const double n = d.pixels() ? static_cast<double>(d.pixels()) : 1.0;
    std::snprintf(line, sizeof line,
                  "depth frame: %llu pixels; no return %.1f %% (%.1f %% filled as holes), beyond "
                  "max range %.1f %%, nearer than min range %.1f %%; start clearance %.3f m (known "
                  "free radius %.3f m)\n",
                  static_cast<unsigned long long>(d.pixels()), 100 * d.no_return() / n,
                  100 * d.holes_filled() / n,
                  100 * (d.readings_beyond_max_range() + d.no_detection()) / n,
                  100 * (d.readings_below_min_range() + d.too_close()) / n, d.start_clearance(),
                  d.known_free_radius());
    out += line;
  }
  for (const v1::Diagnostic& d : diagnostics) {
    out += (d.code() <= v1::DIAGNOSTIC_MOSTLY_NO_RETURN ? "warning: " : "why: ") +
           DiagnosticName(d.code()) + ": " + d.message() + "\n";
  }
  return out;
}

int RunPlanCommand(const PlanOptions& options) {
  ConvexScene scene;
  std::optional<v1::DepthScene> depth;
  if (!options.depth.path.empty()) {
    depth.emplace();
    const std::string problem = DepthSceneFromFile(options.depth, &*depth);
    if (!problem.empty()) {
      std::fprintf(stderr, "error: --depth: %s\n", problem.c_str());
      return 2;
    }
  } else {
    const Status loaded = LoadConvexSceneFile(options.scene_path, &scene);
    if (!loaded.ok()) {
      std::fprintf(stderr, "error: --scene %s: %s\n", options.scene_path.c_str(),
                   loaded.message().c_str());
      return 2;
    }
  }
  // Checked here rather than with the other options: one side may come from the scene's bounds.
  Vec3 end_min, end_max;
  DefaultEndBox(scene, &end_min, &end_max);
  static const char* kAxis[3] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    if (options.end_min.value_or(end_min)[i] > options.end_max.value_or(end_max)[i]) {
      std::fprintf(stderr, "error: the end-position box is empty along %s: --end-min exceeds "
                   "--end-max (either may default to the scene's bounds)\n", kAxis[i]);
      return 2;
    }
  }
  const v1::PlanRequest request = BuildPlanRequest(options, scene, depth ? &*depth : nullptr);

  auto stub = v1::Planner::NewStub(MakeChannel(options.target, /*own_connection=*/false));
  grpc::ClientContext context;
  PrepareCall(&context, options.deadline_ms);
  v1::PlanResponse response;
  const grpc::Status status = stub->Plan(&context, request, &response);
  if (!status.ok()) {
    std::fprintf(stderr, "error: %s\n", FormatRpcError(status).c_str());
    return 1;
  }
  if (options.json) {
    std::printf("%s\n", PlanResponseToJson(options, response).c_str());
  } else {
    PrintResponse(response);
    std::printf("%s", FormatDiagnostics(response.diagnostics(), response.has_depth_frame()
                                                                    ? &response.depth_frame()
                                                                    : nullptr).c_str());
  }
  return 0;
}

}  // namespace rapidplan
