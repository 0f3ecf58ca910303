// `rapidplan-client fly`: closed-loop receding-horizon flights through rendered worlds, each a
// PlanStream session with a real rapidplan-server, judged against the world by the exact ground
// truth (docs/flight.md is the manual).
//
// One flight, in simulated time t (s), starting at rest at the world's start with no plan:
//  1. Frame k is captured at the first camera tick (1 / rate) not before the previous plan's
//     arrival: the vehicle's state at that instant (from the plan it is tracking, optionally with
//     Gaussian estimation noise) and a depth image rendered from its camera (kernels/depth_render.h,
//     with the sensor model below, sent as a 16-bit PNG in millimetres) go to the server in the
//     world frame with the camera's pose. One frame is in flight at a time: ticks passed while
//     waiting are skipped (counted).
//  2. The reply arrives at t_k + latency + extra delay, where latency is the measured round trip
//     (wall clock) or a fixed value (--sim-latency-ms). From then on the vehicle tracks the new
//     trajectory, which starts at the frame's state at t_k, evaluated at t - t_k. When the stage
//     found nothing the vehicle keeps tracking the plan it has (section 6.5's fallback to the last
//     feasible trajectory); after a trajectory's end (at rest) it hovers there.
//  3. Tracking is perfect: the vehicle's state is the trajectory's. At a switch the position
//     jumps by the two trajectories' difference after the latency (both start from the frame's
//     state); the jump is judged as a straight segment and the largest is reported.
//  4. Guidance: "explore" (the paper) sends the cost (6.6) along the exploration direction and
//     turns that direction 90 degrees right (about +z) when the vehicle is at rest and
//     `stuck_stages` stages in a row found nothing; "goal" sends the goal-distance cost with the
//     goal, and turns the same way when stuck. The camera looks along the direction, level.
//  5. Judging: every piece of the flown path (each trajectory between switches, each jump, and
//     hovering) is checked against the world's obstacles with the exact ground truth
//     (kernels/ground_truth.h); any contact ends the flight as a collision. The flight ends at the goal region, at a
//     collision, or after max_time_s.
// Worlds, noise and planner seeds are drawn from (seed, flight index[, frame]): a run is
// deterministic given the seed and the server's answers (and, with measured latency, its timing).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "client/fly_world.h"
#include "kernels/depth_image.h"

namespace rapidplan {

struct FlyOptions {
  std::string target;  // host:port, or a comma list (round_robin), as loadtest's --target
  std::string world = "tunnel";
  FlyWorldOverrides overrides;
  int flights = 1;
  uint64_t seed = 1;
  int parallel = 0;  // flights at a time; 0 = as many as addresses in target
  std::string report_json, report_html;
  bool report_stages = false;  // the JSON rows also list every stage
  bool quiet = false;

  // Sensor (D435-like at 640x480).
  double rate_hz = 30;
  int width = 640, height = 480;
  double focal_px = 386;     // fx = fy; cx, cy at the image centre
  double min_range = 0.2, max_range = 10;
  double fov_free_within = 1.0;  // the paper's l
  bool noise = true;             // false: a perfect sensor (no noise, no dropout)
  double noise_sigma0 = 0.001, noise_sigma2 = 0.004;  // m, 1/m: sigma(z) = s0 + s2 z^2
  double dropout = 0.01;       // per pixel
  double edge_dropout = 0.5;   // per pixel on the far side of a depth edge
  int blobs = 4;               // no-return blobs per frame (radius 2-10 px)
  double state_noise_position = 0, state_noise_velocity = 0;  // m, m/s (sigma per axis)

  // Planning (sent with every frame).
  double budget_ms = 30;
  uint64_t candidates = 0;  // 0 = no count limit
  double target_depth_min = 1.5, target_depth_max = 5;
  double duration_min = 1, duration_max = 3;
  std::string guidance = "explore";  // or "goal"
  int stuck_stages = 3;

  // Vehicle.
  double thrust_min = 5, thrust_max = 30, body_rate_max = 20, radius = 0.2;
  double min_section_time = 0.002;

  // Simulation.
  double extra_delay_ms = 0;
  double sim_latency_ms = -1;  // < 0: the measured round trip
  double max_time_s = 120;
  int frames_per_report = 4;   // depth frames of flight 0 shown in the HTML report
};

// "" or a message naming the offending flag.
std::string ValidateFlyOptions(const FlyOptions& options);

// One stage (frame and reply).
struct FlyStage {
  double t = 0;             // capture time (simulated s)
  Vec3 position = Vec3::Zero();
  double speed = 0;         // m/s at capture
  bool found = false;
  bool fallback = false;    // nothing found; the vehicle kept its plan
  double latency_ms = 0;    // measured round trip
  uint64_t candidates = 0;
  uint32_t pyramids = 0;
  double start_clearance = 0;
  std::string diagnostic;   // the reply's diagnostics, by name, comma-separated
};

// A point of the flown path (at stage captures and switches).
struct FlyPathPoint {
  double t = 0;
  Vec3 position = Vec3::Zero();
  double speed = 0;
};

// A depth frame for the report: an 8-bit thumbnail (near bright) and the plan drawn on it.
struct FlyFrameShot {
  double t = 0;
  int width = 0, height = 0;
  std::vector<uint8_t> gray;
  std::vector<std::pair<double, double>> plan_px;  // the trajectory in thumbnail pixels
  bool found = false;
};

struct FlightResult {
  int index = 0;
  uint64_t world_seed = 0;
  std::string end;  // "goal", "collision", "timeout", "error"
  std::string error;
  bool reached_goal = false, collided = false;
  Vec3 collision_point = Vec3::Zero();
  double collision_time = 0;
  double time_s = 0, distance_m = 0, mean_speed = 0, top_speed = 0;
  uint64_t stages = 0, stages_found = 0, fallbacks = 0, frames_skipped = 0, turns = 0;
  double candidates_per_stage = 0, pyramids_per_stage = 0;
  double candidates_per_found_stage = 0, pyramids_per_found_stage = 0;
  double latency_p50_ms = 0, latency_p99_ms = 0;
  double min_clearance = 0;  // m, over the flown path (ground truth)
  double max_switch_jump = 0;  // m
  double goal_distance = 0;   // m, from the final position to the goal's centre
  double route_length = 0;    // m, the world's route from the start to the goal
  double progress = 0;        // m, along the route, of the final position
  std::map<std::string, uint64_t> diagnostics;  // code name -> stages with it
  // Colliding candidates by cause, summed over the stages (PlanStats).
  uint64_t colliding_occupied = 0, colliding_left_fov = 0, colliding_no_pyramid = 0,
           colliding_refused = 0, infeasible = 0, collision_free_candidates = 0;
  std::vector<FlyStage> stage_log;
  std::vector<FlyPathPoint> path;
  std::vector<FlyFrameShot> shots;
};

struct FlyReport {
  FlyOptions options;
  FlyWorld world;  // flight 0's, for drawing
  std::vector<FlyWorld> worlds;  // per flight (the obstacles drawn in the report)
  std::vector<FlightResult> flights;
  double wall_s = 0;
};

// Flies options.flights flights; "" or an error (flags, world, the server unreachable).
std::string RunFlights(const FlyOptions& options, FlyReport* report);

// The command: runs, prints a summary, writes the reports. Exit 0 when every flight ended without
// a collision or an error, 1 otherwise, 2 on a usage error.
int RunFlyCommand(const FlyOptions& options);

}  // namespace rapidplan
