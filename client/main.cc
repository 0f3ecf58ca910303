// rapidplan-client: the command-line client of rapidplan.v1.Planner.
//
//   rapidplan-client plan     --target ADDR --scene FILE [state, limit, sampler, budget flags] [--json]
//   rapidplan-client loadtest --target ADDR --scenario NAME (--requests N | --duration S) ...
//   rapidplan-client check    --target ADDR --scene FILE --trajectories FILE [--ground-truth]
//   rapidplan-client info     --target ADDR
//   rapidplan-client fly      --target ADDR[,ADDR...] --world tunnel|forest|FILE --flights N --seed K
//
// What a user needs to know:
//  - Exit codes: 0 success; 1 an RPC failed (printed as `error: CODE: message` on stderr) or, for
//    loadtest, any counted request did not return OK; 2 a usage error (bad flags, unreadable scene).
//  - plan: the cost is the mean squared jerk. Without --end-min / --end-max, end positions are
//    drawn from the scene's bounds (their axis-aligned hull) if it has them, else [-2.5, 2.5]^3.
//  - loadtest is closed-loop by default: each of the C workers waits for its answer before sending
//    again, so the request rate is what the server sustains at that concurrency. With --rate it is
//    open loop (client/loadtest.h: late and not-sent requests are counted). Each worker has its
//    own channel and TCP connection (like C independent clients).
//  - Request i is drawn from a generator seeded from (--seed, i) only: the same --seed and
//    --requests send the same problems whatever --concurrency is; a --duration run sends a
//    prefix of that sequence. Warmup requests come from a separate stream and are not counted.
//  - Without --budget-ms / --candidates the scenario's own budget applies (100 candidates, no time
//    limit). Giving either replaces that budget with exactly the flags' values, 0 meaning no limit
//    of that kind (so `--budget-ms 5` alone plans for 5 ms with no candidate limit).
//  - Latency is the wall time of the blocking call (serialisation, network, queueing, planning);
//    percentiles are nearest-rank over every counted request, from a log-bucketed histogram
//    (within 1%; min, mean and max exact). The progress line's p50 / p99 are approximate too. In --duration mode requests in flight at
//    the end are awaited and counted.
//  - Planner statistics average over OK responses: found_fraction is the share of OK responses
//    that found a trajectory.
#include <unistd.h>

#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "client/check_command.h"
#include "client/fly.h"
#include "client/info_command.h"
#include "client/loadtest.h"
#include "client/plan_command.h"
#include "client/rpc.h"

namespace {

using rapidplan::EndCondition;
using rapidplan::Vec3;

// A flag taking three numbers, e.g. `--velocity 4 0 -1`.
CLI::Option* AddVec3(CLI::App* app, const std::string& name, std::vector<double>* store,
                     const std::string& description, const std::string& default_text) {
  return app->add_option(name, *store, description)
      ->expected(3)
      ->type_name("X Y Z")
      ->default_str(default_text);
}

Vec3 ToVec3(const std::vector<double>& v) { return Vec3(v[0], v[1], v[2]); }

// The flags that describe a depth image given with --depth (plan and check).
struct DepthRuleFlags {
  bool no_return_free = false;  // the older spelling of --no-return free-to-max-range
  std::string no_return = "unknown-beyond-near-field", hole_fill = "nearest-rim";
};
const std::map<std::string, rapidplan::DepthOptions::NoReturn> kNoReturnRules{
    {"unknown-beyond-near-field", rapidplan::DepthOptions::NoReturn::kUnknownBeyondNearField},
    {"unknown", rapidplan::DepthOptions::NoReturn::kUnknown},
    {"free-to-max-range", rapidplan::DepthOptions::NoReturn::kFreeToMaxRange}};
const std::map<std::string, rapidplan::DepthOptions::HoleFill> kHoleFillRules{
    {"nearest-rim", rapidplan::DepthOptions::HoleFill::kNearestRim},
    {"none", rapidplan::DepthOptions::HoleFill::kNone}};

void AddDepthImageFlags(CLI::App* app, rapidplan::DepthImageOptions* depth, DepthRuleFlags* rules) {
  app->add_option("--intrinsics", depth->intrinsics, "with --depth: width height fx fy cx cy (pixels)")
      ->expected(6);
  app->add_option("--depth-scale", depth->options.depth_scale,
                  "with a PNG --depth: metres per unit (a TUM RGB-D frame: 0.0002)")
      ->capture_default_str();
  app->add_option("--min-range", depth->options.min_range,
                  "with --depth: the sensor's minimum range (m); --no-return unknown starts there")
      ->capture_default_str();
  app->add_option("--max-range", depth->options.max_range,
                  "with --depth: everything beyond is unknown; readings beyond it and +inf are free "
                  "to it (m)")
      ->capture_default_str();
  app->add_option("--fov-free-within", depth->options.fov_free_within,
                  "with --depth: the near field (m; the paper's l): outside the field of view, and "
                  "behind no-return pixels under the default rule, free within this distance of "
                  "the camera")
      ->capture_default_str();
  app->add_option("--no-return", rules->no_return,
                  "with --depth: what a no-return pixel (0, NaN) that is not a filled hole says: "
                  "unknown-beyond-near-field (free within --fov-free-within), unknown (from "
                  "--min-range), free-to-max-range")
      ->check(CLI::IsMember(kNoReturnRules))
      ->capture_default_str();
  app->add_flag("--no-return-free", rules->no_return_free,
                "with --depth: the same as --no-return free-to-max-range");
  app->add_option("--hole-fill", rules->hole_fill,
                  "with --depth: nearest-rim (a no-return region at most --max-hole-width pixels "
                  "wide is a surface at the nearest depth on its rim) or none")
      ->check(CLI::IsMember(kHoleFillRules))
      ->capture_default_str();
  app->add_option("--max-hole-width", depth->options.max_hole_width,
                  "with --depth: widest sensor hole filled (pixels; half of it along the border)")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
}

void ApplyDepthRules(const DepthRuleFlags& rules, rapidplan::DepthImageOptions* depth) {
  depth->options.no_return = kNoReturnRules.at(rules.no_return);
  if (rules.no_return_free) depth->options.no_return = rapidplan::DepthOptions::NoReturn::kFreeToMaxRange;
  depth->options.hole_fill = kHoleFillRules.at(rules.hole_fill);
}

// TLS and token flags, on every subcommand (client/rpc.h).
struct SecurityFlags {
  std::string ca, cert, key, token_file;
};
void AddSecurityFlags(CLI::App* app, SecurityFlags* flags) {
  app->add_option("--tls-ca", flags->ca,
                  "PEM root certificates: connect with TLS trusting them (default: plaintext)")
      ->check(CLI::ExistingFile);
  app->add_option("--tls-cert", flags->cert,
                  "PEM client certificate for mutual TLS (with --tls-key)")
      ->check(CLI::ExistingFile);
  app->add_option("--tls-key", flags->key, "PEM private key of --tls-cert")
      ->check(CLI::ExistingFile);
  app->add_option("--token-file", flags->token_file,
                  "send its contents as \"authorization: Bearer <token>\" on every call "
                  "(default: the RAPIDPLAN_TOKEN environment variable, if set)")
      ->check(CLI::ExistingFile);
}

void Check(const std::string& problem) {
  if (!problem.empty()) throw CLI::ValidationError(problem);
}

const std::map<std::string, EndCondition> kEndConditions{
    {"at-rest", EndCondition::kAtRest},
    {"free-acceleration", EndCondition::kFreeAcceleration},
    {"free-velocity-and-acceleration", EndCondition::kFreeVelocityAndAcceleration}};

// One struct per subcommand: its options and the CLI state that must outlive parsing (CLI11 binds
// options to these members by address and runs the callbacks during parse). Add registers the
// subcommand on `app`; its callback, ApplyAndValidate, turns the flags into the options and
// throws CLI::ValidationError for a usage error. Run is called after a successful parse.

struct PlanCommand {
  rapidplan::PlanOptions plan;
  std::vector<double> position{0, 0, 0}, velocity{0, 0, 0}, acceleration{0, 0, 0};
  std::vector<double> gravity{0, 0, -9.81}, end_min, end_max;
  std::vector<double> exploration, goal;
  DepthRuleFlags plan_rules;
  std::string end_name = "at-rest";
  CLI::App* cmd = nullptr;
  CLI::Option* scene_option = nullptr;
  CLI::Option* depth_option = nullptr;
  CLI::Option* gravity_option = nullptr;
  CLI::Option* exploration_option = nullptr;
  CLI::Option* goal_option = nullptr;

  CLI::App* Add(CLI::App& app);
  void ApplyAndValidate();
  int Run() const { return rapidplan::RunPlanCommand(plan); }
};

struct LoadtestCommand {
  rapidplan::LoadtestOptions load;
  double rate = 0;
  std::string arrivals = "poisson";
  std::string schedule = "const";
  CLI::App* cmd = nullptr;
  CLI::Option* requests = nullptr;
  CLI::Option* duration = nullptr;
  CLI::Option* concurrency = nullptr;
  CLI::Option* rate_option = nullptr;
  CLI::Option* budget_ms = nullptr;
  CLI::Option* candidates = nullptr;

  CLI::App* Add(CLI::App& app);
  void ApplyAndValidate();
  int Run() const { return rapidplan::RunLoadtestCommand(load); }
};

struct CheckCommand {
  rapidplan::CheckCommandOptions check;
  std::vector<double> check_gravity{0, 0, -9.81};
  DepthRuleFlags check_rules;
  std::string check_progress = "auto";
  CLI::App* cmd = nullptr;
  CLI::Option* check_scene = nullptr;
  CLI::Option* check_depth = nullptr;
  CLI::Option* check_gravity_option = nullptr;
  CLI::Option* check_deadline = nullptr;

  CLI::App* Add(CLI::App& app);
  void ApplyAndValidate();
  int Run() const { return rapidplan::RunCheckCommand(check, check_deadline->count() > 0); }
};

struct InfoCommand {
  rapidplan::InfoOptions info;
  CLI::App* cmd = nullptr;

  CLI::App* Add(CLI::App& app);
  int Run() const { return rapidplan::RunInfoCommand(info); }
};

struct FlyCommand {
  rapidplan::FlyOptions fly;
  std::vector<double> fly_start, fly_goal, fly_direction, fly_resolution;
  double fly_goal_radius = 0;
  bool fly_no_noise = false;
  CLI::App* cmd = nullptr;

  CLI::App* Add(CLI::App& app);
  void ApplyAndValidate();
  int Run() const { return rapidplan::RunFlyCommand(fly); }
};

CLI::App* PlanCommand::Add(CLI::App& app) {
  cmd = app.add_subcommand(
      "plan",
      "Sends one Plan query for a convex scene file or a depth image and prints the best\n"
      "trajectory found "
      "(coefficients, end state), the search statistics and, with --samples, points along it.");
  cmd->add_option("--target", plan.target, "server address, host:port")->required();
  scene_option =
      cmd->add_option("--scene", plan.scene_path, "convex scene JSON file (scenes/README.md)")
          ->check(CLI::ExistingFile);
  depth_option = cmd->add_option(
      "--depth", plan.depth.path,
      "instead of --scene: a depth image, 16-bit PNG (depth_scale m per unit) or RPDEPTH1 float "
      "file (scenes/README.md); the state is then in the camera frame (z forward, y down, focal "
      "point at the origin)")
      ->check(CLI::ExistingFile);
  scene_option->excludes(depth_option);
  AddDepthImageFlags(cmd, &plan.depth, &plan_rules);
  cmd->add_option("--target-depth-min", plan.depth.target_depth_min,
                  "with --depth: candidates end at a pixel deprojected to a depth from here (m)")
      ->capture_default_str();
  cmd->add_option("--target-depth-max", plan.depth.target_depth_max,
                  "with --depth: ... to here (m)")->capture_default_str();
  AddVec3(cmd, "--position", &position, "initial position (m)", "0 0 0");
  AddVec3(cmd, "--velocity", &velocity, "initial velocity (m/s)", "0 0 0");
  AddVec3(cmd, "--acceleration", &acceleration, "initial acceleration (m/s^2)", "0 0 0");
  gravity_option =
      AddVec3(cmd, "--gravity", &gravity,
              "gravity in the state's frame (m/s^2): the world's, or with --depth the camera's "
              "(z forward, y down: a level camera has 0 9.81 0)",
              "0 0 -9.81, with --depth 0 9.81 0");
  exploration_option = AddVec3(
      cmd, "--exploration-direction", &exploration,
      "cost: progress along this direction per second (the paper's (6.6)) instead of jerk", "none");
  goal_option = AddVec3(cmd, "--goal", &goal, "cost: distance of the end point from this goal (m)",
                        "none");
  exploration_option->excludes(goal_option);
  cmd->add_option("--goal-jerk-weight", plan.goal_jerk_weight,
                  "with --goal: weight of the mean squared jerk added to the distance")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--thrust-min", plan.limits.thrust_min,
                  "least mass-normalised thrust (m/s^2)")
      ->capture_default_str();
  cmd->add_option("--thrust-max", plan.limits.thrust_max,
                  "greatest mass-normalised thrust (m/s^2)")
      ->capture_default_str();
  cmd->add_option("--body-rate-max", plan.limits.body_rate_max, "greatest body rate (rad/s)")
      ->capture_default_str();
  cmd->add_option("--radius", plan.limits.radius, "vehicle radius (m); obstacles are inflated by it")
      ->capture_default_str();
  cmd->add_option("--min-section-time", plan.limits.min_section_time,
                  "shortest section a check splits to before it answers undecided (s)")
      ->capture_default_str();
  AddVec3(cmd, "--end-min", &end_min, "lower corner of the box end positions are drawn from (m)",
          "the scene's bounds, else -2.5 -2.5 -2.5");
  AddVec3(cmd, "--end-max", &end_max, "upper corner of that box (m)",
          "the scene's bounds, else 2.5 2.5 2.5");
  cmd->add_option("--duration-min", plan.duration_min, "shortest candidate duration (s)")
      ->capture_default_str();
  cmd->add_option("--duration-max", plan.duration_max, "longest candidate duration (s)")
      ->capture_default_str();
  cmd->add_option("--end", end_name,
                  "end condition of the candidates: at-rest (velocity and acceleration 0), "
                  "free-acceleration, free-velocity-and-acceleration")
      ->check(CLI::IsMember(kEndConditions))
      ->capture_default_str();
  cmd->add_option("--budget-ms", plan.budget_ms, "planning time budget (ms); 0 = no time limit")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--candidates", plan.candidates,
                  "most candidates to evaluate; 0 = no count limit")
      ->capture_default_str();
  cmd->add_option("--seed", plan.seed, "seed of the planner's candidate draws")
      ->capture_default_str();
  cmd->add_option("--samples", plan.samples,
                  "also print this many points along the best trajectory")
      ->capture_default_str();
  cmd->add_option("--deadline-ms", plan.deadline_ms, "deadline of the call (ms)")
      ->capture_default_str();
  cmd->add_flag("--json", plan.json, "print the answer as one JSON object");
  cmd->callback([this] { ApplyAndValidate(); });
  return cmd;
}

void PlanCommand::ApplyAndValidate() {
  plan.initial = {ToVec3(position), ToVec3(velocity), ToVec3(acceleration)};
  // A depth image's state is in the camera frame, where a level camera has gravity along +y.
  plan.gravity = depth_option->count() && !gravity_option->count() ? Vec3(0, 9.81, 0)
                                                                     : ToVec3(gravity);
  if (!exploration.empty()) plan.exploration_direction = ToVec3(exploration);
  if (!goal.empty()) plan.goal = ToVec3(goal);
  plan.end = kEndConditions.at(end_name);
  if (!end_min.empty()) plan.end_min = ToVec3(end_min);
  if (!end_max.empty()) plan.end_max = ToVec3(end_max);
  if (scene_option->count() + depth_option->count() != 1) {
    throw CLI::ValidationError("give a convex scene (--scene) or a depth image (--depth)");
  }
  if (depth_option->count() && plan.depth.intrinsics.empty()) {
    throw CLI::ValidationError("--depth needs --intrinsics width height fx fy cx cy");
  }
  ApplyDepthRules(plan_rules, &plan.depth);
  Check(rapidplan::ValidatePlanOptions(plan));
}

CLI::App* LoadtestCommand::Add(CLI::App& app) {
  cmd = app.add_subcommand(
      "loadtest",
      "Load test of Plan (or of Check with --rpc check, Label with --rpc label, PlanBatch with --rpc batch). Closed loop (default): --concurrency workers each send a request, wait\n"
      "for the answer and send the next. Open loop (--rate R): requests arrive at R per second\n"
      "(Poisson or constant gaps, or a step / line --load-schedule) whether or not earlier ones\n"
      "have been answered. Every request is a problem drawn from a built-in Monte Carlo scenario,\n"
      "seeded from (--seed, request index), so a run is repeatable exactly. --verify re-checks\n"
      "every returned trajectory locally. Prints a ghz-style summary on stdout. Exit code 0 when\n"
      "every counted request returned OK and verification found nothing, else 1.");
  cmd->add_option("--target", load.target,
                  "server address host:port; several as a comma list of ip:port (gRPC "
                  "round_robin over them), or a gRPC target such as dns:///name:port "
                  "(round_robin over its records)")
      ->required();
  cmd->add_option("--scenario", load.scenario,
                  "built-in Monte Carlo scenario: " + rapidplan::KnownScenarios());
  cmd->add_option("--scenario-file", load.scenario_file,
                  "instead of --scenario: a JSON spec naming a convex scene file or depth "
                  "images and the state distribution (docs/client.md, \"Scenario files\")")
      ->check(CLI::ExistingFile);
  requests = cmd->add_option(
      "--requests", load.requests, "send this many counted requests (give this or --duration)")
      ->check(CLI::PositiveNumber);
  duration = cmd->add_option(
      "--duration", load.duration_s,
      "send for this many seconds (give this or --requests; a step / line schedule with "
      "--load-end may give neither: it runs until one step past the end rate)")
      ->check(CLI::PositiveNumber);
  concurrency = cmd->add_option(
      "--concurrency", load.concurrency,
      "closed loop: workers, each with its own connection and one request in flight; open loop: "
      "sender threads, i.e. the most requests in flight (default 1 closed, 16 open)");
  cmd->add_option("--seed", load.seed, "seed of the request sequence and of the arrivals")
      ->capture_default_str();
  rate_option = cmd->add_option(
      "--rate,--load-start", rate,
      "open loop: requests per second (the start rate of a --load-schedule)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--arrivals", arrivals, "open loop: poisson or constant inter-arrival gaps")
      ->check(CLI::IsMember({"poisson", "constant"}))
      ->capture_default_str();
  cmd->add_option("--load-schedule", schedule,
                  "open loop: const, step (rate + load-step every load-step-duration) or "
                  "line (rate growing by load-step per load-step-duration, continuously)")
      ->check(CLI::IsMember({"const", "step", "line"}))
      ->capture_default_str();
  cmd->add_option("--load-step", load.schedule.step,
                  "step / line: rate change per --load-step-duration (requests/s)");
  cmd->add_option("--load-end", load.schedule.end,
                  "step / line: the rate stops changing here (0: never)");
  cmd->add_option("--load-step-duration", load.schedule.step_duration,
                  "step / line: seconds per step")
      ->capture_default_str();
  cmd->add_option("--late-ms", load.late_ms,
                  "open loop: a request sent this long after its arrival time counts as late")
      ->capture_default_str();
  budget_ms = cmd->add_option(
      "--budget-ms", load.budget_ms,
      "planning time budget per request (ms; 0 = no time limit). Default: the scenario's budget "
      "(100 candidates, no time limit); with --budget-ms and/or --candidates the budget is exactly "
      "what they say")
      ->check(CLI::NonNegativeNumber);
  candidates = cmd->add_option(
      "--candidates", load.candidates,
      "most candidates per request (0 = no count limit). Default: the scenario's (100)");
  cmd->add_option("--deadline-ms,--deadline", load.deadline_ms, "deadline of each call (ms)")
      ->capture_default_str();
  cmd->add_option("--warmup", load.warmup_s,
                  "seconds of uncounted requests (a separate request stream) before the run")
      ->capture_default_str();
  cmd->add_option("--rpc", load.rpc,
                  "plan: each request is a Plan of the drawn problem; check: each request is "
                  "a Check labelling --trajectories-per-call candidates drawn from the "
                  "problem's sampler on its convex scene (batch labelling; --verify then "
                  "re-checks every FREE label of a feasible candidate); batch: each request "
                  "is a PlanBatch of --problems-per-call problems (the same problems plan "
                  "would send one by one; the service's highest-throughput path); label: the "
                  "candidates check would send, as one Label call of packed rows")
      ->check(CLI::IsMember({"plan", "check", "label", "batch"}))
      ->capture_default_str();
  cmd->add_option("--request-threads", load.request_threads,
                  "threads asked of the server per Plan (budget.threads) or Check "
                  "(CheckRequest.threads) request, 0..256; the server gives at most its free "
                  "planning slots; 0 = the server's default (--default-request-threads)")
      ->capture_default_str();
  cmd->add_option("--problems-per-call", load.problems_per_call,
                  "--rpc batch: problems per PlanBatch call (the server's "
                  "--max-batch-problems caps it)")
      ->capture_default_str();
  cmd->add_option("--label-rows", load.label_rows,
                  "--rpc label: trajectories (the client generates each candidate and sends its "
                  "coefficients) or end-states (it sends the candidates' end states and the "
                  "server generates them); the same candidates and labels either way")
      ->check(CLI::IsMember({"trajectories", "end-states"}))
      ->capture_default_str();
  cmd->add_option("--trajectories-per-call", load.trajectories_per_call,
                  "--rpc check / label: trajectories labelled per call")
      ->capture_default_str();
  cmd->add_flag("--verify", load.verify,
                "re-check every returned trajectory locally (boundary conditions, thrust and "
                "body-rate limits, exact ground-truth collision label, field of view) off the "
                "request path; any violation makes the exit code 1");
  cmd->add_option("--verify-threads", load.verify_threads, "verifier threads")
      ->capture_default_str();
  cmd->add_option("--verify-queue", load.verify_queue,
                  "answers waiting for the verifier at most; beyond it they are skipped and "
                  "reported (the verifier fell behind)")
      ->capture_default_str();
  cmd->add_option("--report-json", load.report_json,
                  "also write the report as JSON to this file");
  cmd->add_option("--report-html", load.report_html,
                  "also write a self-contained HTML report with SVG charts to this file");
  cmd->add_flag("--quiet", load.quiet, "no progress line on stderr");
  cmd->callback([this] { ApplyAndValidate(); });
  return cmd;
}

void LoadtestCommand::ApplyAndValidate() {
  load.override_budget = budget_ms->count() > 0 || candidates->count() > 0;
  if (requests->count() == 0) load.requests = 0;
  if (duration->count() == 0) load.duration_s = 0;
  load.open_loop = rate_option->count() > 0;
  load.schedule.start = rate;
  load.poisson = arrivals == "poisson";
  rapidplan::LoadSchedule::ParseKind(schedule, &load.schedule.kind);
  if (concurrency->count() == 0) load.concurrency = load.open_loop ? 16 : 1;
  Check(rapidplan::ValidateLoadtestOptions(load));
}

CLI::App* CheckCommand::Add(CLI::App& app) {
  cmd = app.add_subcommand(
      "check",
      "Labels the trajectories of a file (scenes/README.md) against a convex scene (--scene) or\n"
      "a depth image (--depth, with --intrinsics; trajectories in the camera frame) with the\n"
      "Check RPC: input feasibility, the fast checker, the room bounds and, with --ground-truth,\n"
      "the exact Embree reference (clearance, first contact) of the same known free space. Exit\n"
      "code 1 when the ground truth contradicts a FREE label of the fast checker. A binary file\n"
      "(.npy or raw float64 rows of 19 columns) of any size is streamed through LabelStream,\n"
      "--chunk-rows a chunk: a summary (and with --output every row's labels as .npy) instead of a\n"
      "row per trajectory.");
  cmd->add_option("--target", check.target,
                  "server address, host:port; for a binary file also several: a comma list or "
                  "ipv4:a:1,b:2 (a LabelStream to each, the setup sent once on each, chunks "
                  "dealt out in turn), dns:///name:port (a stream to each address the name "
                  "resolves to and that accepts a connection)")
      ->required();
  check_scene =
      cmd->add_option("--scene", check.scene_path, "convex scene JSON file (scenes/README.md)")
          ->check(CLI::ExistingFile);
  check_depth = cmd->add_option(
      "--depth", check.depth.path,
      "instead of --scene: a depth image (16-bit PNG or RPDEPTH1); trajectories are then in the "
      "camera frame")->check(CLI::ExistingFile);
  check_scene->excludes(check_depth);
  AddDepthImageFlags(cmd, &check.depth, &check_rules);
  cmd->add_option("--trajectories", check.trajectories_path,
                  "trajectory list: JSON, or binary rows (.npy or raw float64; scenes/README.md)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--mesh", check.mesh_paths,
                  "OBJ file of a static obstacle for the ground truth only (repeatable; "
                  "needs --skip-fast)")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--ground-truth", check.ground_truth, "also run the exact ground truth");
  cmd->add_flag("--skip-fast", check.skip_fast, "do not run the fast checker");
  cmd->add_option("--tolerance", check.tolerance, "ground-truth contact tolerance (m)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  check_gravity_option =
      AddVec3(cmd, "--gravity", &check_gravity,
              "gravity in the trajectories' frame (m/s^2): the world's, or with --depth the "
              "camera's (a level camera has 0 9.81 0)",
              "0 0 -9.81, with --depth 0 9.81 0");
  cmd->add_option("--thrust-min", check.limits.thrust_min, "least mass-normalised thrust (m/s^2)")
      ->capture_default_str();
  cmd->add_option("--thrust-max", check.limits.thrust_max, "greatest mass-normalised thrust (m/s^2)")
      ->capture_default_str();
  cmd->add_option("--body-rate-max", check.limits.body_rate_max, "greatest body rate (rad/s)")
      ->capture_default_str();
  cmd->add_option("--radius", check.limits.radius, "vehicle radius (m)")->capture_default_str();
  cmd->add_option("--min-section-time", check.limits.min_section_time,
                  "shortest section the fast checker splits to (s)")
      ->capture_default_str();
  cmd->add_option("--deadline-ms", check.deadline_ms, "deadline of the call (ms)")
      ->capture_default_str();
  check_deadline = cmd->get_option("--deadline-ms");
  check_deadline->description("deadline of the call (ms); a binary file's stream has none unless given");
  cmd->add_flag("--json", check.json, "print the results as JSON");
  cmd->add_option("--chunk-rows", check.chunk_rows, "binary files: trajectories a LabelStream chunk")
      ->check(CLI::Range(1u, 1u << 20))
      ->capture_default_str();
  cmd->add_option("--output", check.output_path,
                  "binary files: write every row's labels to this .npy file (scenes/README.md)");
  cmd->add_flag("--end-states", check.end_states,
                "binary files: the rows are end states (p0 v0 a0, end position, velocity, "
                "acceleration, duration; scenes/README.md), from which the server generates "
                "the minimum-jerk trajectories");
  const auto axes = CLI::Validator(
      [](std::string& value) -> std::string {
        return value.find_first_not_of("xyz") == std::string::npos
                   ? ""
                   : "axes are letters of xyz, e.g. z or xyz, got '" + value + "'";
      },
      "AXES");
  for (auto [flag, target] : {std::pair{"--free-position", &check.free_position},
                              std::pair{"--free-velocity", &check.free_velocity},
                              std::pair{"--free-acceleration", &check.free_acceleration}}) {
    cmd->add_option(flag, *target,
                    "with --end-states: the end axes left free for every row (e.g. xyz)")
        ->check(axes);
  }
  cmd->add_option("--progress", check_progress,
                  "binary files: a progress line on stderr (auto: when stderr is a terminal)")
      ->check(CLI::IsMember({"auto", "on", "off"}))
      ->capture_default_str();
  cmd->callback([this] { ApplyAndValidate(); });
  return cmd;
}

void CheckCommand::ApplyAndValidate() {
  check.gravity = check_depth->count() && !check_gravity_option->count() ? Vec3(0, 9.81, 0)
                                                                         : ToVec3(check_gravity);
  check.progress = check_progress == "on" || (check_progress == "auto" && isatty(STDERR_FILENO) == 1);
  if (check.skip_fast && !check.ground_truth) {
    throw CLI::ValidationError("--skip-fast needs --ground-truth: nothing would be checked");
  }
  if (check_scene->count() + check_depth->count() != 1) {
    throw CLI::ValidationError("give a convex scene (--scene) or a depth image (--depth)");
  }
  if (check_depth->count() && check.depth.intrinsics.empty()) {
    throw CLI::ValidationError("--depth needs --intrinsics width height fx fy cx cy");
  }
  ApplyDepthRules(check_rules, &check.depth);
  if (!check.mesh_paths.empty() && !check.skip_fast) {
    throw CLI::ValidationError("--mesh needs --skip-fast: the fast checker cannot check meshes");
  }
}

CLI::App* InfoCommand::Add(CLI::App& app) {
  cmd = app.add_subcommand(
      "info", "Prints what GetServerInfo reports: version, SIMD target, threads, limits.");
  cmd->add_option("--target", info.target, "server address, host:port")->required();
  cmd->add_option("--deadline-ms", info.deadline_ms, "deadline of the call (ms)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  return cmd;
}

CLI::App* FlyCommand::Add(CLI::App& app) {
  cmd = app.add_subcommand(
      "fly",
      "Closed-loop flights through a rendered world (docs/flight.md): at every camera frame the\n"
      "vehicle's state and a depth image rendered from its camera (noise and dropout on by\n"
      "default, sent as a 16-bit PNG in millimetres) go over PlanStream in the world frame; the\n"
      "vehicle tracks the newest plan from its arrival (measured latency plus --extra-delay-ms, in\n"
      "simulated time), keeps its plan when a stage finds none, and turns its exploration\n"
      "direction 90 degrees right when at rest and stuck. Tracking is perfect. The flown path is\n"
      "judged against the world with the exact ground truth: any contact ends the flight as a\n"
      "collision. Exit code 0 when no flight collided or failed, else 1.");
  cmd->add_option("--target", fly.target,
                  "server address host:port; several as a comma list of ip:port (gRPC "
                  "round_robin: each flight's stream goes to the next server)")
      ->required();
  cmd->add_option("--world", fly.world,
                  "tunnel (the paper's U-shaped tunnel, seeded obstacles), forest (seeded "
                  "trunks) or an OBJ file (needs --start and --goal)")
      ->capture_default_str();
  cmd->add_option("--flights", fly.flights, "number of flights (Monte Carlo)")->capture_default_str();
  cmd->add_option("--seed", fly.seed, "seed of the worlds, the sensor noise and the planner")
      ->capture_default_str();
  cmd->add_option("--parallel", fly.parallel,
                  "flights at a time (0: as many as --target addresses)")
      ->capture_default_str();
  cmd->add_option("--report-json", fly.report_json, "write the JSON report to this file");
  cmd->add_option("--report-html", fly.report_html,
                  "write a self-contained HTML report (top and side views, charts, depth frames)");
  cmd->add_flag("--quiet", fly.quiet, "no line per flight on stderr");
  cmd->add_flag("--report-stages", fly.report_stages,
                "the JSON report also lists every stage of every flight");
  AddVec3(cmd, "--start", &fly_start, "start position (m, world frame)", "the world's");
  AddVec3(cmd, "--goal", &fly_goal, "centre of the goal region (m)", "the world's");
  cmd->add_option("--goal-radius", fly_goal_radius, "radius of the goal region (m; default: the world's, 1.5)");
  AddVec3(cmd, "--direction", &fly_direction, "initial exploration direction (horizontal)",
          "the world's");
  cmd->add_option("--rate", fly.rate_hz, "camera frame rate (Hz)")->capture_default_str();
  cmd->add_option("--resolution", fly_resolution, "image width and height (pixels)")
      ->expected(2)->default_str("640 480");
  cmd->add_option("--focal", fly.focal_px, "focal length fx = fy (pixels; D435-like at 640x480)")
      ->capture_default_str();
  cmd->add_option("--min-range", fly.min_range, "sensor minimum range (m)")->capture_default_str();
  cmd->add_option("--max-range", fly.max_range, "sensor maximum range (m); rays meeting nothing "
                  "read it")->capture_default_str();
  cmd->add_option("--fov-free-within", fly.fov_free_within, "the paper's l (m)")->capture_default_str();
  cmd->add_flag("--no-noise", fly_no_noise, "a perfect sensor: no depth noise, no dropout");
  cmd->add_option("--noise-sigma0", fly.noise_sigma0, "depth noise sigma(z) = s0 + s2 z^2: s0 (m)")
      ->capture_default_str();
  cmd->add_option("--noise-sigma2", fly.noise_sigma2, "... s2 (1/m)")->capture_default_str();
  cmd->add_option("--dropout", fly.dropout, "no-return probability per pixel")->capture_default_str();
  cmd->add_option("--edge-dropout", fly.edge_dropout,
                  "no-return probability of a pixel on the far side of a depth edge")
      ->capture_default_str();
  cmd->add_option("--blobs", fly.blobs, "no-return blobs per frame (radius 2-10 px)")
      ->capture_default_str();
  cmd->add_option("--state-noise-position", fly.state_noise_position,
                  "sigma of the estimated position sent (m per axis)")->capture_default_str();
  cmd->add_option("--state-noise-velocity", fly.state_noise_velocity,
                  "sigma of the estimated velocity sent (m/s per axis)")->capture_default_str();
  cmd->add_option("--budget-ms", fly.budget_ms, "planning time per frame (ms)")->capture_default_str();
  cmd->add_option("--candidates", fly.candidates, "most candidates per frame (0: no count limit)")
      ->capture_default_str();
  cmd->add_option("--target-depth-min", fly.target_depth_min,
                  "candidates end at a pixel deprojected to a depth from here (m)")
      ->capture_default_str();
  cmd->add_option("--target-depth-max", fly.target_depth_max, "... to here (m)")->capture_default_str();
  cmd->add_option("--duration-min", fly.duration_min, "shortest candidate (s)")->capture_default_str();
  cmd->add_option("--duration-max", fly.duration_max, "longest candidate (s)")->capture_default_str();
  cmd->add_option("--guidance", fly.guidance,
                  "explore: the cost (6.6) along the exploration direction (the paper); goal: "
                  "the distance to the goal")
      ->capture_default_str();
  cmd->add_option("--stuck-stages", fly.stuck_stages,
                  "stages at rest finding nothing before the direction turns right")
      ->capture_default_str();
  cmd->add_option("--thrust-min", fly.thrust_min, "least mass-normalised thrust (m/s^2)")
      ->capture_default_str();
  cmd->add_option("--thrust-max", fly.thrust_max, "greatest mass-normalised thrust (m/s^2)")
      ->capture_default_str();
  cmd->add_option("--body-rate-max", fly.body_rate_max, "greatest body rate (rad/s)")
      ->capture_default_str();
  cmd->add_option("--radius", fly.radius, "vehicle radius (m)")->capture_default_str();
  cmd->add_option("--extra-delay-ms", fly.extra_delay_ms,
                  "simulated delay added to every reply's latency (ms)")->capture_default_str();
  cmd->add_option("--sim-latency-ms", fly.sim_latency_ms,
                  "simulate this latency instead of the measured one (ms; < 0: measured); with "
                  "--candidates and --budget-ms 0 a flight is then deterministic")
      ->capture_default_str();
  cmd->add_option("--max-time", fly.max_time_s, "end a flight after this simulated time (s)")
      ->capture_default_str();
  cmd->add_option("--report-frames", fly.frames_per_report,
                  "depth frames of flight 0 shown in the HTML report")->capture_default_str();
  cmd->callback([this] { ApplyAndValidate(); });
  return cmd;
}

void FlyCommand::ApplyAndValidate() {
  if (!fly_start.empty()) fly.overrides.start = ToVec3(fly_start);
  if (!fly_goal.empty()) fly.overrides.goal = ToVec3(fly_goal);
  if (!fly_direction.empty()) fly.overrides.direction = ToVec3(fly_direction);
  if (cmd->count("--goal-radius")) {
    if (!(fly_goal_radius > 0)) throw CLI::ValidationError("--goal-radius must be positive");
    fly.overrides.goal_radius = fly_goal_radius;
  }
  if (!fly_resolution.empty()) {
    fly.width = static_cast<int>(fly_resolution[0]);
    fly.height = static_cast<int>(fly_resolution[1]);
    if (!cmd->count("--focal")) fly.focal_px = 386.0 * fly.width / 640.0;
  }
  if (fly_no_noise) fly.noise = false;
  Check(rapidplan::ValidateFlyOptions(fly));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "rapidplan-client: queries, checks with and load-tests a rapidplan-server\n"
      "(rapidplan.v1.Planner).\n"
      "Exit codes: 0 success, 1 RPC failure (or any failed loadtest request), 2 usage error.\n"
      "Run `rapidplan-client COMMAND --help` for a command's flags.",
      "rapidplan-client"};
  app.require_subcommand(1);
  app.get_formatter()->column_width(42);

  PlanCommand plan;
  LoadtestCommand load;
  CheckCommand check;
  InfoCommand info;
  FlyCommand fly;
  // Registered in the order --help lists them; the security flags come after each one's own.
  CLI::App* const commands[] = {plan.Add(app), load.Add(app), check.Add(app), info.Add(app),
                                fly.Add(app)};
  SecurityFlags security;
  for (CLI::App* command : commands) AddSecurityFlags(command, &security);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  rapidplan::ClientSecurity loaded;
  const std::string security_error = rapidplan::LoadClientSecurity(
      security.ca, security.cert, security.key, security.token_file, &loaded);
  if (!security_error.empty()) {
    std::fprintf(stderr, "error: %s\n", security_error.c_str());
    return 2;
  }
  rapidplan::SetClientSecurity(loaded);
  if (*plan.cmd) return plan.Run();
  if (*load.cmd) return load.Run();
  if (*check.cmd) return check.Run();
  if (*fly.cmd) return fly.Run();
  return info.Run();
}
