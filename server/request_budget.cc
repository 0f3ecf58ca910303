#include "server/request_budget.h"

#include <algorithm>
#include <climits>
#include <functional>
#include <mutex>
#include <new>
#include <unordered_map>
#include <utility>

#include <google/protobuf/arena.h>
#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>
#include <google/protobuf/message.h>
#include <google/protobuf/wire_format_lite.h>
#include <grpcpp/impl/rpc_service_method.h>
#include <grpcpp/server_context.h>
#include <grpcpp/support/byte_buffer.h>
#include <grpcpp/support/method_handler.h>
#include <grpcpp/support/proto_buffer_reader.h>
#include <spdlog/spdlog.h>

#include "server/log_limit.h"

namespace rapidplan {
namespace {

using google::protobuf::Descriptor;
using google::protobuf::FieldDescriptor;
using google::protobuf::io::CodedInputStream;
using google::protobuf::internal::WireFormatLite;

// The model's constants (request_budget.h).
constexpr uint64_t kRepeatedSlotBytes = 32;
constexpr uint64_t kStringBytes = 80;
constexpr uint64_t kRepeatedScalarFactor = 4;
constexpr uint64_t kMapNodeBytes = 64;
constexpr uint64_t kUnknownFieldBytes = 48;
constexpr uint64_t kUnknownSetBytes = 64;
constexpr int kMaxDepth = 100;  // protobuf's default recursion limit

std::string MiB(uint64_t bytes) {
  const uint64_t tenths = (bytes * 10 + (1 << 19)) >> 20;
  return std::to_string(tenths / 10) + "." + std::to_string(tenths % 10) + " MiB";
}

// The in-memory size of a scalar field's element.
uint64_t ScalarBytes(const FieldDescriptor* field) {
  switch (field->cpp_type()) {
    case FieldDescriptor::CPPTYPE_BOOL: return 1;
    case FieldDescriptor::CPPTYPE_INT32:
    case FieldDescriptor::CPPTYPE_UINT32:
    case FieldDescriptor::CPPTYPE_FLOAT:
    case FieldDescriptor::CPPTYPE_ENUM: return 4;
    default: return 8;
  }
}

// Whether a packed run of `field` holds fixed-width elements, and their width on the wire.
int FixedWireWidth(const FieldDescriptor* field) {
  switch (field->type()) {
    case FieldDescriptor::TYPE_FIXED32:
    case FieldDescriptor::TYPE_SFIXED32:
    case FieldDescriptor::TYPE_FLOAT: return 4;
    case FieldDescriptor::TYPE_FIXED64:
    case FieldDescriptor::TYPE_SFIXED64:
    case FieldDescriptor::TYPE_DOUBLE: return 8;
    default: return 0;  // varints
  }
}

// One walk over a serialised message (ParseCostModel::Estimate).
class Walk {
 public:
  Walk(CodedInputStream* in, const std::function<uint64_t(const Descriptor*)>& object_bytes)
      : in_(in), object_bytes_(object_bytes) {}

  uint64_t bytes = 0;
  std::string error;

  // The fields of one `type` up to the current limit (or the end of the input).
  bool Message(const Descriptor* type, int depth, const std::string& path) {
    if (depth > kMaxDepth) return Fail(path + ": nested deeper than " + std::to_string(kMaxDepth));
    bool unknown_seen = false;
    for (;;) {
      const uint32_t tag = in_->ReadTag();
      if (tag == 0) {
        if (in_->ConsumedEntireMessage()) return true;
        return Fail(path + ": invalid tag");
      }
      const int number = static_cast<int>(WireFormatLite::GetTagFieldNumber(tag));
      const WireFormatLite::WireType wire = WireFormatLite::GetTagWireType(tag);
      if (number == 0) return Fail(path + ": field number 0");
      const FieldDescriptor* field = type->FindFieldByNumber(number);
      if (field != nullptr && Known(field, wire, depth, path)) continue;
      if (!error.empty()) return false;
      // Not a field of `type`, or not in its wire type: kept as an unknown field.
      if (!unknown_seen) bytes += kUnknownSetBytes;
      unknown_seen = true;
      if (!Unknown(tag, depth, path + "." + std::to_string(number))) return false;
    }
  }

 private:
  bool Fail(const std::string& what) {
    if (error.empty()) error = what;
    return false;
  }

  bool ReadLength(const std::string& where, uint32_t* length) {
    if (!in_->ReadVarint32(length) || *length > static_cast<uint32_t>(INT32_MAX)) {
      return Fail(where + ": invalid length");
    }
    return true;
  }

  bool Skip(uint32_t length, const std::string& where) {
    return in_->Skip(static_cast<int>(length)) || Fail(where + ": truncated");
  }

  // A sub-message of `length` bytes.
  bool SubMessage(const Descriptor* type, uint32_t length, int depth, const std::string& where) {
    const CodedInputStream::Limit limit = in_->PushLimit(static_cast<int>(length));
    if (!Message(type, depth + 1, where)) return false;
    if (in_->BytesUntilLimit() != 0) return Fail(where + ": truncated");
    in_->PopLimit(limit);
    return true;
  }

  // A field of the type: false without an error when its wire type is not the field's (the
  // parser keeps it as an unknown field; the caller counts it so).
  bool Known(const FieldDescriptor* field, WireFormatLite::WireType wire, int depth,
             const std::string& path) {
    const std::string where = path + "." + field->name();
    const bool repeated = field->is_repeated();
    const auto natural = WireFormatLite::WireTypeForFieldType(
        static_cast<WireFormatLite::FieldType>(field->type()));
    if (field->type() == FieldDescriptor::TYPE_MESSAGE) {
      if (wire != WireFormatLite::WIRETYPE_LENGTH_DELIMITED) return false;
      uint32_t length = 0;
      if (!ReadLength(where, &length)) return false;
      bytes += object_bytes_(field->message_type());
      if (repeated) bytes += kRepeatedSlotBytes;
      if (field->is_map()) bytes += kMapNodeBytes;
      return SubMessage(field->message_type(), length, depth, where);
    }
    if (field->type() == FieldDescriptor::TYPE_STRING ||
        field->type() == FieldDescriptor::TYPE_BYTES) {
      if (wire != WireFormatLite::WIRETYPE_LENGTH_DELIMITED) return false;
      uint32_t length = 0;
      if (!ReadLength(where, &length)) return false;
      bytes += length + kStringBytes + (repeated ? kRepeatedSlotBytes : 0);
      return Skip(length, where);
    }
    if (field->type() == FieldDescriptor::TYPE_GROUP) return false;  // none in proto3: unknown
    if (wire == natural) {
      if (repeated) bytes += kRepeatedScalarFactor * ScalarBytes(field);
      return SkipValue(wire, where);
    }
    if (!repeated || wire != WireFormatLite::WIRETYPE_LENGTH_DELIMITED) return false;
    // A packed run.
    uint32_t length = 0;
    if (!ReadLength(where, &length)) return false;
    uint64_t count = 0;
    if (const int width = FixedWireWidth(field); width > 0) {
      count = length / static_cast<uint32_t>(width);
      if (!Skip(length, where)) return false;
    } else {
      // One varint ends at each byte without the continuation bit.
      uint32_t left = length;
      while (left > 0) {
        const void* data = nullptr;
        int size = 0;
        if (!in_->GetDirectBufferPointer(&data, &size) || size <= 0) return Fail(where + ": truncated");
        const uint32_t take = std::min<uint32_t>(left, static_cast<uint32_t>(size));
        const auto* p = static_cast<const unsigned char*>(data);
        for (uint32_t i = 0; i < take; ++i) count += (p[i] & 0x80) == 0;
        in_->Skip(static_cast<int>(take));
        left -= take;
      }
    }
    bytes += kRepeatedScalarFactor * ScalarBytes(field) * count;
    return true;
  }

  bool SkipValue(WireFormatLite::WireType wire, const std::string& where) {
    switch (wire) {
      case WireFormatLite::WIRETYPE_VARINT: {
        uint64_t v = 0;
        return in_->ReadVarint64(&v) || Fail(where + ": invalid varint");
      }
      case WireFormatLite::WIRETYPE_FIXED32: return Skip(4, where);
      case WireFormatLite::WIRETYPE_FIXED64: return Skip(8, where);
      default: return Fail(where + ": invalid wire type");
    }
  }

  // An unknown field (its tag read), as protobuf keeps it in an UnknownFieldSet.
  bool Unknown(uint32_t tag, int depth, const std::string& where) {
    bytes += kUnknownFieldBytes;
    const WireFormatLite::WireType wire = WireFormatLite::GetTagWireType(tag);
    switch (wire) {
      case WireFormatLite::WIRETYPE_VARINT:
      case WireFormatLite::WIRETYPE_FIXED32:
      case WireFormatLite::WIRETYPE_FIXED64: return SkipValue(wire, where);
      case WireFormatLite::WIRETYPE_LENGTH_DELIMITED: {
        uint32_t length = 0;
        if (!ReadLength(where, &length)) return false;
        bytes += length + kStringBytes;
        return Skip(length, where);
      }
      case WireFormatLite::WIRETYPE_START_GROUP: {
        if (depth + 1 > kMaxDepth) return Fail(where + ": nested deeper than " + std::to_string(kMaxDepth));
        bytes += kUnknownSetBytes;
        const uint32_t end = WireFormatLite::MakeTag(WireFormatLite::GetTagFieldNumber(tag),
                                                     WireFormatLite::WIRETYPE_END_GROUP);
        for (;;) {
          const uint32_t inner = in_->ReadTag();
          if (inner == end) return true;
          if (inner == 0 || WireFormatLite::GetTagFieldNumber(inner) == 0 ||
              WireFormatLite::GetTagWireType(inner) == WireFormatLite::WIRETYPE_END_GROUP) {
            return Fail(where + ": unterminated group");
          }
          if (!Unknown(inner, depth + 1, where)) return false;
        }
      }
      default: return Fail(where + ": invalid wire type");
    }
  }

  CodedInputStream* const in_;
  const std::function<uint64_t(const Descriptor*)>& object_bytes_;
};

}  // namespace

// ---------- ParseCostModel ----------

ParseCostModel::ParseCostModel(const std::vector<const Descriptor*>& roots) {
  for (const Descriptor* root : roots) Add(root);
}

void ParseCostModel::Add(const Descriptor* type) {
  if (types_.count(type) != 0) return;
  TypeCost& cost = types_[type];
  const google::protobuf::Message* prototype =
      google::protobuf::MessageFactory::generated_factory()->GetPrototype(type);
  // An empty message's SpaceUsedLong is its object's size; rounded up to the arena's alignment.
  cost.object_bytes = prototype ? (prototype->SpaceUsedLong() + 7) / 8 * 8 : 256;
  for (int i = 0; i < type->field_count(); ++i) {
    if (const Descriptor* sub = type->field(i)->message_type()) Add(sub);
  }
}

uint64_t ParseCostModel::ObjectBytes(const Descriptor* type) const {
  const auto found = types_.find(type);
  return found != types_.end() ? found->second.object_bytes : 256;
}

bool ParseCostModel::Estimate(const Descriptor* type, google::protobuf::io::ZeroCopyInputStream* in,
                              uint64_t* bytes, std::string* error) const {
  CodedInputStream coded(in);
  const std::function<uint64_t(const Descriptor*)> object_bytes = [this](const Descriptor* t) {
    return ObjectBytes(t);
  };
  Walk walk(&coded, object_bytes);
  const bool ok = walk.Message(type, 0, type->name());
  *bytes = kFixedBytes + ObjectBytes(type) + walk.bytes;
  if (!ok) *error = walk.error;
  return ok;
}

bool ParseCostModel::Estimate(const Descriptor* type, const std::string& serialized,
                              uint64_t* bytes, std::string* error) const {
  google::protobuf::io::ArrayInputStream in(serialized.data(), static_cast<int>(serialized.size()));
  return Estimate(type, &in, bytes, error);
}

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
  // The handler reuses its message, which keeps what its largest one allocated: the stream holds
  // the largest bound until it ends.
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
    grpc::ProtoBufferReader reader(bytes);
    if (!message->ParseFromZeroCopyStream(&reader)) {
      return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                          which + " is not a valid " + message->GetDescriptor()->full_name());
    }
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
                MemoryBudget* budget, const std::string* rpc)
      : prototype_(prototype), model_(model), budget_(budget), rpc_(rpc) {}
  ~ParsedRequest() {
    arena_.reset();  // the message with it
    if (reserved_ > 0) budget_->Give(reserved_);
  }
  ParsedRequest(const ParsedRequest&) = delete;
  ParsedRequest& operator=(const ParsedRequest&) = delete;

  google::protobuf::Message* message() const { return message_; }

  // Walks `buffer`, reserves its bound and parses it.
  grpc::Status Parse(grpc::ByteBuffer* buffer) {
    if (buffer == nullptr || !buffer->Valid()) {
      return grpc::Status(grpc::StatusCode::INTERNAL, "no request message");
    }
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
    buffer->Clear();  // the bytes go before the handler runs
    return grpc::Status::OK;
  }

 private:
  const google::protobuf::Message* const prototype_;
  const ParseCostModel* const model_;
  MemoryBudget* const budget_;
  const std::string* const rpc_;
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
                       MemoryBudget* budget, std::string rpc, LogLimit* log)
      : inner_(inner), prototype_(prototype), model_(model), budget_(budget), rpc_(std::move(rpc)),
        log_(log) {}

  // Runs on the thread that then runs RunHandler for the call. gRPC 1.51's synchronous server
  // passes no handler data (handler_data is null), so the parsed requests are found again by
  // their message.
  void* Deserialize(grpc_call* call, grpc_byte_buffer* req, grpc::Status* status,
                    void** /*handler_data*/) override {
    // On the call's arena, as gRPC's own handlers place their requests; UnaryDeserializeHelper
    // runs its destructor when the request is refused.
    auto* request = new (grpc::g_core_codegen_interface->grpc_call_arena_alloc(
        call, sizeof(ParsedRequest))) ParsedRequest(prototype_, model_, budget_, &rpc_);
    if (grpc::internal::UnaryDeserializeHelper(req, status, request) == nullptr) return nullptr;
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
    inner_->RunHandler(param);
    if (parsed != nullptr) parsed->~ParsedRequest();  // its memory is the call's
  }

 private:
  grpc::internal::MethodHandler* const inner_;
  const google::protobuf::Message* const prototype_;
  const ParseCostModel* const model_;
  MemoryBudget* const budget_;
  const std::string rpc_;
  LogLimit* const log_;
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
                         MemoryBudget* budget, const StreamMethods& streams)
      : model_(RequestTypes(descriptor)) {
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
            &model_, budget, method->name(), &log_);
      } else if (const auto body = streams.bodies_.find(method->name());
                 body != streams.bodies_.end() && method->client_streaming() &&
                 method->server_streaming()) {
        handler = new grpc::internal::TemplatedBidiStreamingHandler<
            grpc::ServerReaderWriter<grpc::ByteBuffer, grpc::ByteBuffer>, false>(
            [run = body->second, model = &model_, budget](
                grpc::ServerContext* context,
                grpc::ServerReaderWriter<grpc::ByteBuffer, grpc::ByteBuffer>* raw) {
              return run(context, raw, model, budget);
            });
      } else {
        handler = new ForwardingHandler(inner);
      }
      const auto type = unary                        ? grpc::internal::RpcMethod::NORMAL_RPC
                        : !method->server_streaming() ? grpc::internal::RpcMethod::CLIENT_STREAMING
                        : !method->client_streaming() ? grpc::internal::RpcMethod::SERVER_STREAMING
                                                      : grpc::internal::RpcMethod::BIDI_STREAMING;
      AddMethod(new grpc::internal::RpcServiceMethod(names_.back()->c_str(), type, handler));
    }
  }

 private:
  static std::vector<const Descriptor*> RequestTypes(
      const google::protobuf::ServiceDescriptor* descriptor) {
    std::vector<const Descriptor*> types;
    for (int i = 0; i < descriptor->method_count(); ++i) {
      types.push_back(descriptor->method(i)->input_type());
    }
    return types;
  }

  const ParseCostModel model_;
  std::vector<std::unique_ptr<std::string>> names_;
  LogLimit log_{20};  // lines a second for refused requests
};

std::unique_ptr<grpc::Service> BudgetedService(grpc::Service* service,
                                               const google::protobuf::ServiceDescriptor* descriptor,
                                               MemoryBudget* budget, const StreamMethods& streams) {
  return std::make_unique<BudgetedServiceImpl>(service, descriptor, budget, streams);
}

}  // namespace rapidplan
