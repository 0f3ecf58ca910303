#include "server/listener_guard.h"

#include <dirent.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdlib>
#include <utility>

#include <grpcpp/server_posix.h>
#include <spdlog/spdlog.h>

#include "server/capped_listener.h"

namespace rapidplan {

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
  }  // no descriptor for the probe: the listener is out of them too
  freeaddrinfo(found);
  return answered;
}

namespace {

// The open descriptors of this process (those /proc/self/fd lists, its own excluded); false when
// the directory cannot be opened (no descriptor left for it).
bool OpenDescriptors(std::vector<int>* fds) {
  DIR* dir = opendir("/proc/self/fd");
  if (dir == nullptr) return false;
  const int own = dirfd(dir);
  while (const dirent* entry = readdir(dir)) {
    if (entry->d_name[0] == '.') continue;
    const int fd = std::atoi(entry->d_name);
    if (fd != own) fds->push_back(fd);
  }
  closedir(dir);
  return true;
}

// The port a socket is bound to, when it is a listening TCP socket (else 0).
int ListeningPort(int fd) {
  int accepting = 0;
  socklen_t size = sizeof accepting;
  if (getsockopt(fd, SOL_SOCKET, SO_ACCEPTCONN, &accepting, &size) != 0 || !accepting) return 0;
  int type = 0;
  size = sizeof type;
  if (getsockopt(fd, SOL_SOCKET, SO_TYPE, &type, &size) != 0 || type != SOCK_STREAM) return 0;
  return BoundPort(fd);
}

}  // namespace

uint64_t FreeDescriptors() {
  rlimit limit{};
  std::vector<int> fds;
  if (getrlimit(RLIMIT_NOFILE, &limit) != 0 || !OpenDescriptors(&fds)) return 0;
  // The directory's own descriptor was one more while it was read.
  const uint64_t used = fds.size() + 1;
  return limit.rlim_cur > used ? limit.rlim_cur - used : 0;
}

std::vector<int> ListeningSockets(int port) {
  std::vector<int> fds, listening;
  OpenDescriptors(&fds);
  for (const int fd : fds) {
    if (port > 0 && ListeningPort(fd) == port) listening.push_back(fd);
  }
  return listening;
}

namespace {

// What a rebuild needs besides the descriptors it takes: a margin, so one is not attempted (and
// the new listener does not die at once) while the process is still near its limit.
constexpr uint64_t kRebuildFreeDescriptors = 64;
// Probes in a row without an answer before a rebuild: one slow answer on a loaded machine is not
// a dead listener.
constexpr int kDeadProbesBeforeRebuild = 2;
// Calls in flight on a replaced server get this long to finish (as at SIGTERM).
constexpr std::chrono::seconds kRetireGrace{10};

std::string HostOf(const std::string& listen) { return listen.substr(0, listen.rfind(':')); }

}  // namespace

bool ListenerIsCapped(const std::string& listen, uint32_t max_connections, bool plaintext) {
  return max_connections > 0 && plaintext && listen.rfind("unix:", 0) != 0;
}

GuardedServer::GuardedServer(Build build, std::string listen, uint32_t probe_period_ms,
                             uint32_t max_connections, bool plaintext, uint32_t first_bytes_ms)
    : build_(std::move(build)),
      listen_(std::move(listen)),
      host_(HostOf(listen_)),
      probe_period_ms_(listen_.rfind("unix:", 0) == 0 ? 0 : probe_period_ms),
      capped_(ListenerIsCapped(listen_, max_connections, plaintext)),
      max_connections_(max_connections),
      first_bytes_ms_(first_bytes_ms) {}

GuardedServer::~GuardedServer() { Shutdown(std::chrono::system_clock::now()); }

bool GuardedServer::Start() {
  int port = 0;
  if (capped_) {
    listener_ = std::make_unique<CappedListener>(max_connections_, first_bytes_ms_,
                                                 [this](int fd) { return HandOff(fd); });
    std::string error;
    if (!listener_->Listen(host_, std::atoi(listen_.substr(listen_.rfind(':') + 1).c_str()),
                           &error)) {
      spdlog::error("{}", error);
      return false;
    }
    current_ = build_("", &port);  // no listening port of its own
    if (!current_) return false;
    port_ = listener_->port();
    listener_->Start();
  } else {
    current_ = build_(listen_, &port);
    if (!current_ || port == 0) return false;
    port_ = port;
  }
  if (probe_period_ms_ > 0) probe_ = std::thread([this] { Run(); });
  return true;
}

bool GuardedServer::HandOff(int fd) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (stopping_ || !current_) return false;
  grpc::AddInsecureChannelFromFd(current_.get(), fd);
  return true;
}

void GuardedServer::Shutdown(std::chrono::system_clock::time_point deadline) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  stop_.notify_all();
  if (listener_) listener_->Stop();  // no connection is handed over once stopping_ is set
  // No rebuild starts once stopping_ is set, so current_ is final. A probe in flight takes up to
  // 2 s: it is joined after the server stopped.
  std::unique_ptr<grpc::Server> server;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    server = std::move(current_);
  }
  if (server) {
    server->Shutdown(deadline);
    server->Wait();
  }
  if (probe_.joinable()) probe_.join();
  for (Retiring& r : retiring_) r.thread.join();
  retiring_.clear();
}

bool GuardedServer::Rebuild() {
  // The dead listener's sockets, found before the new server adds its own on the same port, with
  // their inodes: an old server still retiring may close one meanwhile, and the new server get
  // its number.
  std::vector<std::pair<int, ino_t>> dead;
  for (const int fd : ListeningSockets(port_)) dead.emplace_back(fd, InodeOf(fd));
  int port = 0;
  std::unique_ptr<grpc::Server> server = build_(host_ + ":" + std::to_string(port_), &port);
  if (!server || port != port_) {
    if (server) server->Shutdown(std::chrono::system_clock::now());
    return false;
  }
  // New connections now reach only the new listener; those queued on the dead one are reset
  // (their clients connect again). shutdown, not close: gRPC still owns the descriptors.
  for (const auto& [fd, inode] : dead) {
    if (InodeOf(fd) == inode) shutdown(fd, SHUT_RDWR);
  }
  std::lock_guard<std::mutex> lock(mutex_);
  if (stopping_) {
    server->Shutdown(std::chrono::system_clock::now());
    return false;
  }
  std::unique_ptr<grpc::Server> old = std::move(current_);
  current_ = std::move(server);
  old->GetHealthCheckService()->SetServingStatus(false);
  for (auto it = retiring_.begin(); it != retiring_.end();) {
    if (it->done->load()) {
      it->thread.join();
      it = retiring_.erase(it);
    } else {
      ++it;
    }
  }
  auto done = std::make_shared<std::atomic<bool>>(false);
  retiring_.push_back({std::thread([old = std::move(old), done] {
                         old->Shutdown(std::chrono::system_clock::now() + kRetireGrace);
                         old->Wait();
                         *done = true;
                       }),
                       done});
  return true;
}

void GuardedServer::Run() {
  bool serving = true;
  int dead_probes = 0;
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stop_.wait_for(lock, std::chrono::milliseconds(probe_period_ms_),
                         [&] { return stopping_; })) {
    lock.unlock();
    const bool answers = ListenerAnswers(host_, port_);
    dead_probes = answers ? 0 : dead_probes + 1;
    bool rebuilt = false;
    if (!capped_ && dead_probes >= kDeadProbesBeforeRebuild &&
        FreeDescriptors() >= kRebuildFreeDescriptors) {
      rebuilt = Rebuild();
      if (rebuilt) {
        spdlog::warn("the gRPC listener on {}:{} was dead: a new server listens on the port (the "
                     "old one's connections are closed, its calls in flight finish)",
                     host_, port_);
        dead_probes = 0;
      }
    }
    lock.lock();
    if (stopping_) break;
    if (rebuilt) {
      serving = true;  // the new server's health service starts SERVING
      continue;
    }
    if (answers == serving) continue;
    serving = answers;
    current_->GetHealthCheckService()->SetServingStatus(serving);
    if (serving) {
      spdlog::info("the gRPC listener answers again: health SERVING");
    } else {
      spdlog::error(
          "the gRPC listener on {}:{} does not answer (out of descriptors?): health NOT_SERVING",
          host_, port_);
    }
  }
}

}  // namespace rapidplan
