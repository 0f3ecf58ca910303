// The gRPC service rapidplan.v1.Planner: validates each request (server/wire.h), runs the kernels,
// converts back. It holds no math. Planning work runs in at most `threads` planning slots
// (server/admission.h); up to `max_queued_calls` further calls wait for one within their
// deadline, and any beyond that are refused at once with RESOURCE_EXHAUSTED. Every finished call
// is counted in the statistics (server/stats.h).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <string>

#include "rapidplan/v1/planner.grpc.pb.h"
#include "server/admission.h"
#include "server/stats.h"
#include "server/wire.h"

namespace rapidplan {

struct ServiceOptions {
  uint32_t threads = 1;            // planning slots: calls (or batch workers) that run at once
  uint32_t max_queued_calls = 4;   // calls that may wait for a slot; beyond: RESOURCE_EXHAUSTED
  uint32_t max_batch_problems = 1024;
  uint64_t max_message_bytes = 64u << 20;
  WireLimits limits;
  // Every problem runs the scalar reference kernels (PlanProblem::use_scalar_path) instead of the
  // batched SIMD ones (--scalar-path): same answers, for comparison and as a way out.
  bool use_scalar_path = false;
  // The team of a Plan (convex scene) or Check call whose request says threads = 0. One: a call
  // that did not ask for more must not take every free slot from the callers that come after it.
  uint32_t default_request_threads = 1;
  // Taken off the time a call's deadline leaves before planning: a fixed part for serialising and
  // sending the reply, and a fraction for the stragglers (the last block of candidates, a busy
  // core).
  double reply_margin_ms = 2.0;
  double reply_margin_fraction = 0.05;
};

class PlannerService final : public v1::Planner::Service {
 public:
  explicit PlannerService(const ServiceOptions& options);

  grpc::Status Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                    v1::PlanResponse* response) override;
  grpc::Status PlanBatch(grpc::ServerContext* context, const v1::PlanBatchRequest* request,
                         v1::PlanBatchResponse* response) override;
  grpc::Status Check(grpc::ServerContext* context, const v1::CheckRequest* request,
                     v1::CheckResponse* response) override;
  grpc::Status PlanStream(
      grpc::ServerContext* context,
      grpc::ServerReaderWriter<v1::PlanResponse, v1::PlanRequest>* stream) override;
  grpc::Status GetServerInfo(grpc::ServerContext* context, const v1::GetServerInfoRequest* request,
                             v1::ServerInfo* response) override;
  grpc::Status GetStats(grpc::ServerContext* context, const v1::GetStatsRequest* request,
                        v1::ServerStats* response) override;
  // Columnar Check (server/label_service.cc).
  grpc::Status Label(grpc::ServerContext* context, const v1::LabelRequest* request,
                     v1::LabelResponse* response) override;
  grpc::Status LabelStream(
      grpc::ServerContext* context,
      grpc::ServerReaderWriter<v1::LabelChunkResult, v1::LabelChunk>* stream) override;

  // The Prometheus exposition text (for the metrics HTTP endpoint).
  std::string PrometheusText() const;

  // Called before grpc::Server::Shutdown: PlanStream sessions end after the frame they are
  // planning (UNAVAILABLE), rather than keeping the shutdown waiting for their clients.
  void BeginShutdown() { stopping_ = true; }

 private:
  using TimePoint = std::chrono::system_clock::time_point;

  grpc::Status PlanImpl(grpc::ServerContext* context, const v1::PlanRequest* request,
                        v1::PlanResponse* response);
  grpc::Status PlanBatchImpl(grpc::ServerContext* context, const v1::PlanBatchRequest* request,
                             v1::PlanBatchResponse* response);
  grpc::Status CheckImpl(grpc::ServerContext* context, const v1::CheckRequest* request,
                         v1::CheckResponse* response);
  grpc::Status PlanStreamImpl(grpc::ServerContext* context,
                              grpc::ServerReaderWriter<v1::PlanResponse, v1::PlanRequest>* stream);
  grpc::Status LabelImpl(grpc::ServerContext* context, const v1::LabelRequest* request,
                         v1::LabelResponse* response);
  grpc::Status LabelStreamImpl(
      grpc::ServerContext* context,
      grpc::ServerReaderWriter<v1::LabelChunkResult, v1::LabelChunk>* stream);
  // Labels `problem` (setup and rows decoded) with a team of `team` threads, the results as
  // columns; `where` prefixes the errors ("chunk 3: ").
  grpc::Status LabelProblem(grpc::ServerContext* context, CheckProblem* problem,
                            PreparedCheck* prepared, bool item_timings, const std::string& where,
                            v1::LabelColumns* out, v1::LabelTimings* timings);

  // PlanProblemFromProto, then the service's choice of kernels.
  Status ProblemFromProto(const v1::PlanRequest& request, PlanProblem* problem,
                          ReplyFrame* reply_frame) const;
  // Waits for one planning slot (the call's queue place); a status other than OK when refused.
  grpc::Status Admit(grpc::ServerContext* context, AdmissionSlots* slots);
  // Widens an admitted call's team to `requested` threads (0: default_request_threads), at most
  // `useful`, with the slots that are free right now (never waiting, never jumping the queue), so
  // planning threads never exceed --threads. Returns the team: slots->count().
  uint32_t TakeTeam(uint32_t requested, uint32_t useful, AdmissionSlots* slots);
  // The time planning must end by: the call's deadline minus the reply margin (max() without a
  // deadline). DEADLINE_EXCEEDED when that leaves no time.
  grpc::Status PlanDeadline(grpc::ServerContext* context, TimePoint* plan_deadline) const;
  // A request that failed validation: logged, and answered with its status.
  grpc::Status Rejected(const char* rpc, grpc::ServerContext* context, const Status& status);
  // Counts a finished call.
  grpc::Status Finished(const char* rpc, std::chrono::steady_clock::time_point start,
                        grpc::Status status);
  ServerStatistics::Gauges Gauges() const;

  const ServiceOptions options_;
  Admission admission_;
  ServerStatistics stats_;
  std::atomic<bool> stopping_{false};
};

// Maps a rapidplan status to the gRPC one.
grpc::Status ToGrpc(const Status& status);

// Plans one validated problem on the calling thread until its budget, `plan_deadline` or
// `stop()`; `cut_short` is set when the deadline or stop() ended it. The budget's time is cut to
// what the deadline leaves. Shared by Plan, PlanBatch and PlanStream.
PlanResult SolveUntil(PlanProblem problem, std::chrono::system_clock::time_point plan_deadline,
                      const std::function<bool()>& stop, bool* cut_short);

}  // namespace rapidplan
