// Memory for requests, bounded before they are parsed. gRPC's --max-message-bytes bounds a
// request's bytes, not what protobuf builds from them: an empty Vec3 is 2 bytes on the wire and
// ~70 bytes parsed, so a 60 MB Check of empty mesh vertices would need ~2.2 GB before any handler
// could look at it. Here every request is first walked on the wire (ParseCostModel,
// server/parse_cost.h), which bounds what parsing it costs; a call whose bound exceeds the
// per-call budget, or would take the calls in flight over the per-server budget, is refused with
// RESOURCE_EXHAUSTED naming the limit before anything is parsed. Otherwise the request is parsed
// on a protobuf Arena freed in one piece when the call ends, and its bound stays reserved until
// then. The service's handlers see ordinary messages and need no change; PlanStream-like
// handlers take a grpc::ServerReaderWriterInterface (StreamMethods).
//
//   rapidplan::MemoryBudget budget(per_call_bytes, per_server_bytes);
//   rapidplan::StreamMethods streams;
//   streams.Add<v1::PlanResponse, v1::PlanRequest>(
//       "PlanStream", [&](auto* context, auto* stream, const auto& refusal) {
//         return planner.PlanStreamOn(context, stream, refusal);
//       });
//   std::unique_ptr<grpc::Service> served = rapidplan::BudgetedService(
//       &planner, v1::PlanRequest::descriptor()->file()->FindServiceByName("Planner"), &budget,
//       streams);
//   builder.RegisterService(served.get());  // instead of &planner
//
// See docs/server.md ("Memory") for the cost model and the bound it gives.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>
#include <grpcpp/impl/service_type.h>
#include <grpcpp/server_context.h>
#include <grpcpp/support/byte_buffer.h>
#include <grpcpp/impl/codegen/proto_utils.h>
#include <grpcpp/support/sync_stream.h>

#include "server/parse_cost.h"

namespace rapidplan {

// The per-call and per-server budgets (--max-call-memory-bytes, --max-server-memory-bytes) and
// what the calls in flight hold of the latter.
class MemoryBudget {
 public:
  MemoryBudget(uint64_t per_call, uint64_t per_server) : per_call_(per_call), per_server_(per_server) {}

  uint64_t per_call() const { return per_call_; }
  uint64_t per_server() const { return per_server_; }
  uint64_t in_use() const { return in_use_.load(); }
  // Takes `bytes` when the calls in flight and they fit in the per-server budget.
  bool TryTake(uint64_t bytes);
  void Give(uint64_t bytes) { in_use_ -= bytes; }

 private:
  const uint64_t per_call_;
  const uint64_t per_server_;
  std::atomic<uint64_t> in_use_{0};
};

namespace request_budget_internal {

// Walks `bytes` (message `index` of a stream), checks its bound against the per-call budget and,
// when it exceeds what the stream holds (`*held`), takes the difference from the per-server one;
// then parses it into `message`. The status names the limit a refused message exceeds.
grpc::Status ReadStreamMessage(const ParseCostModel& model, MemoryBudget* budget, uint64_t index,
                               grpc::ByteBuffer* bytes, google::protobuf::Message* message,
                               uint64_t* held);

// A bidirectional stream of W (written) and R (read) over one of serialised messages: each R is
// read as ReadStreamMessage says. A refused message ends the reading (Read returns false) and
// becomes the stream's status (refusal()).
template <class W, class R>
class BudgetedStream final : public grpc::ServerReaderWriterInterface<W, R> {
 public:
  BudgetedStream(grpc::ServerReaderWriter<grpc::ByteBuffer, grpc::ByteBuffer>* raw,
                 const ParseCostModel* model, MemoryBudget* budget)
      : raw_(raw), model_(model), budget_(budget) {}
  ~BudgetedStream() override {
    if (held_ > 0) budget_->Give(held_);
  }
  BudgetedStream(const BudgetedStream&) = delete;
  BudgetedStream& operator=(const BudgetedStream&) = delete;

  void SendInitialMetadata() override { raw_->SendInitialMetadata(); }
  bool NextMessageSize(uint32_t* size) override { return raw_->NextMessageSize(size); }
  bool Read(R* message) override {
    if (!refusal_.ok()) return false;
    grpc::ByteBuffer bytes;
    if (!raw_->Read(&bytes)) return false;
    refusal_ = ReadStreamMessage(*model_, budget_, read_++, &bytes, message, &held_);
    return refusal_.ok();
  }
  bool Write(const W& message, grpc::WriteOptions options) override {
    grpc::ByteBuffer bytes;
    bool own = false;
    if (!grpc::SerializationTraits<W>::Serialize(message, &bytes, &own).ok()) return false;
    return raw_->Write(bytes, options);
  }

  // OK, or why a message was refused. Read it once the handler has returned.
  const grpc::Status& refusal() const { return refusal_; }

 private:
  grpc::ServerReaderWriter<grpc::ByteBuffer, grpc::ByteBuffer>* const raw_;
  const ParseCostModel* const model_;
  MemoryBudget* const budget_;
  uint64_t read_ = 0;
  uint64_t held_ = 0;  // the largest bound of the messages read so far
  grpc::Status refusal_;
};

using RawStreamBody = std::function<grpc::Status(
    grpc::ServerContext*, grpc::ServerReaderWriter<grpc::ByteBuffer, grpc::ByteBuffer>*,
    const ParseCostModel*, MemoryBudget*)>;

}  // namespace request_budget_internal

// The bodies of a service's bidirectional streaming methods, by method name, over any
// reader-writer: BudgetedService reads their messages through a BudgetedStream.
class StreamMethods {
 public:
  // A body gets the stream and its refusal: OK, or why reading ended on a refused message (the
  // status the call ends with, which the body may count).
  template <class W, class R>
  using Body = std::function<grpc::Status(grpc::ServerContext*,
                                          grpc::ServerReaderWriterInterface<W, R>*,
                                          const std::function<grpc::Status()>& refusal)>;

  template <class W, class R>
  void Add(const std::string& method, Body<W, R> body) {
    bodies_[method] = [body](grpc::ServerContext* context,
                             grpc::ServerReaderWriter<grpc::ByteBuffer, grpc::ByteBuffer>* raw,
                             const ParseCostModel* model, MemoryBudget* budget) {
      request_budget_internal::BudgetedStream<W, R> stream(raw, model, budget);
      const grpc::Status status = body(context, &stream, [&stream] { return stream.refusal(); });
      return stream.refusal().ok() ? status : stream.refusal();
    };
  }

 private:
  friend class BudgetedServiceImpl;
  std::map<std::string, request_budget_internal::RawStreamBody> bodies_;
};

// A grpc::Service serving every method of `service`, a generated synchronous service whose
// methods are those of `descriptor` (in order: the descriptor of the proto's service), through
// that service's own handlers: unary requests are walked, checked against `budget` and parsed on an Arena before
// the handler runs; the handler's code is unchanged. A bidirectional streaming method named in
// `streams` runs its body there, each message read through a BudgetedStream; server-streaming
// methods run as they are. A method that reads a stream of requests without a body in `streams`,
// or a body naming no bidirectional streaming method, throws std::logic_error (a wiring mistake:
// its requests would go unbounded). Register the result with the ServerBuilder instead of
// `service`, which must outlive it (as must `budget`). `refused`, when set, is told of each unary
// call refused before its handler (its method's name, the status and the milliseconds the walk
// and parse took), for the statistics.
using RefusedCall = std::function<void(const char* method, const grpc::Status&, double ms)>;
std::unique_ptr<grpc::Service> BudgetedService(grpc::Service* service,
                                               const google::protobuf::ServiceDescriptor* descriptor,
                                               MemoryBudget* budget,
                                               const StreamMethods& streams = StreamMethods(),
                                               RefusedCall refused = nullptr);

}  // namespace rapidplan
