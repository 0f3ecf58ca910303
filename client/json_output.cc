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
  ordered_json samples = ordered_json::array();
  for (const v1::Vec3& p : response.samples()) samples.push_back(Array(p));
  j["samples"] = std::move(samples);
  ordered_json& request = j["request"];
  request["target"] = options.target;
  request["scene"] = options.scene_path;
  request["end"] = EndConditionName(options.end);
  request["seed"] = options.seed;
  request["budget"] = {{"time_ms", options.budget_ms}, {"max_candidates", options.candidates}};
  return j.dump();
}

std::string LoadtestReportToJson(const LoadtestReport& r) {
  ordered_json j;
  j["count"] = r.count;
  j["total_s"] = r.total_s;
  j["rps"] = r.rps;
  j["status_codes"] = ordered_json::object();
  for (const auto& [code, count] : r.status_codes) j["status_codes"][code] = count;
  j["errors"] = ordered_json::array();
  for (const auto& [message, count] : r.errors) {
    j["errors"].push_back({{"message", message}, {"count", count}});
  }
  j["errors_not_listed"] = r.errors_not_listed;
  const LatencySummary& l = r.latency;
  j["latency_ms"] = {{"min", l.min_ms}, {"mean", l.mean_ms}, {"p50", l.p50_ms},
                     {"p90", l.p90_ms}, {"p99", l.p99_ms},   {"max", l.max_ms}};
  const PlannerSummary& p = r.planner;
  j["planner"] = {{"ok_responses", p.ok},
                  {"mean_candidates", p.mean_candidates},
                  {"found_fraction", p.found_fraction},
                  {"mean_plan_ms", p.mean_plan_ms}};
  const LoadtestOptions& s = r.settings;
  ordered_json& settings = j["settings"];
  settings["target"] = s.target;
  settings["scenario"] = s.scenario;
  settings["seed"] = s.seed;
  settings["concurrency"] = s.concurrency;
  if (s.requests > 0) settings["requests"] = s.requests;
  else settings["duration_s"] = s.duration_s;
  settings["warmup_s"] = s.warmup_s;
  settings["warmup_requests"] = r.warmup_count;
  settings["deadline_ms"] = s.deadline_ms;
  settings["budget"] = {{"time_ms", r.budget_ms},
                        {"max_candidates", r.budget_candidates},
                        {"source", s.override_budget ? "flags" : "scenario"}};
  settings["connections"] = "one per worker";
  return j.dump(2);
}

}  // namespace rapidplan
