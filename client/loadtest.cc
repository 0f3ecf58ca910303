#include "client/loadtest.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <mutex>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "client/html_report.h"
#include "client/json_output.h"
#include "client/progress.h"
#include "client/rpc.h"
#include "kernels/random.h"
#include "rapidplan/v1/planner.grpc.pb.h"
#include "scenes/scenarios.h"
#include "scenes/trajectory_rows.h"
#include "server/wire.h"

namespace rapidplan {
namespace {

using Clock = std::chrono::steady_clock;

// Distinct error messages kept per worker and in the report; the rest are only counted.
constexpr std::size_t kListedErrors = 10;
constexpr std::size_t kDepthExamples = 3;
constexpr int kMaxConcurrency = 4096;
constexpr double kMaxSteps = 10000;  // schedule steps reported (later arrivals join the last)
constexpr auto kConnectTimeout = std::chrono::seconds(5);
// --request-threads: the server refuses more (server/wire.cc).
constexpr uint32_t kMaxRequestThreads = 256;
// --rpc batch: the server's default --max-batch-problems.
constexpr uint32_t kMaxProblemsPerCall = 1024;
// --rpc check: the server's default max_check_items (server/wire.h) is the useful ceiling.
constexpr uint32_t kMaxTrajectoriesPerCall = 100000;

// splitmix64's output function: a bijection on 64 bits that spreads every input bit.
uint64_t Mix64(uint64_t z) { return SplitMix64(&z); }

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

// Counts of one time window or one schedule step.
struct Bucket {
  uint64_t sent = 0, done = 0, errors = 0, late = 0, not_sent = 0;
  LogHistogram latency;
  void Merge(const Bucket& o) {
    sent += o.sent;
    done += o.done;
    errors += o.errors;
    late += o.late;
    not_sent += o.not_sent;
    latency.Merge(o.latency);
  }
};

Bucket& At(std::vector<Bucket>* buckets, std::size_t index) {
  if (buckets->size() <= index) buckets->resize(index + 1);
  return (*buckets)[index];
}

// Completions per time window. Windows start 10 ms wide and double (merging neighbours) whenever
// the run outgrows kMaxWindows of them, so memory stays bounded and a chart gets 64..128 points
// whatever the run's length.
struct Timeline {
  static constexpr std::size_t kMaxWindows = 128;
  double width_s = 0.01;
  std::vector<Bucket> windows;

  Bucket& At(double t_s) {
    while (t_s / width_s >= kMaxWindows) Coarsen();
    return rapidplan::At(&windows, static_cast<std::size_t>(t_s / width_s));
  }
  void Coarsen() {
    std::vector<Bucket> merged((windows.size() + 1) / 2);
    for (std::size_t i = 0; i < windows.size(); ++i) merged[i / 2].Merge(windows[i]);
    windows = std::move(merged);
    width_s *= 2;
  }
  void Merge(Timeline& other) {
    while (other.width_s < width_s) other.Coarsen();
    while (width_s < other.width_s) Coarsen();
    for (std::size_t i = 0; i < other.windows.size(); ++i) {
      rapidplan::At(&windows, i).Merge(other.windows[i]);
    }
  }
};

// What one worker saw; merged once the workers have stopped, so no locks.
struct WorkerTally {
  LogHistogram latency, candidates;
  std::map<std::string, uint64_t> status_codes, targets, errors;
  uint64_t errors_not_listed = 0;
  uint64_t ok = 0, problems = 0, found = 0, candidate_sum = 0, pyramids = 0, late = 0, not_sent = 0;
  double plan_ms = 0, max_lateness_ms = 0;
  std::map<std::string, uint64_t> diagnostics;
  Timeline timeline;
  std::vector<Bucket> steps;

  // --rpc check / label: the labels (CheckSummary's fields, fast_us summed; label: the server's
  // stage times summed).
  CheckSummary check;
  double fast_us = 0;
  double decode_ms = 0, check_ms = 0, encode_ms = 0, feasibility_ms = 0;

  void Record(const grpc::Status& status, const v1::PlanResponse& response, double latency_ms,
              const std::string& peer) {
    if (!RecordCall(status, latency_ms, peer)) return;
    RecordProblem(response);
  }

  void Record(const grpc::Status& status, const v1::PlanBatchResponse& response, double latency_ms,
              const std::string& peer) {
    if (!RecordCall(status, latency_ms, peer)) return;
    for (const v1::PlanResponse& r : response.results()) RecordProblem(r);
  }

  void Record(const grpc::Status& status, const v1::CheckResponse& response, double latency_ms,
              const std::string& peer) {
    if (!RecordCall(status, latency_ms, peer)) return;
    check.trajectories += response.results_size();
    for (const v1::CheckResult& r : response.results()) {
      check.free += r.fast() == v1::LABEL_FREE ? 1 : 0;
      check.collides += r.fast() == v1::LABEL_COLLIDES ? 1 : 0;
      check.undecided += r.fast() == v1::LABEL_UNDECIDED ? 1 : 0;
      check.infeasible += r.feasibility() == v1::FEASIBILITY_INFEASIBLE ? 1 : 0;
      fast_us += r.fast_us();
    }
  }

  void Record(const grpc::Status& status, const v1::LabelResponse& response, double latency_ms,
              const std::string& peer) {
    if (!RecordCall(status, latency_ms, peer)) return;
    const v1::LabelColumns& c = response.results();
    check.trajectories += c.count();
    for (uint32_t i = 0; i < c.count() && i < c.fast().size() && i < c.feasibility().size(); ++i) {
      const int fast = static_cast<uint8_t>(c.fast()[i]);
      check.free += fast == v1::LABEL_FREE ? 1 : 0;
      check.collides += fast == v1::LABEL_COLLIDES ? 1 : 0;
      check.undecided += fast == v1::LABEL_UNDECIDED ? 1 : 0;
      check.infeasible += static_cast<uint8_t>(c.feasibility()[i]) == v1::FEASIBILITY_INFEASIBLE ? 1 : 0;
    }
    fast_us += response.timings().fast_ms() * 1000.0;
    decode_ms += response.timings().decode_ms();
    check_ms += response.timings().check_ms();
    feasibility_ms += response.timings().feasibility_ms();
    encode_ms += response.timings().encode_ms();
  }

 private:
  void RecordProblem(const v1::PlanResponse& response) {
    ++problems;
    found += response.found() ? 1 : 0;
    candidate_sum += response.stats().candidates();
    candidates.Record(static_cast<double>(std::max<uint64_t>(1, response.stats().candidates())));
    pyramids += response.stats().pyramids();
    plan_ms += response.stats().time_ms();
    for (const v1::Diagnostic& d : response.diagnostics()) ++diagnostics[DiagnosticName(d.code())];
  }

  // The parts common to every RPC; true when the call returned OK.
  bool RecordCall(const grpc::Status& status, double latency_ms, const std::string& peer) {
    latency.Record(latency_ms);
    ++status_codes[StatusCodeName(status.error_code())];
    if (!peer.empty()) ++targets[peer];
    if (status.ok()) {
      ++ok;
      return true;
    }
    const std::string message = FormatRpcError(status);
    auto it = errors.find(message);
    if (it != errors.end()) ++it->second;
    else if (errors.size() < kListedErrors) errors.emplace(message, 1);
    else ++errors_not_listed;
    return false;
  }
};

// "ipv4:127.0.0.1:5000" -> "127.0.0.1:5000"; "ipv6:[::1]:5000" -> "[::1]:5000".
std::string PeerAddress(const std::string& peer) {
  for (const char* prefix : {"ipv4:", "ipv6:"}) {
    if (peer.rfind(prefix, 0) == 0) return peer.substr(std::string(prefix).size());
  }
  return peer;
}

// One phase of the run: warmup (stream 1) or the counted requests (stream 0).
struct Phase {
  uint64_t stream = 0;
  bool counted = false;
  uint64_t requests = 0;   // > 0: stop after this many requests ...
  double duration_s = 0;   // ... otherwise stop sending after this long
  bool open_loop = false;
  LoadSchedule schedule;   // open loop
};

class Runner {
 public:
  Runner(const LoadtestOptions& options, const ScenarioSpec* spec)
      : options_(options),
        spec_(spec),
        check_rpc_(options.rpc == "check"),
        label_rpc_(options.rpc == "label"),
        batch_rpc_(options.rpc == "batch") {}

  // One channel, and so one TCP connection per server, per worker: each worker stands for an
  // independent client (a vehicle or ground station with its own connection). Several targets
  // are balanced by gRPC itself (round_robin, see MakeChannel).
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

  void set_verifier(Verifier* verifier) { verifier_ = verifier; }

  // Runs the phase on every worker; returns its wall-clock length in seconds.
  double RunPhase(const Phase& phase, ProgressCounters* progress, std::vector<WorkerTally>* tallies,
                  double* offered_rps) {
    tallies->assign(stubs_.size(), WorkerTally{});
    std::atomic<uint64_t> next_index{0};
    std::unique_ptr<ArrivalSchedule> arrivals;
    if (phase.open_loop) {
      arrivals = std::make_unique<ArrivalSchedule>(phase.schedule, options_.poisson,
                                                   Mix64(options_.seed ^ (0x5eedULL + phase.stream)));
    }
    start_ = Clock::now();
    std::vector<std::thread> workers;
    for (std::size_t w = 0; w < stubs_.size(); ++w) {
      workers.emplace_back([&, w] {
        RunWorker(*stubs_[w], phase, next_index, arrivals.get(), progress, &(*tallies)[w]);
      });
    }
    for (std::thread& worker : workers) worker.join();
    const double length = Seconds(Clock::now() - start_);
    if (offered_rps) {
      // Arrivals inside the run (answered or not sent) over the run's scheduled length.
      *offered_rps = 0;
      if (phase.open_loop) {
        const double span = phase.duration_s > 0 ? phase.duration_s : length;
        uint64_t inside = 0;
        for (const WorkerTally& t : *tallies) inside += t.latency.count() + t.not_sent;
        *offered_rps = span > 0 ? inside / span : 0;
      }
    }
    return length;
  }

  std::vector<DepthExample> TakeDepthExamples() {
    std::lock_guard<std::mutex> lock(examples_mutex_);
    std::sort(examples_.begin(), examples_.end(),
              [](const DepthExample& a, const DepthExample& b) { return a.index < b.index; });
    return std::move(examples_);
  }

 private:
  void RunWorker(v1::Planner::Stub& stub, const Phase& phase, std::atomic<uint64_t>& next_index,
                 ArrivalSchedule* arrivals, ProgressCounters* progress, WorkerTally* tally) {
    // --rpc label: one request and reply per worker, their byte buffers kept between calls.
    v1::LabelRequest label_request;
    v1::LabelResponse label_response;
    for (;;) {
      uint64_t index = 0;
      double arrival_s = 0;
      if (arrivals) {
        // The schedule hands out arrival times in order; the index is taken under the same order.
        std::lock_guard<std::mutex> lock(arrival_mutex_);
        index = next_index.fetch_add(1);
        arrival_s = arrivals->Next();
      } else {
        index = next_index.fetch_add(1);
      }
      if (phase.requests > 0 && index >= phase.requests) return;
      const double now_s = Seconds(Clock::now() - start_);
      if (phase.requests == 0) {
        if (arrivals ? arrival_s >= phase.duration_s : now_s >= phase.duration_s) return;
      }
      const std::size_t step =
          arrivals && phase.schedule.kind != LoadSchedule::Kind::kConst
              ? static_cast<std::size_t>(
                    std::min(arrival_s / phase.schedule.step_duration, kMaxSteps - 1))
              : 0;
      if (arrivals) {
        if (phase.requests == 0 && now_s >= phase.duration_s) {
          // Due inside the run, but no sender was free before it ended.
          ++tally->not_sent;
          if (phase.counted) ++At(&tally->steps, step).not_sent;
          continue;
        }
        if (arrival_s > now_s) {
          std::this_thread::sleep_until(start_ + std::chrono::duration_cast<Clock::duration>(
                                                     std::chrono::duration<double>(arrival_s)));
        } else {
          const double lateness_ms = (now_s - arrival_s) * 1000.0;
          if (lateness_ms > options_.late_ms) {
            ++tally->late;
            if (phase.counted) ++At(&tally->steps, step).late;
            tally->max_lateness_ms = std::max(tally->max_lateness_ms, lateness_ms);
          }
        }
      }

      // Request `request_index` of the "plan" rpc's stream; a batch call takes several.
      auto draw = [&](uint64_t request_index, Random* rng) {
        auto problem = std::make_shared<PlanProblem>();
        if (spec_) DrawSpecProblem(*spec_, request_index, *rng, problem.get());
        else DrawScenarioProblem(options_.scenario, *rng, problem.get());
        if (options_.override_budget) {
          problem->budget.time_ms = options_.budget_ms;
          problem->budget.max_candidates = options_.candidates;
        }
        return problem;
      };
      Random rng(RequestSeed(options_.seed, phase.stream, index));
      std::shared_ptr<PlanProblem> problem;
      std::vector<std::shared_ptr<PlanProblem>> batch;  // --rpc batch
      v1::PlanRequest request;
      v1::CheckRequest check_request;
      v1::PlanBatchRequest batch_request;
      std::vector<Trajectory> candidates;
      if (batch_rpc_) {
        for (uint32_t k = 0; k < options_.problems_per_call; ++k) {
          const uint64_t request_index = index * options_.problems_per_call + k;
          Random problem_rng(RequestSeed(options_.seed, phase.stream, request_index));
          batch.push_back(draw(request_index, &problem_rng));
          PlanProblemToProto(*batch.back(), batch_request.add_problems());
        }
      } else {
        problem = draw(index, &rng);
        if (check_rpc_) {
          BuildCheckRequest(*problem, rng, &check_request, &candidates);
          check_request.set_threads(options_.request_threads);
        } else if (label_rpc_) {
          // The same candidates as --rpc check would send, as rows written straight into the
          // worker's request (no per-candidate message, the buffers reused call after call).
          BuildLabelRequest(*problem, rng, &label_request,
                            verifier_ && phase.counted ? &candidates : nullptr);
        } else {
          PlanProblemToProto(*problem, &request);
          request.mutable_budget()->set_threads(options_.request_threads);
        }
      }

      v1::PlanResponse response;
      v1::CheckResponse check_response;
      v1::PlanBatchResponse batch_response;
      grpc::ClientContext context;
      PrepareCall(&context, options_.deadline_ms);
      if (progress) ++progress->sent;
      const Clock::time_point sent = Clock::now();
      const grpc::Status status =
          batch_rpc_   ? stub.PlanBatch(&context, batch_request, &batch_response)
          : check_rpc_ ? stub.Check(&context, check_request, &check_response)
          : label_rpc_ ? stub.Label(&context, label_request, &label_response)
                       : stub.Plan(&context, request, &response);
      const Clock::time_point done = Clock::now();
      const double latency_ms = std::chrono::duration<double, std::milli>(done - sent).count();
      if (batch_rpc_) {
        tally->Record(status, batch_response, latency_ms, PeerAddress(context.peer()));
      } else if (check_rpc_) {
        tally->Record(status, check_response, latency_ms, PeerAddress(context.peer()));
      } else if (label_rpc_) {
        tally->Record(status, label_response, latency_ms, PeerAddress(context.peer()));
      } else {
        tally->Record(status, response, latency_ms, PeerAddress(context.peer()));
      }
      if (phase.counted) {
        Bucket& window = tally->timeline.At(Seconds(done - start_));
        ++window.done;
        window.errors += status.ok() ? 0 : 1;
        window.latency.Record(latency_ms);
        Bucket& s = At(&tally->steps, step);
        ++s.sent;
        ++s.done;
        s.errors += status.ok() ? 0 : 1;
        s.latency.Record(latency_ms);
      }
      if (progress) {
        progress->latency.Record(latency_ms);
        if (!status.ok()) ++progress->errors;
        ++progress->done;
      }
      if (check_rpc_) {
        // Every FREE label of a feasible candidate inside the room is a claim the verifier checks
        // (exact ground truth, limits, boundary conditions against the sampler).
        if (phase.counted && status.ok() && verifier_ &&
            check_response.results_size() == static_cast<int>(candidates.size())) {
          for (int i = 0; i < check_response.results_size(); ++i) {
            const v1::CheckResult& r = check_response.results(i);
            if (r.fast() == v1::LABEL_FREE && r.feasibility() == v1::FEASIBILITY_FEASIBLE &&
                r.bounds() != v1::LABEL_COLLIDES) {
              verifier_->Submit(problem, candidates[i]);
            }
          }
        }
        continue;
      }
      if (label_rpc_) {
        // As for Check: every FREE label of a feasible candidate inside the room.
        const v1::LabelColumns& c = label_response.results();
        if (phase.counted && status.ok() && verifier_ && c.count() == candidates.size()) {
          for (uint32_t i = 0; i < c.count(); ++i) {
            if (static_cast<uint8_t>(c.fast()[i]) == v1::LABEL_FREE &&
                static_cast<uint8_t>(c.feasibility()[i]) == v1::FEASIBILITY_FEASIBLE &&
                static_cast<uint8_t>(c.bounds()[i]) != v1::LABEL_COLLIDES) {
              verifier_->Submit(problem, candidates[i]);
            }
          }
        }
        continue;
      }
      if (batch_rpc_) {
        // Every answer of the batch, against its own problem.
        if (phase.counted && status.ok() && verifier_ &&
            batch_response.results_size() == static_cast<int>(batch.size())) {
          for (int k = 0; k < batch_response.results_size(); ++k) {
            const v1::PlanResponse& r = batch_response.results(k);
            if (r.found()) verifier_->Submit(batch[k], TrajectoryFromProto(r.trajectory()));
          }
        }
        continue;
      }
      if (phase.counted && status.ok() && response.found()) {
        const Trajectory traj = TrajectoryFromProto(response.trajectory());
        if (verifier_) verifier_->Submit(problem, traj);
        if (problem->depth) KeepDepthExample(problem, traj, index);
      }
    }
  }

  // A CheckRequest labelling trajectories_per_call candidates of the (convex) problem, drawn from
  // its sampler with the request's own generator after the problem (so a run is repeatable).
  void BuildCheckRequest(const PlanProblem& problem, Random& rng, v1::CheckRequest* request,
                         std::vector<Trajectory>* candidates) const {
    v1::PlanRequest plan;
    PlanProblemToProto(problem, &plan);
    request->set_state_frame(plan.state_frame());
    *request->mutable_gravity() = plan.gravity();
    *request->mutable_limits() = plan.limits();
    *request->mutable_convex() = plan.convex();
    candidates->clear();
    for (uint32_t i = 0; i < options_.trajectories_per_call; ++i) {
      candidates->push_back(DrawCandidate(problem.initial, problem.sampler, rng));
      v1::Trajectory* item = request->add_items()->mutable_explicit_();
      *item = TrajectoryToProto(candidates->back());
      item->set_frame(v1::FRAME_WORLD);
    }
  }

  // A Label request for trajectories_per_call candidates of the (convex) problem, the ones
  // BuildCheckRequest draws with the same generator: their rows (--label-rows trajectories) or
  // their end states (end-states), written into the request's bytes in place. `candidates`, when
  // given, gets the trajectories (for the verifier).
  void BuildLabelRequest(const PlanProblem& problem, Random& rng, v1::LabelRequest* request,
                         std::vector<Trajectory>* candidates) const {
    v1::PlanRequest plan;
    PlanProblemToProto(problem, &plan);
    v1::LabelSetup* setup = request->mutable_setup();
    setup->set_state_frame(plan.state_frame());
    *setup->mutable_gravity() = plan.gravity();
    *setup->mutable_limits() = plan.limits();
    *setup->mutable_convex() = std::move(*plan.mutable_convex());
    setup->set_threads(options_.request_threads);
    const bool end_states = options_.label_rows == "end-states";
    const uint32_t n = options_.trajectories_per_call;
    std::string* data = end_states ? request->mutable_end_states()->mutable_data()
                                   : request->mutable_trajectories()->mutable_data();
    data->resize(size_t{n} * kTrajectoryRowBytes);
    if (candidates) candidates->clear();
    char* at = data->data();
    auto put = [&at](const Vec3& v) {
      std::memcpy(at, v.data(), 3 * sizeof(double));
      at += 3 * sizeof(double);
    };
    EndState end;
    for (uint32_t i = 0; i < n; ++i) {
      double duration = 0;
      DrawCandidateEnd(problem.sampler, rng, &end, &duration);
      const bool need_trajectory = !end_states || candidates;
      const Trajectory t = need_trajectory ? MinJerkTrajectory(problem.initial, end, duration)
                                           : Trajectory();
      if (candidates) candidates->push_back(t);
      put(problem.initial.position);
      put(problem.initial.velocity);
      put(problem.initial.acceleration);
      if (end_states) {
        put(end.position);
        put(end.velocity);
        put(end.acceleration);
      } else {
        put(t.alpha);
        put(t.beta);
        put(t.gamma);
      }
      std::memcpy(at, end_states ? &duration : &t.duration, sizeof(double));
      at += sizeof(double);
    }
    if (end_states) {
      // The sampler's end condition: the same free axes for every candidate of the problem.
      v1::EndStateRows* rows = request->mutable_end_states();
      for (auto [flags, axes] : {std::pair{&end.free_position, rows->mutable_free_position()},
                                 std::pair{&end.free_velocity, rows->mutable_free_velocity()},
                                 std::pair{&end.free_acceleration, rows->mutable_free_acceleration()}}) {
        axes->set_x((*flags)[0]);
        axes->set_y((*flags)[1]);
        axes->set_z((*flags)[2]);
      }
    }
  }

  void KeepDepthExample(const std::shared_ptr<PlanProblem>& problem, const Trajectory& traj,
                        uint64_t index) {
    std::lock_guard<std::mutex> lock(examples_mutex_);
    if (examples_.size() >= kDepthExamples) return;
    examples_.push_back(DepthExample{problem, traj, index});
  }

  const LoadtestOptions& options_;
  const ScenarioSpec* spec_;
  const bool check_rpc_;
  const bool label_rpc_;
  const bool batch_rpc_;
  std::vector<std::unique_ptr<v1::Planner::Stub>> stubs_;
  Verifier* verifier_ = nullptr;
  Clock::time_point start_;
  std::mutex arrival_mutex_, examples_mutex_;
  std::vector<DepthExample> examples_;
};

void MergeTallies(std::vector<WorkerTally>&& tallies, const Phase& phase, LoadtestReport* report) {
  std::map<std::string, uint64_t> errors;
  uint64_t found = 0, candidates = 0, pyramids = 0;
  double plan_ms = 0, fast_us = 0;
  Timeline timeline;
  std::vector<Bucket> steps;
  for (WorkerTally& tally : tallies) {
    report->latency_histogram.Merge(tally.latency);
    report->candidates_histogram.Merge(tally.candidates);
    for (const auto& [code, count] : tally.status_codes) report->status_codes[code] += count;
    for (const auto& [peer, count] : tally.targets) report->targets[peer] += count;
    for (const auto& [message, count] : tally.errors) errors[message] += count;
    report->errors_not_listed += tally.errors_not_listed;
    report->planner.ok += tally.ok;
    report->planner.problems += tally.problems;
    report->late += tally.late;
    report->not_sent += tally.not_sent;
    report->max_lateness_ms = std::max(report->max_lateness_ms, tally.max_lateness_ms);
    report->check.trajectories += tally.check.trajectories;
    report->check.free += tally.check.free;
    report->check.collides += tally.check.collides;
    report->check.undecided += tally.check.undecided;
    report->check.infeasible += tally.check.infeasible;
    fast_us += tally.fast_us;
    report->check.decode_ms += tally.decode_ms;
    report->check.check_ms += tally.check_ms;
    report->check.feasibility_ms += tally.feasibility_ms;
    report->check.encode_ms += tally.encode_ms;
    found += tally.found;
    candidates += tally.candidate_sum;
    pyramids += tally.pyramids;
    plan_ms += tally.plan_ms;
    for (const auto& [code, count] : tally.diagnostics) report->planner.diagnostics[code] += count;
    timeline.Merge(tally.timeline);
    for (std::size_t i = 0; i < tally.steps.size(); ++i) At(&steps, i).Merge(tally.steps[i]);
  }
  report->count = report->latency_histogram.count();
  report->latency = SummarizeHistogram(report->latency_histogram);

  const std::vector<Bucket>& windows = timeline.windows;
  for (std::size_t i = 0; i < windows.size(); ++i) {
    TimelinePoint p;
    p.start_s = i * timeline.width_s;
    p.width_s = timeline.width_s;
    p.done = windows[i].done;
    p.errors = windows[i].errors;
    p.p50_ms = windows[i].latency.Percentile(50);
    p.p99_ms = windows[i].latency.Percentile(99);
    p.max_ms = windows[i].latency.max();
    report->timeline.push_back(p);
  }
  if (phase.open_loop) {
    const bool stepped = phase.schedule.kind != LoadSchedule::Kind::kConst;
    for (std::size_t i = 0; i < steps.size(); ++i) {
      StepReport s;
      s.duration_s = stepped ? phase.schedule.step_duration : report->total_s;
      s.start_s = stepped ? i * phase.schedule.step_duration : 0;
      if (stepped && phase.duration_s > 0) {
        s.duration_s = std::max(0.0, std::min(s.duration_s, phase.duration_s - s.start_s));
      }
      s.target_rps = phase.schedule.RateAt(s.start_s);
      s.sent = steps[i].sent;
      s.done = steps[i].done;
      s.errors = steps[i].errors;
      s.late = steps[i].late;
      s.not_sent = steps[i].not_sent;
      s.achieved_rps = s.duration_s > 0 ? s.done / s.duration_s : 0;
      s.p50_ms = steps[i].latency.Percentile(50);
      s.p99_ms = steps[i].latency.Percentile(99);
      report->steps.push_back(s);
    }
  }

  report->errors.assign(errors.begin(), errors.end());
  std::stable_sort(report->errors.begin(), report->errors.end(),
                   [](const auto& a, const auto& b) { return a.second > b.second; });
  if (report->errors.size() > kListedErrors) {
    for (std::size_t i = kListedErrors; i < report->errors.size(); ++i) {
      report->errors_not_listed += report->errors[i].second;
    }
    report->errors.resize(kListedErrors);
  }

  const uint64_t ok = report->planner.problems;
  if (ok > 0) {
    report->planner.mean_candidates = static_cast<double>(candidates) / ok;
    report->planner.found_fraction = static_cast<double>(found) / ok;
    report->planner.mean_plan_ms = plan_ms / ok;
    report->planner.mean_pyramids = static_cast<double>(pyramids) / ok;
  }
  if (report->check.trajectories > 0) report->check.mean_fast_us = fast_us / report->check.trajectories;
}

}  // namespace

uint64_t RequestSeed(uint64_t seed, uint64_t stream, uint64_t index) {
  return Mix64(Mix64(Mix64(seed) ^ stream) + index);
}

std::vector<std::string> SplitTargets(const std::string& target) {
  std::vector<std::string> out;
  if (target.find("://") != std::string::npos || target.rfind("dns:", 0) == 0 ||
      target.rfind("ipv4:", 0) == 0 || target.rfind("ipv6:", 0) == 0) {
    out.push_back(target);
    return out;
  }
  std::size_t begin = 0;
  while (begin <= target.size()) {
    const std::size_t comma = std::min(target.find(',', begin), target.size());
    out.push_back(target.substr(begin, comma - begin));
    begin = comma + 1;
  }
  return out;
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
  if (!options.scenario.empty() && !options.scenario_file.empty()) {
    return "give --scenario or --scenario-file, not both";
  }
  if (options.scenario.empty() && options.scenario_file.empty()) {
    return "give --scenario NAME (" + KnownScenarios() + ") or --scenario-file SPEC.json";
  }
  if (options.scenario_file.empty() &&
      std::find(names.begin(), names.end(), options.scenario) == names.end()) {
    return "--scenario: unknown scenario '" + options.scenario + "'; known scenarios: " +
           KnownScenarios();
  }
  for (const std::string& t : SplitTargets(options.target)) {
    if (t.empty()) return "--target: an empty address in '" + options.target + "'";
  }
  if (options.concurrency < 1 || options.concurrency > kMaxConcurrency) {
    return "--concurrency must be in 1.." + std::to_string(kMaxConcurrency) + ", got " +
           std::to_string(options.concurrency);
  }
  if (options.open_loop) {
    const std::string schedule = options.schedule.Validate();
    if (!schedule.empty()) return schedule;
    if (!(options.late_ms >= 0)) return "--late-ms must not be negative";
    if (options.schedule.kind != LoadSchedule::Kind::kConst) {
      if (!(options.schedule.step_duration >= 0.01)) return "--load-step-duration must be at least 0.01 s";
      const double length = options.duration_s > 0 ? options.duration_s : options.schedule.NaturalDuration();
      if (length / options.schedule.step_duration > kMaxSteps) {
        return "--load-step-duration: the run would have more than 10000 steps";
      }
    }
    if (options.schedule.start > 1e7 || options.schedule.end > 1e7) {
      return "--rate / --load-end: at most 1e7 requests/s";
    }
  } else if (options.schedule.kind != LoadSchedule::Kind::kConst) {
    return "--load-schedule needs an open-loop rate: give --rate (or --load-start)";
  }
  const bool by_count = options.requests > 0, by_time = options.duration_s > 0;
  if (by_count && by_time) return "give --requests N or --duration S, not both";
  if (!by_count && !by_time && !(options.open_loop && options.schedule.NaturalDuration() > 0)) {
    return "give one of --requests N or --duration S";
  }
  if (!(options.deadline_ms > 0) || options.deadline_ms > 3.6e6) {
    return "--deadline-ms must be in (0, 3600000]";
  }
  if (options.warmup_s < 0 || options.warmup_s > 3600) return "--warmup must be in [0, 3600] s";
  if (options.duration_s > 7 * 86400) return "--duration: at most a week";
  if (options.override_budget && options.budget_ms == 0 && options.candidates == 0) {
    return "--budget-ms 0 with --candidates 0 would plan forever: set one of them above 0";
  }
  if (options.rpc != "plan" && options.rpc != "check" && options.rpc != "batch" &&
      options.rpc != "label") {
    return "--rpc must be plan, check, label or batch, got '" + options.rpc + "'";
  }
  if (options.request_threads > kMaxRequestThreads) {
    return "--request-threads must be in 0.." + std::to_string(kMaxRequestThreads) + ", got " +
           std::to_string(options.request_threads);
  }
  if (options.rpc == "batch" &&
      (options.problems_per_call < 1 || options.problems_per_call > kMaxProblemsPerCall)) {
    return "--problems-per-call must be in 1.." + std::to_string(kMaxProblemsPerCall) + ", got " +
           std::to_string(options.problems_per_call);
  }
  if (options.label_rows != "trajectories" && options.label_rows != "end-states") {
    return "--label-rows must be trajectories or end-states, got '" + options.label_rows + "'";
  }
  if ((options.rpc == "check" || options.rpc == "label") &&
      (options.trajectories_per_call < 1 || options.trajectories_per_call > kMaxTrajectoriesPerCall)) {
    return "--trajectories-per-call must be in 1.." + std::to_string(kMaxTrajectoriesPerCall) +
           ", got " + std::to_string(options.trajectories_per_call);
  }
  if (options.verify && options.verify_threads < 1) return "--verify-threads must be at least 1";
  if (options.verify && options.verify_queue < 1) return "--verify-queue must be at least 1";
  return "";
}

bool RunLoadtest(const LoadtestOptions& options, LoadtestReport* report, std::string* error,
                 const ScenarioSpec* spec) {
  *report = LoadtestReport{};
  report->settings = options;
  if (!options.scenario_file.empty() && !spec) {
    *error = "the scenario file was not loaded";
    return false;
  }
  if (spec) report->settings.scenario = "file:" + spec->name;
  PlanProblem probe;
  Random probe_rng(0);
  if (spec) DrawSpecProblem(*spec, 0, probe_rng, &probe);
  else DrawScenarioProblem(options.scenario, probe_rng, &probe);
  if ((options.rpc == "check" || options.rpc == "label") && probe.depth) {
    *error = "--rpc " + options.rpc + ": labels trajectories in convex scenes only; " + report->settings.scenario +
             " is a depth scenario (use --rpc plan)";
    return false;
  }
  report->budget_ms = options.override_budget ? options.budget_ms : probe.budget.time_ms;
  report->budget_candidates =
      options.override_budget ? options.candidates : probe.budget.max_candidates;

  Runner runner(options, spec);
  if (!runner.Connect(error)) return false;
  std::vector<WorkerTally> tallies;

  if (options.warmup_s > 0) {
    if (!options.quiet) std::fprintf(stderr, "warming up for %g s\n", options.warmup_s);
    Phase warmup;
    warmup.stream = 1;
    warmup.duration_s = options.warmup_s;
    warmup.open_loop = options.open_loop;
    warmup.schedule = options.schedule;
    warmup.schedule.kind = LoadSchedule::Kind::kConst;
    runner.RunPhase(warmup, nullptr, &tallies, nullptr);
    for (const WorkerTally& tally : tallies) report->warmup_count += tally.latency.count();
  }

  Phase counted;
  counted.stream = 0;
  counted.counted = true;
  counted.requests = options.requests;
  counted.duration_s = options.duration_s;
  if (counted.requests == 0 && counted.duration_s == 0) {
    counted.duration_s = options.schedule.NaturalDuration();
  }
  counted.open_loop = options.open_loop;
  counted.schedule = options.schedule;
  report->settings.duration_s = options.requests > 0 ? 0 : counted.duration_s;

  std::unique_ptr<Verifier> verifier;
  if (options.verify) {
    verifier = std::make_unique<Verifier>(options.verify_threads, options.verify_queue);
    runner.set_verifier(verifier.get());
  }
  ProgressCounters progress;
  std::unique_ptr<ProgressDisplay> display;
  if (!options.quiet) {
    display = std::make_unique<ProgressDisplay>(progress, stderr, isatty(STDERR_FILENO) == 1);
  }
  report->total_s = runner.RunPhase(counted, &progress, &tallies, &report->offered_rps);
  if (display) display->Stop();
  if (verifier) {
    if (!options.quiet) std::fprintf(stderr, "verifying the answers still queued ...\n");
    report->verification = verifier->Finish();
    report->verified = true;
  }

  MergeTallies(std::move(tallies), counted, report);
  report->rps = report->total_s > 0 ? report->count / report->total_s : 0.0;
  report->check.trajectories_per_s =
      report->total_s > 0 ? report->check.trajectories / report->total_s : 0.0;
  report->planner.problems_per_s =
      report->total_s > 0 ? report->planner.problems / report->total_s : 0.0;
  report->depth_examples = runner.TakeDepthExamples();
  return true;
}

int RunLoadtestCommand(const LoadtestOptions& options) {
  LoadtestReport report;
  std::string error;
  ScenarioSpec spec;
  if (!options.scenario_file.empty()) {
    error = LoadScenarioSpec(options.scenario_file, &spec);
    if (!error.empty()) {
      std::fprintf(stderr, "error: --scenario-file: %s\n", error.c_str());
      return 2;
    }
  }
  if (!RunLoadtest(options, &report, &error, options.scenario_file.empty() ? nullptr : &spec)) {
    std::fprintf(stderr, "error: %s\n", error.c_str());
    return 1;
  }
  std::fputs(FormatLoadtestSummary(report).c_str(), stdout);
  std::fflush(stdout);
  int code = report.AllOk() ? 0 : 1;
  if (report.verified &&
      (report.verification.total_violations() > 0 || report.verification.skipped_queue_full > 0)) {
    code = 1;
  }
  if (!options.report_json.empty()) {
    std::ofstream file(options.report_json);
    file << LoadtestReportToJson(report) << '\n';
    file.close();
    if (!file) {
      std::fprintf(stderr, "error: cannot write the report to %s\n", options.report_json.c_str());
      code = 1;
    }
  }
  if (!options.report_html.empty()) {
    std::ofstream file(options.report_html);
    file << LoadtestReportToHtml(report);
    file.close();
    if (!file) {
      std::fprintf(stderr, "error: cannot write the report to %s\n", options.report_html.c_str());
      code = 1;
    }
  }
  return code;
}

}  // namespace rapidplan
