// Starts the real rapidplan-server binary on a free loopback port for end-to-end tests, and stops
// it (SIGTERM, then SIGKILL after a grace period) when the object goes away, even when a test's
// assertion fails first.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "tests/support/process.h"

namespace rapidplan::testing {

class ServerProcess {
 public:
  // Runs `binary --listen 127.0.0.1:0 extra_args...` and waits for its `listening on` line.
  // `environment` entries ("NAME=value") are set in the server's environment only. A
  // `metrics on 127.0.0.1:PORT` line before it (--metrics-listen) is kept as metrics_address().
  // `stderr_path`, when given, receives the server's stderr (its log). `address_space_bytes`,
  // when not 0, is the server's RLIMIT_AS (soft and hard).
  explicit ServerProcess(const std::string& binary, const std::vector<std::string>& extra_args = {},
                         const std::vector<std::string>& environment = {},
                         const std::string& stderr_path = "", uint64_t address_space_bytes = 0) {
    // Everything the child needs is built before fork: after it, only async-signal-safe calls.
    std::vector<std::string> args = {binary, "--listen", "127.0.0.1:0"};
    args.insert(args.end(), extra_args.begin(), extra_args.end());
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    std::vector<std::string> env = environment;  // first, so they win over inherited ones
    for (char** e = environ; *e; ++e) env.emplace_back(*e);
    std::vector<char*> envp;
    for (std::string& e : env) envp.push_back(e.data());
    envp.push_back(nullptr);
    int out[2];
    if (pipe(out) != 0) return;
    const int err = stderr_path.empty() ? -1 : open(stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    pid_ = fork();
    if (pid_ == 0) {
      if (address_space_bytes > 0) {
        const rlimit limit{address_space_bytes, address_space_bytes};
        if (setrlimit(RLIMIT_AS, &limit) != 0) _exit(126);
      }
      if (err >= 0) dup2(err, STDERR_FILENO);
      dup2(out[1], STDOUT_FILENO);
      close(out[0]);
      close(out[1]);
      execve(binary.c_str(), argv.data(), envp.data());
      _exit(127);
    }
    close(out[1]);
    if (err >= 0) close(err);
    FILE* stream = fdopen(out[0], "r");
    char line[256];
    while (stream && std::fgets(line, sizeof line, stream)) {
      int port = 0;
      if (std::sscanf(line, "metrics on 127.0.0.1:%d", &port) == 1) {
        metrics_address_ = "127.0.0.1:" + std::to_string(port);
        continue;
      }
      if (std::sscanf(line, "listening on 127.0.0.1:%d", &port) == 1) {
        address_ = "127.0.0.1:" + std::to_string(port);
        break;
      }
    }
    stdout_ = stream;
  }

  ~ServerProcess() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGTERM);
      if (!WaitForExit(std::chrono::seconds(15))) {
        kill(pid_, SIGKILL);
        waitpid(pid_, nullptr, 0);
      }
    }
    if (stdout_) std::fclose(stdout_);
  }

  // "127.0.0.1:PORT", or empty when the server did not start.
  const std::string& address() const { return address_; }
  // "127.0.0.1:PORT" of the metrics endpoint, or empty without --metrics-listen.
  const std::string& metrics_address() const { return metrics_address_; }
  pid_t pid() const { return pid_; }

  // Waits for the process to exit; true if it did in time (its status is then exit_status()).
  bool WaitForExit(std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < until) {
      if (waitpid(pid_, &status_, WNOHANG) == pid_) {
        exited_ = true;
        return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }
  int exit_status() const { return status_; }

 private:
  pid_t pid_ = -1;
  FILE* stdout_ = nullptr;
  std::string address_;
  std::string metrics_address_;
  bool exited_ = false;
  int status_ = 0;
};

// Runs `binary` with the space-separated `flags` to its end and returns its exit code and
// stdout + stderr: for flags the server must refuse at start. One that starts serving instead is
// killed after 10 s (exit code -1).
inline std::pair<int, std::string> RunServerToExit(const std::string& binary, const std::string& flags) {
  std::vector<std::string> argv = {binary};
  std::istringstream words(flags);
  for (std::string word; words >> word;) argv.push_back(word);
  RunOptions options;
  options.timeout = std::chrono::seconds(10);
  const ProcessResult run = RunProcess(argv, options);
  return {run.exit_code, run.output()};
}

}  // namespace rapidplan::testing
