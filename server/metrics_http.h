// A minimal HTTP/1.1 endpoint for Prometheus scrapes: GET /metrics answers 200 with the text
// exposition (Content-Type: text/plain; version=0.0.4) and closes the connection; other paths 404,
// other methods 405, a malformed or oversized (> 8 KiB, blank line included) request head 400.
// One thread serves up to 64 connections at once (poll, non-blocking sockets; a 65th closes the
// oldest), each with 2 s to send its head and 2 s to take the answer, so a slow or silent client
// delays no other. No Prometheus C++ client is packaged in Debian 12, hence this.
#pragma once

#include <atomic>
#include <functional>
#include <string>
#include <thread>

namespace rapidplan {

class MetricsHttpServer {
 public:
  // `body` builds the exposition text for each scrape.
  explicit MetricsHttpServer(std::function<std::string()> body) : body_(std::move(body)) {}
  ~MetricsHttpServer() { Stop(); }

  // Binds host:port (host may be a name, an IPv4 address or [IPv6]; port 0 picks one) and starts
  // the thread. False with `error` set when it cannot.
  bool Start(const std::string& address, std::string* error);
  void Stop();
  int port() const { return port_; }

 private:
  void Serve();
  // The answer to a complete request head.
  std::string Answer(const std::string& head);

  std::function<std::string()> body_;
  int listen_fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace rapidplan
