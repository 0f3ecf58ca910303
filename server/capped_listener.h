// A plaintext TCP listener that accepts connections for a grpc::Server itself
// (grpc::AddInsecureChannelFromFd hands each one over), because gRPC 1.51's own listener has no
// cap on connections and stops accepting for good after one EMFILE. This one:
//   - caps the connections it has open or handed over at max_connections, and at the soft
//     RLIMIT_NOFILE less kReserveDescriptors (for the server's own files and sockets); one more
//     is accepted and closed at once;
//   - keeps each new connection until the client's 24-byte HTTP/2 preface has arrived (or bytes
//     that cannot begin one), closing those that have not sent it within first_bytes_ms: a flood
//     of idle or trickling connections never reaches gRPC (a connection handed over gets no
//     handshake timeout there: one that sends its preface and nothing more is held until
//     --max-connection-idle-ms sends it GOAWAY and closes it);
//   - when accept fails for want of descriptors or memory, waits 100 ms and accepts again.
// Connections handed over are counted until their descriptor is closed (checked by its inode).
// gRPC names the peer of such a connection "fd:N" instead of its address.
#pragma once

#include <sys/types.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

namespace rapidplan {

class CappedListener {
 public:
  // Gives a connected socket to gRPC; false when it could not (the socket is then closed here).
  using HandOff = std::function<bool(int fd)>;
  static constexpr uint64_t kReserveDescriptors = 64;

  CappedListener(uint32_t max_connections, uint32_t first_bytes_ms, HandOff hand_off);
  ~CappedListener();  // Stop()

  CappedListener(const CappedListener&) = delete;
  CappedListener& operator=(const CappedListener&) = delete;

  // Listens on every address `host` resolves to ("127.0.0.1", "[::1]", "localhost", "0.0.0.0"),
  // at `port` (0: a free one, the same for every address). False with `*error` when none could.
  bool Listen(const std::string& host, int port, std::string* error);
  int port() const { return port_; }

  void Start();
  // Stops accepting and closes the listening sockets and the connections not handed over.
  void Stop();

 private:
  struct Waiting {
    int fd;
    std::chrono::steady_clock::time_point until;
    bool partial = false;  // part of the client preface has come
  };
  void Run();
  // The cap in force: max_connections_, at most the soft descriptor limit less the reserve.
  uint64_t Cap() const;
  // Connections handed over whose descriptor is still the same socket (the rest are forgotten).
  uint64_t LiveHandedOver();
  void Accept(int listen_fd, std::chrono::steady_clock::time_point now);

  const uint32_t max_connections_;
  const std::chrono::milliseconds first_bytes_;
  const HandOff hand_off_;
  int port_ = 0;
  std::vector<int> listen_fds_;
  int wake_[2] = {-1, -1};
  std::atomic<bool> stopping_{false};
  std::thread thread_;
  std::vector<Waiting> waiting_;
  std::unordered_map<int, ino_t> handed_over_;  // descriptor -> the socket's inode
  std::chrono::steady_clock::time_point accept_after_{};  // after EMFILE and the like
  uint64_t refused_ = 0;
};

// The inode of socket `fd` (0 when it is not an open socket): tells a descriptor from a later
// one given the same number.
ino_t InodeOf(int fd);
// The TCP port socket `fd` is bound to (IPv4 or IPv6); 0 when it is not bound to one.
int BoundPort(int fd);

}  // namespace rapidplan
