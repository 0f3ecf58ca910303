// `rapidplan-client loadtest`: a closed-loop load test of Plan on a built-in Monte Carlo scenario.
//
// `concurrency` workers each send one request, wait for its answer, and send the next. Request i
// (i = 0, 1, ...) is drawn with DrawScenarioProblem from Random(RequestSeed(seed, i)): whatever the
// concurrency and timing, a run of N requests sends exactly the same N problems, and a
// duration-limited run sends a prefix of that same sequence. Warmup requests come from a separate
// stream (so they never shift the counted ones), are sent before the timed phase, and are not
// counted.
//
// Example:
//   LoadtestOptions options;
//   options.target = "127.0.0.1:50051";
//   options.scenario = "stopping-prisms";
//   options.requests = 1000;
//   options.concurrency = 4;
//   return RunLoadtestCommand(options);   // the process exit code
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "client/latency.h"

namespace rapidplan {

struct LoadtestOptions {
  std::string target;
  std::string scenario;
  uint64_t seed = 1;
  int concurrency = 1;
  uint64_t requests = 0;    // > 0: send this many requests ...
  double duration_s = 0.0;  // ... otherwise send for this long (exactly one of the two is set)
  // When false the scenario's own budget is used; when true exactly budget_ms and candidates
  // (0 meaning no limit of that kind).
  bool override_budget = false;
  double budget_ms = 0.0;
  uint64_t candidates = 0;
  double deadline_ms = 1000.0;
  double warmup_s = 0.0;
  std::string report_json;  // "" for none
  bool quiet = false;
};

// The built-in scenarios' names, comma-separated, for help and error messages.
std::string KnownScenarios();

// Returns a usage message, or "" when the options are fine.
std::string ValidateLoadtestOptions(const LoadtestOptions& options);

// The seed of request `index` of stream `stream` (0: counted requests, 1: warmup).
uint64_t RequestSeed(uint64_t seed, uint64_t stream, uint64_t index);

struct PlannerSummary {
  uint64_t ok = 0;             // OK responses, the denominator of the fields below
  double mean_candidates = 0;  // candidates evaluated per request
  double found_fraction = 0;   // fraction of OK responses with a solution
  double mean_plan_ms = 0;     // server-side planning time per request
};

struct LoadtestReport {
  LoadtestOptions settings;
  double budget_ms = 0;        // the budget actually sent (the scenario's, or the flags')
  uint64_t budget_candidates = 0;
  uint64_t count = 0;          // counted requests (warmup excluded)
  uint64_t warmup_count = 0;
  double total_s = 0;
  double rps = 0;
  LatencySummary latency;
  std::map<std::string, uint64_t> status_codes;              // code name -> count
  std::vector<std::pair<std::string, uint64_t>> errors;      // "CODE: message" -> count, most first
  uint64_t errors_not_listed = 0;  // failed requests whose message is beyond the listed ones
  PlannerSummary planner;

  bool AllOk() const;
};

// Runs the load test. Returns false (with `error` set) only when it cannot start, e.g. when the
// target cannot be reached.
bool RunLoadtest(const LoadtestOptions& options, LoadtestReport* report, std::string* error);

// The ghz-like summary printed on stdout.
std::string FormatLoadtestSummary(const LoadtestReport& report);

// Runs, prints the summary, writes the JSON report. Returns 0 when every counted request returned
// OK, 1 otherwise: some request failed, none was counted, the run could not start, or the report
// could not be written.
int RunLoadtestCommand(const LoadtestOptions& options);

}  // namespace rapidplan
