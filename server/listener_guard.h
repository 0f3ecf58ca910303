// The gRPC server on its address, and what keeps it listening. gRPC 1.51's TCP listener stops
// accepting for good once accept4 fails (EMFILE when a flood of connections takes every
// descriptor), while the server, its health service and its existing connections look alive. A
// probe thread connects to the port every period and sends the HTTP/2 preface: while nothing
// answers, health says NOT_SERVING; after two such probes in a row, once descriptors are free
// again, a new grpc::Server with the same service is built on the same port (gRPC binds with
// SO_REUSEPORT), the dead listening socket is shut down (the connections queued on it are reset)
// and the old server is shut down in the background (GOAWAY on its connections, whose clients
// reconnect to the new one; its calls in flight get up to 10 s). That is for gRPC's own listener
// (TLS, unix:, --max-connections 0); on plaintext TCP a CappedListener accepts for the server
// instead, which does not die, and the probe only sets health.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "server/capped_listener.h"

namespace rapidplan {

// Whether something listening on host:port accepts connections and answers: connects, sends the
// HTTP/2 client preface and waits up to 2 s for any answer (the server's SETTINGS, a TLS alert or
// a close). A listener that stopped accepting leaves the connection in its backlog, unanswered.
bool ListenerAnswers(const std::string& host, int port);

// Descriptors this process may still open under its soft RLIMIT_NOFILE (counted in
// /proc/self/fd); 0 when even that directory cannot be opened.
uint64_t FreeDescriptors();

// The descriptors of this process's TCP sockets listening on `port`.
std::vector<int> ListeningSockets(int port);

// Whether a GuardedServer on `listen` caps its connections: max_connections > 0, plaintext, and
// a TCP address (a CappedListener accepts for it); otherwise gRPC's own listener, uncapped.
bool ListenerIsCapped(const std::string& listen, uint32_t max_connections, bool plaintext);

class GuardedServer {
 public:
  // Builds and starts a server listening on `listen` (HOST:PORT); `*port` gets the port it
  // listens on, 0 when it could not.
  using Build = std::function<std::unique_ptr<grpc::Server>(const std::string& listen, int* port)>;

  // `listen` as given to --listen; no probe when probe_period_ms is 0 or it is a unix: address.
  // With max_connections > 0 and `plaintext` on a TCP address the server gets no listening port
  // of its own: a CappedListener accepts for it (first_bytes_ms: its wait for a connection's
  // first bytes), and the probe only sets health (that listener does not die).
  GuardedServer(Build build, std::string listen, uint32_t probe_period_ms,
                uint32_t max_connections = 0, bool plaintext = false,
                uint32_t first_bytes_ms = 10000);
  ~GuardedServer();

  // Builds the first server; false when it could not listen.
  bool Start();
  int port() const { return port_; }
  // The host part of --listen.
  const std::string& host() const { return host_; }

  // Stops the probe (no rebuild after this), then shuts down the current server and any old one
  // still shutting down, with `deadline` for their calls in flight, and waits for them.
  void Shutdown(std::chrono::system_clock::time_point deadline);

 private:
  void Run();
  // Gives an accepted connection to the current server (the CappedListener's hand-off).
  bool HandOff(int fd);
  // Replaces the current server by a new one on the same port; false when it could not be built.
  bool Rebuild();

  const Build build_;
  const std::string listen_;
  const std::string host_;
  const uint32_t probe_period_ms_;
  const bool capped_;
  const uint32_t max_connections_;
  const uint32_t first_bytes_ms_;
  int port_ = 0;
  std::unique_ptr<CappedListener> listener_;

  std::mutex mutex_;
  std::condition_variable stop_;
  bool stopping_ = false;
  std::unique_ptr<grpc::Server> current_;
  // Each shuts an old server down (and owns it); `done` once it has. Joined by the next rebuild
  // when done (a finished thread keeps its stack until joined), the rest by Shutdown.
  struct Retiring {
    std::thread thread;
    std::shared_ptr<std::atomic<bool>> done;
  };
  std::vector<Retiring> retiring_;
  std::thread probe_;
};

}  // namespace rapidplan
