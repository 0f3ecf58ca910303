// The client's side of gRPC: channels to a target, call deadlines, and status codes by name.
//
// Example:
//   auto channel = MakeChannel("127.0.0.1:50051", /*own_connection=*/false);
//   auto stub = v1::Planner::NewStub(channel);
//   grpc::ClientContext context;
//   SetDeadlineFromNow(&context, 1000.0);
//   grpc::Status status = stub->GetServerInfo(&context, request, &info);
//   if (!status.ok()) std::fprintf(stderr, "error: %s\n", FormatRpcError(status).c_str());
#pragma once

#include <memory>
#include <string>

#include <grpcpp/channel.h>
#include <grpcpp/client_context.h>
#include <grpcpp/support/status.h>

namespace rapidplan {

// Insecure channel to `target` (host:port or any gRPC target URI). With `own_connection`, the
// channel gets its own subchannel pool, so it opens its own TCP connection instead of sharing
// the process-wide one that gRPC otherwise gives every channel to the same target.
//
// Several servers: a comma list of numeric addresses ("127.0.0.1:5001,127.0.0.1:5002") becomes
// the target "ipv4:127.0.0.1:5001,127.0.0.1:5002" ("ipv6:" when it starts with '['), and it and
// any "dns:" target get the service config {"loadBalancingConfig":[{"round_robin":{}}]}: gRPC
// itself connects to every address and spreads the calls round robin (a DNS name with many
// records included).
std::shared_ptr<grpc::Channel> MakeChannel(const std::string& target, bool own_connection);

// The gRPC target for `target` as above; *balanced tells whether round_robin applies.
std::string ChannelTarget(const std::string& target, bool* balanced);

// Sets the call's deadline `deadline_ms` milliseconds from now.
void SetDeadlineFromNow(grpc::ClientContext* context, double deadline_ms);

// The canonical name of a gRPC status code, e.g. "DEADLINE_EXCEEDED".
std::string StatusCodeName(grpc::StatusCode code);

// "CODE: message", the form every command prints after "error: ".
std::string FormatRpcError(const grpc::Status& status);

}  // namespace rapidplan
