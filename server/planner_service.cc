#include "server/planner_service.h"

#include <algorithm>
#include <chrono>

#include <spdlog/spdlog.h>

#include "kernels/planner.h"

namespace rapidplan {
namespace {

using SystemClock = std::chrono::system_clock;

double MillisecondsUntil(SystemClock::time_point t) {
  return std::chrono::duration<double, std::milli>(t - SystemClock::now()).count();
}

bool HasDeadline(const grpc::ServerContext* context) {
  return context->deadline() != SystemClock::time_point::max();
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

PlannerService::PlannerService(const ServiceOptions& options) : options_(options) {}

grpc::Status PlannerService::Rejected(const char* rpc, grpc::ServerContext* context,
                                      const Status& status) {
  spdlog::warn("{} from {}: {}", rpc, context->peer(), status.message());
  return ToGrpc(status);
}

grpc::Status PlannerService::SlotTimeout() {
  return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                      "the deadline passed while the call waited for one of the " +
                          std::to_string(options_.threads) + " planning slots");
}

bool PlannerService::AcquireSlot(grpc::ServerContext* context) {
  std::unique_lock<std::mutex> lock(mutex_);
  while (busy_ >= options_.threads) {
    // Woken by a freed slot, or every 10 ms to notice cancellation and the deadline.
    slot_freed_.wait_for(lock, std::chrono::milliseconds(10));
    if (context->IsCancelled() ||
        (HasDeadline(context) && MillisecondsUntil(context->deadline()) <= 0)) {
      return false;
    }
  }
  ++busy_;
  return true;
}

void PlannerService::ReleaseSlot() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    --busy_;
  }
  slot_freed_.notify_one();
}

grpc::Status PlannerService::Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                                  v1::PlanResponse* response) {
  PlanProblem problem;
  ReplyFrame frame;
  const Status valid = PlanProblemFromProto(*request, options_.limits, &problem, &frame);
  if (!valid.ok()) return Rejected("Plan", context, valid);
  Slot slot(this, context);
  if (!slot.acquired()) return SlotTimeout();

  // The planning budget ends a reply margin before the call's deadline.
  SystemClock::time_point plan_deadline = SystemClock::time_point::max();
  if (HasDeadline(context)) {
    const double until_deadline_ms = MillisecondsUntil(context->deadline());
    const double margin_ms =
        options_.reply_margin_ms + options_.reply_margin_fraction * std::max(0.0, until_deadline_ms);
    const double left_ms = until_deadline_ms - margin_ms;
    if (left_ms <= 0) {
      return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                          "the call's deadline leaves no time to plan (" +
                              std::to_string(until_deadline_ms) + " ms left, reply margin " +
                              std::to_string(margin_ms) + " ms)");
    }
    if (problem.budget.time_ms > 0) problem.budget.time_ms = std::min(problem.budget.time_ms, left_ms);
    plan_deadline = SystemClock::now() + std::chrono::duration_cast<SystemClock::duration>(
                                             std::chrono::duration<double, std::milli>(left_ms));
  }
  bool cut_short = false;
  const PlanResult result = rapidplan::Plan(problem, [&] {
    cut_short = context->IsCancelled() || SystemClock::now() >= plan_deadline;
    return cut_short;
  });
  if (context->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "call cancelled");
  if (cut_short && problem.budget.time_ms == 0 &&
      result.stats.candidates < problem.budget.max_candidates) {
    return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                        "deadline reached after " + std::to_string(result.stats.candidates) +
                            " of budget.max_candidates = " +
                            std::to_string(problem.budget.max_candidates));
  }
  PlanResultToProto(result, request->sample_points(), frame, response);
  response->set_frame_id(request->frame_id());
  return grpc::Status::OK;
}

grpc::Status PlannerService::Check(grpc::ServerContext* context, const v1::CheckRequest* request,
                                   v1::CheckResponse* response) {
  CheckProblem problem;
  ReplyFrame frame;
  const Status valid = CheckProblemFromProto(*request, options_.limits, &problem, &frame);
  if (!valid.ok()) return Rejected("Check", context, valid);
  Slot slot(this, context);
  if (!slot.acquired()) return SlotTimeout();
  const bool has_deadline = HasDeadline(context);
  auto next_cancel_poll = std::chrono::steady_clock::now();
  std::vector<TrajectoryCheck> results;
  const Status status = CheckTrajectories(problem, &results, [&] {
    // Before every item: the deadline (a clock read), and cancellation at most every 100 us
    // (IsCancelled costs ~10 us).
    if (has_deadline && MillisecondsUntil(context->deadline()) <= 0) return true;
    const auto now = std::chrono::steady_clock::now();
    if (now < next_cancel_poll) return false;
    next_cancel_poll = now + std::chrono::microseconds(100);
    return context->IsCancelled();
  });
  if (context->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "call cancelled");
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

grpc::Status PlannerService::GetServerInfo(grpc::ServerContext*, const v1::GetServerInfoRequest*,
                                           v1::ServerInfo* response) {
  response->set_version(RAPIDPLAN_VERSION);
  response->set_simd_target("scalar");
  response->set_threads(options_.threads);
  v1::ServerLimits* limits = response->mutable_limits();
  limits->set_max_message_bytes(options_.max_message_bytes);
  limits->set_max_obstacles(options_.limits.max_obstacles);
  limits->set_max_budget_ms(options_.limits.max_budget_ms);
  limits->set_max_check_items(options_.limits.max_check_items);
  limits->set_max_image_pixels(static_cast<uint32_t>(options_.limits.max_image_pixels));
  return grpc::Status::OK;
}

}  // namespace rapidplan
