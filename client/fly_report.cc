#include "client/fly_report.h"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>
#include <map>

#include <nlohmann/json.hpp>

#include "client/html_report.h"
#include "client/latency.h"
#include "kernels/text.h"

namespace rapidplan {
namespace {

using nlohmann::json;


// The summary over flights.
struct Summary {
  int flights = 0, collisions = 0, goals = 0, errors = 0;
  uint64_t stages = 0, found = 0, fallbacks = 0, skipped = 0, turns = 0;
  double time_s = 0, distance_m = 0, top_speed = 0, min_clearance = 0;
  double candidates_per_stage = 0, pyramids_per_stage = 0;
  double candidates_per_found_stage = 0, pyramids_per_found_stage = 0;
  double latency_p50 = 0, latency_p99 = 0, max_jump = 0;
  std::map<std::string, uint64_t> diagnostics;
  uint64_t colliding_occupied = 0, colliding_left_fov = 0, colliding_no_pyramid = 0,
           colliding_refused = 0, infeasible = 0;
  double goal_fraction() const { return flights ? double(goals) / flights : 0; }
  double stage_success() const { return stages ? double(found) / stages : 0; }
  double mean_speed() const { return time_s > 0 ? distance_m / time_s : 0; }
};

Summary Summarize(const FlyReport& report) {
  Summary s;
  s.min_clearance = std::numeric_limits<double>::infinity();
  std::vector<double> latencies;
  uint64_t candidates = 0, pyramids = 0, found_candidates = 0, found_pyramids = 0;
  for (const FlightResult& f : report.flights) {
    ++s.flights;
    s.collisions += f.collided;
    s.goals += f.reached_goal;
    s.errors += f.end == "error";
    s.stages += f.stages;
    s.found += f.stages_found;
    s.fallbacks += f.fallbacks;
    s.skipped += f.frames_skipped;
    s.turns += f.turns;
    s.time_s += f.time_s;
    s.distance_m += f.distance_m;
    s.top_speed = std::max(s.top_speed, f.top_speed);
    s.min_clearance = std::min(s.min_clearance, f.min_clearance);
    s.max_jump = std::max(s.max_jump, f.max_switch_jump);
    for (const auto& [name, count] : f.diagnostics) s.diagnostics[name] += count;
    s.colliding_occupied += f.colliding_occupied;
    s.colliding_left_fov += f.colliding_left_fov;
    s.colliding_no_pyramid += f.colliding_no_pyramid;
    s.colliding_refused += f.colliding_refused;
    s.infeasible += f.infeasible;
    for (const FlyStage& st : f.stage_log) {
      latencies.push_back(st.latency_ms);
      candidates += st.candidates;
      pyramids += st.pyramids;
      if (st.found) {
        found_candidates += st.candidates;
        found_pyramids += st.pyramids;
      }
    }
  }
  if (!std::isfinite(s.min_clearance)) s.min_clearance = 0;
  std::sort(latencies.begin(), latencies.end());
  if (!latencies.empty()) {
    s.latency_p50 = NearestRankPercentile(latencies, 50);
    s.latency_p99 = NearestRankPercentile(latencies, 99);
  }
  if (s.stages) {
    s.candidates_per_stage = double(candidates) / s.stages;
    s.pyramids_per_stage = double(pyramids) / s.stages;
  }
  if (s.found) {
    s.candidates_per_found_stage = double(found_candidates) / s.found;
    s.pyramids_per_found_stage = double(found_pyramids) / s.found;
  }
  return s;
}

json Vec(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }

json Causes(uint64_t occupied, uint64_t left_fov, uint64_t no_pyramid, uint64_t refused,
            uint64_t infeasible) {
  return {{"infeasible", infeasible},
          {"colliding_occupied", occupied},
          {"colliding_left_field_of_view", left_fov},
          {"colliding_no_pyramid", no_pyramid},
          {"colliding_refused", refused}};
}

json Settings(const FlyOptions& o) {
  return {{"target", o.target},
          {"world", o.world},
          {"seed", o.seed},
          {"rate_hz", o.rate_hz},
          {"resolution", {o.width, o.height}},
          {"focal_px", o.focal_px},
          {"min_range_m", o.min_range},
          {"max_range_m", o.max_range},
          {"fov_free_within_m", o.fov_free_within},
          {"noise", o.noise},
          {"noise_sigma0_m", o.noise_sigma0},
          {"noise_sigma2_per_m", o.noise_sigma2},
          {"dropout", o.dropout},
          {"edge_dropout", o.edge_dropout},
          {"blobs", o.blobs},
          {"state_noise_position_m", o.state_noise_position},
          {"state_noise_velocity_mps", o.state_noise_velocity},
          {"budget_ms", o.budget_ms},
          {"candidates", o.candidates},
          {"target_depth_m", {o.target_depth_min, o.target_depth_max}},
          {"duration_s", {o.duration_min, o.duration_max}},
          {"guidance", o.guidance},
          {"stuck_stages", o.stuck_stages},
          {"thrust_mps2", {o.thrust_min, o.thrust_max}},
          {"body_rate_max_rps", o.body_rate_max},
          {"radius_m", o.radius},
          {"extra_delay_ms", o.extra_delay_ms},
          {"sim_latency_ms", o.sim_latency_ms},
          {"max_time_s", o.max_time_s},
          {"tracking", "perfect"}};
}

// Speed to a colour: blue (0) through green and yellow to red (vmax).
std::string SpeedColour(double v, double vmax) {
  const double x = vmax > 0 ? std::clamp(v / vmax, 0.0, 1.0) : 0;
  return Format("hsl(%.0f,85%%,45%%)", 240 * (1 - x));
}

// A view of the world: x across, y (top) or z (side) up.
struct View {
  double x0, x1, y0, y1;  // world range
  int width, height, margin = 30;
  double scale = 1;
  View(double x0_, double x1_, double y0_, double y1_, int width_)
      : x0(x0_), x1(x1_), y0(y0_), y1(y1_), width(width_) {
    scale = (width - 2 * margin) / std::max(1e-9, x1 - x0);
    height = static_cast<int>((y1 - y0) * scale) + 2 * margin;
  }
  double X(double x) const { return margin + (x - x0) * scale; }
  double Y(double y) const { return height - margin - (y - y0) * scale; }
};

// The footprint of an obstacle in the view (axis a across, b up): a polygon of its bounds' corners
// projected, or a circle for a vertical cylinder seen from above.
std::string ObstacleShape(const ConvexObstacle& o, const View& v, int a, int b) {
  if (o.kind == ConvexObstacle::Kind::kCylinder && b == 1 &&
      std::abs(o.R_WB.col(2).z()) > 0.999) {
    return Format("<circle class=\"obstacle\" cx=\"%.1f\" cy=\"%.1f\" r=\"%.2f\"/>", v.X(o.center.x()),
             v.Y(o.center.y()), std::max(0.8, o.radius * v.scale));
  }
  if (o.kind == ConvexObstacle::Kind::kBox) {
    // The box's eight corners projected; their 2-D hull is drawn as the bounding rectangle of the
    // projection when axis-aligned, else as the hull polygon of the four top-face corners.
    std::vector<Eigen::Vector2d> points;
    for (int i = 0; i < 8; ++i) {
      const Vec3 c(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1);
      const Vec3 p = o.center + o.R_WB * c.cwiseProduct(o.half_extents);
      points.emplace_back(p[a], p[b]);
    }
    Eigen::Vector2d lo = points[0], hi = points[0];
    for (const auto& p : points) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    return Format("<rect class=\"obstacle\" x=\"%.1f\" y=\"%.1f\" width=\"%.2f\" height=\"%.2f\"/>",
             v.X(lo.x()), v.Y(hi.y()), std::max(0.8, (hi.x() - lo.x()) * v.scale),
             std::max(0.8, (hi.y() - lo.y()) * v.scale));
  }
  // Cylinders seen from the side (and any other shape): the rectangle of the axis's extent.
  const Vec3 axis = o.R_WB.col(2) * o.height;
  Vec3 lo = o.center.cwiseMin(o.center + axis) - Vec3::Constant(o.radius);
  Vec3 hi = o.center.cwiseMax(o.center + axis) + Vec3::Constant(o.radius);
  if (o.kind == ConvexObstacle::Kind::kSphere) {
    lo = o.center - Vec3::Constant(o.radius);
    hi = o.center + Vec3::Constant(o.radius);
  }
  return Format("<rect class=\"obstacle\" x=\"%.1f\" y=\"%.1f\" width=\"%.2f\" height=\"%.2f\"/>",
           v.X(lo[a]), v.Y(hi[b]), std::max(0.8, (hi[a] - lo[a]) * v.scale),
           std::max(0.8, (hi[b] - lo[b]) * v.scale));
}

// One view (a = 0 across; b = 1 top view, 2 side view) of `world` with `flights`' paths.
std::string WorldView(const std::string& id, const FlyWorld& world,
                      const std::vector<const FlightResult*>& flights, int b, double vmax,
                      int width) {
  const int a = 0;
  const View v(world.extent_min[a], world.extent_max[a], world.extent_min[b], world.extent_max[b],
               width);
  std::string out = Format("<svg id=\"%s\" width=\"%d\" height=\"%d\" viewBox=\"0 0 %d %d\">\n",
                      id.c_str(), v.width, v.height, v.width, v.height);
  out += Format("<rect x=\"0\" y=\"0\" width=\"%d\" height=\"%d\" fill=\"#fafafa\"/>\n", v.width, v.height);
  // Walls, floor and ceiling are drawn only from above (from the side they would cover the view).
  // Floors and ceilings (from above) and walls along the view (from the side) would cover it:
  // boxes whose projection spans more than half the view in both directions are left out.
  const double span_a = world.extent_max[a] - world.extent_min[a];
  const double span_b = world.extent_max[b] - world.extent_min[b];
  for (const ConvexObstacle& o : world.obstacles_W.obstacles) {
    if (o.kind == ConvexObstacle::Kind::kBox && o.R_WB.isIdentity(1e-9)) {
      const Vec3 extent = o.half_extents * 2;
      if (extent[a] > span_a / 2 && extent[b] > span_b / 2) continue;
      if (b == 2 && extent[a] > span_a / 2 && extent[1] > 0.8 * (world.extent_max[1] - world.extent_min[1])) continue;
    }
    out += ObstacleShape(o, v, a, b) + "\n";
  }
  for (const TriangleMesh& m : world.meshes_W) {
    for (const Eigen::Vector3i& t : m.triangles) {
      Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector2d q(m.vertices_W[t[k]][a], m.vertices_W[t[k]][b]);
        lo = lo.cwiseMin(q);
        hi = hi.cwiseMax(q);
      }
      if (hi.x() - lo.x() > span_a / 2 && hi.y() - lo.y() > span_b / 2) continue;  // a floor
      out += "<polygon class=\"obstacle\" points=\"";
      for (int k = 0; k < 3; ++k) {
        const Vec3& p = m.vertices_W[t[k]];
        out += Format("%.1f,%.1f ", v.X(p[a]), v.Y(p[b]));
      }
      out += "\"/>\n";
    }
  }
  out += Format("<circle class=\"goal\" cx=\"%.1f\" cy=\"%.1f\" r=\"%.1f\"/>\n", v.X(world.goal[a]),
           v.Y(world.goal[b]), world.goal_radius * v.scale);
  out += Format("<circle class=\"start\" cx=\"%.1f\" cy=\"%.1f\" r=\"4\"/>\n", v.X(world.start[a]),
           v.Y(world.start[b]));
  for (const FlightResult* f : flights) {
    // Consecutive points of one speed colour make one polyline.
    const std::vector<FlyPathPoint>& p = f->path;
    size_t i = 0;
    while (i + 1 < p.size()) {
      const std::string colour = SpeedColour(p[i + 1].speed, vmax);
      std::string points = Format("%.1f,%.1f ", v.X(p[i].position[a]), v.Y(p[i].position[b]));
      size_t j = i + 1;
      for (; j < p.size(); ++j) {
        points += Format("%.1f,%.1f ", v.X(p[j].position[a]), v.Y(p[j].position[b]));
        if (j + 1 >= p.size() || SpeedColour(p[j + 1].speed, vmax) != colour) break;
      }
      out += "<polyline class=\"path\" stroke=\"" + colour + "\" points=\"" + points + "\"/>\n";
      i = j;
    }
    for (const FlyStage& st : f->stage_log) {
      if (!st.fallback) continue;
      out += Format("<circle class=\"fallback\" cx=\"%.1f\" cy=\"%.1f\" r=\"1.6\"/>", v.X(st.position[a]),
               v.Y(st.position[b]));
    }
    out += "\n";
    if (f->collided) {
      const double x = v.X(f->collision_point[a]), y = v.Y(f->collision_point[b]);
      out += Format("<path class=\"collision\" d=\"M%.1f %.1fL%.1f %.1fM%.1f %.1fL%.1f %.1f\"/>\n", x - 6,
               y - 6, x + 6, y + 6, x - 6, y + 6, x + 6, y - 6);
    }
  }
  out += Format("<text x=\"%d\" y=\"%d\">x (m) &#8594;</text>", v.margin, v.height - 8);
  out += Format("<text x=\"4\" y=\"%d\">%s</text>", v.margin - 10, b == 1 ? "y (m) &#8593;" : "z (m) &#8593;");
  out += "</svg>\n";
  return out;
}

// A line chart of series (x, y) pairs.
std::string LineChart(const std::string& id, const std::vector<std::vector<std::pair<double, double>>>& series,
                      const std::string& x_label, const std::string& y_label, double y_max_fixed) {
  const int width = 860, height = 260, ml = 50, mr = 15, mt = 15, mb = 35;
  double x_max = 1, y_max = y_max_fixed;
  for (const auto& s : series) {
    for (const auto& [x, y] : s) {
      x_max = std::max(x_max, x);
      if (y_max_fixed <= 0) y_max = std::max(y_max, y);
    }
  }
  if (y_max <= 0) y_max = 1;
  const auto X = [&](double x) { return ml + x / x_max * (width - ml - mr); };
  const auto Y = [&](double y) { return height - mb - y / y_max * (height - mt - mb); };
  std::string out = Format("<svg id=\"%s\" width=\"%d\" height=\"%d\" viewBox=\"0 0 %d %d\">\n", id.c_str(),
                      width, height, width, height);
  out += Format("<line class=\"axis\" x1=\"%d\" y1=\"%d\" x2=\"%d\" y2=\"%d\"/>", ml, height - mb,
           width - mr, height - mb);
  out += Format("<line class=\"axis\" x1=\"%d\" y1=\"%d\" x2=\"%d\" y2=\"%d\"/>\n", ml, mt, ml, height - mb);
  for (int k = 0; k <= 4; ++k) {
    const double y = y_max * k / 4, x = x_max * k / 4;
    out += Format("<text x=\"4\" y=\"%.1f\">%.2g</text>", Y(y) + 4, y);
    out += Format("<text x=\"%.1f\" y=\"%d\">%.3g</text>", X(x) - 8, height - mb + 15, x);
  }
  out += Format("<text x=\"%d\" y=\"%d\">%s</text>", width / 2 - 40, height - 4, x_label.c_str());
  out += Format("<text x=\"%d\" y=\"12\">%s</text>\n", ml + 5, y_label.c_str());
  int index = 0;
  for (const auto& s : series) {
    std::string points;
    for (const auto& [x, y] : s) points += Format("%.1f,%.1f ", X(x), Y(y));
    out += Format("<polyline class=\"series\" stroke=\"hsl(%d,70%%,40%%)\" points=\"%s\"/>\n",
             (index++ * 67) % 360, points.c_str());
  }
  out += "</svg>\n";
  return out;
}

std::string DepthFrame(const std::string& id, const FlyFrameShot& shot) {
  const int scale = 3;
  const int w = shot.width * scale, h = shot.height * scale;
  std::string out = Format("<svg id=\"%s\" width=\"%d\" height=\"%d\" viewBox=\"0 0 %d %d\">\n", id.c_str(),
                      w, h, shot.width, shot.height);
  out += Format("<image width=\"%d\" height=\"%d\" href=\"data:image/png;base64,%s\"/>\n", shot.width,
           shot.height, Base64(EncodeGray8Png(shot.width, shot.height, shot.gray)).c_str());
  if (!shot.plan_px.empty()) {
    std::string points;
    for (const auto& [u, v] : shot.plan_px) points += Format("%.1f,%.1f ", u, v);
    out += "<polyline class=\"trajectory\" points=\"" + points + "\"/>\n";
  }
  out += "</svg>\n";
  return out;
}

}  // namespace

std::string FlyReportToJson(const FlyReport& report) {
  const Summary s = Summarize(report);
  json j;
  j["flights"] = s.flights;
  j["collisions"] = s.collisions;
  j["errors"] = s.errors;
  j["goal_reached_fraction"] = s.goal_fraction();
  j["stage_success_fraction"] = s.stage_success();
  j["top_speed_mps"] = s.top_speed;
  j["mean_speed_mps"] = s.mean_speed();
  j["stages"] = s.stages;
  j["fallbacks"] = s.fallbacks;
  j["frames_skipped"] = s.skipped;
  j["turns"] = s.turns;
  j["time_s"] = s.time_s;
  j["distance_m"] = s.distance_m;
  j["latency_ms"] = {{"p50", s.latency_p50}, {"p99", s.latency_p99}};
  j["candidates_per_stage"] = s.candidates_per_stage;
  j["pyramids_per_stage"] = s.pyramids_per_stage;
  j["candidates_per_successful_stage"] = s.candidates_per_found_stage;
  j["pyramids_per_successful_stage"] = s.pyramids_per_found_stage;
  j["min_clearance_m"] = s.min_clearance;
  j["max_switch_jump_m"] = s.max_jump;
  j["diagnostics"] = s.diagnostics;
  j["candidates_by_cause"] = Causes(s.colliding_occupied, s.colliding_left_fov,
                                    s.colliding_no_pyramid, s.colliding_refused, s.infeasible);
  j["wall_s"] = report.wall_s;
  j["settings"] = Settings(report.options);
  json rows = json::array();
  for (const FlightResult& f : report.flights) {
    json r;
    r["flight"] = f.index;
    r["world_seed"] = f.world_seed;
    r["end"] = f.end;
    if (!f.error.empty()) r["error"] = f.error;
    r["reached_goal"] = f.reached_goal;
    r["collided"] = f.collided;
    if (f.collided) {
      r["collision_point"] = Vec(f.collision_point);
      r["collision_time_s"] = f.collision_time;
    }
    r["time_s"] = f.time_s;
    r["distance_m"] = f.distance_m;
    r["mean_speed_mps"] = f.mean_speed;
    r["top_speed_mps"] = f.top_speed;
    r["stages"] = f.stages;
    r["stage_success_fraction"] = f.stages ? double(f.stages_found) / f.stages : 0.0;
    r["candidates_per_stage"] = f.candidates_per_stage;
    r["pyramids_per_stage"] = f.pyramids_per_stage;
    r["candidates_per_successful_stage"] = f.candidates_per_found_stage;
    r["pyramids_per_successful_stage"] = f.pyramids_per_found_stage;
    r["latency_ms"] = {{"p50", f.latency_p50_ms}, {"p99", f.latency_p99_ms}};
    r["fallbacks"] = f.fallbacks;
    r["frames_skipped"] = f.frames_skipped;
    r["turns"] = f.turns;
    r["min_clearance_m"] = f.min_clearance;
    r["max_switch_jump_m"] = f.max_switch_jump;
    r["goal_distance_m"] = f.goal_distance;
    r["route_length_m"] = f.route_length;
    r["progress_m"] = f.progress;
    r["diagnostics"] = f.diagnostics;
    r["candidates_by_cause"] = Causes(f.colliding_occupied, f.colliding_left_fov,
                                      f.colliding_no_pyramid, f.colliding_refused, f.infeasible);
    if (report.options.report_stages) {
      json stages = json::array();
      for (const FlyStage& st : f.stage_log) {
        stages.push_back({st.t, st.position.x(), st.position.y(), st.position.z(), st.speed,
                          st.found, st.latency_ms, st.candidates, st.pyramids, st.start_clearance,
                          st.diagnostic});
      }
      r["stage_log"] = std::move(stages);
      r["stage_log_columns"] = {"t_s", "x", "y", "z", "speed_mps", "found", "latency_ms",
                                "candidates", "pyramids", "start_clearance_m", "diagnostic"};
    }
    rows.push_back(std::move(r));
  }
  j["flight_rows"] = std::move(rows);
  return j.dump(2);
}

std::string FlySummaryText(const FlyReport& report) {
  const Summary s = Summarize(report);
  std::string out;
  out += Format("flights %d, collisions %d, errors %d, goal reached %.1f %%\n", s.flights, s.collisions,
           s.errors, 100 * s.goal_fraction());
  out += Format("stages %llu, with a collision-free trajectory %.1f %% (fallbacks %llu, turns %llu)\n",
           static_cast<unsigned long long>(s.stages), 100 * s.stage_success(),
           static_cast<unsigned long long>(s.fallbacks), static_cast<unsigned long long>(s.turns));
  out += Format("distance %.1f m in %.1f s simulated; mean speed %.2f m/s, top %.2f m/s\n", s.distance_m,
           s.time_s, s.mean_speed(), s.top_speed);
  out += Format("per stage: %.0f candidates, %.2f pyramids (successful stages: %.0f, %.2f)\n",
           s.candidates_per_stage, s.pyramids_per_stage, s.candidates_per_found_stage,
           s.pyramids_per_found_stage);
  out += Format("latency p50 %.1f ms, p99 %.1f ms; min clearance %.3f m; wall %.1f s\n", s.latency_p50,
           s.latency_p99, s.min_clearance, report.wall_s);
  return out;
}

std::string FlyReportToHtml(const FlyReport& report) {
  const Summary s = Summarize(report);
  const FlyOptions& o = report.options;
  std::string out =
      "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>rapidplan flight report</title>\n"
      "<style>body{font-family:sans-serif;margin:20px;color:#222}table{border-collapse:collapse;"
      "margin:8px 0}td,th{border:1px solid #ccc;padding:2px 8px;font-size:13px;text-align:right}"
      "th{background:#eee}svg{border:1px solid #ddd;margin:4px 0;display:block}"
      "svg text{font-size:11px;fill:#444}.obstacle{fill:#9aa;stroke:#566;stroke-width:0.5}"
      ".path{fill:none;stroke-width:2}.fallback{fill:#f80}.collision{stroke:#d00;stroke-width:3}"
      ".goal{fill:rgba(0,160,0,0.15);stroke:#0a0}.start{fill:#000}.axis{stroke:#444}"
      ".series{fill:none;stroke-width:1.5}.trajectory{fill:none;stroke:#f22;stroke-width:1.2}"
      "</style></head><body>\n<h1>rapidplan flight report</h1>\n";
  out += Format("<p>%d flight(s) in world <b>%s</b>, seed %llu, against %s. Closed loop over "
           "PlanStream; perfect tracking; judged by the exact ground truth against the world. "
           "Wall time %.1f s.</p>\n",
           s.flights, HtmlEscape(o.world).c_str(), static_cast<unsigned long long>(o.seed),
           HtmlEscape(o.target).c_str(), report.wall_s);
  out += "<h2>Summary</h2><table>\n";
  const auto row = [&](const std::string& k, const std::string& v) {
    out += "<tr><th>" + k + "</th><td>" + v + "</td></tr>\n";
  };
  row("flights", Format("%d", s.flights));
  row("collisions", Format("%d", s.collisions));
  row("errors", Format("%d", s.errors));
  row("goal reached", Format("%.1f %%", 100 * s.goal_fraction()));
  row("stages with a collision-free trajectory", Format("%.1f %% of %llu", 100 * s.stage_success(),
                                                   static_cast<unsigned long long>(s.stages)));
  row("top speed / mean speed", Format("%.2f / %.2f m/s", s.top_speed, s.mean_speed()));
  row("distance / time (simulated)", Format("%.1f m / %.1f s", s.distance_m, s.time_s));
  row("candidates, pyramids per stage", Format("%.0f, %.2f", s.candidates_per_stage, s.pyramids_per_stage));
  row("... per successful stage", Format("%.0f, %.2f", s.candidates_per_found_stage, s.pyramids_per_found_stage));
  row("latency p50 / p99", Format("%.1f / %.1f ms", s.latency_p50, s.latency_p99));
  row("fallbacks, turns, frames skipped", Format("%llu, %llu, %llu", static_cast<unsigned long long>(s.fallbacks),
                                            static_cast<unsigned long long>(s.turns),
                                            static_cast<unsigned long long>(s.skipped)));
  row("min clearance to the world", Format("%.3f m", s.min_clearance));
  row("settings", Format("%dx%d at %.0f Hz, f %.0f px, range %.2f-%.1f m, noise %s, budget %.0f ms, "
                    "radius %.2f m, thrust %.0f-%.0f m/s&#178;, %.0f rad/s, guidance %s",
                    o.width, o.height, o.rate_hz, o.focal_px, o.min_range, o.max_range,
                    o.noise ? "on" : "off", o.budget_ms, o.radius, o.thrust_min, o.thrust_max,
                    o.body_rate_max, HtmlEscape(o.guidance).c_str()));
  out += "</table>\n<h2>Why stages failed</h2><table><tr><th>diagnostic</th><th>stages</th></tr>\n";
  for (const auto& [name, count] : s.diagnostics) {
    out += Format("<tr><td>%s</td><td>%llu</td></tr>\n", HtmlEscape(name).c_str(),
             static_cast<unsigned long long>(count));
  }
  out += Format("</table><table><tr><th>candidates</th><th>infeasible</th><th>occupied or unknown</th>"
           "<th>left field of view</th><th>no pyramid</th><th>refused (cap, time)</th></tr>"
           "<tr><td>all stages</td><td>%llu</td><td>%llu</td><td>%llu</td><td>%llu</td><td>%llu</td>"
           "</tr></table>\n",
           static_cast<unsigned long long>(s.infeasible),
           static_cast<unsigned long long>(s.colliding_occupied),
           static_cast<unsigned long long>(s.colliding_left_fov),
           static_cast<unsigned long long>(s.colliding_no_pyramid),
           static_cast<unsigned long long>(s.colliding_refused));

  const double vmax = std::max(0.5, s.top_speed);
  std::vector<const FlightResult*> all;
  for (const FlightResult& f : report.flights) all.push_back(&f);
  out += Format("<h2>Paths</h2><p>Colour: speed from 0 (blue) to %.2f m/s (red); orange dots: stages "
           "that found nothing (fallback); red cross: collision; green: the goal region. All "
           "flights over flight 0's world (each flight has its own seeded obstacles).</p>\n",
           vmax);
  out += "<h3>From above</h3>\n" + WorldView("top-view", report.world, all, 1, vmax, 860);
  out += "<h3>From the side</h3>\n" + WorldView("side-view", report.world, all, 2, vmax, 860);
  for (size_t k = 0; k < report.flights.size() && k < 3; ++k) {
    const FlightResult& f = report.flights[k];
    out += Format("<h3>Flight %zu over its own world: %s, %.1f m in %.1f s</h3>\n", k, f.end.c_str(),
             f.distance_m, f.time_s);
    out += WorldView(Format("top-view-%zu", k), report.worlds[k], {&f}, 1, vmax, 860);
  }

  std::vector<std::vector<std::pair<double, double>>> speeds, success(1);
  double t_max = 0;
  for (const FlightResult& f : report.flights) {
    std::vector<std::pair<double, double>> series;
    for (const FlyPathPoint& p : f.path) series.emplace_back(p.t, p.speed);
    speeds.push_back(std::move(series));
    t_max = std::max(t_max, f.time_s);
  }
  const int bins = std::max(1, static_cast<int>(std::ceil(t_max)));
  std::vector<uint64_t> found(bins, 0), total(bins, 0);
  for (const FlightResult& f : report.flights) {
    for (const FlyStage& st : f.stage_log) {
      const int b = std::min(bins - 1, static_cast<int>(st.t));
      ++total[b];
      found[b] += st.found;
    }
  }
  for (int b = 0; b < bins; ++b) {
    if (total[b]) success[0].emplace_back(b + 0.5, double(found[b]) / total[b]);
  }
  out += "<h2>Speed over time</h2>\n" + LineChart("speed-over-time", speeds, "t (s)", "speed (m/s)", 0);
  out += "<h2>Stage success over time</h2><p>Share of stages (all flights) with a collision-free "
         "trajectory, per second of simulated time.</p>\n" +
         LineChart("stage-success-over-time", success, "t (s)", "share of stages", 1);
  if (!report.flights.empty() && !report.flights[0].shots.empty()) {
    out += "<h2>Depth frames (flight 0)</h2><p>As sent (near bright, no return black), with the "
           "trajectory planned on the frame in red when the stage found one.</p>\n";
    int k = 0;
    for (const FlyFrameShot& shot : report.flights[0].shots) {
      out += Format("<p>t = %.2f s: %s</p>\n", shot.t, shot.found ? "found" : "nothing found");
      out += DepthFrame(Format("depth-frame-%d", k++), shot);
    }
  }
  out += "<h2>Flights</h2><table><tr><th>flight</th><th>end</th><th>time s</th><th>distance m</th>"
         "<th>mean / top m/s</th><th>stage success</th><th>cand. / pyr. per stage</th>"
         "<th>latency p50 / p99 ms</th><th>fallbacks</th><th>min clearance m</th></tr>\n";
  for (const FlightResult& f : report.flights) {
    out += Format("<tr><td>%d</td><td>%s</td><td>%.1f</td><td>%.1f</td><td>%.2f / %.2f</td><td>%.1f %%"
             "</td><td>%.0f / %.2f</td><td>%.1f / %.1f</td><td>%llu</td><td>%.3f</td></tr>\n",
             f.index, HtmlEscape(f.end).c_str(), f.time_s, f.distance_m, f.mean_speed, f.top_speed,
             f.stages ? 100.0 * f.stages_found / f.stages : 0.0, f.candidates_per_stage,
             f.pyramids_per_stage, f.latency_p50_ms, f.latency_p99_ms,
             static_cast<unsigned long long>(f.fallbacks), f.min_clearance);
  }
  out += "</table>\n</body></html>\n";
  return out;
}

}  // namespace rapidplan
