#include "client/json_output.h"

#include <nlohmann/json.hpp>

#include "server/wire.h"

namespace rapidplan {
namespace {

using nlohmann::ordered_json;

ordered_json Array(const Vec3& v) { return ordered_json::array({v.x(), v.y(), v.z()}); }
ordered_json Array(const v1::Vec3& v) { return ordered_json::array({v.x(), v.y(), v.z()}); }

ordered_json StateJson(const Vec3& position, const Vec3& velocity, const Vec3& acceleration) {
  ordered_json j;
  j["position"] = Array(position);
  j["velocity"] = Array(velocity);
  j["acceleration"] = Array(acceleration);
  return j;
}

const char* EndConditionName(EndCondition end) {
  switch (end) {
    case EndCondition::kAtRest: return "at-rest";
    case EndCondition::kFreeAcceleration: return "free-acceleration";
    case EndCondition::kFreeVelocityAndAcceleration: return "free-velocity-and-acceleration";
  }
  return "?";
}

}  // namespace

std::string DiagnosticName(v1::DiagnosticCode code) {
  std::string name = v1::DiagnosticCode_Name(code);
  if (name.rfind("DIAGNOSTIC_", 0) == 0) name = name.substr(11);
  return name;
}

std::string PlanResponseToJson(const PlanOptions& options, const v1::PlanResponse& response) {
  ordered_json j;
  j["found"] = response.found();
  if (response.found()) {
    const Trajectory t = TrajectoryFromProto(response.trajectory());
    j["cost"] = response.cost();
    j["duration"] = t.duration;
    ordered_json& traj = j["trajectory"];
    traj["initial"] = StateJson(t.initial.position, t.initial.velocity, t.initial.acceleration);
    traj["alpha"] = Array(t.alpha);
    traj["beta"] = Array(t.beta);
    traj["gamma"] = Array(t.gamma);
    traj["duration"] = t.duration;
    j["end_state"] = StateJson(t.Position(t.duration), t.Velocity(t.duration),
                               t.Acceleration(t.duration));
  }
  const v1::PlanStats& s = response.stats();
  ordered_json& stats = j["stats"];
  stats["candidates"] = s.candidates();
  stats["rejected_by_cost"] = s.rejected_by_cost();
  stats["infeasible"] = s.infeasible();
  stats["feasibility_undecided"] = s.feasibility_undecided();
  stats["out_of_bounds"] = s.out_of_bounds();
  stats["colliding"] = s.colliding();
  stats["collision_undecided"] = s.collision_undecided();
  stats["collision_free"] = s.collision_free();
  stats["time_ms"] = s.time_ms();
  stats["generate_ms"] = s.generate_ms();
  stats["feasibility_ms"] = s.feasibility_ms();
  stats["collision_ms"] = s.collision_ms();
  stats["simd_target"] = s.simd_target();
  stats["threads"] = s.threads();
  stats["pyramids"] = s.pyramids();
  stats["pyramid_ms"] = s.pyramid_ms();
  stats["colliding_by_cause"] = {{"occupied", s.colliding_occupied()},
                                 {"left_field_of_view", s.colliding_left_field_of_view()},
                                 {"no_pyramid", s.colliding_no_pyramid()},
                                 {"refused", s.colliding_refused()}};
  ordered_json diagnostics = ordered_json::array();
  for (const v1::Diagnostic& d : response.diagnostics()) {
    diagnostics.push_back({{"code", DiagnosticName(d.code())}, {"message", d.message()}});
  }
  j["diagnostics"] = std::move(diagnostics);
  if (response.has_depth_frame()) {
    const v1::DepthFrameSummary& d = response.depth_frame();
    j["depth_frame"] = {{"pixels", d.pixels()},
                        {"readings", d.readings()},
                        {"readings_beyond_max_range", d.readings_beyond_max_range()},
                        {"readings_below_min_range", d.readings_below_min_range()},
                        {"no_detection", d.no_detection()},
                        {"too_close", d.too_close()},
                        {"no_return", d.no_return()},
                        {"holes_filled", d.holes_filled()},
                        {"known_free_radius_m", d.known_free_radius()},
                        {"start_clearance_m", d.start_clearance()}};
  }
  ordered_json samples = ordered_json::array();
  for (const v1::Vec3& p : response.samples()) samples.push_back(Array(p));
  j["samples"] = std::move(samples);
  ordered_json& request = j["request"];
  request["target"] = options.target;
  request["scene"] = options.scene_path;
  request["end"] = EndConditionName(options.end);
  request["seed"] = options.seed;
  request["budget"] = {{"time_ms", options.budget_ms}, {"max_candidates", options.candidates}};
  if (!options.depth.path.empty()) {
    const DepthOptions& o = options.depth.options;
    request["depth"] = {
        {"image", options.depth.path},
        {"depth_scale", o.depth_scale},
        {"min_range", o.min_range},
        {"max_range", o.max_range},
        {"fov_free_within", o.fov_free_within},
        {"no_return", o.no_return == DepthOptions::NoReturn::kUnknown          ? "unknown"
                      : o.no_return == DepthOptions::NoReturn::kFreeToMaxRange ? "free-to-max-range"
                                                                               : "unknown-beyond-near-field"},
        {"hole_fill", o.hole_fill == DepthOptions::HoleFill::kNone ? "none" : "nearest-rim"},
        {"max_hole_width", o.max_hole_width},
        {"target_depth", {options.depth.target_depth_min, options.depth.target_depth_max}}};
  }
  return j.dump();
}

namespace {

// The latency percentiles, in ms.
ordered_json LatencyJson(const LatencySummary& l) {
  ordered_json latency = {{"min", l.min_ms},   {"mean", l.mean_ms}, {"p10", l.p10_ms},
                          {"p25", l.p25_ms},   {"p50", l.p50_ms},   {"p75", l.p75_ms},
                          {"p90", l.p90_ms},   {"p95", l.p95_ms},   {"p99", l.p99_ms},
                          {"p999", l.p999_ms}, {"max", l.max_ms}};
  return latency;
}

// The log-bucketed histogram itself (non-empty buckets): [low_ms, high_ms, count].
ordered_json HistogramJson(const LogHistogram& h) {
  ordered_json buckets = ordered_json::array();
  for (std::size_t b = 0; b < h.counts().size(); ++b) {
    if (h.counts()[b] == 0) continue;
    buckets.push_back({LogHistogram::BucketLow(b), LogHistogram::BucketHigh(b), h.counts()[b]});
  }
  return buckets;
}

// status_codes, targets (the peers that answered), errors and errors_not_listed.
void AddOutcomesJson(const LoadtestReport& r, ordered_json* j) {
  (*j)["status_codes"] = ordered_json::object();
  for (const auto& [code, count] : r.status_codes) (*j)["status_codes"][code] = count;
  (*j)["targets"] = ordered_json::object();
  for (const auto& [peer, count] : r.targets) (*j)["targets"][peer] = count;
  (*j)["errors"] = ordered_json::array();
  for (const auto& [message, count] : r.errors) {
    (*j)["errors"].push_back({{"message", message}, {"count", count}});
  }
  (*j)["errors_not_listed"] = r.errors_not_listed;
}

// open_loop and steps, for an open-loop run only.
void AddOpenLoopJson(const LoadtestReport& r, ordered_json* j) {
  if (!r.settings.open_loop) return;
  (*j)["open_loop"] = {{"offered_rps", r.offered_rps},
                       {"late", r.late},
                       {"not_sent", r.not_sent},
                       {"max_lateness_ms", r.max_lateness_ms}};
  ordered_json steps = ordered_json::array();
  for (const StepReport& s : r.steps) {
    steps.push_back({{"start_s", s.start_s},
                     {"duration_s", s.duration_s},
                     {"target_rps", s.target_rps},
                     {"achieved_rps", s.achieved_rps},
                     {"sent", s.sent},
                     {"done", s.done},
                     {"errors", s.errors},
                     {"late", s.late},
                     {"not_sent", s.not_sent},
                     {"p50_ms", s.p50_ms},
                     {"p99_ms", s.p99_ms}});
  }
  (*j)["steps"] = std::move(steps);
}

ordered_json TimelineJson(const std::vector<TimelinePoint>& points) {
  ordered_json timeline = ordered_json::array();
  for (const TimelinePoint& p : points) {
    timeline.push_back({{"start_s", p.start_s},
                        {"width_s", p.width_s},
                        {"done", p.done},
                        {"errors", p.errors},
                        {"p50_ms", p.p50_ms},
                        {"p99_ms", p.p99_ms},
                        {"max_ms", p.max_ms}});
  }
  return timeline;
}

// planner, and batch, check or label for those RPCs.
void AddRpcJson(const LoadtestReport& r, ordered_json* j) {
  const PlannerSummary& p = r.planner;
  const LogHistogram& c = r.candidates_histogram;
  (*j)["planner"] = {{"ok_responses", p.ok},
                     {"mean_candidates", p.mean_candidates},
                     {"candidates_p50", c.Percentile(50)},
                     {"candidates_p99", c.Percentile(99)},
                     {"candidates_max", c.max()},
                     {"mean_pyramids", p.mean_pyramids},
                     {"found_fraction", p.found_fraction},
                     {"mean_plan_ms", p.mean_plan_ms},
                     {"diagnostics", ordered_json::object()}};
  for (const auto& [code, count] : p.diagnostics) {
    (*j)["planner"]["diagnostics"][code] = {
        {"answers", count},
        {"fraction", p.problems ? static_cast<double>(count) / p.problems : 0.0}};
  }
  if (r.settings.rpc == "batch") {
    (*j)["batch"] = {{"problems_per_call", r.settings.problems_per_call},
                     {"problems", p.problems},
                     {"problems_per_s", p.problems_per_s}};
  }
  if (r.settings.rpc == "check") {
    const CheckSummary& k = r.check;
    (*j)["check"] = {{"trajectories_per_call", r.settings.trajectories_per_call},
                     {"trajectories", k.trajectories},
                     {"trajectories_per_s", k.trajectories_per_s},
                     {"free", k.free},
                     {"collides", k.collides},
                     {"undecided", k.undecided},
                     {"infeasible", k.infeasible},
                     {"mean_fast_us", k.mean_fast_us}};
  }
  if (r.settings.rpc == "label") {
    const CheckSummary& k = r.check;
    const double per = k.trajectories > 0 ? 1000.0 / k.trajectories : 0.0;
    (*j)["label"] = {
        {"trajectories_per_call", r.settings.trajectories_per_call},
        {"rows", r.settings.label_rows},
        {"trajectories", k.trajectories},
        {"trajectories_per_second", k.trajectories_per_s},
        {"free", k.free},
        {"collides", k.collides},
        {"undecided", k.undecided},
        {"infeasible", k.infeasible},
        {"mean_fast_us", k.mean_fast_us},
        {"server_decode_us", k.decode_ms * per},
        {"server_check_us", k.check_ms * per},
        {"server_feasibility_us", k.feasibility_ms * per},
        {"server_beyond_fast_and_feasibility_us",
         (k.decode_ms + k.check_ms + k.encode_ms - k.feasibility_ms) * per - k.mean_fast_us},
        {"server_encode_us", k.encode_ms * per}};
  }
}

ordered_json VerificationJson(const LoadtestReport& r) {
  ordered_json v;
  v["enabled"] = r.verified;
  const VerificationSummary& vs = r.verification;
  v["submitted"] = vs.submitted;
  v["checked"] = vs.checked;
  v["skipped_queue_full"] = vs.skipped_queue_full;
  v["max_queue_depth"] = vs.max_queue_depth;
  v["drain_s"] = vs.drain_s;
  v["failed_answers"] = vs.failed_answers;
  v["violations"] = ordered_json::object();
  for (const std::string& kind : VerificationKinds()) {
    const auto it = vs.violations.find(kind);
    v["violations"][kind] = it == vs.violations.end() ? 0 : it->second;
  }
  v["examples"] = vs.examples;
  return v;
}

ordered_json SettingsJson(const LoadtestReport& r) {
  const LoadtestOptions& s = r.settings;
  ordered_json settings;
  settings["target"] = s.target;
  settings["scenario"] = s.scenario;
  if (!s.scenario_file.empty()) settings["scenario_file"] = s.scenario_file;
  settings["seed"] = s.seed;
  settings["rpc"] = s.rpc;
  settings["request_threads"] = s.request_threads;
  ordered_json& model = settings["load_model"];
  model["kind"] = s.open_loop ? "open" : "closed";
  model["description"] = DescribeLoadModel(s);
  model["concurrency"] = s.concurrency;
  if (s.open_loop) {
    model["arrivals"] = s.poisson ? "poisson" : "constant";
    model["schedule"] = LoadSchedule::KindName(s.schedule.kind);
    model["rate"] = s.schedule.start;
    model["step"] = s.schedule.step;
    model["end"] = s.schedule.end;
    model["step_duration_s"] = s.schedule.step_duration;
    model["late_ms"] = s.late_ms;
  }
  settings["concurrency"] = s.concurrency;
  if (s.requests > 0) settings["requests"] = s.requests;
  else settings["duration_s"] = s.duration_s;
  settings["warmup_s"] = s.warmup_s;
  settings["warmup_requests"] = r.warmup_count;
  settings["deadline_ms"] = s.deadline_ms;
  settings["budget"] = {{"time_ms", r.budget_ms},
                        {"max_candidates", r.budget_candidates},
                        {"source", s.override_budget ? "flags" : "scenario"}};
  settings["verify"] = s.verify;
  settings["connections"] = "one per worker";
  return settings;
}

}  // namespace

std::string LoadtestReportToJson(const LoadtestReport& r) {
  ordered_json j;
  j["count"] = r.count;
  j["total_s"] = r.total_s;
  j["rps"] = r.rps;
  j["latency_ms"] = LatencyJson(r.latency);
  j["latency_histogram_ms"] = HistogramJson(r.latency_histogram);
  AddOutcomesJson(r, &j);
  AddOpenLoopJson(r, &j);
  j["timeline"] = TimelineJson(r.timeline);
  AddRpcJson(r, &j);
  j["verification"] = VerificationJson(r);
  j["settings"] = SettingsJson(r);
  return j.dump(2);
}

}  // namespace rapidplan
