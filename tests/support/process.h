// Runs a program to its end for a test and captures what it printed and how it exited:
//   const testing::ProcessResult r = testing::RunProcess({RAPIDPLAN_CLIENT_BINARY, "info"});
//   EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
// stdout and stderr go through files (no pipe can fill up and block the child); a child still
// running after the timeout is killed, so a hang fails the test instead of stalling ctest.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "tests/support/temp_files.h"

extern char** environ;

namespace rapidplan::testing {

struct ProcessResult {
  int exit_code = -1;  // -1: killed by a signal (the timeout's SIGKILL included) or not started
  std::string out, err;
  // stdout then stderr, for a test that only looks for a message in either.
  std::string output() const { return out + err; }
};

struct RunOptions {
  std::chrono::seconds timeout{120};
  std::string stdin_path = "/dev/null";  // the child's stdin
  std::vector<std::string> environment;  // "NAME=value", set on top of this process's environment
};

// Runs argv[0] (looked up on PATH when it has no '/') with argv[1..].
inline ProcessResult RunProcess(std::vector<std::string> argv, const RunOptions& options = {}) {
  ProcessResult result;
  if (argv.empty()) return result;
  static std::atomic<int> runs{0};  // several runs in one test get their own files
  const std::string run = std::to_string(++runs);
  const std::string out_path = TempPath("stdout-" + run), err_path = TempPath("stderr-" + run);
  posix_spawn_file_actions_t files;
  posix_spawn_file_actions_init(&files);
  posix_spawn_file_actions_addopen(&files, STDIN_FILENO, options.stdin_path.c_str(), O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&files, STDOUT_FILENO, out_path.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&files, STDERR_FILENO, err_path.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::vector<char*> args;
  for (std::string& a : argv) args.push_back(a.data());
  args.push_back(nullptr);
  std::vector<std::string> env = options.environment;  // first, so they win over inherited ones
  for (char** e = environ; *e; ++e) env.emplace_back(*e);
  std::vector<char*> envp;
  for (std::string& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);

  pid_t pid = -1;
  const int spawned = posix_spawnp(&pid, args[0], &files, nullptr, args.data(), envp.data());
  posix_spawn_file_actions_destroy(&files);
  if (spawned != 0) {
    result.err = "posix_spawn " + argv[0] + " failed: " + std::strerror(spawned);
    return result;
  }
  int status = 0;
  const auto until = std::chrono::steady_clock::now() + options.timeout;
  while (waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() > until) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (WIFEXITED(status)) result.exit_code = WEXITSTATUS(status);
  result.out = ReadFile(out_path);
  result.err = ReadFile(err_path);
  std::remove(out_path.c_str());
  std::remove(err_path.c_str());
  return result;
}

#ifdef RAPIDPLAN_CLIENT_BINARY
// The real rapidplan-client (RAPIDPLAN_CLIENT_BINARY, its path, set by the test's CMake) with
// `args`.
inline ProcessResult RunClient(std::vector<std::string> args,
                               std::chrono::seconds timeout = std::chrono::seconds(180)) {
  args.insert(args.begin(), RAPIDPLAN_CLIENT_BINARY);
  RunOptions options;
  options.timeout = timeout;
  return RunProcess(args, options);
}
#endif

}  // namespace rapidplan::testing
