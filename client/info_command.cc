#include "client/info_command.h"

#include <cstdio>

#include <grpcpp/grpcpp.h>

#include "client/rpc.h"
#include "rapidplan/v1/planner.grpc.pb.h"

namespace rapidplan {
namespace {

// Limits the server leaves at 0 are ones it does not report.
void PrintLimit(const char* name, double value, const char* unit) {
  if (value == 0) std::printf("  %-20s not reported\n", name);
  else std::printf("  %-20s %.15g%s\n", name, value, unit);
}

}  // namespace

int RunInfoCommand(const InfoOptions& options) {
  auto stub = v1::Planner::NewStub(MakeChannel(options.target, /*own_connection=*/false));
  grpc::ClientContext context;
  PrepareCall(&context, options.deadline_ms);
  v1::ServerInfo info;
  const grpc::Status status = stub->GetServerInfo(&context, v1::GetServerInfoRequest(), &info);
  if (!status.ok()) {
    std::fprintf(stderr, "error: %s\n", FormatRpcError(status).c_str());
    return 1;
  }
  std::printf("target:           %s\n", options.target.c_str());
  std::printf("version:          %s\n", info.version().c_str());
  std::printf("simd target:      %s\n", info.simd_target().c_str());
  std::printf("planning threads: %u\n", info.threads());
  const v1::ServerLimits& l = info.limits();
  std::printf("limits:\n");
  PrintLimit("max message", static_cast<double>(l.max_message_bytes()), " bytes");
  PrintLimit("max image pixels", l.max_image_pixels(), "");
  PrintLimit("max obstacles", l.max_obstacles(), "");
  PrintLimit("max check items", l.max_check_items(), "");
  PrintLimit("max batch problems", l.max_batch_problems(), "");
  PrintLimit("max budget", l.max_budget_ms(), " ms");
  PrintLimit("max queued calls", l.max_queued_calls(), "");
  PrintLimit("max reply", static_cast<double>(l.max_reply_bytes()), " bytes");
  PrintLimit("max call time", l.max_call_ms(), " ms");
  PrintLimit("max batch samples", static_cast<double>(l.max_batch_sample_points()), "");
  PrintLimit("max batch pixels", static_cast<double>(l.max_batch_pixels()), "");
  PrintLimit("max batch obstacles", static_cast<double>(l.max_batch_obstacles()), "");
  PrintLimit("stream idle timeout", l.stream_idle_timeout_ms(), " ms");
  PrintLimit("max call memory", static_cast<double>(l.max_call_memory_bytes()), " bytes");
  PrintLimit("max server memory", static_cast<double>(l.max_server_memory_bytes()), " bytes");
  // 0 is a reported value here: no cap (TLS or a unix: address, or --max-connections 0).
  if (l.max_connections() > 0) PrintLimit("max connections", l.max_connections(), "");
  else std::printf("  %-20s none (or not reported)\n", "max connections");
  return 0;
}

}  // namespace rapidplan
