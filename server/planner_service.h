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
#include "server/log_limit.h"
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
  // A PlanStream session that receives no frame for this long (from its start or its last frame)
  // ends and frees its slot: a stream that never sends would hold it forever.
  uint32_t stream_idle_timeout_ms = 10000;
  // Longest a Plan, PlanBatch or Check call may take, queueing included, whatever its own deadline
  // (none is one too): the earlier of the two ends it with DEADLINE_EXCEEDED. 0: no server bound.
  uint32_t max_call_ms = 120000;
  // Replies are estimated from the request before any work (ReplyBytesBound): a call whose reply
  // could exceed this is refused with RESOURCE_EXHAUSTED. gRPC's own send limit is set to it too.
  uint64_t max_reply_bytes = 64u << 20;
  // Per PlanBatch call, summed over its problems and checked before any problem is built.
  uint64_t max_batch_sample_points = 1000000;
  uint64_t max_batch_pixels = uint64_t{1} << 24;  // depth images' width x height
  uint64_t max_batch_obstacles = uint64_t{1} << 18;
  // Memory for parsing requests, a call's bound and all calls' at once: enforced before the
  // service sees a request (server/request_budget.h, set up by server/main.cc), reported here.
  uint64_t max_call_memory_bytes = uint64_t{256} << 20;
  uint64_t max_server_memory_bytes = uint64_t{512} << 20;
  // The listener's cap on open connections (server/capped_listener.h), reported only; 0: none
  // (TLS, unix: and --max-connections 0 listen through gRPC's own listener).
  uint32_t max_connections = 0;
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
  // PlanStream and LabelStream over any reader-writer: the server reads their messages through
  // one that bounds each before parsing it (server/request_budget.h).
  using PlanStreamRw = grpc::ServerReaderWriterInterface<v1::PlanResponse, v1::PlanRequest>;
  using LabelStreamRw = grpc::ServerReaderWriterInterface<v1::LabelChunkResult, v1::LabelChunk>;
  // `refusal`, when given: why the reader refused a message (OK when it did not), the status the
  // stream ends with and is counted with.
  grpc::Status PlanStreamOn(grpc::ServerContext* context, PlanStreamRw* stream,
                            const std::function<grpc::Status()>& refusal = {});
  grpc::Status LabelStreamOn(grpc::ServerContext* context, LabelStreamRw* stream,
                             const std::function<grpc::Status()>& refusal = {});
  // Counts a call refused before its handler ran (server/request_budget.h) in the statistics.
  void CountRefused(const char* rpc, const grpc::Status& status, double ms) {
    stats_.RecordCall(rpc, StatusCodeName(status.error_code()), ms);
  }

  // The Prometheus exposition text (for the metrics HTTP endpoint).
  std::string PrometheusText() const;

  // Called before grpc::Server::Shutdown: PlanStream sessions end after the frame they are
  // planning (UNAVAILABLE), rather than keeping the shutdown waiting for their clients.
  void BeginShutdown() { stopping_ = true; }

 private:
  using TimePoint = std::chrono::system_clock::time_point;

  // When a call must end: the earlier of its own deadline and --max-call-ms after it arrived.
  struct CallDeadline {
    TimePoint at = TimePoint::max();
    bool server_bound = false;  // --max-call-ms is the earlier one
    bool has() const { return at != TimePoint::max(); }
    bool passed() const { return has() && std::chrono::system_clock::now() >= at; }
    // gRPC cancels a call at its deadline a few ms before `at` says (6 ms measured for a 1 s
    // deadline: the grpc-timeout header's rounding), so a cancellation within this of `at` is
    // the deadline's.
    static constexpr std::chrono::milliseconds kCancelSlack{50};
    bool near() const { return has() && std::chrono::system_clock::now() + kCancelSlack >= at; }
  };
  CallDeadline DeadlineOf(const grpc::ServerContext* context) const;
  // A cancelled call's status: DEADLINE_EXCEEDED when its deadline is near (CallDeadline::near;
  // `what` says where), else CANCELLED "call cancelled" + `where`.
  grpc::Status Cancelled(const CallDeadline& deadline, const std::string& what,
                         const std::string& where = "") const;
  // " (--max-call-ms N)" when the server's bound is the one in force, else "".
  std::string DeadlineSource(const CallDeadline& deadline) const;

  grpc::Status PlanImpl(grpc::ServerContext* context, const CallDeadline& deadline,
                        const v1::PlanRequest* request, v1::PlanResponse* response);
  grpc::Status PlanBatchImpl(grpc::ServerContext* context, const CallDeadline& deadline,
                             const v1::PlanBatchRequest* request, v1::PlanBatchResponse* response);
  // PlanBatch's bounds on the whole call, checked before any problem is built or any image
  // decoded: the problem count, sample points, pixels, obstacles and the reply's size.
  grpc::Status CheckBatchSize(grpc::ServerContext* context, const v1::PlanBatchRequest* request);
  grpc::Status CheckImpl(grpc::ServerContext* context, const CallDeadline& deadline,
                         const v1::CheckRequest* request, v1::CheckResponse* response);
  // A reply that could exceed --max-reply-bytes: RESOURCE_EXHAUSTED naming the estimate.
  grpc::Status CheckReplySize(uint64_t bound, const std::string& what) const;
  grpc::Status PlanStreamImpl(grpc::ServerContext* context, PlanStreamRw* stream);
  grpc::Status LabelImpl(grpc::ServerContext* context, const v1::LabelRequest* request,
                         v1::LabelResponse* response);
  // CheckReplySize for a Label reply or chunk result of `rows` rows with the columns `setup`
  // asks for (the message built only for a refusal).
  grpc::Status LabelReplySize(uint64_t rows, const v1::LabelSetup& setup) const;
  grpc::Status LabelStreamImpl(grpc::ServerContext* context, LabelStreamRw* stream);
  // Labels `problem` (setup and rows decoded) with its team, the results as columns;
  // `where()` prefixes the errors ("chunk 3: "); `results` is scratch a stream keeps between
  // chunks.
  grpc::Status LabelProblem(grpc::ServerContext* context, CheckProblem* problem,
                            PreparedCheck* prepared, bool item_timings,
                            const std::function<std::string()>& where,
                            std::vector<TrajectoryCheck>* results, v1::LabelColumns* out,
                            v1::LabelTimings* timings);

  // PlanProblemFromProto, then the service's choice of kernels.
  Status ProblemFromProto(const v1::PlanRequest& request, PlanProblem* problem,
                          ReplyFrame* reply_frame, const std::function<bool()>* stop = nullptr) const;
  // True once `deadline` passed or the call is cancelled (IsCancelled at most every 100 us); not
  // thread-safe: one caller at a time.
  std::function<bool()> ValidationStop(grpc::ServerContext* context,
                                       const CallDeadline& deadline) const;
  // A validation failure: kAborted (a stop) answers DEADLINE_EXCEEDED or CANCELLED naming where
  // it stopped; others are Rejected.
  grpc::Status Stopped(const char* rpc, grpc::ServerContext* context, const CallDeadline& deadline,
                       const Status& status);
  // Runs a call; std::bad_alloc becomes RESOURCE_EXHAUSTED rather than ending the process.
  grpc::Status Guarded(const char* rpc, grpc::ServerContext* context,
                       const std::function<grpc::Status()>& call);
  // Waits for one planning slot (the call's queue place); a status other than OK when refused.
  grpc::Status Admit(grpc::ServerContext* context, const CallDeadline& deadline,
                     AdmissionSlots* slots);
  // A PlanStream session's slot for its pending frame: waits in the queue (retrying every 10 ms
  // while it is full) until admitted, the stream's deadline, cancellation or shutdown (false).
  bool AcquireStreamSlot(grpc::ServerContext* context, const CallDeadline& deadline,
                         AdmissionSlots* slots);
  // Widens an admitted call's team to `requested` threads (0: default_request_threads), at most
  // `useful`, with the slots that are free right now (never waiting, never jumping the queue), so
  // planning threads never exceed --threads. Returns the team: slots->count().
  uint32_t TakeTeam(uint32_t requested, uint32_t useful, AdmissionSlots* slots);
  // The time planning must end by: `deadline` minus the reply margin (max() without a deadline).
  // DEADLINE_EXCEEDED when that leaves no time.
  grpc::Status PlanDeadline(const CallDeadline& deadline, TimePoint* plan_deadline) const;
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
  LogLimit rejected_log_{20};  // lines a second for rejected requests
};

// Maps a rapidplan status to the gRPC one.
grpc::Status ToGrpc(const Status& status);

// Upper bounds on the serialised size of replies, from what the request asks for: a PlanResponse
// with `sample_points` samples, and a CheckResponse for `items` results of which `generated` echo
// a trajectory.
uint64_t PlanReplyBytesBound(uint64_t sample_points);
uint64_t CheckReplyBytesBound(uint64_t items, uint64_t generated);
// A LabelResponse's or LabelChunkResult's for `rows` rows: the columns asked for (the ground
// truth's, the item timings) at their bytes a row, plus a fixed part.
uint64_t LabelReplyBytesBound(uint64_t rows, bool ground_truth, bool item_timings);

// Plans one validated problem on the calling thread until its budget, `plan_deadline` or
// `stop()`; `cut_short` is set when the deadline or stop() ended it. The budget's time is cut to
// what the deadline leaves. Shared by Plan, PlanBatch and PlanStream.
PlanResult SolveUntil(PlanProblem problem, std::chrono::system_clock::time_point plan_deadline,
                      const std::function<bool()>& stop, bool* cut_short);

}  // namespace rapidplan
