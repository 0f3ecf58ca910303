#include "server/request_budget.h"

#include <algorithm>
#include <chrono>
#include <functional>
#include <mutex>
#include <new>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>

#include <google/protobuf/arena.h>
#include <google/protobuf/message.h>
#include <grpcpp/impl/rpc_service_method.h>
#include <grpcpp/server_context.h>
#include <grpcpp/support/byte_buffer.h>
#include <grpcpp/support/method_handler.h>
#include <grpcpp/support/proto_buffer_reader.h>
#include <spdlog/spdlog.h>

#include "server/log_limit.h"

namespace rapidplan {
namespace {

std::string MiB(uint64_t bytes) {
  const uint64_t tenths = (bytes * 10 + (1 << 19)) >> 20;
  return std::to_string(tenths / 10) + "." + std::to_string(tenths % 10) + " MiB";
}

}  // namespace

// ---------- MemoryBudget ----------

bool MemoryBudget::TryTake(uint64_t bytes) {
  uint64_t now = in_use_.load();
  do {
    if (now + bytes > per_server_) return false;
  } while (!in_use_.compare_exchange_weak(now, now + bytes));
  return true;
}

// ---------- streams ----------

namespace request_budget_internal {

grpc::Status ReadStreamMessage(const ParseCostModel& model, MemoryBudget* budget, uint64_t index,
                               grpc::ByteBuffer* bytes, google::protobuf::Message* message,
                               uint64_t* held) {
  const std::string which = "message " + std::to_string(index) + " of the stream";
  const uint64_t size = bytes->Length();
  uint64_t bound = 0;
  std::string error;
  {
    grpc::ProtoBufferReader reader(bytes);
    if (!model.Estimate(message->GetDescriptor(), &reader, &bound, &error)) {
      return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                          which + " is not a valid " + message->GetDescriptor()->full_name() +
                              " (" + error + ")");
    }
  }
  // Parsed on the heap, into the handler's own message: malloc's chunk headers on top of the
  // arena's figures.
  bound += bound / 4;
  if (bound > budget->per_call()) {
    return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                        which + " (" + std::to_string(size) + " bytes) would need ~" + MiB(bound) +
                            " parsed, over --max-call-memory-bytes " +
                            std::to_string(budget->per_call()) + " (" + MiB(budget->per_call()) +
                            "): send fewer or larger elements");
  }
  // The handler's message holds the current one's contents (below), and what the handler kept of
  // earlier ones (a LabelStream's setup) is within their bounds: the stream holds the largest
  // bound until it ends.
  if (bound > *held) {
    if (!budget->TryTake(bound - *held)) {
      return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                          "server busy: " + which + " would need ~" + MiB(bound) +
                              " parsed and the calls in flight hold " + MiB(budget->in_use()) +
                              " of --max-server-memory-bytes " +
                              std::to_string(budget->per_server()) + "; retry later");
    }
    *held = bound;
  }
  try {
    // Parsed into a fresh message, then swapped in: the handler's message then holds this one's
    // contents only (a message parsed into in place keeps every field's largest capacity so far,
    // which the largest single bound would not cover).
    std::unique_ptr<google::protobuf::Message> fresh(message->New());
    grpc::ProtoBufferReader reader(bytes);
    if (!fresh->ParseFromZeroCopyStream(&reader)) {
      return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                          which + " is not a valid " + message->GetDescriptor()->full_name());
    }
    message->GetReflection()->Swap(message, fresh.get());
  } catch (const std::bad_alloc&) {
    return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                        "the server ran out of memory parsing " + which + "; retry later or send less");
  }
  return grpc::Status::OK;
}

}  // namespace request_budget_internal

// ---------- BudgetedService ----------

namespace {

// A unary request walked, checked and parsed: what the handler sees, and what it holds.
class ParsedRequest {
 public:
  ParsedRequest(const google::protobuf::Message* prototype, const ParseCostModel* model,
                MemoryBudget* budget)
      : prototype_(prototype), model_(model), budget_(budget) {}
  ~ParsedRequest() {
    arena_.reset();  // the message with it
    if (reserved_ > 0) budget_->Give(reserved_);
  }
  ParsedRequest(const ParsedRequest&) = delete;
  ParsedRequest& operator=(const ParsedRequest&) = delete;

  google::protobuf::Message* message() const { return message_; }

  // Walks `buffer`, reserves its bound and parses it. The bytes are freed on every path, as
  // gRPC's own deserialisation frees them (the caller only releases the buffer).
  grpc::Status Parse(grpc::ByteBuffer* buffer) {
    if (buffer == nullptr || !buffer->Valid()) {
      return grpc::Status(grpc::StatusCode::INTERNAL, "no request message");
    }
    grpc::Status status = WalkReserveAndParse(buffer);
    buffer->Clear();  // the bytes go before the handler runs, or with the refusal
    return status;
  }

 private:
  grpc::Status WalkReserveAndParse(grpc::ByteBuffer* buffer) {
    const uint64_t size = buffer->Length();
    uint64_t bound = 0;
    std::string error;
    {
      grpc::ProtoBufferReader reader(buffer);
      if (!model_->Estimate(prototype_->GetDescriptor(), &reader, &bound, &error)) {
        return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                            "the request is not a valid " + prototype_->GetDescriptor()->full_name() +
                                " (" + error + ")");
      }
    }
    if (bound > budget_->per_call()) {
      return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                          "the request (" + std::to_string(size) + " bytes) would need ~" +
                              MiB(bound) + " parsed, over --max-call-memory-bytes " +
                              std::to_string(budget_->per_call()) + " (" + MiB(budget_->per_call()) +
                              "): send fewer or larger elements");
    }
    if (!budget_->TryTake(bound)) {
      return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                          "server busy: the request would need ~" + MiB(bound) +
                              " parsed and the calls in flight hold " + MiB(budget_->in_use()) +
                              " of --max-server-memory-bytes " + std::to_string(budget_->per_server()) +
                              "; retry later");
    }
    reserved_ = bound;
    try {
      google::protobuf::ArenaOptions options;
      options.max_block_size = ParseCostModel::kArenaMaxBlockBytes;
      arena_ = std::make_unique<google::protobuf::Arena>(options);
      message_ = prototype_->New(arena_.get());
      grpc::ProtoBufferReader reader(buffer);
      if (!message_->ParseFromZeroCopyStream(&reader)) {
        return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                            "the request is not a valid " + prototype_->GetDescriptor()->full_name());
      }
    } catch (const std::bad_alloc&) {
      return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                          "the server ran out of memory parsing the request (" +
                              std::to_string(size) + " bytes, ~" + MiB(bound) +
                              " parsed); retry later or send less");
    }
    return grpc::Status::OK;
  }

  const google::protobuf::Message* const prototype_;
  const ParseCostModel* const model_;
  MemoryBudget* const budget_;
  std::unique_ptr<google::protobuf::Arena> arena_;
  google::protobuf::Message* message_ = nullptr;
  uint64_t reserved_ = 0;
};

}  // namespace
}  // namespace rapidplan

// ParsedRequest as a message gRPC can deserialise (grpc::internal::UnaryDeserializeHelper uses it).
namespace grpc {
template <>
class SerializationTraits<rapidplan::ParsedRequest, void> {
 public:
  static Status Deserialize(ByteBuffer* buffer, rapidplan::ParsedRequest* request) {
    return request->Parse(buffer);
  }
};
}  // namespace grpc

namespace rapidplan {
namespace {

// Runs a generated unary handler (`inner`, which the service owns) on a request ParsedRequest
// parsed.
class BudgetedUnaryHandler final : public grpc::internal::MethodHandler {
 public:
  BudgetedUnaryHandler(grpc::internal::MethodHandler* inner,
                       const google::protobuf::Message* prototype, const ParseCostModel* model,
                       MemoryBudget* budget, std::string rpc, LogLimit* log,
                       const RefusedCall* refused)
      : inner_(inner), prototype_(prototype), model_(model), budget_(budget), rpc_(std::move(rpc)),
        log_(log), refused_(refused) {}

  // Runs on the thread that then runs RunHandler for the call. gRPC 1.51's synchronous server
  // passes no handler data (handler_data is null), so the parsed requests are found again by
  // their message.
  void* Deserialize(grpc_call* call, grpc_byte_buffer* req, grpc::Status* status,
                    void** /*handler_data*/) override {
    // On the call's arena, as gRPC's own handlers place their requests; UnaryDeserializeHelper
    // runs its destructor when the request is refused.
    const auto start = std::chrono::steady_clock::now();
    auto* request = new (grpc::g_core_codegen_interface->grpc_call_arena_alloc(
        call, sizeof(ParsedRequest))) ParsedRequest(prototype_, model_, budget_);
    if (grpc::internal::UnaryDeserializeHelper(req, status, request) == nullptr) {
      if (*refused_) {
        (*refused_)(rpc_.c_str(), *status,
                    std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                        .count());
      }
      return nullptr;
    }
    std::lock_guard<std::mutex> lock(mutex_);
    parsed_[request->message()] = request;
    return request->message();
  }

  void RunHandler(const HandlerParameter& param) override {
    if (!param.status.ok()) {
      std::string note;
      if (log_->Allow(&note)) {
        spdlog::warn("{} from {}: {}{}", rpc_, param.server_context->peer(),
                     param.status.error_message(), note);
      }
    }
    // The generated handler calls the method, sends its reply and runs the request's destructor
    // (a no-op for a message on an arena). Then the arena goes, and the reservation with it.
    ParsedRequest* parsed = nullptr;
    if (param.request != nullptr) {
      std::lock_guard<std::mutex> lock(mutex_);
      const auto found = parsed_.find(param.request);
      if (found != parsed_.end()) {
        parsed = found->second;
        parsed_.erase(found);
      }
    }
    // Its memory is the call's; destroyed however the handler ends (a throw from the reply's
    // serialisation too), so the arena and the reservation always go.
    struct Destroy {
      ParsedRequest* parsed;
      ~Destroy() {
        if (parsed != nullptr) parsed->~ParsedRequest();
      }
    } destroy{parsed};
    inner_->RunHandler(param);
  }

 private:
  grpc::internal::MethodHandler* const inner_;
  const google::protobuf::Message* const prototype_;
  const ParseCostModel* const model_;
  MemoryBudget* const budget_;
  const std::string rpc_;
  LogLimit* const log_;
  const RefusedCall* const refused_;
  std::mutex mutex_;
  std::unordered_map<const void*, ParsedRequest*> parsed_;  // by message, until RunHandler
};

// A generated handler run as it is (streaming methods).
class ForwardingHandler final : public grpc::internal::MethodHandler {
 public:
  explicit ForwardingHandler(grpc::internal::MethodHandler* inner) : inner_(inner) {}
  void RunHandler(const HandlerParameter& param) override { inner_->RunHandler(param); }
  void* Deserialize(grpc_call* call, grpc_byte_buffer* req, grpc::Status* status,
                    void** handler_data) override {
    return inner_->Deserialize(call, req, status, handler_data);
  }

 private:
  grpc::internal::MethodHandler* const inner_;
};

// grpc::Service::GetHandler is protected; a pointer to it taken through a derived class applies
// to any service.
struct HandlerAccess : grpc::Service {
  static grpc::internal::MethodHandler* Get(grpc::Service* service, int index) {
    return (service->*(&HandlerAccess::GetHandler))(index);
  }
};

}  // namespace

class BudgetedServiceImpl final : public grpc::Service {
 public:
  BudgetedServiceImpl(grpc::Service* service,
                         const google::protobuf::ServiceDescriptor* descriptor,
                         MemoryBudget* budget, const StreamMethods& streams,
                         RefusedCall refused)
      : model_(RequestTypes(descriptor)), refused_(std::move(refused)) {
    size_t streams_matched = 0;
    for (int i = 0; i < descriptor->method_count(); ++i) {
      const google::protobuf::MethodDescriptor* method = descriptor->method(i);
      names_.push_back(std::make_unique<std::string>("/" + descriptor->full_name() + "/" +
                                                     method->name()));
      grpc::internal::MethodHandler* inner = HandlerAccess::Get(service, i);
      const bool unary = !method->client_streaming() && !method->server_streaming();
      grpc::internal::MethodHandler* handler = nullptr;
      if (unary) {
        handler = new BudgetedUnaryHandler(
            inner,
            google::protobuf::MessageFactory::generated_factory()->GetPrototype(method->input_type()),
            &model_, budget, method->name(), &log_, &refused_);
      } else if (const auto body = streams.bodies_.find(method->name());
                 body != streams.bodies_.end() && method->client_streaming() &&
                 method->server_streaming()) {
        ++streams_matched;
        handler = new grpc::internal::TemplatedBidiStreamingHandler<
            grpc::ServerReaderWriter<grpc::ByteBuffer, grpc::ByteBuffer>, false>(
            [run = body->second, model = &model_, budget](
                grpc::ServerContext* context,
                grpc::ServerReaderWriter<grpc::ByteBuffer, grpc::ByteBuffer>* raw) {
              return run(context, raw, model, budget);
            });
      } else if (method->client_streaming()) {
        // A streaming request that would be read without a bound: a wiring mistake, not input.
        throw std::logic_error("BudgetedService: " + method->full_name() +
                               " reads a stream of requests and has no StreamMethods body");
      } else {
        handler = new ForwardingHandler(inner);
      }
      const auto type = unary                        ? grpc::internal::RpcMethod::NORMAL_RPC
                        : !method->server_streaming() ? grpc::internal::RpcMethod::CLIENT_STREAMING
                        : !method->client_streaming() ? grpc::internal::RpcMethod::SERVER_STREAMING
                                                      : grpc::internal::RpcMethod::BIDI_STREAMING;
      AddMethod(new grpc::internal::RpcServiceMethod(names_.back()->c_str(), type, handler));
    }
    if (streams_matched != streams.bodies_.size()) {
      throw std::logic_error("BudgetedService: a StreamMethods body names no bidirectional "
                             "streaming method of " + descriptor->full_name());
    }
  }

 private:
  static std::vector<const google::protobuf::Descriptor*> RequestTypes(
      const google::protobuf::ServiceDescriptor* descriptor) {
    std::vector<const google::protobuf::Descriptor*> types;
    for (int i = 0; i < descriptor->method_count(); ++i) {
      types.push_back(descriptor->method(i)->input_type());
    }
    return types;
  }

  const ParseCostModel model_;
  const RefusedCall refused_;
  std::vector<std::unique_ptr<std::string>> names_;
  LogLimit log_{20};  // lines a second for refused requests
};

std::unique_ptr<grpc::Service> BudgetedService(grpc::Service* service,
                                               const google::protobuf::ServiceDescriptor* descriptor,
                                               MemoryBudget* budget, const StreamMethods& streams,
                                               RefusedCall refused) {
  return std::make_unique<BudgetedServiceImpl>(service, descriptor, budget, streams,
                                               std::move(refused));
}

}  // namespace rapidplan
