// A bound on log lines that clients can cause (rejected requests, failed handshakes): at most
// `per_second` lines each second from one source; lines beyond are counted, not written, and the
// next line written says how many were left out.
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace rapidplan {

class LogLimit {
 public:
  explicit LogLimit(uint32_t per_second) : per_second_(per_second) {}

  // True when a line may be written now; then `note` is "" or " (N similar lines not logged)".
  bool Allow(std::string* note) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto now = std::chrono::steady_clock::now();
    if (now - window_start_ >= std::chrono::seconds(1)) {
      window_start_ = now;
      written_ = 0;
    }
    if (written_ >= per_second_) {
      ++suppressed_;
      return false;
    }
    ++written_;
    note->clear();
    if (suppressed_ > 0) {
      *note = " (" + std::to_string(suppressed_) + " similar lines not logged)";
      suppressed_ = 0;
    }
    return true;
  }

 private:
  const uint32_t per_second_;
  std::mutex mutex_;
  std::chrono::steady_clock::time_point window_start_{};
  uint32_t written_ = 0;
  uint64_t suppressed_ = 0;
};

}  // namespace rapidplan
