#include "server/server_options.h"

#include <algorithm>
#include <cstdlib>
#include <thread>
#include <utility>

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <CLI/CLI.hpp>
#include <grpcpp/security/auth_metadata_processor.h>

#include "kernels/text.h"
#include "server/listener_guard.h"

namespace rapidplan {

bool SplitHostPort(const std::string& address, std::string* host, std::string* port) {
  const size_t colon = address.rfind(':');
  if (colon == std::string::npos || colon + 1 == address.size() || address.size() - colon - 1 > 5) {
    return false;
  }
  *port = address.substr(colon + 1);
  if (port->find_first_not_of("0123456789") != std::string::npos) return false;
  *host = address.substr(0, colon);
  // An IPv6 address without brackets ("::1") has colons left in the host.
  return host->find(':') == std::string::npos || (host->front() == '[' && host->back() == ']');
}

namespace {

// Whether `host` is loopback: localhost, or a name or address all of whose addresses are in
// 127.0.0.0/8 or ::1 (a name such as "127.example.com" is resolved, not trusted on its spelling).
bool IsLoopbackHost(std::string host) {
  if (host == "localhost") return true;
  if (host.size() >= 2 && host.front() == '[') host = host.substr(1, host.size() - 2);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  if (host.empty() || getaddrinfo(host.c_str(), nullptr, &hints, &found) != 0) return false;
  bool loopback = found != nullptr;
  for (addrinfo* a = found; a; a = a->ai_next) {
    if (a->ai_family == AF_INET) {
      const uint32_t ip = ntohl(reinterpret_cast<sockaddr_in*>(a->ai_addr)->sin_addr.s_addr);
      loopback = loopback && (ip >> 24) == 127;
    } else if (a->ai_family == AF_INET6) {
      loopback =
          loopback && IN6_IS_ADDR_LOOPBACK(&reinterpret_cast<sockaddr_in6*>(a->ai_addr)->sin6_addr);
    } else {
      loopback = false;
    }
  }
  freeaddrinfo(found);
  return loopback;
}

bool IsLoopback(const std::string& address) {
  if (address.rfind("unix:", 0) == 0) return true;  // local by definition
  std::string host, port;
  return SplitHostPort(address, &host, &port) && IsLoopbackHost(host);
}

// Checks "authorization: Bearer <token>" on every call except the health service's.
class BearerTokenProcessor final : public grpc::AuthMetadataProcessor {
 public:
  explicit BearerTokenProcessor(std::string token) : expected_("Bearer " + std::move(token)) {}
  bool IsBlocking() const override { return false; }

  grpc::Status Process(const InputMetadata& metadata, grpc::AuthContext*, OutputMetadata* consumed,
                       OutputMetadata*) override {
    const auto path = metadata.find(":path");
    if (path != metadata.end() &&
        std::string(path->second.data(), path->second.size()).rfind("/grpc.health.v1.Health/", 0) ==
            0) {
      return grpc::Status::OK;
    }
    const auto found = metadata.find("authorization");
    if (found == metadata.end()) {
      return grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                          "missing bearer token: send metadata \"authorization: Bearer <token>\"");
    }
    const std::string given(found->second.data(), found->second.size());
    // Constant time in the token's length: no early exit on the first differing byte.
    unsigned char diff = given.size() == expected_.size() ? 0 : 1;
    for (size_t i = 0; i < expected_.size(); ++i) {
      diff |= static_cast<unsigned char>(expected_[i] ^ (i < given.size() ? given[i] : 0));
    }
    if (diff != 0) return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "wrong bearer token");
    consumed->insert({"authorization", given});  // handlers never see the token
    return grpc::Status::OK;
  }

 private:
  const std::string expected_;
};

}  // namespace

ServerFlags::ServerFlags() { service.threads = std::max(1u, std::thread::hardware_concurrency()); }

void AddServerFlags(CLI::App* app, ServerFlags* flags) {
  app->add_option("--listen", flags->listen,
                  "address to listen on, host:port; port 0 picks a free port (printed at start). "
                  "Only loopback addresses unless --allow-remote")
      ->capture_default_str();
  app->add_flag("--allow-remote", flags->allow_remote,
                "allow --listen / --metrics-listen addresses other than loopback (127.0.0.0/8, "
                "[::1], localhost); use TLS and a token when you do");
  app->add_option("--threads", flags->service.threads,
                  "planning slots: calls (or batch workers) that run at once")
      ->check(CLI::Range(1u, 1024u))
      ->capture_default_str();
  app->add_option("--default-request-threads", flags->service.default_request_threads,
                  "team of a Plan (convex scene) or Check call whose request asks for threads 0; "
                  "a call never gets more than the planning slots free when it starts")
      ->check(CLI::Range(1u, 256u))
      ->capture_default_str();
  app->add_option("--max-queued-calls", flags->max_queued_calls,
                  "calls that may wait for a planning slot; more are refused with "
                  "RESOURCE_EXHAUSTED at once (default 4 x --threads)")
      ->check(CLI::Range(int64_t{0}, int64_t{1} << 20));
  app->add_option("--max-batch-problems", flags->service.max_batch_problems,
                  "most problems in one PlanBatch call")
      ->check(CLI::Range(1u, 1u << 20))
      ->capture_default_str();
  app->add_option("--stream-idle-timeout-ms", flags->service.stream_idle_timeout_ms,
                  "a PlanStream session with no frame for this long (from its start or its last "
                  "frame) ends and frees its planning slot")
      ->check(CLI::Range(1u, 3600u * 1000u))
      ->capture_default_str();
  app->add_option("--max-call-ms", flags->service.max_call_ms,
                  "longest a Plan, PlanBatch or Check call may take, queueing included, whatever "
                  "its deadline (0: no bound); PlanStream sessions are bounded by "
                  "--stream-idle-timeout-ms instead")
      ->check(CLI::Range(0u, 24u * 3600u * 1000u))
      ->capture_default_str();
  app->add_option("--max-reply-bytes", flags->service.max_reply_bytes,
                  "largest reply: a call whose reply could exceed it (estimated from the request "
                  "before any work) is refused with RESOURCE_EXHAUSTED")
      ->check(CLI::Range(uint64_t{1024}, uint64_t{1} << 31))
      ->capture_default_str();
  app->add_option("--max-batch-sample-points", flags->service.max_batch_sample_points,
                  "most sample points asked for by all problems of one PlanBatch")
      ->check(CLI::Range(uint64_t{0}, uint64_t{1} << 40))
      ->capture_default_str();
  app->add_option("--max-batch-pixels", flags->service.max_batch_pixels,
                  "most depth-image pixels (width x height) in all problems of one PlanBatch")
      ->check(CLI::Range(uint64_t{0}, uint64_t{1} << 40))
      ->capture_default_str();
  app->add_option("--max-batch-obstacles", flags->service.max_batch_obstacles,
                  "most obstacles in all problems of one PlanBatch")
      ->check(CLI::Range(uint64_t{0}, uint64_t{1} << 40))
      ->capture_default_str();
  app->add_option("--max-call-memory-bytes", flags->service.max_call_memory_bytes,
                  "most memory one request may need once parsed, bounded from its bytes before "
                  "parsing; a call over it is refused with RESOURCE_EXHAUSTED (streams: each "
                  "message)")
      ->check(CLI::Range(uint64_t{1} << 20, uint64_t{1} << 40))
      ->capture_default_str();
  app->add_option("--max-server-memory-bytes", flags->service.max_server_memory_bytes,
                  "most memory the requests of all calls in flight may need once parsed; a call "
                  "that would exceed it is refused with RESOURCE_EXHAUSTED (retry later)")
      ->check(CLI::Range(uint64_t{1} << 20, uint64_t{1} << 44))
      ->capture_default_str();
  app->add_option("--max-obstacles", flags->service.limits.max_obstacles,
                  "most obstacles in one scene")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app->add_option("--max-budget-ms", flags->service.limits.max_budget_ms,
                  "longest planning budget (ms)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app->add_option("--max-check-items", flags->service.limits.max_check_items,
                  "most trajectories in one Check call")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app->add_option("--max-message-bytes", flags->service.max_message_bytes,
                  "largest request accepted")
      ->check(CLI::Range(uint64_t{1024}, uint64_t{1} << 30))
      ->capture_default_str();
  app->add_option("--handshake-timeout-ms", flags->handshake_timeout_ms,
                  "a connection that has not completed its TLS and HTTP/2 handshake by then is "
                  "closed (gRPC's default is 120 s)")
      ->check(CLI::Range(100u, 600000u))
      ->capture_default_str();
  app->add_option("--max-connection-idle-ms", flags->max_connection_idle_ms,
                  "a connection with no call for this long is closed with GOAWAY (clients "
                  "reconnect when they next call); 0: never")
      ->check(CLI::Range(0u, 24u * 3600u * 1000u))
      ->capture_default_str();
  app->add_option("--listener-probe-ms", flags->listener_probe_ms,
                  "how often the server connects to its own gRPC port; while that gets no answer "
                  "within 2 s (the listener stopped accepting, e.g. out of descriptors) health "
                  "checks say NOT_SERVING, and after two such probes, once descriptors are free, "
                  "the server listens anew on the port; 0: no probe, no recovery")
      ->check(CLI::Range(0u, 3600u * 1000u))
      ->capture_default_str();
  app->add_option("--max-connections", flags->max_connections,
                  "plaintext TCP: most connections open at once (and at most the descriptor limit "
                  "less 64); one more is closed at once, and a connection that has not sent its "
                  "HTTP/2 preface within --handshake-timeout-ms is closed before gRPC sees it. "
                  "Not with TLS or "
                  "unix: (gRPC's own listener, uncapped); 0: gRPC's own listener for plaintext "
                  "too")
      ->check(CLI::Range(0u, 10000000u))
      ->capture_default_str();
  app->add_option("--metrics-listen", flags->metrics_listen,
                  "serve Prometheus text exposition at http://HOST:PORT/metrics (port 0 picks one, "
                  "printed as `metrics on HOST:PORT`); loopback only unless --allow-remote");
  app->add_option("--tls-cert", flags->tls_cert,
                  "PEM server certificate chain: serve TLS (needs --tls-key)")
      ->check(CLI::ExistingFile);
  app->add_option("--tls-key", flags->tls_key, "PEM private key of --tls-cert")
      ->check(CLI::ExistingFile);
  app->add_option("--tls-client-ca", flags->tls_client_ca,
                  "PEM CA bundle: require client certificates signed by it (mutual TLS)")
      ->check(CLI::ExistingFile);
  app->add_option("--token-file", flags->token_file,
                  "file holding the bearer token every call must send as metadata "
                  "\"authorization: Bearer <token>\" (needs TLS); RAPIDPLAN_TOKEN works too")
      ->check(CLI::ExistingFile);
  app->add_flag("--scalar-path", flags->service.use_scalar_path,
                "plan every request with the scalar reference kernels instead of the batched SIMD "
                "ones (same answers, slower; for comparison). GetServerInfo and each reply's "
                "stats.simd_target then say \"scalar (forced)\" instead of the SIMD target");
}

std::string CheckServerFlags(ServerFlags* flags_out, std::string* token) {
  ServerFlags& flags = *flags_out;
  token->clear();
  flags.service.max_queued_calls = flags.max_queued_calls >= 0
                                       ? static_cast<uint32_t>(flags.max_queued_calls)
                                       : 4 * flags.service.threads;
  flags.service.max_connections =
      ListenerIsCapped(flags.listen, flags.max_connections, !flags.tls()) ? flags.max_connections : 0;
  for (const auto& [flag, address] :
       {std::pair{"--listen", flags.listen}, std::pair{"--metrics-listen", flags.metrics_listen}}) {
    std::string host, port;
    if (address.empty() || address.rfind("unix:", 0) == 0 || SplitHostPort(address, &host, &port)) {
      continue;
    }
    return std::string(flag) + " " + address +
           " is not HOST:PORT ([IPv6]:PORT for IPv6; port 0 picks a free one)";
  }
  if (!flags.allow_remote && !IsLoopback(flags.listen)) {
    return "--listen " + flags.listen +
           " is not a loopback address (127.0.0.0/8, ::1, localhost; names are resolved); "
           "pass --allow-remote to serve other hosts";
  }
  if (!flags.metrics_listen.empty() && !flags.allow_remote && !IsLoopback(flags.metrics_listen)) {
    return "--metrics-listen " + flags.metrics_listen +
           " is not a loopback address (127.0.0.0/8, ::1, localhost; names are resolved); "
           "pass --allow-remote to serve other hosts";
  }
  if (flags.service.max_call_memory_bytes > flags.service.max_server_memory_bytes) {
    return "--max-call-memory-bytes " + std::to_string(flags.service.max_call_memory_bytes) +
           " is over --max-server-memory-bytes " +
           std::to_string(flags.service.max_server_memory_bytes);
  }
  if (flags.tls_cert.empty() != flags.tls_key.empty()) {
    return "--tls-cert and --tls-key go together";
  }
  const bool tls = flags.tls();
  if (!flags.tls_client_ca.empty() && !tls) return "--tls-client-ca needs --tls-cert and --tls-key";
  if (!flags.token_file.empty()) {
    if (!ReadFile(flags.token_file, token).ok()) {
      return "--token-file " + flags.token_file + ": cannot read";
    }
    *token = Trim(*token);
    if (token->empty()) return "--token-file " + flags.token_file + " is empty";
  } else if (const char* env = std::getenv("RAPIDPLAN_TOKEN"); env && *env) {
    *token = Trim(env);
  }
  if (!token->empty() && !tls) {
    return "a bearer token (--token-file or RAPIDPLAN_TOKEN) needs TLS (--tls-cert, --tls-key): "
           "over plaintext anyone on the path could read it";
  }
  return "";
}

std::string MakeServerCredentials(const ServerFlags& flags, const std::string& token,
                                  std::shared_ptr<grpc::ServerCredentials>* credentials) {
  if (flags.tls()) {
    grpc::SslServerCredentialsOptions ssl(GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
    grpc::SslServerCredentialsOptions::PemKeyCertPair pair;
    if (!ReadFile(flags.tls_cert, &pair.cert_chain).ok()) {
      return "--tls-cert " + flags.tls_cert + ": cannot read";
    }
    if (!ReadFile(flags.tls_key, &pair.private_key).ok()) {
      return "--tls-key " + flags.tls_key + ": cannot read";
    }
    if (pair.cert_chain.find("-----BEGIN CERTIFICATE-----") == std::string::npos) {
      return "--tls-cert " + flags.tls_cert + " holds no PEM certificate";
    }
    if (pair.private_key.find("PRIVATE KEY-----") == std::string::npos) {
      return "--tls-key " + flags.tls_key + " holds no PEM private key";
    }
    ssl.pem_key_cert_pairs.push_back(pair);
    if (!flags.tls_client_ca.empty()) {
      if (!ReadFile(flags.tls_client_ca, &ssl.pem_root_certs).ok()) {
        return "--tls-client-ca " + flags.tls_client_ca + ": cannot read";
      }
      if (ssl.pem_root_certs.find("-----BEGIN CERTIFICATE-----") == std::string::npos) {
        return "--tls-client-ca " + flags.tls_client_ca + " holds no PEM certificate";
      }
      ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
    }
    *credentials = grpc::SslServerCredentials(ssl);
    if (!token.empty()) {
      (*credentials)->SetAuthMetadataProcessor(std::make_shared<BearerTokenProcessor>(token));
    }
  } else {
    *credentials = grpc::InsecureServerCredentials();
  }
  return "";
}

}  // namespace rapidplan
