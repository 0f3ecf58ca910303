// rapidplan-server: the gRPC planning service. See docs/server.md for the flags and the contract.
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <thread>

#include <arpa/inet.h>
#include <malloc.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <condition_variable>
#include <mutex>

#include <CLI/CLI.hpp>
#include <grpc/support/log.h>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/security/auth_metadata_processor.h>
#include <grpcpp/security/server_credentials.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "kernels/text.h"
#include "server/log_limit.h"
#include "server/metrics_http.h"
#include "server/planner_service.h"

namespace {

using rapidplan::ReadFile;
using rapidplan::Trim;

// Splits "host:port" ("[v6]:port" for IPv6). False without a port of 1-5 digits: gRPC would
// take "127.0.0.1" alone as host 127.0.0.1, port 443.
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
      loopback = loopback && IN6_IS_ADDR_LOOPBACK(&reinterpret_cast<sockaddr_in6*>(a->ai_addr)->sin6_addr);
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
        std::string(path->second.data(), path->second.size()).rfind("/grpc.health.v1.Health/", 0) == 0) {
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

// The OpenMP wait policy: passive unless the caller chose one. An OpenMP thread that waits (for
// the next team, or at a team's closing barrier) spins by default, for milliseconds, on a core that
// admission control has given to another call, which can make a 2-thread team slower than one
// thread while another process holds a core. GCC's libgomp reads its environment in a library
// constructor, before main, so setenv here would come too late (the workers would still spin).
// Hence: set it, and run this binary again, once.
void EnsurePassiveOpenMpWait(char** argv) {
  if (std::getenv("OMP_WAIT_POLICY") != nullptr) return;
  setenv("OMP_WAIT_POLICY", "passive", 1);
  execv("/proc/self/exe", argv);
  std::fprintf(stderr,
               "rapidplan-server: warning: could not re-execute with OMP_WAIT_POLICY=passive (%s); "
               "Check teams' OpenMP threads will spin while waiting: set it before starting\n",
               std::strerror(errno));
}

// Raises the soft limit on open descriptors to the hard one: every connection costs one, and a
// listener that hits the limit (1024 under systemd's default) stops accepting for good.
void RaiseDescriptorLimit() {
  rlimit limit{};
  if (getrlimit(RLIMIT_NOFILE, &limit) != 0) return;
  const rlim_t before = limit.rlim_cur;
  if (limit.rlim_cur < limit.rlim_max) {
    limit.rlim_cur = limit.rlim_max;
    if (setrlimit(RLIMIT_NOFILE, &limit) != 0) limit.rlim_cur = before;
  }
  spdlog::info("open descriptors: at most {} (soft limit {} at start, hard limit {})",
               static_cast<uint64_t>(limit.rlim_cur), static_cast<uint64_t>(before),
               static_cast<uint64_t>(limit.rlim_max));
}

// Whether the gRPC listener at host:port still accepts: connects, sends the HTTP/2 client preface
// and waits up to 2 s for any answer (the server's SETTINGS, a TLS alert, or a close). A listener
// that has stopped accepting (descriptors exhausted) leaves the connection in its backlog,
// unanswered.
bool ListenerAnswers(const std::string& host, int port) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  std::string name = host;
  if (name.size() >= 2 && name.front() == '[') name = name.substr(1, name.size() - 2);
  if (name == "0.0.0.0" || name.empty()) name = "127.0.0.1";
  if (name == "::") name = "::1";
  if (getaddrinfo(name.c_str(), std::to_string(port).c_str(), &hints, &found) != 0) return true;
  bool answered = false;
  const int fd = socket(found->ai_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd >= 0) {
    timeval timeout{2, 0};
    setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &timeout, sizeof timeout);
    if (connect(fd, found->ai_addr, found->ai_addrlen) == 0) {
      static const char kPreface[] = "PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n\0\0\0\4\0\0\0\0\0";
      send(fd, kPreface, sizeof kPreface - 1, MSG_NOSIGNAL);
      pollfd p{fd, POLLIN, 0};
      answered = poll(&p, 1, 2000) > 0;
    }
    close(fd);
  }
  freeaddrinfo(found);
  return answered;
}

// gRPC's own log lines (failed handshakes, accept errors) through spdlog, at most 20 a second: a
// client making handshakes fail must not fill the disk.
void GrpcLog(gpr_log_func_args* args) {
  static rapidplan::LogLimit limit(20);
  std::string note;
  if (!limit.Allow(&note)) return;
  const auto level = args->severity == GPR_LOG_SEVERITY_ERROR  ? spdlog::level::err
                     : args->severity == GPR_LOG_SEVERITY_INFO ? spdlog::level::info
                                                               : spdlog::level::debug;
  spdlog::log(level, "grpc: {}{} ({}:{})", args->message, note, args->file, args->line);
}

int UsageError(const std::string& message) {
  std::fprintf(stderr, "rapidplan-server: %s\n", message.c_str());
  return 2;
}

}  // namespace

// Freed request-sized buffers (a Label call's rows and results, megabytes) stay in malloc's heaps
// instead of going back to the kernel after every call: re-faulting them can cost as much as
// decoding them. Memory in use is still bounded by the calls in flight.
void KeepFreedBuffers() {
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
}

int main(int argc, char** argv) {
  EnsurePassiveOpenMpWait(argv);  // first: before anything else runs or is printed
  KeepFreedBuffers();
  std::string listen = "127.0.0.1:50051";
  std::string metrics_listen;
  std::string tls_cert, tls_key, tls_client_ca, token_file;
  rapidplan::ServiceOptions options;
  options.threads = std::max(1u, std::thread::hardware_concurrency());
  int64_t max_queued_calls = -1;
  uint32_t handshake_timeout_ms = 10000;
  uint32_t max_connection_idle_ms = 300000;
  uint32_t listener_probe_ms = 5000;

  CLI::App app{
      "rapidplan-server: plans minimum-jerk quadcopter trajectories through convex obstacles and\n"
      "depth images. Serves rapidplan.v1.Planner (Plan, PlanBatch, PlanStream, Check, Label,\n"
      "LabelStream, GetServerInfo, GetStats) with gRPC health checking and server reflection.\n"
      "Stops gracefully on SIGINT / SIGTERM: calls in flight finish first (up to 10 s).\n"
      "A bearer token is read from --token-file or the environment variable RAPIDPLAN_TOKEN."};
  bool allow_remote = false;
  app.add_option("--listen", listen,
                 "address to listen on, host:port; port 0 picks a free port (printed at start). "
                 "Only loopback addresses unless --allow-remote")
      ->capture_default_str();
  app.add_flag("--allow-remote", allow_remote,
               "allow --listen / --metrics-listen addresses other than loopback (127.0.0.0/8, "
               "[::1], localhost); use TLS and a token when you do");
  app.add_option("--threads", options.threads, "planning slots: calls (or batch workers) that run at once")
      ->check(CLI::Range(1u, 1024u))
      ->capture_default_str();
  app.add_option("--default-request-threads", options.default_request_threads,
                 "team of a Plan (convex scene) or Check call whose request asks for threads 0; "
                 "a call never gets more than the planning slots free when it starts")
      ->check(CLI::Range(1u, 256u))
      ->capture_default_str();
  app.add_option("--max-queued-calls", max_queued_calls,
                 "calls that may wait for a planning slot; more are refused with "
                 "RESOURCE_EXHAUSTED at once (default 4 x --threads)")
      ->check(CLI::Range(int64_t{0}, int64_t{1} << 20));
  app.add_option("--max-batch-problems", options.max_batch_problems,
                 "most problems in one PlanBatch call")
      ->check(CLI::Range(1u, 1u << 20))
      ->capture_default_str();
  app.add_option("--stream-idle-timeout-ms", options.stream_idle_timeout_ms,
                 "a PlanStream session with no frame for this long (from its start or its last "
                 "frame) ends and frees its planning slot")
      ->check(CLI::Range(1u, 3600u * 1000u))
      ->capture_default_str();
  app.add_option("--max-call-ms", options.max_call_ms,
                 "longest a Plan, PlanBatch or Check call may take, queueing included, whatever "
                 "its deadline (0: no bound); PlanStream sessions are bounded by "
                 "--stream-idle-timeout-ms instead")
      ->check(CLI::Range(0u, 24u * 3600u * 1000u))
      ->capture_default_str();
  app.add_option("--max-reply-bytes", options.max_reply_bytes,
                 "largest reply: a call whose reply could exceed it (estimated from the request "
                 "before any work) is refused with RESOURCE_EXHAUSTED")
      ->check(CLI::Range(uint64_t{1024}, uint64_t{1} << 31))
      ->capture_default_str();
  app.add_option("--max-batch-sample-points", options.max_batch_sample_points,
                 "most sample points asked for by all problems of one PlanBatch")
      ->check(CLI::Range(uint64_t{0}, uint64_t{1} << 40))
      ->capture_default_str();
  app.add_option("--max-batch-pixels", options.max_batch_pixels,
                 "most depth-image pixels (width x height) in all problems of one PlanBatch")
      ->check(CLI::Range(uint64_t{0}, uint64_t{1} << 40))
      ->capture_default_str();
  app.add_option("--max-batch-obstacles", options.max_batch_obstacles,
                 "most obstacles in all problems of one PlanBatch")
      ->check(CLI::Range(uint64_t{0}, uint64_t{1} << 40))
      ->capture_default_str();
  app.add_option("--max-obstacles", options.limits.max_obstacles, "most obstacles in one scene")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-budget-ms", options.limits.max_budget_ms, "longest planning budget (ms)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-check-items", options.limits.max_check_items,
                 "most trajectories in one Check call")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-message-bytes", options.max_message_bytes, "largest request accepted")
      ->check(CLI::Range(uint64_t{1024}, uint64_t{1} << 30))
      ->capture_default_str();
  app.add_option("--handshake-timeout-ms", handshake_timeout_ms,
                 "a connection that has not completed its TLS and HTTP/2 handshake by then is "
                 "closed (gRPC's default is 120 s)")
      ->check(CLI::Range(100u, 600000u))
      ->capture_default_str();
  app.add_option("--max-connection-idle-ms", max_connection_idle_ms,
                 "a connection with no call for this long is closed with GOAWAY (clients "
                 "reconnect when they next call); 0: never")
      ->check(CLI::Range(0u, 24u * 3600u * 1000u))
      ->capture_default_str();
  app.add_option("--listener-probe-ms", listener_probe_ms,
                 "how often the server connects to its own gRPC port; while that gets no answer "
                 "within 2 s (the listener stopped accepting, e.g. out of descriptors) health "
                 "checks say NOT_SERVING; 0: no probe")
      ->check(CLI::Range(0u, 3600u * 1000u))
      ->capture_default_str();
  app.add_option("--metrics-listen", metrics_listen,
                 "serve Prometheus text exposition at http://HOST:PORT/metrics (port 0 picks one, "
                 "printed as `metrics on HOST:PORT`); loopback only unless --allow-remote");
  app.add_option("--tls-cert", tls_cert, "PEM server certificate chain: serve TLS (needs --tls-key)")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-key", tls_key, "PEM private key of --tls-cert")->check(CLI::ExistingFile);
  app.add_option("--tls-client-ca", tls_client_ca,
                 "PEM CA bundle: require client certificates signed by it (mutual TLS)")
      ->check(CLI::ExistingFile);
  app.add_option("--token-file", token_file,
                 "file holding the bearer token every call must send as metadata "
                 "\"authorization: Bearer <token>\" (needs TLS); RAPIDPLAN_TOKEN works too")
      ->check(CLI::ExistingFile);
  app.add_flag("--scalar-path", options.use_scalar_path,
               "plan every request with the scalar reference kernels instead of the batched SIMD "
               "ones (same answers, slower; for comparison). GetServerInfo and each reply's "
               "stats.simd_target then say \"scalar (forced)\" instead of the SIMD target");
  CLI11_PARSE(app, argc, argv);
  options.max_queued_calls = max_queued_calls >= 0 ? static_cast<uint32_t>(max_queued_calls)
                                                   : 4 * options.threads;
  for (const auto& [flag, address] : {std::pair{"--listen", listen}, std::pair{"--metrics-listen", metrics_listen}}) {
    std::string host, port;
    if (address.empty() || address.rfind("unix:", 0) == 0 || SplitHostPort(address, &host, &port)) continue;
    return UsageError(std::string(flag) + " " + address +
                      " is not HOST:PORT ([IPv6]:PORT for IPv6; port 0 picks a free one)");
  }
  if (!allow_remote && !IsLoopback(listen)) {
    return UsageError("--listen " + listen +
                      " is not a loopback address (127.0.0.0/8, ::1, localhost; names are resolved); "
                      "pass --allow-remote to serve other hosts");
  }
  if (!metrics_listen.empty() && !allow_remote && !IsLoopback(metrics_listen)) {
    return UsageError("--metrics-listen " + metrics_listen +
                      " is not a loopback address (127.0.0.0/8, ::1, localhost; names are resolved); "
                      "pass --allow-remote to serve other hosts");
  }
  if (tls_cert.empty() != tls_key.empty()) {
    return UsageError("--tls-cert and --tls-key go together");
  }
  const bool tls = !tls_cert.empty();
  if (!tls_client_ca.empty() && !tls) return UsageError("--tls-client-ca needs --tls-cert and --tls-key");
  std::string token;
  if (!token_file.empty()) {
    if (!ReadFile(token_file, &token).ok()) return UsageError("--token-file " + token_file + ": cannot read");
    token = Trim(token);
    if (token.empty()) return UsageError("--token-file " + token_file + " is empty");
  } else if (const char* env = std::getenv("RAPIDPLAN_TOKEN"); env && *env) {
    token = Trim(env);
  }
  if (!token.empty() && !tls) {
    return UsageError(
        "a bearer token (--token-file or RAPIDPLAN_TOKEN) needs TLS (--tls-cert, --tls-key): over "
        "plaintext anyone on the path could read it");
  }

  std::shared_ptr<grpc::ServerCredentials> credentials;
  if (tls) {
    grpc::SslServerCredentialsOptions ssl(GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
    grpc::SslServerCredentialsOptions::PemKeyCertPair pair;
    if (!ReadFile(tls_cert, &pair.cert_chain).ok()) return UsageError("--tls-cert " + tls_cert + ": cannot read");
    if (!ReadFile(tls_key, &pair.private_key).ok()) return UsageError("--tls-key " + tls_key + ": cannot read");
    if (pair.cert_chain.find("-----BEGIN CERTIFICATE-----") == std::string::npos) {
      return UsageError("--tls-cert " + tls_cert + " holds no PEM certificate");
    }
    if (pair.private_key.find("PRIVATE KEY-----") == std::string::npos) {
      return UsageError("--tls-key " + tls_key + " holds no PEM private key");
    }
    ssl.pem_key_cert_pairs.push_back(pair);
    if (!tls_client_ca.empty()) {
      if (!ReadFile(tls_client_ca, &ssl.pem_root_certs).ok()) {
        return UsageError("--tls-client-ca " + tls_client_ca + ": cannot read");
      }
      if (ssl.pem_root_certs.find("-----BEGIN CERTIFICATE-----") == std::string::npos) {
        return UsageError("--tls-client-ca " + tls_client_ca + " holds no PEM certificate");
      }
      ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
    }
    credentials = grpc::SslServerCredentials(ssl);
    if (!token.empty()) {
      credentials->SetAuthMetadataProcessor(std::make_shared<BearerTokenProcessor>(token));
    }
  } else {
    credentials = grpc::InsecureServerCredentials();
  }

  spdlog::set_default_logger(spdlog::stderr_color_mt("rapidplan-server"));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");
  gpr_set_log_function(GrpcLog);
  RaiseDescriptorLimit();

  // Signals are taken by one thread with sigwait, so no handler runs inside gRPC's threads.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  rapidplan::PlannerService service(options);
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(listen, credentials, &port);
  builder.SetMaxReceiveMessageSize(static_cast<int>(options.max_message_bytes));
  // A backstop behind the estimate each call makes before its work (--max-reply-bytes).
  builder.SetMaxSendMessageSize(static_cast<int>(std::min<uint64_t>(options.max_reply_bytes, INT32_MAX)));
  builder.AddChannelArgument(GRPC_ARG_SERVER_HANDSHAKE_TIMEOUT_MS, static_cast<int>(handshake_timeout_ms));
  if (max_connection_idle_ms > 0) {
    builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_IDLE_MS, static_cast<int>(max_connection_idle_ms));
  }
  builder.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server || port == 0) {
    spdlog::error("cannot listen on {}{}", listen,
                  tls ? " (or the TLS credentials are unusable: are --tls-cert and --tls-key a "
                        "matching PEM certificate chain and key?)"
                      : "");
    return 1;
  }
  const std::string host = listen.substr(0, listen.rfind(':'));

  // The metrics line comes before the `listening on` line, which tells readers start-up is done.
  rapidplan::MetricsHttpServer metrics([&service] { return service.PrometheusText(); });
  if (!metrics_listen.empty()) {
    std::string error;
    if (!metrics.Start(metrics_listen, &error)) {
      spdlog::error("{}", error);
      server->Shutdown();
      return 1;
    }
    const std::string metrics_host = metrics_listen.substr(0, metrics_listen.rfind(':'));
    spdlog::info("metrics on http://{}:{}/metrics", metrics_host, metrics.port());
    std::printf("metrics on %s:%d\n", metrics_host.c_str(), metrics.port());
  }
  spdlog::info(
      "rapidplan-server {} listening on {}:{} ({}; {} planning threads, queue {}, simd {}, "
      "default request team {}, OMP_WAIT_POLICY={})",
      RAPIDPLAN_VERSION, host, port,
      !tls ? "plaintext" : tls_client_ca.empty() ? "TLS" : "mutual TLS",
      options.threads, options.max_queued_calls, rapidplan::ServedSimdTarget(options.use_scalar_path),
      options.default_request_threads, std::getenv("OMP_WAIT_POLICY"));
  if (!token.empty()) spdlog::info("bearer token required (health checks excepted)");
  std::printf("listening on %s:%d\n", host.c_str(), port);
  std::fflush(stdout);

  // The listener probe: health follows whether the gRPC port still accepts.
  std::mutex probe_mutex;
  std::condition_variable probe_stop;
  bool probe_stopping = false;
  std::thread probe;
  if (listener_probe_ms > 0 && listen.rfind("unix:", 0) != 0) {
    probe = std::thread([&] {
      bool serving = true;
      std::unique_lock<std::mutex> lock(probe_mutex);
      while (!probe_stop.wait_for(lock, std::chrono::milliseconds(listener_probe_ms),
                                  [&] { return probe_stopping; })) {
        lock.unlock();
        const bool answers = ListenerAnswers(host, port);
        lock.lock();
        if (answers == serving || probe_stopping) continue;
        serving = answers;
        server->GetHealthCheckService()->SetServingStatus(serving);
        if (serving) {
          spdlog::info("the gRPC listener answers again: health SERVING");
        } else {
          spdlog::error("the gRPC listener on {}:{} does not answer (out of descriptors?): health "
                        "NOT_SERVING", host, port);
        }
      }
    });
  }

  int signal_number = 0;
  sigwait(&stop_signals, &signal_number);
  {
    std::lock_guard<std::mutex> lock(probe_mutex);
    probe_stopping = true;
  }
  probe_stop.notify_all();  // joined after the server stops: a probe in flight takes up to 2 s
  spdlog::info("{} received: finishing calls in flight, then stopping", strsignal(signal_number));
  service.BeginShutdown();
  server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(10));
  server->Wait();
  if (probe.joinable()) probe.join();
  metrics.Stop();
  spdlog::info("rapidplan-server stopped");
  return 0;
}
