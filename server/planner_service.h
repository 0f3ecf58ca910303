// The gRPC service rapidplan.v1.Planner: validates each request (server/wire.h), runs the kernels,
// converts back. It holds no math. Planning calls run on gRPC's threads, at most `threads` at a
// time; the others wait for a slot within their deadline.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>

#include "rapidplan/v1/planner.grpc.pb.h"
#include "server/wire.h"

namespace rapidplan {

struct ServiceOptions {
  uint32_t threads = 1;                 // planning calls that run at once
  uint64_t max_message_bytes = 64u << 20;
  WireLimits limits;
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
  grpc::Status Check(grpc::ServerContext* context, const v1::CheckRequest* request,
                     v1::CheckResponse* response) override;
  grpc::Status GetServerInfo(grpc::ServerContext* context, const v1::GetServerInfoRequest* request,
                             v1::ServerInfo* response) override;

 private:
  // One of the `threads` planning slots, held for the life of the object: acquired() is false
  // when the call was cancelled or its deadline passed while it waited.
  class Slot {
   public:
    Slot(PlannerService* service, grpc::ServerContext* context)
        : service_(service), acquired_(service->AcquireSlot(context)) {}
    ~Slot() {
      if (acquired_) service_->ReleaseSlot();
    }
    Slot(const Slot&) = delete;
    Slot& operator=(const Slot&) = delete;
    bool acquired() const { return acquired_; }

   private:
    PlannerService* service_;
    bool acquired_;
  };

  bool AcquireSlot(grpc::ServerContext* context);
  void ReleaseSlot();
  // A request that failed validation: logged, and answered with its status.
  grpc::Status Rejected(const char* rpc, grpc::ServerContext* context, const Status& status);
  grpc::Status SlotTimeout();

  const ServiceOptions options_;
  std::mutex mutex_;
  std::condition_variable slot_freed_;
  uint32_t busy_ = 0;
};

// Maps a rapidplan status to the gRPC one.
grpc::Status ToGrpc(const Status& status);

}  // namespace rapidplan
