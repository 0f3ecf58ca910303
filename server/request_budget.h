// Memory for requests, bounded before they are parsed. gRPC's --max-message-bytes bounds a
// request's bytes, not what protobuf builds from them: an empty Vec3 is 2 bytes on the wire and
// ~80 bytes parsed, so a 60 MB Check of empty mesh vertices would need ~2.4 GB before any handler
// code could look at it. Here every request is first walked on the wire (ParseCostModel, driven
// by the message's Descriptor, so new fields need no code), which gives an upper bound on what
// parsing it costs; a call whose bound exceeds the per-call budget, or that would take the
// server's calls in flight over the per-server budget, is refused with RESOURCE_EXHAUSTED naming
// the limit, before anything is parsed. Otherwise the request is parsed on a protobuf Arena that
// is freed in one piece when the call ends, and its bound stays reserved until then.
//
//   rapidplan::MemoryBudget budget(per_call_bytes, per_server_bytes);
//   std::unique_ptr<grpc::Service> served =
//       rapidplan::BudgetedService(&planner_service, v1::Planner::descriptor(), &budget);
//   builder.RegisterService(served.get());  // instead of &planner_service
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
#include <google/protobuf/io/zero_copy_stream.h>
#include <google/protobuf/message.h>
#include <grpcpp/impl/service_type.h>
#include <grpcpp/server_context.h>
#include <grpcpp/support/byte_buffer.h>
#include <grpcpp/support/proto_buffer_writer.h>
#include <grpcpp/support/sync_stream.h>

namespace rapidplan {

// What parsing a serialised message costs in memory, at most: protobuf 3.21 C++ generated
// classes on an Arena, 64-bit glibc. Per item found on the wire:
//   a message (field or repeated element)  its object's size, + 32 as a repeated element
//                                          (the pointer slot, x4 for the arrays grown and left)
//   a string or bytes field                its length + 80 (+ 32 as a repeated element)
//   a repeated scalar element              4 x its in-memory size (arrays grown and left)
//   a map entry                            its entry message + 64 (the map's node and buckets)
//   an unknown field                       48 (+ its length + 80 when length-delimited), + 64 the
//                                          first in each message (UnknownFieldSet, on the heap)
// plus the top message and kFixedBytes for the arena. Each occurrence of a singular field counts
// (protobuf merges them: more than it needs, never less).
class ParseCostModel {
 public:
  static constexpr uint64_t kFixedBytes = 64 << 10;
  // Requests are parsed on an Arena with blocks of at most this size (ArenaOptions).
  static constexpr size_t kArenaMaxBlockBytes = 64 << 10;

  // Prepares the cost of every message type reachable from `roots`.
  explicit ParseCostModel(const std::vector<const google::protobuf::Descriptor*>& roots);

  // Walks the serialised `type` in `in` and sets `*bytes` to the bound. False when the bytes are
  // not a well-formed `type` (bad tag, truncated field, nesting deeper than protobuf's 100):
  // `*error` says what and where. The walk reads every byte once and allocates nothing.
  bool Estimate(const google::protobuf::Descriptor* type,
                google::protobuf::io::ZeroCopyInputStream* in, uint64_t* bytes,
                std::string* error) const;
  bool Estimate(const google::protobuf::Descriptor* type, const std::string& serialized,
                uint64_t* bytes, std::string* error) const;

 private:
  struct TypeCost {
    uint64_t object_bytes = 0;  // sizeof the generated class
  };
  void Add(const google::protobuf::Descriptor* type);
  uint64_t ObjectBytes(const google::protobuf::Descriptor* type) const;

  std::unordered_map<const google::protobuf::Descriptor*, TypeCost> types_;
};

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
  template <class W, class R>
  using Body =
      std::function<grpc::Status(grpc::ServerContext*, grpc::ServerReaderWriterInterface<W, R>*)>;

  template <class W, class R>
  void Add(const std::string& method, Body<W, R> body) {
    bodies_[method] = [body](grpc::ServerContext* context,
                             grpc::ServerReaderWriter<grpc::ByteBuffer, grpc::ByteBuffer>* raw,
                             const ParseCostModel* model, MemoryBudget* budget) {
      request_budget_internal::BudgetedStream<W, R> stream(raw, model, budget);
      const grpc::Status status = body(context, &stream);
      return stream.refusal().ok() ? status : stream.refusal();
    };
  }

 private:
  friend class BudgetedServiceImpl;
  std::map<std::string, request_budget_internal::RawStreamBody> bodies_;
};

// A grpc::Service serving every method of `service`, a generated synchronous service whose
// methods are those of `descriptor` (v1::Planner::descriptor()), through that service's own
// handlers: unary requests are walked, checked against `budget` and parsed on an Arena before
// the handler runs; the handler's code is unchanged. A bidirectional streaming method named in
// `streams` runs its body there, each message read through a BudgetedStream; other streaming
// methods run as they are. Register the result with the ServerBuilder instead of `service`,
// which must outlive it (as must `budget`).
std::unique_ptr<grpc::Service> BudgetedService(grpc::Service* service,
                                               const google::protobuf::ServiceDescriptor* descriptor,
                                               MemoryBudget* budget,
                                               const StreamMethods& streams = StreamMethods());

}  // namespace rapidplan
