// The load test's text summary (FormatLoadtestSummary, DescribeLoadModel in loadtest.h), in the
// layout of ghz's: settings and totals, the response-time histogram, percentiles, schedule
// steps, status codes and errors, then the planner's or the checker's figures and the
// verification. Apart from loadtest.cc, which runs the load and fills the report.
#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "client/loadtest.h"
#include "kernels/text.h"

namespace rapidplan {
namespace {

using ull = unsigned long long;

std::string DescribeBudget(double time_ms, uint64_t candidates) {
  std::string out;
  if (candidates > 0)
    out += Format("%llu candidates", static_cast<ull>(candidates));
  else
    out = "no candidate limit";
  if (time_ms > 0)
    out += Format(", %g ms", time_ms);
  else
    out += ", no time limit";
  return out;
}

// The settings, the totals and the open loop's lateness.
void AppendOverview(const LoadtestReport& r, std::string* out) {
  const LoadtestOptions& s = r.settings;
  *out += Format("Summary:\n");
  *out += Format("  Target:       %s\n", s.target.c_str());
  *out += Format("  Scenario:     %s (seed %llu)\n", s.scenario.c_str(), static_cast<ull>(s.seed));
  *out += Format("  Budget:       %s%s\n", DescribeBudget(r.budget_ms, r.budget_candidates).c_str(),
                 s.override_budget ? "" : " (the scenario's)");
  *out += Format("  Load model:   %s\n", DescribeLoadModel(s).c_str());
  if (r.warmup_count > 0) {
    *out += Format("  Warmup:       %llu requests in %g s, not counted\n",
                   static_cast<ull>(r.warmup_count), s.warmup_s);
  }
  const LatencySummary& l = r.latency;
  *out += Format("  Count:        %llu\n", static_cast<ull>(r.count));
  *out += Format("  Total:        %.3f s\n", r.total_s);
  *out += Format("  Slowest:      %.3f ms\n", l.max_ms);
  *out += Format("  Fastest:      %.3f ms\n", l.min_ms);
  *out += Format("  Average:      %.3f ms\n", l.mean_ms);
  *out += Format("  Requests/s:   %.1f\n", r.rps);
  if (s.open_loop) {
    *out += Format("  Offered:      %.1f requests/s (arrivals inside the run)\n", r.offered_rps);
    *out +=
        Format("  Late:         %llu sent more than %g ms after their arrival (worst %.1f ms)\n",
               static_cast<ull>(r.late), s.late_ms, r.max_lateness_ms);
    *out += Format("  Not sent:     %llu due inside the run, no sender free before it ended\n",
                   static_cast<ull>(r.not_sent));
  }
}

// ghz's histogram: ten equal-width bins from the fastest to the slowest.
void AppendHistogram(const LogHistogram& h, std::string* out) {
  if (h.count() == 0) return;
  *out += Format("\nResponse time histogram (ms):\n");
  const int bins = 10;
  const double lo = h.min(), hi = h.max(), width = (hi - lo) / bins;
  std::vector<uint64_t> counts(bins, 0);
  for (std::size_t b = 0; b < h.counts().size(); ++b) {
    if (h.counts()[b] == 0) continue;
    const double centre =
        std::clamp(std::sqrt(LogHistogram::BucketLow(b) * LogHistogram::BucketHigh(b)), lo, hi);
    const int bin = width > 0 ? std::min(bins - 1, static_cast<int>((centre - lo) / width)) : 0;
    counts[bin] += h.counts()[b];
  }
  const uint64_t most = *std::max_element(counts.begin(), counts.end());
  for (int i = 0; i < bins; ++i) {
    const int bar = most ? static_cast<int>(40.0 * counts[i] / most + 0.5) : 0;
    *out += Format("  %9.3f [%llu]\t|%s\n", lo + width * (i + 1), static_cast<ull>(counts[i]),
                   std::string(bar, '#').c_str());
  }
}

void AppendPercentiles(const LatencySummary& l, std::string* out) {
  *out += Format("\nLatency distribution (ms, nearest rank, log-bucketed within 1%%):\n");
  const std::pair<const char*, double> pcts[] = {
      {"10", l.p10_ms}, {"25", l.p25_ms}, {"50", l.p50_ms}, {"75", l.p75_ms},
      {"90", l.p90_ms}, {"95", l.p95_ms}, {"99", l.p99_ms}, {"99.9", l.p999_ms}};
  for (const auto& [name, value] : pcts) *out += Format("  %5s %% in %9.3f ms\n", name, value);
}

// One row a step of a stepped or ramped schedule (none for a constant rate).
void AppendScheduleSteps(const LoadtestReport& r, std::string* out) {
  if (r.steps.empty() || r.settings.schedule.kind == LoadSchedule::Kind::kConst) return;
  *out += Format("\nSchedule steps (by arrival time):\n");
  *out += Format("  %8s %10s %10s %8s %8s %8s %10s %10s\n", "start_s", "target/s", "achieved/s",
                 "late", "not_sent", "errors", "p50_ms", "p99_ms");
  for (const StepReport& st : r.steps) {
    *out +=
        Format("  %8.2f %10.1f %10.1f %8llu %8llu %8llu %10.3f %10.3f\n", st.start_s, st.target_rps,
               st.achieved_rps, static_cast<ull>(st.late), static_cast<ull>(st.not_sent),
               static_cast<ull>(st.errors), st.p50_ms, st.p99_ms);
  }
}

// Status codes, the servers that answered and the distinct error messages.
void AppendOutcomes(const LoadtestReport& r, std::string* out) {
  *out += Format("\nStatus code distribution:\n");
  for (const auto& [code, count] : r.status_codes) {
    *out += Format("  [%s]%*s%llu responses\n", code.c_str(),
                   std::max(1, 20 - static_cast<int>(code.size())), "", static_cast<ull>(count));
  }
  if (!r.targets.empty()) {
    *out += Format("\nServed by (ClientContext::peer):\n");
    for (const auto& [peer, count] : r.targets) {
      *out += Format("  %-24s %llu\n", peer.c_str(), static_cast<ull>(count));
    }
  }
  if (!r.errors.empty()) {
    *out += Format("\nError distribution:\n");
    for (const auto& [message, count] : r.errors) {
      *out += Format("  [%llu]  %s\n", static_cast<ull>(count), message.c_str());
    }
    if (r.errors_not_listed > 0) {
      *out += Format("  [%llu]  (other messages)\n", static_cast<ull>(r.errors_not_listed));
    }
  }
}

// --rpc check or label: the labels and the server's time per trajectory.
void AppendCheck(const LoadtestReport& r, std::string* out) {
  const LoadtestOptions& s = r.settings;
  const CheckSummary& c = r.check;
  *out += Format("\n%s (over %llu OK responses, %u trajectories a call):\n",
                 s.rpc == "check" ? "Check" : "Label", static_cast<ull>(r.planner.ok),
                 s.trajectories_per_call);
  *out += Format("  trajectories labelled       %llu (%.0f per second)\n",
                 static_cast<ull>(c.trajectories), c.trajectories_per_s);
  *out += Format("  FREE / COLLIDES / UNDECIDED %llu / %llu / %llu\n", static_cast<ull>(c.free),
                 static_cast<ull>(c.collides), static_cast<ull>(c.undecided));
  *out += Format("  infeasible                  %llu\n", static_cast<ull>(c.infeasible));
  *out += Format("  fast check, server side     %.3f us per trajectory\n", c.mean_fast_us);
  if (s.rpc == "label" && c.trajectories > 0) {
    const double per = 1000.0 / c.trajectories;
    *out += Format(
        "  server, us per trajectory   decode %.4f, check %.4f (feasibility %.4f, fast "
        "check %.4f), encode %.4f\n",
        c.decode_ms * per, c.check_ms * per, c.feasibility_ms * per, c.mean_fast_us,
        c.encode_ms * per);
  }
}

// The planning RPCs: candidates, pyramids, answers found and diagnostics.
void AppendPlanner(const LoadtestReport& r, std::string* out) {
  const LoadtestOptions& s = r.settings;
  const PlannerSummary& p = r.planner;
  if (s.rpc == "batch") {
    *out += Format(
        "\nPlanner (PlanBatch: %llu problems in %llu OK responses, %u a call; %.0f "
        "problems per second):\n",
        static_cast<ull>(p.problems), static_cast<ull>(p.ok), s.problems_per_call,
        p.problems_per_s);
  } else {
    *out += Format("\nPlanner (over %llu OK responses):\n", static_cast<ull>(p.ok));
  }
  *out += Format("  mean candidates evaluated   %.1f\n", p.mean_candidates);
  if (r.candidates_histogram.count() > 0) {
    *out += Format("  candidates p50 / p99        %.0f / %.0f\n",
                   r.candidates_histogram.Percentile(50), r.candidates_histogram.Percentile(99));
  }
  *out += Format("  mean pyramids               %.1f\n", p.mean_pyramids);
  *out += Format("  found a trajectory          %.1f %%\n", 100.0 * p.found_fraction);
  for (const auto& [code, count] : p.diagnostics) {
    *out += Format("  diagnostic %-24s %.1f %% of answers\n", code.c_str(),
                   p.problems ? 100.0 * count / p.problems : 0.0);
  }
  *out += Format("  mean planning time          %.3f ms (server side)\n", p.mean_plan_ms);
}

// --verify: what the local checks found (nothing without it).
void AppendVerification(const LoadtestReport& r, std::string* out) {
  if (!r.verified) return;
  const VerificationSummary& v = r.verification;
  *out += Format("\nVerification (local, off the request path):\n");
  *out += Format(
      "  checked %llu of %llu trajectories returned; %llu skipped (queue full); "
      "deepest queue %llu; %.2f s to drain after the load\n",
      static_cast<ull>(v.checked), static_cast<ull>(v.submitted),
      static_cast<ull>(v.skipped_queue_full), static_cast<ull>(v.max_queue_depth), v.drain_s);
  if (v.skipped_queue_full > 0) *out += Format("  THE VERIFIER FELL BEHIND THE LOAD\n");
  for (const auto& [kind, count] : v.violations) {
    *out += Format("  %-20s %llu\n", kind.c_str(), static_cast<ull>(count));
  }
  for (const std::string& example : v.examples) *out += Format("  e.g. %s\n", example.c_str());
}

}  // namespace

std::string DescribeLoadModel(const LoadtestOptions& s) {
  std::string out;
  if (!s.open_loop) {
    out += Format("closed loop, concurrency %d (one connection per worker)", s.concurrency);
    return out;
  }
  const LoadSchedule& l = s.schedule;
  out += Format("open loop, %s arrivals, ", s.poisson ? "Poisson" : "constant");
  if (l.kind == LoadSchedule::Kind::kConst) {
    out += Format("%g requests/s", l.start);
  } else {
    out += Format("%s schedule from %g requests/s by %+g per %g s", LoadSchedule::KindName(l.kind),
                  l.start, l.step, l.step_duration);
    if (l.end > 0) out += Format(" up to %g", l.end);
  }
  out += Format(", %d senders", s.concurrency);
  return out;
}

std::string FormatLoadtestSummary(const LoadtestReport& r) {
  std::string out;
  AppendOverview(r, &out);
  AppendHistogram(r.latency_histogram, &out);
  AppendPercentiles(r.latency, &out);
  AppendScheduleSteps(r, &out);
  AppendOutcomes(r, &out);
  if (r.settings.rpc == "check" || r.settings.rpc == "label") {
    AppendCheck(r, &out);
  } else {
    AppendPlanner(r, &out);
  }
  AppendVerification(r, &out);
  return out;
}

}  // namespace rapidplan
