// An upper bound on the memory protobuf allocates to parse a serialised message, from a walk of
// its wire format driven by the message's Descriptor (generic over every message type; a field
// added to the proto needs no code). No gRPC: server/request_budget.h uses it before parsing each
// request, the fuzz target fuzz_request_walk checks it against protobuf's own parse.
//
//   const rapidplan::ParseCostModel model({v1::PlanRequest::descriptor()});
//   uint64_t bytes = 0;
//   std::string error;
//   if (model.Estimate(v1::PlanRequest::descriptor(), serialized, &bytes, &error)) ...
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include <google/protobuf/descriptor.h>
#include <google/protobuf/io/zero_copy_stream.h>

namespace rapidplan {

// What parsing a serialised message costs in memory, at most: protobuf 3.21 C++ generated
// classes on an Arena, 64-bit glibc. Per item found on the wire:
//   a message (field or repeated element)  its object's size, + 32 as a repeated element
//                                          (the pointer slot, x4 for the arrays grown and left)
//   a string or bytes field                its length + 80 (3 x its length beyond 50 MB, where
//                                          protobuf stops reserving and appends), + 32 as a
//                                          repeated element
//   a repeated scalar element              4 x its in-memory size (arrays grown and left), + an
//                                          array's header and minimum room (8 + 4 x its size)
//                                          per packed run or unpacked element
//   a map entry                            its entry message + 64 (the map's node and buckets)
//   an unknown field                       48 (+ a string's cost when length-delimited), + 64 the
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

}  // namespace rapidplan
