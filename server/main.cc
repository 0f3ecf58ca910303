// rapidplan-server: the gRPC planning service. See README.md for the flags and the contract.
#include <csignal>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/grpcpp.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "server/planner_service.h"

namespace {

// host:port with host 127.x.y.z, localhost, [::1] (or the unix: scheme, local by definition).
bool IsLoopback(const std::string& address) {
  if (address.rfind("unix:", 0) == 0) return true;
  const std::string host = address.substr(0, address.rfind(':'));
  return host == "localhost" || host == "[::1]" || host.rfind("127.", 0) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string listen = "127.0.0.1:50051";
  rapidplan::ServiceOptions options;
  options.threads = std::max(1u, std::thread::hardware_concurrency());

  CLI::App app{
      "rapidplan-server: plans minimum-jerk quadcopter trajectories through convex obstacles.\n"
      "Serves rapidplan.v1.Planner (Plan, Check, GetServerInfo) with gRPC health checking and\n"
      "server reflection. Stops gracefully on SIGINT / SIGTERM: calls in flight finish first."};
  bool allow_remote = false;
  app.add_option("--listen", listen,
                 "address to listen on, host:port; port 0 picks a free port (printed at start). "
                 "Only loopback addresses unless --allow-remote")
      ->capture_default_str();
  app.add_flag("--allow-remote", allow_remote,
               "allow a --listen address other than loopback (127.0.0.0/8, [::1], localhost): "
               "the service has no authentication yet, so anyone who can reach the port can use it");
  app.add_option("--threads", options.threads, "planning calls that run at once")
      ->check(CLI::Range(1u, 1024u))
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
  CLI11_PARSE(app, argc, argv);
  if (!allow_remote && !IsLoopback(listen)) {
    std::fprintf(stderr,
                 "rapidplan-server: --listen %s is not a loopback address; pass --allow-remote to "
                 "serve other hosts (there is no authentication yet)\n",
                 listen.c_str());
    return 2;
  }

  spdlog::set_default_logger(spdlog::stderr_color_mt("rapidplan-server"));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");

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
  builder.AddListeningPort(listen, grpc::InsecureServerCredentials(), &port);
  builder.SetMaxReceiveMessageSize(static_cast<int>(options.max_message_bytes));
  builder.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server || port == 0) {
    spdlog::error("cannot listen on {}", listen);
    return 1;
  }
  const std::string host = listen.substr(0, listen.rfind(':'));
  spdlog::info("rapidplan-server {} listening on {}:{} ({} planning threads, simd scalar)",
               RAPIDPLAN_VERSION, host, port, options.threads);
  std::printf("listening on %s:%d\n", host.c_str(), port);
  std::fflush(stdout);

  int signal_number = 0;
  sigwait(&stop_signals, &signal_number);
  spdlog::info("{} received: finishing calls in flight, then stopping", strsignal(signal_number));
  server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(10));
  server->Wait();
  spdlog::info("rapidplan-server stopped");
  return 0;
}
