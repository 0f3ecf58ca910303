// `rapidplan-client loadtest`: a load test of Plan on a built-in Monte Carlo scenario, closed
// loop (--concurrency workers, one request in flight each) or open loop (--rate, constant or
// Poisson arrivals, optionally a step / line schedule), across one or several servers, with every
// answer optionally re-verified locally (client/verify.h).
//
// Request i (i = 0, 1, ...) is drawn with DrawScenarioProblem from Random(RequestSeed(seed, 0, i)):
// whatever the concurrency, rate and timing, a run of N requests sends exactly the same N problems,
// and a duration-limited run sends a prefix of that same sequence. Warmup requests come from a
// separate stream (1), are sent before the counted phase with the same load model (open loop: at
// the schedule's start rate), and are not counted. Open-loop arrival times come from --seed too.
//
// Open loop: --concurrency sender threads (each its own connection) take the next arrival time,
// sleep until it, and send. A request a sender starts more than --late-ms after its arrival time
// (every sender was busy) is still sent and counted as `late`; one whose arrival falls inside the
// run but that no sender could start before the run ended is counted as `not_sent`. Latency is
// measured from the actual send.
//
// Example:
//   LoadtestOptions options;
//   options.target = "127.0.0.1:50051,127.0.0.1:50052";
//   options.scenario = "stopping-prisms";
//   options.requests = 1000;
//   options.concurrency = 4;
//   options.verify = true;
//   return RunLoadtestCommand(options);   // the process exit code
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "client/histogram.h"
#include "client/latency.h"
#include "client/load_model.h"
#include "client/scenario_file.h"
#include "client/verify.h"
#include "kernels/planner.h"

namespace rapidplan {

struct LoadtestOptions {
  std::string target;  // one address, a comma list of ip:port, or a gRPC target URI (dns:...)
  std::string scenario;       // a built-in scenario, or
  std::string scenario_file;  // a scenario spec file (client/scenario_file.h)
  uint64_t seed = 1;
  int concurrency = 1;      // closed loop: workers; open loop: sender threads (most in flight)
  uint64_t requests = 0;    // > 0: send this many requests ...
  double duration_s = 0.0;  // ... otherwise send for this long (or the schedule's own length)
  // Open loop when rate > 0 (the schedule's start rate); closed loop otherwise.
  bool open_loop = false;
  LoadSchedule schedule;
  bool poisson = true;      // arrivals: Poisson or constant gaps
  double late_ms = 1.0;     // a send this far behind its arrival time counts as late
  // When false the scenario's own budget is used; when true exactly budget_ms and candidates
  // (0 meaning no limit of that kind).
  bool override_budget = false;
  double budget_ms = 0.0;
  uint64_t candidates = 0;
  double deadline_ms = 1000.0;
  double warmup_s = 0.0;
  bool verify = false;
  int verify_threads = 1;
  std::size_t verify_queue = 100000;
  std::string report_json;  // "" for none
  std::string report_html;  // "" for none
  bool quiet = false;
  // What each request is: "plan" (a PlanRequest for the drawn problem) or "check" (a
  // CheckRequest labelling `trajectories_per_call` candidates drawn from the problem's sampler on
  // its convex scene: batch labelling). Convex scenarios only for "check".
  // "label": the same candidates as "check" would send, as one Label call (packed rows).
  // "batch": a PlanBatch of `problems_per_call` problems, problem k of call i being the problem
  // the "plan" rpc would send as request i * problems_per_call + k (the service's
  // highest-throughput path; --verify checks every answer).
  std::string rpc = "plan";
  uint32_t trajectories_per_call = 1000;
  // --rpc label: what the rows are. "trajectories": the candidates' coefficients (TrajectoryRows,
  // the client runs the minimum-jerk primitive); "end-states": their end states (EndStateRows, the
  // server generates the same candidates). The same labels either way.
  std::string label_rows = "trajectories";
  uint32_t problems_per_call = 16;
  // Threads asked of the server per request (Plan: budget.threads; Check: CheckRequest.threads;
  // PlanBatch problems always run on one each); 0 = the server's default (--default-request-threads).
  uint32_t request_threads = 0;
};

// The built-in scenarios' names, comma-separated, for help and error messages.
std::string KnownScenarios();

// Returns a usage message, or "" when the options are fine.
std::string ValidateLoadtestOptions(const LoadtestOptions& options);

// The seed of request `index` of stream `stream` (0: counted requests, 1: warmup).
uint64_t RequestSeed(uint64_t seed, uint64_t stream, uint64_t index);

// "closed loop, concurrency 4 (...)" / "open loop, Poisson arrivals, 500 requests/s, ...".
std::string DescribeLoadModel(const LoadtestOptions& options);

// The addresses of a --target value: "a:1,b:2" -> {"a:1", "b:2"}; a URI ("dns:...") as is.
std::vector<std::string> SplitTargets(const std::string& target);

struct PlannerSummary {
  uint64_t ok = 0;             // OK responses
  uint64_t problems = 0;       // problems answered in them (= ok but for --rpc batch), the
                               // denominator of the fields below
  double problems_per_s = 0;   // problems / total_s
  double mean_candidates = 0;  // candidates evaluated per request
  double found_fraction = 0;   // fraction of OK responses with a solution
  double mean_plan_ms = 0;     // server-side planning time per request
  double mean_pyramids = 0;    // depth scenes: pyramids built per request
  // Problems whose answer carried each diagnostic (code without the DIAGNOSTIC_ prefix).
  std::map<std::string, uint64_t> diagnostics;
};

// --rpc check and --rpc label: the labels of the OK responses.
struct CheckSummary {
  uint64_t trajectories = 0;    // labelled, over all OK responses
  uint64_t free = 0, collides = 0, undecided = 0;  // the fast checker's labels
  uint64_t infeasible = 0;      // the server's feasibility test said INFEASIBLE
  double trajectories_per_s = 0;  // trajectories / total_s
  double mean_fast_us = 0;      // server-side fast-check time per trajectory
  // --rpc label: the server's stage times (LabelTimings), summed over the OK responses.
  double decode_ms = 0, check_ms = 0, encode_ms = 0, feasibility_ms = 0;
};

// One time window of the counted phase (by completion time).
struct TimelinePoint {
  double start_s = 0, width_s = 0;
  uint64_t done = 0, errors = 0;
  double p50_ms = 0, p99_ms = 0, max_ms = 0;
};

// One step of a step / line schedule (by arrival time), or the whole run for a constant rate.
struct StepReport {
  double start_s = 0, duration_s = 0;
  double target_rps = 0;     // the schedule's rate at the step's start
  uint64_t sent = 0, done = 0, errors = 0, late = 0, not_sent = 0;
  double achieved_rps = 0;   // done / duration
  double p50_ms = 0, p99_ms = 0;
};

// A depth-scene answer kept for the HTML report.
struct DepthExample {
  std::shared_ptr<const PlanProblem> problem;
  Trajectory trajectory;
  uint64_t index = 0;
};

struct LoadtestReport {
  LoadtestOptions settings;
  double budget_ms = 0;        // the budget actually sent (the scenario's, or the flags')
  uint64_t budget_candidates = 0;
  uint64_t count = 0;          // counted requests answered (warmup excluded)
  uint64_t warmup_count = 0;
  double total_s = 0;
  double rps = 0;              // achieved: count / total_s
  // Open loop.
  double offered_rps = 0;      // arrivals scheduled inside the run / its length
  uint64_t late = 0, not_sent = 0;
  double max_lateness_ms = 0;
  std::vector<StepReport> steps;
  LatencySummary latency;      // from `latency_histogram`
  LogHistogram latency_histogram;
  LogHistogram candidates_histogram;  // candidates evaluated, OK responses
  std::vector<TimelinePoint> timeline;
  std::map<std::string, uint64_t> status_codes;              // code name -> count
  std::map<std::string, uint64_t> targets;                   // peer address -> calls answered
  std::vector<std::pair<std::string, uint64_t>> errors;      // "CODE: message" -> count, most first
  uint64_t errors_not_listed = 0;  // failed requests whose message is beyond the listed ones
  PlannerSummary planner;
  CheckSummary check;          // --rpc check
  bool verified = false;
  VerificationSummary verification;
  std::vector<DepthExample> depth_examples;

  bool AllOk() const;
};

// Runs the load test. Returns false (with `error` set) only when it cannot start, e.g. when the
// target cannot be reached. With options.scenario_file, `spec` is the loaded spec.
bool RunLoadtest(const LoadtestOptions& options, LoadtestReport* report, std::string* error,
                 const ScenarioSpec* spec = nullptr);

// The ghz-like summary printed on stdout (loadtest_summary.cc).
std::string FormatLoadtestSummary(const LoadtestReport& report);

// Runs, prints the summary, writes the reports. Returns 0 when every counted request returned OK
// and verification (if on) found no violation and skipped no answer; 1 otherwise, or when the run
// could not start or a report could not be written. Late / not-sent requests of an open-loop run
// are reported, not failures (a rate above capacity is a measurement).
int RunLoadtestCommand(const LoadtestOptions& options);

}  // namespace rapidplan
