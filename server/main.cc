// rapidplan-server: the gRPC planning service. See docs/server.md for the flags and the contract.
#include <algorithm>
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

#include <condition_variable>
#include <mutex>

#include <CLI/CLI.hpp>
#include <grpc/support/log.h>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/security/server_credentials.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "server/listener_guard.h"
#include "server/log_limit.h"
#include "server/memory_trim.h"
#include "server/metrics_http.h"
#include "server/planner_service.h"
#include "server/request_budget.h"
#include "server/server_options.h"

namespace {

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

constexpr const char* kDescription =
    "rapidplan-server: plans minimum-jerk quadcopter trajectories through convex obstacles and\n"
    "depth images. Serves rapidplan.v1.Planner (Plan, PlanBatch, PlanStream, Check, Label,\n"
    "LabelStream, GetServerInfo, GetStats) with gRPC health checking and server reflection.\n"
    "Stops gracefully on SIGINT / SIGTERM: calls in flight finish first (up to 10 s).\n"
    "A bearer token is read from --token-file or the environment variable RAPIDPLAN_TOKEN.";

// Builds and starts the gRPC server with the service, health checking and reflection on
// `listen` (flags.listen, or its port once known when the listener is rebuilt; none when empty:
// a CappedListener hands it connections); `*port` is the port it listens on (0 when it could
// not, or none).
std::unique_ptr<grpc::Server> BuildServer(
    const rapidplan::ServerFlags& flags, const std::string& listen,
    const std::shared_ptr<grpc::ServerCredentials>& credentials, grpc::Service* service,
    int* port) {
  const rapidplan::ServiceOptions& options = flags.service;
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  if (!listen.empty()) builder.AddListeningPort(listen, credentials, port);
  builder.SetMaxReceiveMessageSize(static_cast<int>(options.max_message_bytes));
  // A backstop behind the estimate each call makes before its work (--max-reply-bytes).
  builder.SetMaxSendMessageSize(
      static_cast<int>(std::min<uint64_t>(options.max_reply_bytes, INT32_MAX)));
  builder.AddChannelArgument(GRPC_ARG_SERVER_HANDSHAKE_TIMEOUT_MS,
                             static_cast<int>(flags.handshake_timeout_ms));
  if (flags.max_connection_idle_ms > 0) {
    builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_IDLE_MS,
                               static_cast<int>(flags.max_connection_idle_ms));
  }
  builder.RegisterService(service);
  return builder.BuildAndStart();
}

// Serves until SIGINT or SIGTERM (blocked in every thread, taken here by sigwait), then lets the
// calls in flight finish for up to 10 s. Returns the exit status.
int Serve(const rapidplan::ServerFlags& flags,
          const std::shared_ptr<grpc::ServerCredentials>& credentials, bool token_required,
          const sigset_t& stop_signals) {
  const rapidplan::ServiceOptions& options = flags.service;
  rapidplan::PlannerService service(options);
  // The service's methods are served through this one: each request bounded before it is parsed.
  rapidplan::MemoryBudget memory(options.max_call_memory_bytes, options.max_server_memory_bytes);
  rapidplan::StreamMethods streams;
  streams.Add<rapidplan::v1::PlanResponse, rapidplan::v1::PlanRequest>(
      "PlanStream", [&service](grpc::ServerContext* context, auto* stream, const auto& refusal) {
        return service.PlanStreamOn(context, stream, refusal);
      });
  streams.Add<rapidplan::v1::LabelChunkResult, rapidplan::v1::LabelChunk>(
      "LabelStream", [&service](grpc::ServerContext* context, auto* stream, const auto& refusal) {
        return service.LabelStreamOn(context, stream, refusal);
      });
  const std::unique_ptr<grpc::Service> budgeted = rapidplan::BudgetedService(
      &service, rapidplan::v1::PlanRequest::descriptor()->file()->FindServiceByName("Planner"),
      &memory, streams, [&service](const char* rpc, const grpc::Status& status, double ms) {
        service.CountRefused(rpc, status, ms);
      });
  // Plaintext TCP: a CappedListener accepts for the server (--max-connections). gRPC's own
  // listener (TLS, unix:): the listener probe rebuilds the server on the port if it dies.
  rapidplan::GuardedServer server(
      [&](const std::string& listen, int* port) {
        return BuildServer(flags, listen, credentials, budgeted.get(), port);
      },
      flags.listen, flags.listener_probe_ms, flags.max_connections, !flags.tls(),
      flags.handshake_timeout_ms);
  if (!server.Start()) {
    spdlog::error("cannot listen on {}{}", flags.listen,
                  flags.tls() ? " (or the TLS credentials are unusable: are --tls-cert and "
                                "--tls-key a matching PEM certificate chain and key?)"
                              : "");
    return 1;
  }
  const std::string& host = server.host();
  const int port = server.port();

  // The metrics line comes before the `listening on` line, which tells readers start-up is done.
  rapidplan::MetricsHttpServer metrics([&service] { return service.PrometheusText(); });
  if (!flags.metrics_listen.empty()) {
    std::string error;
    if (!metrics.Start(flags.metrics_listen, &error)) {
      spdlog::error("{}", error);
      server.Shutdown(std::chrono::system_clock::now());
      return 1;
    }
    const std::string metrics_host =
        flags.metrics_listen.substr(0, flags.metrics_listen.rfind(':'));
    spdlog::info("metrics on http://{}:{}/metrics", metrics_host, metrics.port());
    std::printf("metrics on %s:%d\n", metrics_host.c_str(), metrics.port());
  }
  spdlog::info(
      "rapidplan-server {} listening on {}:{} ({}; {} planning threads, queue {}, simd {}, "
      "default request team {}, OMP_WAIT_POLICY={})",
      RAPIDPLAN_VERSION, host, port,
      !flags.tls()                  ? "plaintext"
      : flags.tls_client_ca.empty() ? "TLS"
                                    : "mutual TLS",
      options.threads, options.max_queued_calls,
      rapidplan::ServedSimdTarget(options.use_scalar_path), options.default_request_threads,
      std::getenv("OMP_WAIT_POLICY"));
  if (token_required) spdlog::info("bearer token required (health checks excepted)");
  std::printf("listening on %s:%d\n", host.c_str(), port);
  std::fflush(stdout);

  // Memory freed after a burst goes back to the kernel (every 10 s, when over 64 MiB is free).
  rapidplan::FreeMemoryTrimmer trimmer(std::chrono::seconds(10), size_t{64} << 20);
  int signal_number = 0;
  sigwait(&stop_signals, &signal_number);
  spdlog::info("{} received: finishing calls in flight, then stopping", strsignal(signal_number));
  service.BeginShutdown();
  server.Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(10));
  metrics.Stop();
  spdlog::info("rapidplan-server stopped");
  return 0;
}

}  // namespace

// Freed request-sized buffers (a Label call's rows and results, megabytes) stay in malloc's heaps
// instead of going back to the kernel after every call: re-faulting them can cost as much as
// decoding them. Memory in use is still bounded by the calls in flight.
void KeepFreedBuffers() {
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
}

// Under a finite address-space limit (RLIMIT_AS), at most one malloc arena per 512 MiB of it: each
// arena reserves 64 MiB of address space, glibc makes up to 8 per core, and a limit of 1 GiB would
// be spent on arenas before requests (then any allocation fails). Without a limit glibc's default
// stays.
void BoundMallocArenas() {
  rlimit limit{};
  if (getrlimit(RLIMIT_AS, &limit) != 0 || limit.rlim_cur == RLIM_INFINITY) return;
  mallopt(M_ARENA_MAX, static_cast<int>(std::max<rlim_t>(1, limit.rlim_cur >> 29)));
}

int main(int argc, char** argv) {
  EnsurePassiveOpenMpWait(argv);  // first: before anything else runs or is printed
  KeepFreedBuffers();
  BoundMallocArenas();
  rapidplan::ServerFlags flags;
  CLI::App app{kDescription};
  rapidplan::AddServerFlags(&app, &flags);
  CLI11_PARSE(app, argc, argv);
  std::string token;
  std::string problem = rapidplan::CheckServerFlags(&flags, &token);
  std::shared_ptr<grpc::ServerCredentials> credentials;
  if (problem.empty()) problem = rapidplan::MakeServerCredentials(flags, token, &credentials);
  if (!problem.empty()) return UsageError(problem);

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
  return Serve(flags, credentials, !token.empty(), stop_signals);
}
