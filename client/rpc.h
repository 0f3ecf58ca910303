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
#include <vector>

#include <grpcpp/channel.h>
#include <grpcpp/client_context.h>
#include <grpcpp/support/status.h>

namespace rapidplan {

// Channel to `target` (plaintext, or TLS per SetClientSecurity) (host:port or any gRPC target URI). With `own_connection`, the
// channel gets its own subchannel pool, so it opens its own TCP connection instead of sharing
// the process-wide one that gRPC otherwise gives every channel to the same target.
//
// Several servers: a comma list of numeric addresses ("127.0.0.1:5001,127.0.0.1:5002") becomes
// the target "ipv4:127.0.0.1:5001,127.0.0.1:5002" ("ipv6:" when it starts with '['), and it and
// any "dns:" target get the service config {"loadBalancingConfig":[{"round_robin":{}}]}: gRPC
// itself connects to every address and spreads the calls round robin (a DNS name with many
// records included).
// `authority`, when given, is the name the channel's calls carry (:authority) and that TLS verifies
// the server's certificate against, for a channel to one address of a name (ServerTargets).
std::shared_ptr<grpc::Channel> MakeChannel(const std::string& target, bool own_connection,
                                           const std::string& authority = "");

// The servers a --target names, one gRPC target each, for a job that keeps a stream open to every
// server: a comma list of addresses, split; "ipv4:a:1,b:2" and "ipv6:[a]:1,[b]:2", one URI per
// address; "dns:NAME:PORT" or "dns:///NAME:PORT" resolved once, now, by the system resolver
// (getaddrinfo: every A and AAAA record, as a Kubernetes headless Service answers with one per
// ready pod) into "ipv4:IP:PORT" / "ipv6:[IP]:PORT", with *authority set to "NAME:PORT"; one
// address, as it is. Empty for what it does not expand (a dns: target naming its own DNS server,
// unix:, other schemes): the caller then uses the target's own channel. *error names a name that
// does not resolve.
std::vector<std::string> ServerTargets(const std::string& target, std::string* authority,
                                       std::string* error);

// The gRPC target for `target` as above; *balanced tells whether round_robin applies.
std::string ChannelTarget(const std::string& target, bool* balanced);

// Transport security and authentication of every channel and call the process makes (the server
// side follows the same convention):
//  - ca_pem set: TLS (grpc::SslCredentials) trusting these root certificates; cert/key set:
//    mutual TLS with this client certificate (with no CA given, the system roots are trusted);
//    neither: plaintext (InsecureChannelCredentials).
//  - token set: every call carries the metadata "authorization: Bearer <token>" (also over a
//    plaintext channel, where anyone on the path can read it).
struct ClientSecurity {
  std::string ca_pem, cert_pem, key_pem;
  std::string token;
  bool tls() const { return !ca_pem.empty() || !cert_pem.empty(); }
};

// Reads the files of --tls-ca, --tls-cert, --tls-key and --token-file (any may be ""; without
// --token-file the environment variable RAPIDPLAN_TOKEN is used when set). Returns "" or a
// message naming the flag, e.g. "--tls-cert needs --tls-key" or "--token-file: x is empty".
std::string LoadClientSecurity(const std::string& ca_file, const std::string& cert_file,
                               const std::string& key_file, const std::string& token_file,
                               ClientSecurity* out);

// Sets the process-wide security used by MakeChannel and PrepareCall (before any channel).
void SetClientSecurity(const ClientSecurity& security);
const ClientSecurity& GetClientSecurity();

// Prepares a call: its deadline `deadline_ms` milliseconds from now and, with a token, the
// authorization metadata.
void PrepareCall(grpc::ClientContext* context, double deadline_ms);

// Sets the call's deadline `deadline_ms` milliseconds from now (only; see PrepareCall).
void SetDeadlineFromNow(grpc::ClientContext* context, double deadline_ms);

// The canonical name of a gRPC status code, e.g. "DEADLINE_EXCEEDED".
std::string StatusCodeName(grpc::StatusCode code);

// "CODE: message", the form every command prints after "error: ".
std::string FormatRpcError(const grpc::Status& status);

}  // namespace rapidplan
