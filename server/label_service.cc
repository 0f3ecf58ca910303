// Label and LabelStream: Check with the trajectories as packed rows and the answers as packed
// columns (server/wire.h converts; kernels/check_trajectories labels, exactly as for Check).
//
// LabelStream reads one chunk, labels it and writes its result before it reads the next, so the
// server holds one chunk at a time whatever the client sends (gRPC flow control holds back the
// rest). The setup (scene, limits, options) comes with the first chunk; a convex scene's ground
// truth and the fast checker's index are built once for the stream (a depth image is decoded once;
// its own space, pyramids and ground truth follow each chunk's trajectories, as Check's do). The stream holds
// one planning slot for its life and widens each chunk's team with the slots free at the time.
//
// As Check, a call (a chunk) is first judged by its byte lengths alone: the row kind, whole rows,
// the row count, the reply's size (LabelReplyBytesBound against --max-reply-bytes); a Label call
// then takes its slot, and only then is the setup (a depth image) and every row decoded.
#include <algorithm>
#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "server/planner_service.h"

namespace rapidplan {
namespace {

using SystemClock = std::chrono::system_clock;
using SteadyClock = std::chrono::steady_clock;

double MillisecondsSince(SteadyClock::time_point start) {
  return std::chrono::duration<double, std::milli>(SteadyClock::now() - start).count();
}

std::string Count(uint64_t n) { return std::to_string(n); }

Status Prefixed(const std::string& where, const Status& status) {
  return Status(status.code(), where + status.message());
}

}  // namespace

grpc::Status PlannerService::LabelProblem(grpc::ServerContext* context, CheckProblem* problem,
                                          PreparedCheck* prepared, bool item_timings,
                                          const std::function<std::string()>& where,
                                          std::vector<TrajectoryCheck>* results_scratch,
                                          v1::LabelColumns* out, v1::LabelTimings* timings) {
  problem->use_scalar_path = options_.use_scalar_path;
  const bool has_deadline = context->deadline() != SystemClock::time_point::max();
  // As Check: the deadline, and cancellation at most every 100 us.
  auto next_cancel_poll = SteadyClock::now();
  std::vector<TrajectoryCheck>& results = *results_scratch;
  const auto check_start = SteadyClock::now();
  const Status status = CheckTrajectories(*problem, &results, [&] {
    if (has_deadline && SystemClock::now() >= context->deadline()) return true;
    const auto now = SteadyClock::now();
    if (now < next_cancel_poll) return false;
    next_cancel_poll = now + std::chrono::microseconds(100);
    return context->IsCancelled();
  }, prepared);
  timings->set_check_ms(MillisecondsSince(check_start));
  if (context->IsCancelled()) {
    CallDeadline deadline;
    deadline.at = context->deadline();
    return Cancelled(deadline, "reached before every trajectory was checked", "");
  }
  if (!status.ok()) {
    if (status.code() == Status::Code::kAborted) {
      return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                          where() + "deadline reached before every trajectory was checked (" +
                              status.message() + ")");
    }
    return ToGrpc(Prefixed(where(), status));
  }
  const auto encode_start = SteadyClock::now();
  double fast_us = 0, feasibility_us = 0;
  for (const TrajectoryCheck& r : results) {
    fast_us += r.fast_us;
    feasibility_us += r.feasibility_us;
  }
  timings->set_fast_ms(fast_us / 1000.0);
  timings->set_feasibility_ms(feasibility_us / 1000.0);
  LabelResultsToProto(*problem, results, item_timings, out);
  timings->set_encode_ms(MillisecondsSince(encode_start));
  return grpc::Status::OK;
}

uint64_t LabelReplyBytesBound(uint64_t rows, bool ground_truth, bool item_timings) {
  // feasibility, fast, bounds: a byte each; the ground truth's label and query-limit flag a byte
  // each, clearance and first contact time 8; fast_us 8, ground_truth_us 8. Each bytes field's
  // tag and length, the count, the timings and a chunk's index fit in the fixed part.
  // A depth scene's diagnostics and pixel summary stay under 4096 (as a CheckResponse's).
  constexpr uint64_t kFixedBytes = 512 + 4096;
  const uint64_t per_row =
      3 + (ground_truth ? 18 : 0) + (item_timings ? (ground_truth ? 16 : 8) : 0);
  return kFixedBytes + per_row * rows;
}

grpc::Status PlannerService::LabelReplySize(uint64_t rows, const v1::LabelSetup& setup) const {
  const uint64_t bound = LabelReplyBytesBound(rows, setup.ground_truth(), setup.item_timings());
  if (bound <= options_.max_reply_bytes) return grpc::Status::OK;
  return CheckReplySize(bound, Count(rows) + " rows" +
                                   (setup.ground_truth() ? ", the ground truth's columns" : "") +
                                   (setup.item_timings() ? ", item timings" : ""));
}

// ---------- Label ----------

grpc::Status PlannerService::Label(grpc::ServerContext* context, const v1::LabelRequest* request,
                                   v1::LabelResponse* response) {
  const auto start = SteadyClock::now();
  return Finished("Label", start, LabelImpl(context, request, response));
}

grpc::Status PlannerService::LabelImpl(grpc::ServerContext* context,
                                       const v1::LabelRequest* request,
                                       v1::LabelResponse* response) {
  // As Check: what the byte lengths tell (the row count against the limit, the reply's size)
  // before the call takes a slot, and the decoding (a depth image, the rows) in the slot.
  size_t rows = 0;
  if (Status counted = LabelRowCount(*request, options_.limits, &rows); !counted.ok()) {
    return Rejected("Label", context, counted);
  }
  if (grpc::Status s = LabelReplySize(rows, request->setup()); !s.ok()) return s;
  AdmissionSlots slots(&admission_);
  if (grpc::Status s = Admit(context, DeadlineOf(context), &slots); !s.ok()) return s;
  const auto decode_start = SteadyClock::now();
  CheckProblem problem;
  std::shared_ptr<const DepthImage> image;
  Status valid = LabelSetupFromProto(request->setup(), options_.limits, &problem, &image);
  if (!valid.ok()) return Rejected("Label", context, Prefixed("setup.", valid));
  valid = LabelRowsFromProto(*request, options_.limits, image, &problem);
  if (!valid.ok()) return Rejected("Label", context, valid);
  v1::LabelTimings* timings = response->mutable_timings();
  timings->set_decode_ms(MillisecondsSince(decode_start));
  // As Check: a depth scene's fast checker runs on one thread; a team helps the ground truth.
  const bool team_helps = !problem.depth || problem.options.ground_truth;
  problem.threads = static_cast<int>(TakeTeam(
      static_cast<uint32_t>(problem.threads),
      team_helps ? static_cast<uint32_t>(problem.trajectories.size()) : 1, &slots));
  std::vector<TrajectoryCheck> results;
  const grpc::Status labelled =
      LabelProblem(context, &problem, /*prepared=*/nullptr, request->setup().item_timings(),
                   [] { return std::string(); }, &results, response->mutable_results(), timings);
  if (labelled.ok() && problem.depth) {
    DepthSceneReportToProto(*problem.depth->image, DepthCheckerRadius(problem),
                            response->mutable_diagnostics(), response->mutable_depth_frame());
  }
  return labelled;
}

// ---------- LabelStream ----------

grpc::Status PlannerService::LabelStream(
    grpc::ServerContext* context,
    grpc::ServerReaderWriter<v1::LabelChunkResult, v1::LabelChunk>* stream) {
  return LabelStreamOn(context, stream);
}

grpc::Status PlannerService::LabelStreamOn(grpc::ServerContext* context, LabelStreamRw* stream,
                                           const std::function<grpc::Status()>& refusal) {
  const auto start = SteadyClock::now();
  grpc::Status status = LabelStreamImpl(context, stream);
  if (refusal) {
    if (grpc::Status refused = refusal(); !refused.ok()) status = refused;
  }
  return Finished("LabelStream", start, status);
}

grpc::Status PlannerService::LabelStreamImpl(grpc::ServerContext* context, LabelStreamRw* stream) {
  AdmissionSlots slots(&admission_);
  // A stream is bounded by its own deadline only (--max-call-ms is for one-shot calls).
  CallDeadline stream_deadline;
  stream_deadline.at = context->deadline();
  if (grpc::Status s = Admit(context, stream_deadline, &slots); !s.ok()) return s;
  // Kept from chunk to chunk, so that a chunk like the last one allocates little: the
  // trajectories, the results and the reply's columns. (The budgeted reader of
  // server/request_budget.h parses each chunk afresh and swaps it in.)
  v1::LabelChunk chunk;
  v1::LabelChunkResult result;
  std::vector<TrajectoryCheck> results;
  v1::LabelSetup setup;
  CheckProblem problem;
  std::shared_ptr<const DepthImage> image;  // a depth scene's, before any chunk's own space
  PreparedCheck prepared;
  uint64_t index = 0, first_row = 0;
  int requested_threads = 0;
  double reported_radius = -1;  // a depth scene's checker radius in the last report sent
  const std::function<std::string()> where = [&] {
    return "chunk " + std::to_string(index) + " (stream rows from " + std::to_string(first_row) +
           "): ";
  };
  while (stream->Read(&chunk)) {
    const auto decode_start = SteadyClock::now();
    // The byte lengths first, as for Label (the stream's slot is already held).
    size_t rows = 0;
    if (Status counted = LabelRowCount(chunk, options_.limits, &rows); !counted.ok()) {
      return Rejected("LabelStream", context, Prefixed(where(), counted));
    }
    if (grpc::Status s = LabelReplySize(rows, index == 0 ? chunk.setup() : setup);
        !s.ok()) {
      return grpc::Status(s.error_code(), where() + s.error_message());
    }
    if (index == 0) {
      if (!chunk.has_setup()) {
        return Rejected("LabelStream", context,
                        Status::InvalidArgument(where() + "setup is missing: the first chunk "
                                                        "carries the scene, limits and options"));
      }
      setup = std::move(*chunk.mutable_setup());
      Status valid = LabelSetupFromProto(setup, options_.limits, &problem, &image);
      if (!valid.ok()) return Rejected("LabelStream", context, Prefixed(where() + "setup.", valid));
      requested_threads = problem.threads;
      // A depth scene's image takes each chunk's own space (LabelRowsFromProto), and its ground
      // truth is built from that: per chunk. A convex scene's are the stream's.
      if (!problem.depth) {
        valid = PrepareCheck(problem, &prepared);
        if (!valid.ok()) return Rejected("LabelStream", context, Prefixed(where(), valid));
      }
    } else if (chunk.has_setup()) {
      return Rejected(
          "LabelStream", context,
          Status::InvalidArgument(where() + "setup is set again: a stream labels against the setup "
                                          "of its first chunk; start a new stream for another "
                                          "scene, limits or options"));
    }
    const Status valid =
        LabelRowsFromProto(chunk, setup, options_.limits, image, &problem);
    if (!valid.ok()) return Rejected("LabelStream", context, Prefixed(where(), valid));
    result.Clear();  // keeps the columns' room
    result.set_chunk_index(index);
    result.set_first_row(first_row);
    result.mutable_timings()->set_decode_ms(MillisecondsSince(decode_start));
    // The stream's slot, and for this chunk any that are free now (as TakeTeam, never waiting).
    const bool team_helps = !problem.depth || problem.options.ground_truth;
    const uint32_t requested = requested_threads > 0 ? static_cast<uint32_t>(requested_threads)
                                                     : options_.default_request_threads;
    const uint32_t wanted = std::min(
        {requested, team_helps ? static_cast<uint32_t>(problem.trajectories.size()) : 1u,
         options_.threads});
    AdmissionSlots extra(&admission_);
    if (wanted > 1) extra.Add(admission_.TryAcquireMore(wanted - 1));
    problem.threads = static_cast<int>(1 + extra.count());
    const grpc::Status labelled =
        LabelProblem(context, &problem, problem.depth ? nullptr : &prepared, setup.item_timings(),
                     where, &results, result.mutable_results(), result.mutable_timings());
    if (!labelled.ok()) return labelled;
    if (problem.depth) {  // the image's report, again only when the checker's radius changed
      const double radius = DepthCheckerRadius(problem);
      if (radius != reported_radius) {
        DepthSceneReportToProto(*problem.depth->image, radius, result.mutable_diagnostics(),
                                result.mutable_depth_frame());
        reported_radius = radius;
      }
    }
    first_row += problem.trajectories.size();
    ++index;
    if (!stream->Write(result)) {
      return grpc::Status(grpc::StatusCode::UNAVAILABLE, "the client went away");
    }
    if (stopping_) {
      return grpc::Status(grpc::StatusCode::UNAVAILABLE, "server shutting down: stream ended");
    }
  }
  if (context->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "stream cancelled");
  return grpc::Status::OK;
}

}  // namespace rapidplan
