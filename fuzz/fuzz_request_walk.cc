// Fuzz target: the wire walk that bounds a request's parsed size before the server parses it
// (server/parse_cost.h), against protobuf's own parse. The first byte picks the request type
// (PlanRequest, PlanBatchRequest, CheckRequest, LabelRequest, LabelChunk), the rest is the
// message. Checked: no crash, hang or sanitizer report; every message protobuf parses is walked
// without error (the walk never refuses what the service could serve); and its bound covers what
// the parse allocated, on the arena (Arena::SpaceAllocated) and in all (SpaceUsedLong).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include <google/protobuf/arena.h>

#include "fuzz/request_target.h"
#include "rapidplan/v1/planner.pb.h"
#include "server/parse_cost.h"

namespace {

const google::protobuf::Message* Prototype(uint8_t which) {
  switch (which % 5) {
    case 0: return &rapidplan::v1::PlanRequest::default_instance();
    case 1: return &rapidplan::v1::PlanBatchRequest::default_instance();
    case 2: return &rapidplan::v1::CheckRequest::default_instance();
    case 3: return &rapidplan::v1::LabelRequest::default_instance();
    default: return &rapidplan::v1::LabelChunk::default_instance();
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  rapidplan::fuzz::SilenceProtobufLogs();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  static const rapidplan::ParseCostModel model(
      {rapidplan::v1::PlanRequest::descriptor(), rapidplan::v1::PlanBatchRequest::descriptor(),
       rapidplan::v1::CheckRequest::descriptor(), rapidplan::v1::LabelRequest::descriptor(),
       rapidplan::v1::LabelChunk::descriptor()});
  const google::protobuf::Message* prototype = Prototype(data[0]);
  const std::string bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  uint64_t bound = 0;
  std::string error;
  const bool walked = model.Estimate(prototype->GetDescriptor(), bytes, &bound, &error);

  google::protobuf::ArenaOptions options;  // as the server's
  options.max_block_size = rapidplan::ParseCostModel::kArenaMaxBlockBytes;
  google::protobuf::Arena arena(options);
  google::protobuf::Message* message = prototype->New(&arena);
  if (!message->ParseFromString(bytes)) return 0;
  if (!walked) {
    std::fprintf(stderr, "fuzz_request_walk: protobuf parses this %s, the walk refuses it: %s\n",
                 prototype->GetDescriptor()->full_name().c_str(), error.c_str());
    std::abort();
  }
  const uint64_t arena_bytes = arena.SpaceAllocated();
  const uint64_t used = message->SpaceUsedLong();
  if (bound < arena_bytes || bound < used) {
    std::fprintf(stderr,
                 "fuzz_request_walk: %s of %zu bytes: bound %llu under what the parse allocated "
                 "(arena %llu, SpaceUsedLong %llu)\n",
                 prototype->GetDescriptor()->full_name().c_str(), bytes.size(),
                 static_cast<unsigned long long>(bound), static_cast<unsigned long long>(arena_bytes),
                 static_cast<unsigned long long>(used));
    std::abort();
  }
  return 0;
}
