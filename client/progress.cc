#include "client/progress.h"

namespace rapidplan {

ProgressDisplay::ProgressDisplay(const ProgressCounters& counters, std::FILE* out, bool terminal)
    : counters_(counters),
      out_(out),
      terminal_(terminal),
      start_(std::chrono::steady_clock::now()),
      last_time_(start_),
      thread_([this] { Loop(); }) {}

ProgressDisplay::~ProgressDisplay() { Stop(); }

void ProgressDisplay::Stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) return;
    stopping_ = true;
  }
  wake_.notify_all();
  thread_.join();
  PrintLine(/*last=*/true);
}

void ProgressDisplay::Loop() {
  const auto period = terminal_ ? std::chrono::milliseconds(250) : std::chrono::milliseconds(1000);
  std::unique_lock<std::mutex> lock(mutex_);
  while (!wake_.wait_for(lock, period, [this] { return stopping_; })) PrintLine(/*last=*/false);
}

void ProgressDisplay::PrintLine(bool last) {
  const auto now = std::chrono::steady_clock::now();
  const uint64_t done = counters_.done.load();
  const double since_last = std::chrono::duration<double>(now - last_time_).count();
  const double rate = since_last > 0 ? (done - last_done_) / since_last : 0.0;
  last_time_ = now;
  last_done_ = done;
  // The p50 / p99 here come from the live histogram (2% buckets); the summary's are exact.
  std::fprintf(out_,
               "%selapsed %.1f s  sent %llu  done %llu  errors %llu  rate %.0f/s  "
               "p50 ~%.3f ms  p99 ~%.3f ms%s",
               terminal_ ? "\r" : "", std::chrono::duration<double>(now - start_).count(),
               static_cast<unsigned long long>(counters_.sent.load()),
               static_cast<unsigned long long>(done),
               static_cast<unsigned long long>(counters_.errors.load()), rate,
               counters_.latency.ApproximatePercentile(50),
               counters_.latency.ApproximatePercentile(99),
               // On a terminal: clear what a longer previous line left, and end the line only at
               // the end, so the summary starts on a fresh line.
               terminal_ ? (last ? "\x1b[K\n" : "\x1b[K") : "\n");
  std::fflush(out_);
}

}  // namespace rapidplan
