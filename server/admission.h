// Admission control for the planning calls: at most `threads` run at once, at most `max_queued`
// more wait for a slot; a call beyond that is refused at once (RESOURCE_EXHAUSTED) rather than
// making every caller wait longer. A waiting call leaves the queue when its deadline passes or it
// is cancelled. No gRPC types: the caller passes its deadline and a cancellation test.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>

namespace rapidplan {

class Admission {
 public:
  enum class Result { kAdmitted, kQueueFull, kDeadline, kCancelled };

  Admission(uint32_t threads, uint32_t max_queued) : threads_(threads), max_queued_(max_queued) {}

  // Takes one slot, waiting in the queue when all are busy. `cancelled` is polled every 10 ms
  // while waiting; `deadline` may be time_point::max().
  Result Acquire(std::chrono::system_clock::time_point deadline,
                 const std::function<bool()>& cancelled);
  // Takes up to `n` further slots only if they are free now and no call is waiting for one
  // (a batch widens its team without jumping the queue). Returns how many it took.
  uint32_t TryAcquireMore(uint32_t n);
  void Release(uint32_t n = 1);

  uint32_t threads() const { return threads_; }
  uint32_t max_queued() const { return max_queued_; }
  uint32_t queued() const;
  uint32_t running() const;

 private:
  const uint32_t threads_;
  const uint32_t max_queued_;
  mutable std::mutex mutex_;
  std::condition_variable freed_;
  uint32_t busy_ = 0;
  uint32_t waiting_ = 0;
};

// Holds `count` slots for its lifetime.
class AdmissionSlots {
 public:
  explicit AdmissionSlots(Admission* admission, uint32_t count = 0)
      : admission_(admission), count_(count) {}
  ~AdmissionSlots() {
    if (admission_ && count_ > 0) admission_->Release(count_);
  }
  AdmissionSlots(const AdmissionSlots&) = delete;
  AdmissionSlots& operator=(const AdmissionSlots&) = delete;
  void Add(uint32_t n) { count_ += n; }
  void ReleaseAll() {
    if (admission_ && count_ > 0) admission_->Release(count_);
    count_ = 0;
  }
  uint32_t count() const { return count_; }

 private:
  Admission* const admission_;
  uint32_t count_;
};

}  // namespace rapidplan
