#include "server/metrics_http.h"

#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <vector>

namespace rapidplan {
namespace {

constexpr size_t kMaxHead = 8192;  // bytes of a request head, its closing blank line included
constexpr size_t kMaxConnections = 64;

std::string Response(int code, const char* reason, const std::string& content_type,
                     const std::string& body) {
  return "HTTP/1.1 " + std::to_string(code) + " " + reason + "\r\nContent-Type: " + content_type +
         "\r\nContent-Length: " + std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n" +
         body;
}

}  // namespace

bool MetricsHttpServer::Start(const std::string& address, std::string* error) {
  const size_t colon = address.rfind(':');
  if (colon == std::string::npos) {
    *error = "--metrics-listen " + address + " is not host:port";
    return false;
  }
  std::string host = address.substr(0, colon);
  const std::string port = address.substr(colon + 1);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE;
  addrinfo* found = nullptr;
  const int rc = getaddrinfo(host.empty() ? nullptr : host.c_str(), port.c_str(), &hints, &found);
  if (rc != 0) {
    *error = "--metrics-listen " + address + ": " + gai_strerror(rc);
    return false;
  }
  for (addrinfo* a = found; a; a = a->ai_next) {
    const int fd = socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, a->ai_protocol);
    if (fd < 0) continue;
    const int one = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (bind(fd, a->ai_addr, a->ai_addrlen) == 0 && listen(fd, 64) == 0) {
      sockaddr_storage bound{};
      socklen_t length = sizeof bound;
      getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &length);
      port_ = bound.ss_family == AF_INET6
                  ? ntohs(reinterpret_cast<sockaddr_in6*>(&bound)->sin6_port)
                  : ntohs(reinterpret_cast<sockaddr_in*>(&bound)->sin_port);
      listen_fd_ = fd;
      break;
    }
    close(fd);
  }
  freeaddrinfo(found);
  if (listen_fd_ < 0) {
    *error = "--metrics-listen " + address + ": cannot bind (" + std::strerror(errno) + ")";
    return false;
  }
  thread_ = std::thread([this] { Serve(); });
  return true;
}

void MetricsHttpServer::Stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  if (listen_fd_ >= 0) close(listen_fd_);
  listen_fd_ = -1;
}

// One thread serves every connection with poll() and non-blocking sockets, so a client that sends
// nothing, or trickles its head, delays no other: each connection has its own deadline (2 s for
// the head, 2 s to take the answer, 250 ms of draining after it), and at most kMaxConnections are
// open at once; a new one beyond that closes the oldest, which a scrape (sent at once and answered
// in the same turn of the loop) outlives.
void MetricsHttpServer::Serve() {
  using Clock = std::chrono::steady_clock;
  enum class Phase { kReading, kWriting, kDraining };
  struct Connection {
    int fd = -1;
    Phase phase = Phase::kReading;
    std::string head, out;
    size_t sent = 0;
    Clock::time_point deadline;
  };
  std::vector<Connection> connections;
  auto close_connection = [](Connection& c) {
    close(c.fd);
    c.fd = -1;
  };
  auto start_draining = [](Connection& c) {
    // Half-close, then discard what the client still sends (briefly), so closing with unread
    // bytes does not reset the connection before the client has read the answer.
    shutdown(c.fd, SHUT_WR);
    c.phase = Phase::kDraining;
    c.deadline = Clock::now() + std::chrono::milliseconds(250);
  };
  while (!stop_) {
    std::vector<pollfd> fds;
    fds.push_back({listen_fd_, POLLIN, 0});
    auto wake = Clock::now() + std::chrono::milliseconds(100);  // how soon Stop() is noticed
    for (const Connection& c : connections) {
      fds.push_back({c.fd, static_cast<short>(c.phase == Phase::kWriting ? POLLOUT : POLLIN), 0});
      wake = std::min(wake, c.deadline);
    }
    const auto wait_ms = std::chrono::duration_cast<std::chrono::milliseconds>(wake - Clock::now()).count();
    if (poll(fds.data(), fds.size(), static_cast<int>(std::max<int64_t>(0, wait_ms))) < 0 && errno != EINTR) {
      continue;
    }
    const auto now = Clock::now();
    for (size_t k = 0; k < connections.size(); ++k) {
      Connection& c = connections[k];
      const short events = fds[k + 1].revents;
      if (now >= c.deadline) {
        close_connection(c);
        continue;
      }
      if (events == 0) continue;
      if (c.phase == Phase::kReading) {
        char buffer[4096];
        const ssize_t n = recv(c.fd, buffer, sizeof buffer, 0);
        if (n == 0 || (n < 0 && errno != EAGAIN && errno != EINTR)) {
          close_connection(c);
          continue;
        }
        if (n < 0) continue;
        c.head.append(buffer, static_cast<size_t>(n));
        const size_t end = c.head.find("\r\n\r\n");
        if (end == std::string::npos && c.head.size() < kMaxHead) continue;
        c.out = end != std::string::npos && end + 4 <= kMaxHead
                    ? Answer(c.head.substr(0, end + 4))
                    : Response(400, "Bad Request", "text/plain", "request head too large\n");
        c.phase = Phase::kWriting;
        c.deadline = now + std::chrono::seconds(2);
      }
      if (c.phase == Phase::kWriting) {
        const ssize_t n = send(c.fd, c.out.data() + c.sent, c.out.size() - c.sent, MSG_NOSIGNAL);
        if (n < 0 && errno != EAGAIN && errno != EINTR) {
          close_connection(c);
          continue;
        }
        if (n > 0) c.sent += static_cast<size_t>(n);
        if (c.sent == c.out.size()) start_draining(c);
        continue;
      }
      if (c.phase == Phase::kDraining) {
        char discard[4096];
        const ssize_t n = recv(c.fd, discard, sizeof discard, 0);
        if (n == 0 || (n < 0 && errno != EAGAIN && errno != EINTR)) close_connection(c);
      }
    }
    connections.erase(std::remove_if(connections.begin(), connections.end(),
                                     [](const Connection& c) { return c.fd < 0; }),
                      connections.end());
    if (fds[0].revents & POLLIN) {
      for (;;) {  // every pending connection
        const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
        if (fd < 0) break;
        if (connections.size() >= kMaxConnections) {
          close_connection(connections.front());
          connections.erase(connections.begin());
        }
        Connection c;
        c.fd = fd;
        c.deadline = Clock::now() + std::chrono::seconds(2);
        connections.push_back(std::move(c));
      }
    }
  }
  for (Connection& c : connections) close_connection(c);
}

std::string MetricsHttpServer::Answer(const std::string& head) {
  // Request line: METHOD SP TARGET SP HTTP/x.y
  const size_t line_end = head.find("\r\n");
  const std::string line = head.substr(0, line_end);
  const size_t sp1 = line.find(' ');
  const size_t sp2 = sp1 == std::string::npos ? std::string::npos : line.find(' ', sp1 + 1);
  if (sp2 == std::string::npos || line.compare(sp2 + 1, 5, "HTTP/") != 0) {
    return Response(400, "Bad Request", "text/plain", "malformed request line\n");
  }
  const std::string method = line.substr(0, sp1);
  std::string target = line.substr(sp1 + 1, sp2 - sp1 - 1);
  target = target.substr(0, target.find('?'));
  if (target != "/metrics") return Response(404, "Not Found", "text/plain", "only /metrics is served\n");
  if (method != "GET" && method != "HEAD") {
    return "HTTP/1.1 405 Method Not Allowed\r\nAllow: GET, HEAD\r\nContent-Length: 0\r\n"
           "Connection: close\r\n\r\n";
  }
  std::string response = Response(200, "OK", "text/plain; version=0.0.4; charset=utf-8", body_());
  if (method == "HEAD") response = response.substr(0, response.find("\r\n\r\n") + 4);
  return response;
}

}  // namespace rapidplan
