// The load test's progress display on stderr: counters the workers update, and a thread that
// prints them.
//
// On a terminal one line is rewritten in place (`\r`) about four times a second; otherwise (a pipe,
// a CI log) a plain line is appended once a second.
//
// Example:
//   ProgressCounters counters;
//   ProgressDisplay display(counters, stderr, isatty(STDERR_FILENO));
//   ... workers: ++counters.sent; ...; counters.latency.Record(ms); ++counters.done;
//   display.Stop();   // prints the last line and ends it
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <thread>

#include "client/latency.h"

namespace rapidplan {

struct ProgressCounters {
  std::atomic<uint64_t> sent{0};
  std::atomic<uint64_t> done{0};
  std::atomic<uint64_t> errors{0};
  LiveLatencyHistogram latency;
};

class ProgressDisplay {
 public:
  // Starts printing at once.
  ProgressDisplay(const ProgressCounters& counters, std::FILE* out, bool terminal);
  ~ProgressDisplay();
  ProgressDisplay(const ProgressDisplay&) = delete;
  ProgressDisplay& operator=(const ProgressDisplay&) = delete;

  // Prints a last line and stops; idempotent.
  void Stop();

 private:
  void Loop();
  void PrintLine(bool last);

  const ProgressCounters& counters_;
  std::FILE* const out_;
  const bool terminal_;
  const std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_time_;
  uint64_t last_done_ = 0;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace rapidplan
