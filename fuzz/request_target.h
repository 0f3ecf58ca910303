// What the request fuzz targets (fuzz_plan_request, fuzz_check_request, fuzz_label_request)
// share: quiet protobuf logging, and the check every validation result gets.
//
//   extern "C" int LLVMFuzzerInitialize(int*, char***) {
//     rapidplan::fuzz::SilenceProtobufLogs();
//     return 0;
//   }
//   ...
//   if (!rapidplan::fuzz::CheckValidation("fuzz_plan_request", status)) return 0;
#pragma once

#include <cstdio>
#include <cstdlib>

#include <google/protobuf/stubs/logging.h>

#include "kernels/status.h"

namespace rapidplan::fuzz {

// protobuf logs every invalid UTF-8 string it parses; thousands of lines per second bury the
// fuzzer's own output.
inline void SilenceProtobufLogs() { google::protobuf::SetLogHandler(nullptr); }

// Prints the validation result with RAPIDPLAN_FUZZ_VERBOSE set (to see what a seed reaches) and
// aborts, naming `target`, on a rejection without a message. Returns status.ok().
inline bool CheckValidation(const char* target, const Status& status) {
  if (std::getenv("RAPIDPLAN_FUZZ_VERBOSE")) {
    std::fprintf(stderr, "%s\n", status.ok() ? "valid" : status.message().c_str());
  }
  if (!status.ok() && status.message().empty()) {
    std::fprintf(stderr, "%s: a rejection without a message\n", target);
    std::abort();
  }
  return status.ok();
}

}  // namespace rapidplan::fuzz
