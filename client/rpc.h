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
std::shared_ptr<grpc::Channel> MakeChannel(const std::string& target, bool own_connection);

// Sets the call's deadline `deadline_ms` milliseconds from now.
void SetDeadlineFromNow(grpc::ClientContext* context, double deadline_ms);

// The canonical name of a gRPC status code, e.g. "DEADLINE_EXCEEDED".
std::string StatusCodeName(grpc::StatusCode code);

// "CODE: message", the form every command prints after "error: ".
std::string FormatRpcError(const grpc::Status& status);

}  // namespace rapidplan
