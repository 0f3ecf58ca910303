#include "server/parse_cost.h"

#include <algorithm>
#include <climits>
#include <functional>

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>
#include <google/protobuf/message.h>
#include <google/protobuf/wire_format_lite.h>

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
// A repeated scalar field's first array in a message: an 8-byte header and room for at least 4
// elements, whatever the count (a message with one index allocates 24 bytes, not 4).
uint64_t FirstArrayBytes(uint64_t element_bytes) { return 8 + 4 * element_bytes; }
constexpr uint64_t kMapNodeBytes = 64;
constexpr uint64_t kUnknownFieldBytes = 48;
constexpr uint64_t kUnknownSetBytes = 64;
constexpr int kMaxDepth = 100;  // protobuf's default recursion limit
// protobuf reserves a string's length up to this, then grows it by appending (doubling).
constexpr uint64_t kSafeStringBytes = 50000000;

// A string or bytes value of `length`: reserved exactly, or beyond kSafeStringBytes grown to
// twice its length at most while the old buffer is still held.
uint64_t StringBytes(uint64_t length) {
  return (length <= kSafeStringBytes ? length : 3 * length) + kStringBytes;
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

// One walk over a serialised message (ParseCostModel::Estimate). The path to the field being
// read is kept as pointers and numbers; its text is made only for an error.
class Walk {
 public:
  Walk(CodedInputStream* in, const std::function<uint64_t(const Descriptor*)>& object_bytes,
       const Descriptor* root)
      : in_(in), object_bytes_(object_bytes) {
    path_.push_back({&root->name(), 0});
  }

  uint64_t bytes = 0;
  std::string error;

  // The fields of one `type` up to the current limit (or the end of the input).
  bool Message(const Descriptor* type, int depth) {
    if (depth > kMaxDepth) return Fail("nested deeper than " + std::to_string(kMaxDepth));
    bool unknown_seen = false;
    for (;;) {
      const uint32_t tag = in_->ReadTag();
      if (tag == 0) {
        if (in_->ConsumedEntireMessage()) return true;
        return Fail("invalid tag");
      }
      const int number = static_cast<int>(WireFormatLite::GetTagFieldNumber(tag));
      const WireFormatLite::WireType wire = WireFormatLite::GetTagWireType(tag);
      if (number == 0) return Fail("field number 0");
      const FieldDescriptor* field = type->FindFieldByNumber(number);
      if (field != nullptr) {
        const Enter enter(this, &field->name(), 0);
        if (Known(field, wire, depth)) continue;
      }
      if (!error.empty()) return false;
      // Not a field of `type`, or not in its wire type: kept as an unknown field.
      if (!unknown_seen) bytes += kUnknownSetBytes;
      unknown_seen = true;
      const Enter enter(this, nullptr, number);
      if (!Unknown(tag, depth)) return false;
    }
  }

 private:
  struct Part {
    const std::string* name;  // null: an unknown field, by its number
    int number;
  };
  // A field's part of the path while it is read.
  struct Enter {
    Enter(Walk* walk, const std::string* name, int number) : walk(walk) {
      walk->path_.push_back({name, number});
    }
    ~Enter() { walk->path_.pop_back(); }
    Walk* const walk;
  };

  bool Fail(const std::string& what) {
    if (!error.empty()) return false;
    for (size_t i = 0; i < path_.size(); ++i) {
      if (i > 0) error += '.';
      error += path_[i].name ? *path_[i].name : std::to_string(path_[i].number);
    }
    error += ": " + what;
    return false;
  }

  bool ReadLength(uint32_t* length) {
    if (!in_->ReadVarint32(length) || *length > static_cast<uint32_t>(INT32_MAX)) {
      return Fail("invalid length");
    }
    return true;
  }

  bool Skip(uint32_t length) { return in_->Skip(static_cast<int>(length)) || Fail("truncated"); }

  // A sub-message of `length` bytes.
  bool SubMessage(const Descriptor* type, uint32_t length, int depth) {
    const CodedInputStream::Limit limit = in_->PushLimit(static_cast<int>(length));
    if (!Message(type, depth + 1)) return false;
    if (in_->BytesUntilLimit() != 0) return Fail("truncated");
    in_->PopLimit(limit);
    return true;
  }

  // A field of the type: false without an error when its wire type is not the field's (the
  // parser keeps it as an unknown field; the caller counts it so).
  bool Known(const FieldDescriptor* field, WireFormatLite::WireType wire, int depth) {
    const bool repeated = field->is_repeated();
    if (field->type() == FieldDescriptor::TYPE_MESSAGE) {
      if (wire != WireFormatLite::WIRETYPE_LENGTH_DELIMITED) return false;
      uint32_t length = 0;
      if (!ReadLength(&length)) return false;
      bytes += object_bytes_(field->message_type());
      if (repeated) bytes += kRepeatedSlotBytes;
      if (field->is_map()) bytes += kMapNodeBytes;
      return SubMessage(field->message_type(), length, depth);
    }
    if (field->type() == FieldDescriptor::TYPE_STRING ||
        field->type() == FieldDescriptor::TYPE_BYTES) {
      if (wire != WireFormatLite::WIRETYPE_LENGTH_DELIMITED) return false;
      uint32_t length = 0;
      if (!ReadLength(&length)) return false;
      bytes += StringBytes(length) + (repeated ? kRepeatedSlotBytes : 0);
      return Skip(length);
    }
    if (field->type() == FieldDescriptor::TYPE_GROUP) return false;  // none in proto3: unknown
    const auto natural = WireFormatLite::WireTypeForFieldType(
        static_cast<WireFormatLite::FieldType>(field->type()));
    if (wire == natural) {
      // Each element may be its message's first: its array's header and minimum room too.
      if (repeated) bytes += kRepeatedScalarFactor * ScalarBytes(field) + FirstArrayBytes(ScalarBytes(field));
      return SkipValue(wire);
    }
    if (!repeated || wire != WireFormatLite::WIRETYPE_LENGTH_DELIMITED) return false;
    // A packed run.
    uint32_t length = 0;
    if (!ReadLength(&length)) return false;
    uint64_t count = 0;
    if (const int width = FixedWireWidth(field); width > 0) {
      count = length / static_cast<uint32_t>(width);
      if (!Skip(length)) return false;
    } else {
      // One varint ends at each byte without the continuation bit.
      uint32_t left = length;
      while (left > 0) {
        const void* data = nullptr;
        int size = 0;
        if (!in_->GetDirectBufferPointer(&data, &size) || size <= 0) return Fail("truncated");
        const uint32_t take = std::min<uint32_t>(left, static_cast<uint32_t>(size));
        const auto* p = static_cast<const unsigned char*>(data);
        for (uint32_t i = 0; i < take; ++i) count += (p[i] & 0x80) == 0;
        in_->Skip(static_cast<int>(take));
        left -= take;
      }
    }
    bytes += kRepeatedScalarFactor * ScalarBytes(field) * count + FirstArrayBytes(ScalarBytes(field));
    return true;
  }

  bool SkipValue(WireFormatLite::WireType wire) {
    switch (wire) {
      case WireFormatLite::WIRETYPE_VARINT: {
        uint64_t v = 0;
        return in_->ReadVarint64(&v) || Fail("invalid varint");
      }
      case WireFormatLite::WIRETYPE_FIXED32: return Skip(4);
      case WireFormatLite::WIRETYPE_FIXED64: return Skip(8);
      default: return Fail("invalid wire type");
    }
  }

  // An unknown field (its tag read), as protobuf keeps it in an UnknownFieldSet.
  bool Unknown(uint32_t tag, int depth) {
    bytes += kUnknownFieldBytes;
    const WireFormatLite::WireType wire = WireFormatLite::GetTagWireType(tag);
    switch (wire) {
      case WireFormatLite::WIRETYPE_VARINT:
      case WireFormatLite::WIRETYPE_FIXED32:
      case WireFormatLite::WIRETYPE_FIXED64: return SkipValue(wire);
      case WireFormatLite::WIRETYPE_LENGTH_DELIMITED: {
        uint32_t length = 0;
        if (!ReadLength(&length)) return false;
        bytes += StringBytes(length);
        return Skip(length);
      }
      case WireFormatLite::WIRETYPE_START_GROUP: {
        if (depth + 1 > kMaxDepth) return Fail("nested deeper than " + std::to_string(kMaxDepth));
        bytes += kUnknownSetBytes;
        const uint32_t end = WireFormatLite::MakeTag(WireFormatLite::GetTagFieldNumber(tag),
                                                     WireFormatLite::WIRETYPE_END_GROUP);
        for (;;) {
          const uint32_t inner = in_->ReadTag();
          if (inner == end) return true;
          if (inner == 0 || WireFormatLite::GetTagFieldNumber(inner) == 0 ||
              WireFormatLite::GetTagWireType(inner) == WireFormatLite::WIRETYPE_END_GROUP) {
            return Fail("unterminated group");
          }
          const Enter enter(this, nullptr, static_cast<int>(WireFormatLite::GetTagFieldNumber(inner)));
          if (!Unknown(inner, depth + 1)) return false;
        }
      }
      default: return Fail("invalid wire type");
    }
  }

  CodedInputStream* const in_;
  const std::function<uint64_t(const Descriptor*)>& object_bytes_;
  std::vector<Part> path_;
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
  Walk walk(&coded, object_bytes, type);
  const bool ok = walk.Message(type, 0);
  *bytes = kFixedBytes + ObjectBytes(type) + walk.bytes;
  if (!ok) *error = walk.error;
  return ok;
}

bool ParseCostModel::Estimate(const Descriptor* type, const std::string& serialized,
                              uint64_t* bytes, std::string* error) const {
  google::protobuf::io::ArrayInputStream in(serialized.data(), static_cast<int>(serialized.size()));
  return Estimate(type, &in, bytes, error);
}

}  // namespace rapidplan
