// The command line of rapidplan-server: its flags gathered in one struct, their registration
// with CLI11, the checks that follow parsing (address forms, loopback unless --allow-remote, TLS
// files that go together, the bearer token) and the server credentials they make.
//
//   rapidplan::ServerFlags flags;
//   CLI::App app{"rapidplan-server"};
//   rapidplan::AddServerFlags(&app, &flags);
//   CLI11_PARSE(app, argc, argv);
//   std::string token;
//   std::string problem = rapidplan::CheckServerFlags(&flags, &token);
//   std::shared_ptr<grpc::ServerCredentials> credentials;
//   if (problem.empty()) problem = rapidplan::MakeServerCredentials(flags, token, &credentials);
//   // a non-empty problem is the usage error to print (exit status 2)
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include <grpcpp/security/server_credentials.h>

#include "server/planner_service.h"

namespace CLI {
class App;
}  // namespace CLI

namespace rapidplan {

// Every flag of rapidplan-server, with its default.
struct ServerFlags {
  ServerFlags();

  std::string listen = "127.0.0.1:50051";
  std::string metrics_listen;
  bool allow_remote = false;
  std::string tls_cert, tls_key, tls_client_ca, token_file;
  ServiceOptions service;         // threads default to the hardware's
  int64_t max_queued_calls = -1;  // -1: 4 x --threads (CheckServerFlags sets service's)
  uint32_t handshake_timeout_ms = 10000;
  uint32_t max_connection_idle_ms = 300000;
  uint32_t listener_probe_ms = 5000;
  // Plaintext TCP only: connections open at once (server/capped_listener.h); 0: gRPC's own
  // listener, uncapped.
  uint32_t max_connections = 10000;

  bool tls() const { return !tls_cert.empty(); }
};

// Registers every flag on `app`, bound to the fields of `*flags`.
void AddServerFlags(CLI::App* app, ServerFlags* flags);

// After parsing: sets flags->service.max_queued_calls, checks the addresses and the TLS flags,
// and reads the bearer token (from --token-file, else RAPIDPLAN_TOKEN; empty when neither) into
// `*token`. Returns the usage error, or "" when the flags are usable.
std::string CheckServerFlags(ServerFlags* flags, std::string* token);

// The credentials to listen with: TLS (mutual with --tls-client-ca, a bearer token check when
// `token` is not empty) or plaintext. Returns the usage error (a file that cannot be read or is
// not PEM), or "".
std::string MakeServerCredentials(const ServerFlags& flags, const std::string& token,
                                  std::shared_ptr<grpc::ServerCredentials>* credentials);

// Splits "host:port" ("[v6]:port" for IPv6). False without a port of 1-5 digits: gRPC would
// take "127.0.0.1" alone as host 127.0.0.1, port 443.
bool SplitHostPort(const std::string& address, std::string* host, std::string* port);

}  // namespace rapidplan
