#include "client/loadtest.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdarg>
#include <cstdio>
#include <fstream>
#include <memory>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "client/json_output.h"
#include "client/progress.h"
#include "client/rpc.h"
#include "kernels/random.h"
#include "rapidplan/v1/planner.grpc.pb.h"
#include "scenes/scenarios.h"
#include "server/wire.h"

namespace rapidplan {
namespace {

using Clock = std::chrono::steady_clock;

// Distinct error messages kept per worker and in the report; the rest are only counted.
constexpr std::size_t kListedErrors = 10;
constexpr auto kConnectTimeout = std::chrono::seconds(5);

// splitmix64's output function: a bijection on 64 bits that spreads every input bit.
uint64_t Mix64(uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

void Appendf(std::string* out, const char* format, ...) __attribute__((format(printf, 2, 3)));
void Appendf(std::string* out, const char* format, ...) {
  char buffer[512];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buffer, sizeof buffer, format, args);
  va_end(args);
  *out += buffer;
}

// What one worker saw; merged once the workers have stopped, so no locks.
struct WorkerTally {
  std::vector<double> latencies_ms;
  std::map<std::string, uint64_t> status_codes;
  std::map<std::string, uint64_t> errors;
  uint64_t errors_not_listed = 0;
  uint64_t ok = 0, found = 0, candidates = 0;
  double plan_ms = 0;

  void Record(const grpc::Status& status, const v1::PlanResponse& response, double latency_ms) {
    latencies_ms.push_back(latency_ms);
    ++status_codes[StatusCodeName(status.error_code())];
    if (status.ok()) {
      ++ok;
      found += response.found() ? 1 : 0;
      candidates += response.stats().candidates();
      plan_ms += response.stats().time_ms();
      return;
    }
    const std::string message = FormatRpcError(status);
    auto it = errors.find(message);
    if (it != errors.end()) ++it->second;
    else if (errors.size() < kListedErrors) errors.emplace(message, 1);
    else ++errors_not_listed;
  }
};

// One phase of the run: warmup (stream 1) or the counted requests (stream 0).
struct Phase {
  uint64_t stream = 0;
  uint64_t requests = 0;          // > 0: stop after this many requests ...
  Clock::time_point end;          // ... otherwise stop sending at this time
};

class Runner {
 public:
  explicit Runner(const LoadtestOptions& options) : options_(options) {}

  // One channel, and so one TCP connection, per worker: each worker stands for an independent
  // client (a vehicle or ground station with its own connection), so C workers load the server
  // the way C real clients would, and one HTTP/2 connection, whose frames each side processes in
  // turn, cannot become the limit at high C. gRPC would otherwise put every channel to the target
  // on one shared connection (see MakeChannel). On a 2-core machine both measured the same within
  // noise; the choice is about what the numbers mean, not about speed.
  bool Connect(std::string* error) {
    for (int i = 0; i < options_.concurrency; ++i) {
      std::shared_ptr<grpc::Channel> channel = MakeChannel(options_.target, /*own_connection=*/true);
      if (!channel->WaitForConnected(std::chrono::system_clock::now() + kConnectTimeout)) {
        *error = "UNAVAILABLE: cannot connect to " + options_.target + " within " +
                 std::to_string(kConnectTimeout.count()) + " s";
        return false;
      }
      stubs_.push_back(v1::Planner::NewStub(channel));
    }
    return true;
  }

  // Runs the phase on every worker; returns its wall-clock length in seconds.
  double RunPhase(const Phase& phase, ProgressCounters* progress, std::vector<WorkerTally>* tallies) {
    tallies->assign(stubs_.size(), WorkerTally{});
    std::atomic<uint64_t> next_index{0};
    const Clock::time_point start = Clock::now();
    std::vector<std::thread> workers;
    for (std::size_t w = 0; w < stubs_.size(); ++w) {
      workers.emplace_back([&, w] {
        RunWorker(*stubs_[w], phase, next_index, progress, &(*tallies)[w]);
      });
    }
    for (std::thread& worker : workers) worker.join();
    return std::chrono::duration<double>(Clock::now() - start).count();
  }

 private:
  void RunWorker(v1::Planner::Stub& stub, const Phase& phase, std::atomic<uint64_t>& next_index,
                 ProgressCounters* progress, WorkerTally* tally) const {
    for (;;) {
      if (phase.requests == 0 && Clock::now() >= phase.end) return;
      const uint64_t index = next_index.fetch_add(1);
      if (phase.requests > 0 && index >= phase.requests) return;

      Random rng(RequestSeed(options_.seed, phase.stream, index));
      PlanProblem problem;
      DrawScenarioProblem(options_.scenario, rng, &problem);
      if (options_.override_budget) {
        problem.budget.time_ms = options_.budget_ms;
        problem.budget.max_candidates = options_.candidates;
      }
      v1::PlanRequest request;
      PlanProblemToProto(problem, &request);

      v1::PlanResponse response;
      grpc::ClientContext context;
      SetDeadlineFromNow(&context, options_.deadline_ms);
      if (progress) ++progress->sent;
      const Clock::time_point sent = Clock::now();
      const grpc::Status status = stub.Plan(&context, request, &response);
      const double latency_ms =
          std::chrono::duration<double, std::milli>(Clock::now() - sent).count();
      tally->Record(status, response, latency_ms);
      if (progress) {
        progress->latency.Record(latency_ms);
        if (!status.ok()) ++progress->errors;
        ++progress->done;
      }
    }
  }

  const LoadtestOptions& options_;
  std::vector<std::unique_ptr<v1::Planner::Stub>> stubs_;
};

void MergeTallies(std::vector<WorkerTally>&& tallies, LoadtestReport* report) {
  std::vector<std::vector<double>> latencies;
  std::map<std::string, uint64_t> errors;
  uint64_t found = 0, candidates = 0;
  double plan_ms = 0;
  for (WorkerTally& tally : tallies) {
    latencies.push_back(std::move(tally.latencies_ms));
    for (const auto& [code, count] : tally.status_codes) report->status_codes[code] += count;
    for (const auto& [message, count] : tally.errors) errors[message] += count;
    report->errors_not_listed += tally.errors_not_listed;
    report->planner.ok += tally.ok;
    found += tally.found;
    candidates += tally.candidates;
    plan_ms += tally.plan_ms;
  }
  std::vector<double> merged = MergeLatencies(std::move(latencies));
  report->count = merged.size();
  report->latency = SummarizeLatencies(std::move(merged));

  report->errors.assign(errors.begin(), errors.end());
  std::stable_sort(report->errors.begin(), report->errors.end(),
                   [](const auto& a, const auto& b) { return a.second > b.second; });
  if (report->errors.size() > kListedErrors) {
    for (std::size_t i = kListedErrors; i < report->errors.size(); ++i) {
      report->errors_not_listed += report->errors[i].second;
    }
    report->errors.resize(kListedErrors);
  }

  const uint64_t ok = report->planner.ok;
  if (ok > 0) {
    report->planner.mean_candidates = static_cast<double>(candidates) / ok;
    report->planner.found_fraction = static_cast<double>(found) / ok;
    report->planner.mean_plan_ms = plan_ms / ok;
  }
}

std::string DescribeBudget(double time_ms, uint64_t candidates) {
  std::string out;
  if (candidates > 0) Appendf(&out, "%llu candidates", static_cast<unsigned long long>(candidates));
  else out = "no candidate limit";
  if (time_ms > 0) Appendf(&out, ", %g ms", time_ms);
  else out += ", no time limit";
  return out;
}

}  // namespace

uint64_t RequestSeed(uint64_t seed, uint64_t stream, uint64_t index) {
  return Mix64(Mix64(Mix64(seed) ^ stream) + index);
}

std::string KnownScenarios() {
  std::string joined;
  for (const std::string& name : ScenarioNames()) joined += (joined.empty() ? "" : ", ") + name;
  return joined;
}

bool LoadtestReport::AllOk() const {
  const auto ok = status_codes.find("OK");
  return ok != status_codes.end() && ok->second == count;
}

std::string ValidateLoadtestOptions(const LoadtestOptions& options) {
  const std::vector<std::string> names = ScenarioNames();
  if (std::find(names.begin(), names.end(), options.scenario) == names.end()) {
    return "--scenario: unknown scenario '" + options.scenario + "'; known scenarios: " +
           KnownScenarios();
  }
  if (options.concurrency < 1) {
    return "--concurrency must be at least 1, got " + std::to_string(options.concurrency);
  }
  const bool by_count = options.requests > 0, by_time = options.duration_s > 0;
  if (by_count == by_time) {
    return by_count ? "give --requests N or --duration S, not both"
                    : "give one of --requests N or --duration S";
  }
  if (!(options.deadline_ms > 0)) return "--deadline-ms must be positive";
  if (options.warmup_s < 0) return "--warmup must not be negative";
  if (options.override_budget && options.budget_ms == 0 && options.candidates == 0) {
    return "--budget-ms 0 with --candidates 0 would plan forever: set one of them above 0";
  }
  return "";
}

bool RunLoadtest(const LoadtestOptions& options, LoadtestReport* report, std::string* error) {
  *report = LoadtestReport{};
  report->settings = options;
  PlanProblem probe;
  Random probe_rng(0);
  DrawScenarioProblem(options.scenario, probe_rng, &probe);
  report->budget_ms = options.override_budget ? options.budget_ms : probe.budget.time_ms;
  report->budget_candidates =
      options.override_budget ? options.candidates : probe.budget.max_candidates;

  Runner runner(options);
  if (!runner.Connect(error)) return false;
  std::vector<WorkerTally> tallies;

  if (options.warmup_s > 0) {
    if (!options.quiet) std::fprintf(stderr, "warming up for %g s\n", options.warmup_s);
    Phase warmup;
    warmup.stream = 1;
    warmup.end = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                    std::chrono::duration<double>(options.warmup_s));
    runner.RunPhase(warmup, nullptr, &tallies);
    for (const WorkerTally& tally : tallies) report->warmup_count += tally.latencies_ms.size();
  }

  Phase counted;
  counted.stream = 0;
  counted.requests = options.requests;
  counted.end = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                   std::chrono::duration<double>(options.duration_s));
  ProgressCounters progress;
  std::unique_ptr<ProgressDisplay> display;
  if (!options.quiet) {
    display = std::make_unique<ProgressDisplay>(progress, stderr, isatty(STDERR_FILENO) == 1);
  }
  report->total_s = runner.RunPhase(counted, &progress, &tallies);
  if (display) display->Stop();

  MergeTallies(std::move(tallies), report);
  report->rps = report->total_s > 0 ? report->count / report->total_s : 0.0;
  return true;
}

std::string FormatLoadtestSummary(const LoadtestReport& r) {
  const LoadtestOptions& s = r.settings;
  std::string out;
  Appendf(&out, "Summary:\n");
  Appendf(&out, "  Target:       %s\n", s.target.c_str());
  Appendf(&out, "  Scenario:     %s (seed %llu)\n", s.scenario.c_str(),
          static_cast<unsigned long long>(s.seed));
  Appendf(&out, "  Budget:       %s%s\n", DescribeBudget(r.budget_ms, r.budget_candidates).c_str(),
          s.override_budget ? "" : " (the scenario's)");
  Appendf(&out, "  Concurrency:  %d (closed loop, one connection per worker)\n", s.concurrency);
  if (r.warmup_count > 0) {
    Appendf(&out, "  Warmup:       %llu requests in %g s, not counted\n",
            static_cast<unsigned long long>(r.warmup_count), s.warmup_s);
  }
  Appendf(&out, "  Count:        %llu\n", static_cast<unsigned long long>(r.count));
  Appendf(&out, "  Total:        %.3f s\n", r.total_s);
  Appendf(&out, "  Requests/s:   %.1f\n", r.rps);

  const LatencySummary& l = r.latency;
  Appendf(&out, "\nLatency (ms, nearest rank over %llu requests):\n",
          static_cast<unsigned long long>(l.count));
  Appendf(&out, "  min   %9.3f\n  mean  %9.3f\n  p50   %9.3f\n  p90   %9.3f\n  p99   %9.3f\n"
          "  max   %9.3f\n",
          l.min_ms, l.mean_ms, l.p50_ms, l.p90_ms, l.p99_ms, l.max_ms);

  Appendf(&out, "\nStatus code distribution:\n");
  for (const auto& [code, count] : r.status_codes) {
    Appendf(&out, "  [%s]%*s%llu responses\n", code.c_str(),
            std::max(1, 20 - static_cast<int>(code.size())), "",
            static_cast<unsigned long long>(count));
  }

  if (!r.errors.empty()) {
    Appendf(&out, "\nError distribution:\n");
    for (const auto& [message, count] : r.errors) {
      Appendf(&out, "  [%llu]  %s\n", static_cast<unsigned long long>(count), message.c_str());
    }
    if (r.errors_not_listed > 0) {
      Appendf(&out, "  [%llu]  (other messages)\n",
              static_cast<unsigned long long>(r.errors_not_listed));
    }
  }

  const PlannerSummary& p = r.planner;
  Appendf(&out, "\nPlanner (over %llu OK responses):\n", static_cast<unsigned long long>(p.ok));
  Appendf(&out, "  mean candidates evaluated   %.1f\n", p.mean_candidates);
  Appendf(&out, "  found a trajectory          %.1f %%\n", 100.0 * p.found_fraction);
  Appendf(&out, "  mean planning time          %.3f ms (server side)\n", p.mean_plan_ms);
  return out;
}

int RunLoadtestCommand(const LoadtestOptions& options) {
  LoadtestReport report;
  std::string error;
  if (!RunLoadtest(options, &report, &error)) {
    std::fprintf(stderr, "error: %s\n", error.c_str());
    return 1;
  }
  std::fputs(FormatLoadtestSummary(report).c_str(), stdout);
  std::fflush(stdout);
  if (!options.report_json.empty()) {
    std::ofstream file(options.report_json);
    file << LoadtestReportToJson(report) << '\n';
    file.close();
    if (!file) {
      std::fprintf(stderr, "error: cannot write the report to %s\n", options.report_json.c_str());
      return 1;
    }
  }
  return report.AllOk() ? 0 : 1;
}

}  // namespace rapidplan
