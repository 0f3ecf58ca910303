// Raw TCP to a loopback server for tests and test tools: a connected socket, and one HTTP
// exchange (what /metrics answers, byte for byte).
//   const std::string reply = testing::HttpExchange(server.metrics_address(), "GET /metrics HTTP/1.1\r\n\r\n");
// No GoogleTest here: the soak's hostile client uses it too.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cstdint>
#include <string>

namespace rapidplan::testing {

// A socket connected to 127.0.0.1 at the port of `address` ("HOST:PORT"), or -1.
inline int ConnectLoopback(const std::string& address) {
  const int port = std::stoi(address.substr(address.rfind(':') + 1));
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return -1;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

// Sends `request` to the loopback port of `address` and returns everything the server answers
// until it closes; empty when it cannot connect. A server that keeps the connection open past 5 s
// of silence ends the reply there (the test then fails on the reply rather than hanging).
inline std::string HttpExchange(const std::string& address, const std::string& request) {
  const int fd = ConnectLoopback(address);
  if (fd < 0) return "";
  timeval timeout{5, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  send(fd, request.data(), request.size(), MSG_NOSIGNAL);
  std::string reply;
  char buffer[4096];
  ssize_t n;
  while ((n = recv(fd, buffer, sizeof buffer, 0)) > 0) reply.append(buffer, static_cast<size_t>(n));
  close(fd);
  return reply;
}

}  // namespace rapidplan::testing
