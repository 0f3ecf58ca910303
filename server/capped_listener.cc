#include "server/capped_listener.h"

#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <utility>

#include <spdlog/spdlog.h>

#include "server/log_limit.h"

namespace rapidplan {

namespace {

using SteadyClock = std::chrono::steady_clock;

// What an HTTP/2 client sends first (RFC 9113, 3.4), before its SETTINGS frame.
constexpr char kPreface[] = "PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n";
constexpr std::chrono::milliseconds kPartialRecheck{50};
// Connections accepted in one pass of the loop, at most: a reconnect flood at the cap must not
// keep the thread from the connections waiting for their preface.
constexpr int kAcceptsPerPass = 64;

// Refused connections and accept errors: at most a few lines a second.
LogLimit& ListenerLog() {
  static LogLimit limit(5);
  return limit;
}

}  // namespace

ino_t InodeOf(int fd) {
  struct stat s {};
  if (fstat(fd, &s) != 0 || !S_ISSOCK(s.st_mode)) return 0;
  return s.st_ino;
}

int BoundPort(int fd) {
  sockaddr_storage address{};
  socklen_t size = sizeof address;
  if (getsockname(fd, reinterpret_cast<sockaddr*>(&address), &size) != 0) return 0;
  if (address.ss_family == AF_INET) {
    return ntohs(reinterpret_cast<const sockaddr_in*>(&address)->sin_port);
  }
  if (address.ss_family == AF_INET6) {
    return ntohs(reinterpret_cast<const sockaddr_in6*>(&address)->sin6_port);
  }
  return 0;
}

CappedListener::CappedListener(uint32_t max_connections, uint32_t first_bytes_ms,
                               HandOff hand_off)
    : max_connections_(max_connections),
      first_bytes_(first_bytes_ms),
      hand_off_(std::move(hand_off)) {}

CappedListener::~CappedListener() { Stop(); }

bool CappedListener::Listen(const std::string& host, int port, std::string* error) {
  std::string name = host;
  if (name.size() >= 2 && name.front() == '[') name = name.substr(1, name.size() - 2);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE;
  addrinfo* found = nullptr;
  const int resolved = getaddrinfo(name.empty() ? nullptr : name.c_str(),
                                   std::to_string(port).c_str(), &hints, &found);
  if (resolved != 0) {
    *error = "cannot resolve " + host + ": " + gai_strerror(resolved);
    return false;
  }
  std::string last_error;
  for (const addrinfo* a = found; a != nullptr; a = a->ai_next) {
    const int fd = socket(a->ai_family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd < 0) {
      last_error = std::strerror(errno);
      continue;
    }
    const int one = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (a->ai_family == AF_INET6) {
      const int v6_only = name == "::" ? 0 : 1;  // [::] takes IPv4 too, as gRPC's does
      setsockopt(fd, IPPROTO_IPV6, IPV6_V6ONLY, &v6_only, sizeof v6_only);
    }
    // Every address on the same port: the first bound picks it when port is 0.
    sockaddr_storage address{};
    std::memcpy(&address, a->ai_addr, a->ai_addrlen);
    if (port_ > 0) {
      if (address.ss_family == AF_INET) {
        reinterpret_cast<sockaddr_in*>(&address)->sin_port = htons(port_);
      } else if (address.ss_family == AF_INET6) {
        reinterpret_cast<sockaddr_in6*>(&address)->sin6_port = htons(port_);
      }
    }
    if (bind(fd, reinterpret_cast<const sockaddr*>(&address), a->ai_addrlen) != 0 ||
        listen(fd, SOMAXCONN) != 0) {
      last_error = std::strerror(errno);
      close(fd);
      continue;
    }
    port_ = BoundPort(fd);
    listen_fds_.push_back(fd);
  }
  freeaddrinfo(found);
  if (listen_fds_.empty()) {
    *error = "cannot listen on " + host + ":" + std::to_string(port) + ": " + last_error;
    return false;
  }
  return true;
}

void CappedListener::Start() {
  if (pipe2(wake_, O_CLOEXEC | O_NONBLOCK) != 0) wake_[0] = wake_[1] = -1;
  thread_ = std::thread([this] { Run(); });
}

void CappedListener::Stop() {
  if (stopping_.exchange(true)) return;
  if (wake_[1] >= 0) {
    const char byte = 0;
    (void)!write(wake_[1], &byte, 1);
  }
  if (thread_.joinable()) thread_.join();
  for (const Waiting& w : waiting_) close(w.fd);
  waiting_.clear();
  for (const int fd : listen_fds_) close(fd);
  listen_fds_.clear();
  for (int& fd : wake_) {
    if (fd >= 0) close(fd);
    fd = -1;
  }
}

uint64_t CappedListener::Cap() const {
  uint64_t cap = max_connections_;
  rlimit limit{};
  if (getrlimit(RLIMIT_NOFILE, &limit) == 0 && limit.rlim_cur != RLIM_INFINITY) {
    cap = std::min<uint64_t>(cap, limit.rlim_cur > kReserveDescriptors
                                      ? limit.rlim_cur - kReserveDescriptors
                                      : 0);
  }
  return cap;
}

uint64_t CappedListener::LiveHandedOver() {
  for (auto it = handed_over_.begin(); it != handed_over_.end();) {
    it = InodeOf(it->first) == it->second ? std::next(it) : handed_over_.erase(it);
  }
  return handed_over_.size();
}

void CappedListener::Accept(int listen_fd, SteadyClock::time_point now) {
  // The handed-over connections are recounted (an fstat each) at most once a pass.
  bool recounted = false;
  for (int accepted = 0; accepted < kAcceptsPerPass; ++accepted) {
    const int fd = accept4(listen_fd, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) {
      if (errno == EINTR || errno == ECONNABORTED) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) return;
      // Out of descriptors or memory (or another error): not fatal, try again shortly.
      std::string note;
      if (ListenerLog().Allow(&note)) {
        spdlog::error("accepting a connection: {}; trying again in 100 ms{}",
                      std::strerror(errno), note);
      }
      accept_after_ = now + std::chrono::milliseconds(100);
      return;
    }
    const uint64_t cap = Cap();
    if (waiting_.size() + handed_over_.size() >= cap && !recounted) {
      LiveHandedOver();
      recounted = true;
    }
    if (waiting_.size() + handed_over_.size() >= cap) {
      close(fd);
      ++refused_;
      std::string note;
      if (ListenerLog().Allow(&note)) {
        spdlog::warn("connection refused: {} connections open, the cap is {} (--max-connections "
                     "{}, or the descriptor limit less {}); {} refused so far{}",
                     waiting_.size() + handed_over_.size(), cap, max_connections_,
                     kReserveDescriptors, refused_, note);
      }
      continue;
    }
    const int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    waiting_.push_back({fd, now + first_bytes_});
  }
}

void CappedListener::Run() {
  std::vector<pollfd> polled;
  while (!stopping_) {
    auto now = SteadyClock::now();
    const bool accepting = now >= accept_after_;
    polled.clear();
    polled.push_back({wake_[0], POLLIN, 0});
    if (accepting) {
      for (const int fd : listen_fds_) polled.push_back({fd, POLLIN, 0});
    }
    const size_t first_waiting = polled.size();
    auto next = now + std::chrono::seconds(1);
    if (!accepting) next = std::min(next, accept_after_);
    for (const Waiting& w : waiting_) {
      // A connection with part of the preface in hand stays readable: it is looked at again every
      // kPartialRecheck instead (poll still reports its hang-up or error).
      polled.push_back({w.fd, static_cast<short>(w.partial ? 0 : POLLIN), 0});
      next = std::min(next, w.partial ? now + kPartialRecheck : w.until);
    }
    const auto timeout =
        std::chrono::duration_cast<std::chrono::milliseconds>(next - now).count() + 1;
    if (poll(polled.data(), polled.size(), static_cast<int>(std::max<int64_t>(timeout, 0))) < 0 &&
        errno != EINTR) {
      // Out of memory, most likely: the listener must not end (its port would stay bound with
      // nobody accepting). Try again shortly.
      std::string note;
      if (ListenerLog().Allow(&note)) {
        spdlog::error("waiting for connections: {}; trying again in 100 ms{}",
                      std::strerror(errno), note);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      continue;
    }
    if (stopping_) break;
    now = SteadyClock::now();
    // Connections waiting for the client's preface: handed over once it is complete (or once
    // the bytes cannot be one: gRPC then closes the connection), closed when the peer hung up
    // or the time is over. (Kept in order; the new ones are appended after.)
    std::vector<Waiting> still;
    still.reserve(waiting_.size());
    for (size_t i = 0; i < waiting_.size(); ++i) {
      Waiting w = waiting_[i];
      const short events = polled[first_waiting + i].revents;
      char head[sizeof kPreface - 1];
      const ssize_t peeked = (events & POLLIN) || w.partial
                                 ? recv(w.fd, head, sizeof head, MSG_PEEK | MSG_DONTWAIT)
                                 : -1;
      const bool complete = peeked == static_cast<ssize_t>(sizeof head) ||
                            (peeked > 0 && std::memcmp(head, kPreface, peeked) != 0);
      if (complete) {
        const ino_t inode = InodeOf(w.fd);
        if (hand_off_(w.fd)) {
          handed_over_[w.fd] = inode;
        } else {
          close(w.fd);
        }
      } else if (peeked == 0 || (events & (POLLERR | POLLHUP | POLLNVAL)) || now >= w.until) {
        close(w.fd);
      } else {
        w.partial = w.partial || peeked > 0;
        still.push_back(w);
      }
    }
    waiting_ = std::move(still);
    if (accepting) {
      for (size_t i = 0; i < listen_fds_.size(); ++i) {
        if (polled[1 + i].revents & POLLIN) Accept(listen_fds_[i], now);
      }
    }
  }
}

}  // namespace rapidplan
