// `rapidplan-client info`: what GetServerInfo reports (version, instruction set, planning threads,
// request limits), one item a line.
#pragma once

#include <string>

namespace rapidplan {

struct InfoOptions {
  std::string target;
  double deadline_ms = 1000.0;
};

// Returns 0, or 1 after printing `error: CODE: message` on stderr.
int RunInfoCommand(const InfoOptions& options);

}  // namespace rapidplan
