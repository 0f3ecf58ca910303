#include "server/planner_service.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include <spdlog/spdlog.h>

#include "kernels/planner.h"

namespace rapidplan {
namespace {

using SystemClock = std::chrono::system_clock;
using SteadyClock = std::chrono::steady_clock;

double MillisecondsUntil(SystemClock::time_point t) {
  return std::chrono::duration<double, std::milli>(t - SystemClock::now()).count();
}

// Serialised sizes, at most: a Vec3 of three doubles is 27 bytes and 2 of field header; a
// Trajectory under 256; a PlanResponse without samples (trajectory, cost, stats with its SIMD
// target name, frame ids, a depth frame's summary and its few diagnostics, each a code and a
// sentence) under 4096, as are a CheckResponse's own summary and diagnostics; a CheckResult
// without its trajectory under 64; a repeated entry's header under 8.
constexpr uint64_t kSampleBytes = 32;
constexpr uint64_t kPlanReplyFixedBytes = 4096;
constexpr uint64_t kCheckReplyFixedBytes = 4096;
constexpr uint64_t kCheckResultBytes = 64;
constexpr uint64_t kTrajectoryBytes = 256;
constexpr uint64_t kEntryHeaderBytes = 8;

std::string Count(uint64_t n) { return std::to_string(n); }

// `source`: " (--max-call-ms N)" when the server's bound was the deadline, else "".
grpc::Status CountOnlyCutShort(const PlanProblem& problem, const PlanResult& result,
                               const std::string& where, const std::string& source) {
  return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                      "deadline" + source + " reached after " + std::to_string(result.stats.candidates) +
                          " of " + where + "budget.max_candidates = " +
                          std::to_string(problem.budget.max_candidates));
}

bool CountOnlyWasCut(const PlanProblem& problem, const PlanResult& result, bool cut_short) {
  return cut_short && problem.budget.time_ms == 0 &&
         result.stats.candidates < problem.budget.max_candidates;
}

}  // namespace

grpc::Status ToGrpc(const Status& status) {
  switch (status.code()) {
    case Status::Code::kOk: return grpc::Status::OK;
    case Status::Code::kInvalidArgument:
      return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, status.message());
    case Status::Code::kUnimplemented:
      return grpc::Status(grpc::StatusCode::UNIMPLEMENTED, status.message());
    case Status::Code::kNotFound: return grpc::Status(grpc::StatusCode::NOT_FOUND, status.message());
    case Status::Code::kAborted: return grpc::Status(grpc::StatusCode::ABORTED, status.message());
    case Status::Code::kInternal: return grpc::Status(grpc::StatusCode::INTERNAL, status.message());
  }
  return grpc::Status(grpc::StatusCode::UNKNOWN, status.message());
}

PlanResult SolveUntil(PlanProblem problem, SystemClock::time_point plan_deadline,
                      const std::function<bool()>& stop, bool* cut_short) {
  *cut_short = false;
  if (plan_deadline != SystemClock::time_point::max() && problem.budget.time_ms > 0) {
    problem.budget.time_ms = std::min(problem.budget.time_ms, MillisecondsUntil(plan_deadline));
    if (problem.budget.time_ms <= 0) {
      *cut_short = true;
      return PlanResult{};
    }
  }
  return rapidplan::Plan(problem, [&] {
    *cut_short = (stop && stop()) || SystemClock::now() >= plan_deadline;
    return *cut_short;
  });
}

uint64_t PlanReplyBytesBound(uint64_t sample_points) {
  return kPlanReplyFixedBytes + kSampleBytes * sample_points;
}

uint64_t CheckReplyBytesBound(uint64_t items, uint64_t generated) {
  return kCheckReplyFixedBytes + (kCheckResultBytes + kEntryHeaderBytes) * items +
         kTrajectoryBytes * generated;
}

PlannerService::PlannerService(const ServiceOptions& options)
    : options_(options), admission_(options.threads, options.max_queued_calls) {}

Status PlannerService::ProblemFromProto(const v1::PlanRequest& request, PlanProblem* problem,
                                        ReplyFrame* reply_frame,
                                        const std::function<bool()>* stop) const {
  const Status valid = PlanProblemFromProto(request, options_.limits, problem, reply_frame, stop);
  problem->use_scalar_path = options_.use_scalar_path;
  return valid;
}

std::function<bool()> PlannerService::ValidationStop(grpc::ServerContext* context,
                                                    const CallDeadline& deadline) const {
  // The clock every call, IsCancelled (~10 us) at most every 100 us.
  auto next_cancel_poll = std::make_shared<SteadyClock::time_point>(SteadyClock::now());
  return [context, deadline, next_cancel_poll] {
    if (deadline.passed()) return true;
    const auto now = SteadyClock::now();
    if (now < *next_cancel_poll) return false;
    *next_cancel_poll = now + std::chrono::microseconds(100);
    return context->IsCancelled();
  };
}

grpc::Status PlannerService::Stopped(const char* rpc, grpc::ServerContext* context,
                                     const CallDeadline& deadline, const Status& status) {
  if (status.code() != Status::Code::kAborted) return Rejected(rpc, context, status);
  if (deadline.passed()) {
    return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                        "deadline" + DeadlineSource(deadline) + " reached during validation, at " +
                            status.message());
  }
  return Cancelled(deadline, "reached during validation, at " + status.message(),
                   " during validation, at " + status.message());
}

grpc::Status PlannerService::Cancelled(const CallDeadline& deadline, const std::string& what,
                                       const std::string& where) const {
  if (deadline.near()) {
    return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                        "the deadline" + DeadlineSource(deadline) + " " + what);
  }
  return grpc::Status(grpc::StatusCode::CANCELLED, "call cancelled" + where);
}

grpc::Status PlannerService::Guarded(const char* rpc, grpc::ServerContext* context,
                                     const std::function<grpc::Status()>& call) {
  try {
    return call();
  } catch (const std::bad_alloc&) {
    spdlog::warn("{} from {}: out of memory", rpc, context->peer());
    return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                        "the server ran out of memory for this call; retry later or send less");
  }
}

grpc::Status PlannerService::Rejected(const char* rpc, grpc::ServerContext* context,
                                      const Status& status) {
  std::string note;
  if (rejected_log_.Allow(&note)) {
    spdlog::warn("{} from {}: {}{}", rpc, context->peer(), status.message(), note);
  }
  return ToGrpc(status);
}

grpc::Status PlannerService::Finished(const char* rpc, SteadyClock::time_point start,
                                      grpc::Status status) {
  const double ms = std::chrono::duration<double, std::milli>(SteadyClock::now() - start).count();
  stats_.RecordCall(rpc, StatusCodeName(status.error_code()), ms);
  return status;
}

ServerStatistics::Gauges PlannerService::Gauges() const {
  ServerStatistics::Gauges g;
  g.queued_calls = admission_.queued();
  g.running_calls = admission_.running();
  g.threads = options_.threads;
  g.max_queued_calls = options_.max_queued_calls;
  return g;
}

std::string PlannerService::PrometheusText() const { return stats_.PrometheusText(Gauges()); }

PlannerService::CallDeadline PlannerService::DeadlineOf(const grpc::ServerContext* context) const {
  CallDeadline d;
  d.at = context->deadline();
  if (options_.max_call_ms > 0) {
    const TimePoint bound = SystemClock::now() + std::chrono::milliseconds(options_.max_call_ms);
    if (bound < d.at) {
      d.at = bound;
      d.server_bound = true;
    }
  }
  return d;
}

std::string PlannerService::DeadlineSource(const CallDeadline& deadline) const {
  return deadline.server_bound ? " (--max-call-ms " + Count(options_.max_call_ms) + ")" : "";
}

grpc::Status PlannerService::CheckReplySize(uint64_t bound, const std::string& what) const {
  if (bound <= options_.max_reply_bytes) return grpc::Status::OK;
  return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                      "the reply could reach " + Count(bound) + " bytes (" + what +
                          "); the limit is " + Count(options_.max_reply_bytes) +
                          " (--max-reply-bytes)");
}

grpc::Status PlannerService::Admit(grpc::ServerContext* context, const CallDeadline& deadline,
                                   AdmissionSlots* slots) {
  switch (admission_.Acquire(deadline.at, [context] { return context->IsCancelled(); })) {
    case Admission::Result::kAdmitted: slots->Add(1); return grpc::Status::OK;
    case Admission::Result::kQueueFull:
      return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                          "server busy: all " + std::to_string(options_.threads) +
                              " planning slots are in use and " +
                              std::to_string(options_.max_queued_calls) +
                              " calls are already queued (--max-queued-calls " +
                              std::to_string(options_.max_queued_calls) + "); retry later");
    case Admission::Result::kDeadline:
      return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                          "the deadline" + DeadlineSource(deadline) +
                              " passed while the call waited for one of the " +
                              std::to_string(options_.threads) + " planning slots");
    case Admission::Result::kCancelled:
      return Cancelled(deadline, "passed while the call waited for one of the " +
                                     std::to_string(options_.threads) + " planning slots",
                       " while queued");
  }
  return grpc::Status(grpc::StatusCode::INTERNAL, "admission");
}

bool PlannerService::AcquireStreamSlot(grpc::ServerContext* context, const CallDeadline& deadline,
                                       AdmissionSlots* slots) {
  for (;;) {
    switch (admission_.Acquire(deadline.at, [&] { return stopping_ || context->IsCancelled(); })) {
      case Admission::Result::kAdmitted: slots->Add(1); return true;
      case Admission::Result::kQueueFull:
        if (stopping_ || context->IsCancelled() || deadline.passed()) return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        break;
      case Admission::Result::kDeadline:
      case Admission::Result::kCancelled: return false;
    }
  }
}

uint32_t PlannerService::TakeTeam(uint32_t requested, uint32_t useful, AdmissionSlots* slots) {
  if (requested == 0) requested = options_.default_request_threads;
  const uint32_t wanted = std::min({requested, useful, options_.threads});
  if (wanted > slots->count()) slots->Add(admission_.TryAcquireMore(wanted - slots->count()));
  return slots->count();
}

grpc::Status PlannerService::PlanDeadline(const CallDeadline& deadline,
                                          TimePoint* plan_deadline) const {
  *plan_deadline = SystemClock::time_point::max();
  if (!deadline.has()) return grpc::Status::OK;
  const double until_deadline_ms = MillisecondsUntil(deadline.at);
  const double margin_ms =
      options_.reply_margin_ms + options_.reply_margin_fraction * std::max(0.0, until_deadline_ms);
  const double left_ms = until_deadline_ms - margin_ms;
  if (left_ms <= 0) {
    return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                        "the call's deadline" + DeadlineSource(deadline) + " leaves no time to plan (" +
                            std::to_string(until_deadline_ms) + " ms left, reply margin " +
                            std::to_string(margin_ms) + " ms)");
  }
  *plan_deadline = SystemClock::now() + std::chrono::duration_cast<SystemClock::duration>(
                                            std::chrono::duration<double, std::milli>(left_ms));
  return grpc::Status::OK;
}

// ---------- Plan ----------

grpc::Status PlannerService::Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                                  v1::PlanResponse* response) {
  const auto start = SteadyClock::now();
  return Finished("Plan", start, Guarded("Plan", context, [&] {
                    return PlanImpl(context, DeadlineOf(context), request, response);
                  }));
}

grpc::Status PlannerService::PlanImpl(grpc::ServerContext* context, const CallDeadline& deadline,
                                      const v1::PlanRequest* request, v1::PlanResponse* response) {
  // Counted at most at the sample_points limit: beyond it validation names the field.
  const uint32_t sample_points = std::min(request->sample_points(), options_.limits.max_sample_points);
  if (grpc::Status s = CheckReplySize(PlanReplyBytesBound(sample_points),
                                      "sample_points " + Count(sample_points));
      !s.ok()) {
    return s;
  }
  // Decoding and validation (images, polytopes) run in the call's slot, so that at most --threads
  // of them run at once and a full queue refuses the call before any of it.
  AdmissionSlots slots(&admission_);
  if (grpc::Status s = Admit(context, deadline, &slots); !s.ok()) return s;
  PlanProblem problem;
  ReplyFrame frame;
  const std::function<bool()> stop = ValidationStop(context, deadline);
  const Status valid = ProblemFromProto(*request, &problem, &frame, &stop);
  if (!valid.ok()) return Stopped("Plan", context, deadline, valid);
  TimePoint plan_deadline;
  if (grpc::Status s = PlanDeadline(deadline, &plan_deadline); !s.ok()) return s;
  // A depth scene's search runs on one thread (PlanProblem::threads): no extra slots for it.
  problem.threads = static_cast<int>(
      TakeTeam(static_cast<uint32_t>(problem.threads), problem.depth ? 1 : options_.threads, &slots));
  bool cut_short = false;
  const PlanResult result =
      SolveUntil(problem, plan_deadline, [context] { return context->IsCancelled(); }, &cut_short);
  stats_.AddCandidates(result.stats.candidates);
  if (!result.status.ok()) return ToGrpc(result.status);  // refused by the kernels themselves
  if (deadline.passed()) {
    return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                        "deadline" + DeadlineSource(deadline) + " reached while planning");
  }
  if (context->IsCancelled()) return Cancelled(deadline, "reached while planning");
  if (CountOnlyWasCut(problem, result, cut_short)) return CountOnlyCutShort(problem, result, "", DeadlineSource(deadline));
  PlanResultToProto(result, request->sample_points(), frame, response);
  response->set_frame_id(request->frame_id());
  return grpc::Status::OK;
}

namespace {

// What a PlanBatch team leaves: each problem's result, whether a worker reached it (`done`) and
// whether the deadline or a cancellation cut it short, and whether the call was cancelled.
struct BatchResults {
  std::vector<PlanResult> results;
  std::vector<char> done, cut;
  bool cancelled = false;
};

// Solves `problems` on `team` threads, each taking the next problem not started until none is
// left, `plan_deadline` passes or the call is cancelled (which this thread watches for).
BatchResults SolveBatch(const std::vector<PlanProblem>& problems, uint32_t team,
                        SystemClock::time_point plan_deadline, grpc::ServerContext* context) {
  const size_t n = problems.size();
  BatchResults out;
  out.results.resize(n);
  out.done.assign(n, 0);
  out.cut.assign(n, 0);
  std::atomic<size_t> next{0};
  std::atomic<bool> cancelled{false};
  std::mutex mutex;
  std::condition_variable finished;
  uint32_t running = team;
  auto work = [&] {
    for (;;) {
      const size_t i = next.fetch_add(1);
      if (i >= n || cancelled.load() || SystemClock::now() >= plan_deadline) break;
      bool cut_short = false;
      out.results[i] = SolveUntil(
          problems[i], plan_deadline, [&] { return cancelled.load(); }, &cut_short);
      out.cut[i] = cut_short;
      out.done[i] = 1;
    }
    std::lock_guard<std::mutex> lock(mutex);
    if (--running == 0) finished.notify_all();
  };
  std::vector<std::thread> workers;
  workers.reserve(team);
  for (uint32_t k = 0; k < team; ++k) workers.emplace_back(work);
  {
    // This thread only watches for cancellation (IsCancelled from one thread, every 5 ms).
    std::unique_lock<std::mutex> lock(mutex);
    while (running > 0) {
      finished.wait_for(lock, std::chrono::milliseconds(5));
      if (running > 0 && context->IsCancelled()) cancelled = true;
    }
  }
  for (std::thread& w : workers) w.join();
  out.cancelled = cancelled.load();
  return out;
}

}  // namespace

// ---------- PlanBatch ----------

grpc::Status PlannerService::PlanBatch(grpc::ServerContext* context,
                                       const v1::PlanBatchRequest* request,
                                       v1::PlanBatchResponse* response) {
  const auto start = SteadyClock::now();
  return Finished("PlanBatch", start, Guarded("PlanBatch", context, [&] {
                    return PlanBatchImpl(context, DeadlineOf(context), request, response);
                  }));
}

grpc::Status PlannerService::CheckBatchSize(grpc::ServerContext* context,
                                            const v1::PlanBatchRequest* request) {
  const size_t n = static_cast<size_t>(request->problems_size());
  if (n == 0) {
    return Rejected("PlanBatch", context,
                    Status(Status::Code::kInvalidArgument, "problems is empty: nothing to plan"));
  }
  if (n > options_.max_batch_problems) {
    return Rejected("PlanBatch", context,
                    Status(Status::Code::kInvalidArgument,
                           "problems has " + std::to_string(n) + " entries; the limit is " +
                               std::to_string(options_.max_batch_problems) +
                               " (--max-batch-problems)"));
  }
  // What the whole call asks for, counted before any problem is built or any image decoded.
  uint64_t sample_points = 0, pixels = 0, obstacles = 0, reply_bytes = 0;
  for (const v1::PlanRequest& p : request->problems()) {
    // At most the per-problem limit each: beyond it validation names problems[i].sample_points.
    const uint32_t samples = std::min(p.sample_points(), options_.limits.max_sample_points);
    sample_points += samples;
    // Likewise at most the per-scene limits: a problem beyond them is named by its own rule.
    if (p.has_depth()) {
      pixels += std::min(uint64_t{p.depth().image().intrinsics().width()} *
                             p.depth().image().intrinsics().height(),
                         options_.limits.max_image_pixels);
    }
    obstacles += std::min<uint64_t>(static_cast<uint64_t>(p.convex().obstacles_size()),
                                    options_.limits.max_obstacles);
    reply_bytes += PlanReplyBytesBound(samples) + kEntryHeaderBytes;
  }
  // "problems: the batch <verb> <count> <what>; the limit is <limit> (<flag>)".
  auto too_many = [&](const char* verb, uint64_t count, const char* what, uint64_t limit,
                      const char* flag) {
    return Rejected("PlanBatch", context,
                    Status::InvalidArgument(std::string("problems: the batch ") + verb + " " +
                                            Count(count) + " " + what + "; the limit is " +
                                            Count(limit) + " (" + flag + ")"));
  };
  if (sample_points > options_.max_batch_sample_points) {
    return too_many("asks for", sample_points, "sample points in all",
                    options_.max_batch_sample_points, "--max-batch-sample-points");
  }
  if (pixels > options_.max_batch_pixels) {
    return too_many("decodes to", pixels, "pixels", options_.max_batch_pixels, "--max-batch-pixels");
  }
  if (obstacles > options_.max_batch_obstacles) {
    return too_many("has", obstacles, "obstacles in all", options_.max_batch_obstacles,
                    "--max-batch-obstacles");
  }
  if (grpc::Status s = CheckReplySize(reply_bytes, Count(n) + " problems, " + Count(sample_points) +
                                                       " sample points");
      !s.ok()) {
    return s;
  }
  return grpc::Status::OK;
}

grpc::Status PlannerService::PlanBatchImpl(grpc::ServerContext* context,
                                           const CallDeadline& deadline,
                                           const v1::PlanBatchRequest* request,
                                           v1::PlanBatchResponse* response) {
  if (grpc::Status s = CheckBatchSize(context, request); !s.ok()) return s;
  const size_t n = static_cast<size_t>(request->problems_size());
  AdmissionSlots slots(&admission_);
  if (grpc::Status s = Admit(context, deadline, &slots); !s.ok()) return s;
  std::vector<PlanProblem> problems(n);
  std::vector<ReplyFrame> frames(n);
  const std::function<bool()> stop = ValidationStop(context, deadline);
  for (size_t i = 0; i < n; ++i) {
    const std::string path = "problems[" + Count(i) + "]";
    const Status valid = stop() ? Status::Aborted("")
                                : ProblemFromProto(request->problems(static_cast<int>(i)),
                                                   &problems[i], &frames[i], &stop);
    if (!valid.ok()) {
      const bool aborted = valid.code() == Status::Code::kAborted;
      return Stopped("PlanBatch", context, deadline,
                     Status(valid.code(), path + (aborted && valid.message().empty() ? "" : ".") +
                                              valid.message()));
    }
  }
  TimePoint plan_deadline;
  if (grpc::Status s = PlanDeadline(deadline, &plan_deadline); !s.ok()) return s;

  // The team: this call's slot plus any slots free right now, never more than the problems. Each
  // problem runs on one thread (budget.threads is not used): the batch already spreads across the
  // slots, and a team inside each worker would oversubscribe them.
  const uint32_t wanted = static_cast<uint32_t>(std::min<size_t>(options_.threads, n));
  if (wanted > 1) slots.Add(admission_.TryAcquireMore(wanted - 1));
  const uint32_t team = slots.count();
  for (PlanProblem& p : problems) p.threads = 1;

  BatchResults batch = SolveBatch(problems, team, plan_deadline, context);
  const std::vector<PlanResult>& results = batch.results;
  const std::vector<char>& done = batch.done;
  const std::vector<char>& cut = batch.cut;
  const bool cancelled = batch.cancelled;

  uint64_t candidates = 0;
  for (const PlanResult& r : results) candidates += r.stats.candidates;
  stats_.AddCandidates(candidates);
  if (deadline.passed()) {
    return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                        "deadline" + DeadlineSource(deadline) + " reached while planning the batch");
  }
  if (cancelled || context->IsCancelled()) {
    return Cancelled(deadline, "reached while planning the batch");
  }
  for (size_t i = 0; i < n; ++i) {
    if (!done[i]) {
      const size_t solved = static_cast<size_t>(std::count(done.begin(), done.end(), 1));
      return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                          "deadline" + DeadlineSource(deadline) + " reached with " +
                              std::to_string(solved) + " of " +
                              std::to_string(n) + " problems solved (problems[" +
                              std::to_string(i) + "] was not started)");
    }
    if (CountOnlyWasCut(problems[i], results[i], cut[i])) {
      return CountOnlyCutShort(problems[i], results[i], "problems[" + std::to_string(i) + "].",
                               DeadlineSource(deadline));
    }
  }
  for (size_t i = 0; i < n; ++i) {
    const v1::PlanRequest& problem = request->problems(static_cast<int>(i));
    v1::PlanResponse* out = response->add_results();
    PlanResultToProto(results[i], problem.sample_points(), frames[i], out);
    out->set_frame_id(problem.frame_id());
  }
  return grpc::Status::OK;
}

// ---------- Check ----------

grpc::Status PlannerService::Check(grpc::ServerContext* context, const v1::CheckRequest* request,
                                   v1::CheckResponse* response) {
  const auto start = SteadyClock::now();
  return Finished("Check", start, Guarded("Check", context, [&] {
                    return CheckImpl(context, DeadlineOf(context), request, response);
                  }));
}

grpc::Status PlannerService::CheckImpl(grpc::ServerContext* context, const CallDeadline& deadline,
                                       const v1::CheckRequest* request,
                                       v1::CheckResponse* response) {
  uint64_t generated = 0;
  for (const v1::CheckItem& item : request->items()) generated += item.has_generated();
  if (grpc::Status s = CheckReplySize(
          CheckReplyBytesBound(static_cast<uint64_t>(request->items_size()), generated),
          Count(request->items_size()) + " items, " + Count(generated) + " generated");
      !s.ok()) {
    return s;
  }
  // Validation (meshes, images, items) runs in the call's slot, as for Plan.
  AdmissionSlots slots(&admission_);
  if (grpc::Status s = Admit(context, deadline, &slots); !s.ok()) return s;
  // Asked between validated items and before every checked item: the deadline (a clock read), and
  // cancellation at most every 100 us (IsCancelled costs ~10 us). Called by one thread of the team
  // at a time (the kernel serialises it), not always this one.
  const std::function<bool()> stop = ValidationStop(context, deadline);
  CheckProblem problem;
  ReplyFrame frame;
  const Status valid = CheckProblemFromProto(*request, options_.limits, &problem, &frame, &stop);
  if (!valid.ok()) return Stopped("Check", context, deadline, valid);
  problem.use_scalar_path = options_.use_scalar_path;
  // A depth scene's fast checker runs on the calling thread (CheckProblem::threads): a team helps
  // it only with the ground truth.
  const bool team_helps = !problem.depth || problem.options.ground_truth;
  problem.threads = static_cast<int>(TakeTeam(
      static_cast<uint32_t>(problem.threads),
      team_helps ? static_cast<uint32_t>(problem.trajectories.size()) : 1, &slots));
  std::vector<TrajectoryCheck> results;
  const Status status = CheckTrajectories(problem, &results, stop);
  // The deadline first: a call past its own deadline is also cancelled in gRPC's eyes. Items all
  // checked just after the server's bound are still answered.
  if (deadline.passed() && (!status.ok() || !deadline.server_bound)) {
    return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                        "deadline" + DeadlineSource(deadline) +
                            " reached before every item was checked" +
                            (status.ok() ? "" : " (" + status.message() + ")"));
  }
  if (context->IsCancelled()) return Cancelled(deadline, "reached before every item was checked");
  if (!status.ok()) {
    if (status.code() == Status::Code::kAborted) {
      return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                          "deadline reached before every item was checked (" + status.message() + ")");
    }
    spdlog::error("Check from {}: {}", context->peer(), status.message());
    return ToGrpc(status);
  }
  CheckResultsToProto(*request, problem, frame, results, response);
  return grpc::Status::OK;
}

namespace {

// A PlanStream frame, validated, waiting to be planned.
struct StreamFrame {
  PlanProblem problem;
  ReplyFrame reply_frame;
  uint64_t frame_id = 0;
  uint32_t sample_points = 0;
};

// What a PlanStream session's reader thread and its planning loop share.
struct StreamShared {
  std::mutex mutex;
  std::condition_variable changed;
  std::optional<StreamFrame> pending;
  uint64_t dropped = 0;  // since the last reply
  bool ended = false;
  // Set when the session ends while its client still sends: the reader stops after the frame
  // it is reading, so the session's status is sent rather than a cancellation.
  bool stop_reading = false;
  std::optional<grpc::Status> error;
  // The last frame's arrival, the last reply or the session's start: idle time is measured
  // from the latest.
  SteadyClock::time_point last_activity = SteadyClock::now();
};

// How long a PlanStream session ending on shutdown waits for its client's next frame (a
// camera-rate client sends one every few tens of ms) before it cancels the stream to stop reading.
constexpr std::chrono::milliseconds kStopReadingGrace{1000};

// Takes the pending frame into `*frame` and the count of frames it replaced into `*dropped`,
// waiting while none is pending. False when none will come: reading ended, a frame was invalid,
// the server is stopping, or the session was idle for `idle_timeout` (then `*idle` is set).
bool NextFrame(StreamShared* shared, SteadyClock::duration idle_timeout,
               const std::atomic<bool>& stopping, StreamFrame* frame, uint64_t* dropped,
               bool* idle) {
  std::unique_lock<std::mutex> lock(shared->mutex);
  // Woken by a frame or the end of reading; every 50 ms to notice a server shutdown or a
  // session idle for longer than --stream-idle-timeout-ms (its slot goes back to other calls).
  while (!shared->pending && !shared->ended && !shared->error && !stopping) {
    if (SteadyClock::now() - shared->last_activity >= idle_timeout) {
      *idle = true;
      break;
    }
    shared->changed.wait_for(lock, std::chrono::milliseconds(50));
  }
  if (!shared->pending) return false;  // ended, an invalid frame, idle, or shutting down
  *frame = std::move(*shared->pending);
  shared->pending.reset();
  *dropped = shared->dropped;
  shared->dropped = 0;
  return true;
}

// A found trajectory becomes the session's fallback; a reply without one carries the last
// fallback, marked as such.
void KeepOrUseFallback(bool found, uint64_t frame_id, std::optional<v1::Trajectory>* fallback,
                       uint64_t* fallback_frame_id, v1::PlanResponse* response) {
  if (found) {
    *fallback = response->trajectory();
    *fallback_frame_id = frame_id;
  } else if (*fallback) {
    *response->mutable_trajectory() = **fallback;
    response->set_fallback(true);
    response->set_fallback_frame_id(*fallback_frame_id);
  }
}

// How a session that saw no invalid frame ends: idle, the server stopping, cancelled, the
// client gone, or OK.
grpc::Status SessionEnd(bool idle, bool stopping, bool write_failed, grpc::ServerContext* context,
                        uint32_t idle_timeout_ms, LogLimit* log) {
  if (idle) {
    // The client sees CANCELLED (a client that neither sends nor half-closes can only be stopped
    // by cancelling its stream); the log and the statistics keep the reason.
    std::string note;
    if (log->Allow(&note)) {
      spdlog::warn(
          "PlanStream from {}: no frame for {} ms (--stream-idle-timeout-ms): session ended{}",
          context->peer(), idle_timeout_ms, note);
    }
    return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                        "no frame for " + std::to_string(idle_timeout_ms) +
                            " ms (--stream-idle-timeout-ms): session ended");
  }
  if (stopping) {
    return grpc::Status(grpc::StatusCode::UNAVAILABLE, "server shutting down: session ended");
  }
  if (context->IsCancelled()) {
    return grpc::Status(grpc::StatusCode::CANCELLED, "stream cancelled");
  }
  if (write_failed) return grpc::Status(grpc::StatusCode::UNAVAILABLE, "the client went away");
  return grpc::Status::OK;
}

}  // namespace

// ---------- PlanStream ----------

grpc::Status PlannerService::PlanStream(
    grpc::ServerContext* context,
    grpc::ServerReaderWriter<v1::PlanResponse, v1::PlanRequest>* stream) {
  return PlanStreamOn(context, stream);
}

grpc::Status PlannerService::PlanStreamOn(grpc::ServerContext* context, PlanStreamRw* stream,
                                          const std::function<grpc::Status()>& refusal) {
  const auto start = SteadyClock::now();
  grpc::Status status =
      Guarded("PlanStream", context, [&] { return PlanStreamImpl(context, stream); });
  if (refusal) {
    if (grpc::Status refused = refusal(); !refused.ok()) status = refused;
  }
  return Finished("PlanStream", start, status);
}

grpc::Status PlannerService::PlanStreamImpl(grpc::ServerContext* context, PlanStreamRw* stream) {
  // A session holds a planning slot while it has a frame to plan: taken when a frame is pending
  // (waiting in the queue like any call; while the queue is full it keeps trying), kept while
  // frames keep coming (a camera-rate stream takes it once), given back when a reply leaves no
  // frame pending. A session that sends nothing holds no slot.
  CallDeadline session_deadline;  // the stream's own; --max-call-ms does not apply to sessions
  session_deadline.at = context->deadline();
  AdmissionSlots slots(&admission_);

  // The reader thread validates each frame as it arrives and keeps only the newest pending one
  // (latest frame wins); frames it replaces are counted and reported in the next reply. An
  // invalid frame ends the reading, and the session ends with its error once the frame being
  // planned is answered.
  StreamShared shared;
  std::thread reader([&] {
    v1::PlanRequest request;
    uint64_t index = 0;
    while (stream->Read(&request)) {
      {
        std::lock_guard<std::mutex> lock(shared.mutex);
        if (shared.stop_reading) break;  // the session is ending: this frame is not planned
      }
      StreamFrame frame;
      const Status valid =
          ProblemFromProto(request, &frame.problem, &frame.reply_frame);
      if (!valid.ok()) {
        std::lock_guard<std::mutex> lock(shared.mutex);
        shared.error = Rejected(
            "PlanStream", context,
            Status(valid.code(), "frame " + std::to_string(index) + " (frame_id " +
                                     std::to_string(request.frame_id()) + "): " + valid.message()));
        break;
      }
      frame.frame_id = request.frame_id();
      frame.sample_points = request.sample_points();
      ++index;
      std::lock_guard<std::mutex> lock(shared.mutex);
      shared.last_activity = SteadyClock::now();
      if (shared.pending) ++shared.dropped;
      shared.pending = std::move(frame);
      shared.changed.notify_all();
    }
    std::lock_guard<std::mutex> lock(shared.mutex);
    shared.ended = true;
    shared.changed.notify_all();
  });

  std::optional<v1::Trajectory> fallback;
  uint64_t fallback_frame_id = 0;
  bool write_failed = false;
  bool idle = false;
  const auto idle_timeout = std::chrono::duration_cast<SteadyClock::duration>(
      std::chrono::milliseconds(options_.stream_idle_timeout_ms));
  for (;;) {
    StreamFrame frame;
    uint64_t dropped = 0;
    if (!NextFrame(&shared, idle_timeout, stopping_, &frame, &dropped, &idle)) break;
    stats_.AddFramesDropped(dropped);
    if (slots.count() == 0 && !AcquireStreamSlot(context, session_deadline, &slots)) break;
    TimePoint plan_deadline;
    if (!PlanDeadline(session_deadline, &plan_deadline).ok()) break;  // the call's deadline is over
    bool cut_short = false;
    frame.problem.threads = 1;  // the session holds one slot while it plans
    const PlanResult result = SolveUntil(frame.problem, plan_deadline,
                                         [context] { return context->IsCancelled(); }, &cut_short);
    stats_.AddCandidates(result.stats.candidates);
    if (context->IsCancelled()) break;
    v1::PlanResponse response;
    PlanResultToProto(result, frame.sample_points, frame.reply_frame, &response);
    response.set_frame_id(frame.frame_id);
    response.set_frames_dropped(dropped);
    KeepOrUseFallback(result.found, frame.frame_id, &fallback, &fallback_frame_id, &response);
    if (!stream->Write(response)) {
      write_failed = true;
      break;
    }
    {
      std::lock_guard<std::mutex> lock(shared.mutex);
      shared.last_activity = SteadyClock::now();
      if (!shared.pending) slots.ReleaseAll();
    }
    if (stopping_) break;
  }
  // The reader must be done with the stream before the handler returns. It is, once the client
  // half-closes or the call ends. On shutdown a client still sending frames lets it stop after
  // its next frame (within kStopReadingGrace), so the client gets the session's UNAVAILABLE; a
  // reader still waiting then (a client that sends nothing), or after an idle timeout or a failed
  // write, is stopped by cancelling the stream, which is all the client then sees.
  {
    std::unique_lock<std::mutex> lock(shared.mutex);
    shared.stop_reading = true;
    const auto reader_done = [&] { return shared.ended || shared.error.has_value(); };
    const bool wait = stopping_ && !idle && !write_failed && !context->IsCancelled();
    if (!(wait && shared.changed.wait_for(lock, kStopReadingGrace, reader_done)) &&
        !reader_done()) {
      context->TryCancel();
    }
  }
  reader.join();
  if (shared.error) return *shared.error;
  return SessionEnd(idle, stopping_, write_failed, context, options_.stream_idle_timeout_ms,
                    &rejected_log_);
}

// ---------- info and statistics ----------

grpc::Status PlannerService::GetServerInfo(grpc::ServerContext*, const v1::GetServerInfoRequest*,
                                           v1::ServerInfo* response) {
  const auto start = SteadyClock::now();
  response->set_version(RAPIDPLAN_VERSION);
  response->set_simd_target(ServedSimdTarget(options_.use_scalar_path));
  response->set_threads(options_.threads);
  v1::ServerLimits* limits = response->mutable_limits();
  limits->set_max_message_bytes(options_.max_message_bytes);
  limits->set_max_obstacles(options_.limits.max_obstacles);
  limits->set_max_budget_ms(options_.limits.max_budget_ms);
  limits->set_max_check_items(options_.limits.max_check_items);
  limits->set_max_image_pixels(static_cast<uint32_t>(options_.limits.max_image_pixels));
  limits->set_max_batch_problems(options_.max_batch_problems);
  limits->set_max_queued_calls(options_.max_queued_calls);
  limits->set_max_reply_bytes(options_.max_reply_bytes);
  limits->set_max_call_ms(options_.max_call_ms);
  limits->set_max_batch_sample_points(options_.max_batch_sample_points);
  limits->set_max_batch_pixels(options_.max_batch_pixels);
  limits->set_max_batch_obstacles(options_.max_batch_obstacles);
  limits->set_stream_idle_timeout_ms(options_.stream_idle_timeout_ms);
  limits->set_max_call_memory_bytes(options_.max_call_memory_bytes);
  limits->set_max_server_memory_bytes(options_.max_server_memory_bytes);
  limits->set_max_connections(options_.max_connections);
  return Finished("GetServerInfo", start, grpc::Status::OK);
}

grpc::Status PlannerService::GetStats(grpc::ServerContext*, const v1::GetStatsRequest*,
                                      v1::ServerStats* response) {
  // This call itself is counted after the snapshot, so the numbers are the calls before it.
  const auto start = SteadyClock::now();
  stats_.ToProto(Gauges(), response);
  return Finished("GetStats", start, grpc::Status::OK);
}

}  // namespace rapidplan
