#include "server/admission.h"

#include <algorithm>

namespace rapidplan {

Admission::Result Admission::Acquire(std::chrono::system_clock::time_point deadline,
                                     const std::function<bool()>& cancelled) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (busy_ < threads_ && waiting_ == 0) {
    ++busy_;
    return Result::kAdmitted;
  }
  if (waiting_ >= max_queued_) return Result::kQueueFull;
  ++waiting_;
  Result result = Result::kAdmitted;
  while (busy_ >= threads_) {
    // Woken by a freed slot, or every 10 ms to notice cancellation and the deadline.
    const auto wake = std::min(deadline, std::chrono::system_clock::now() + std::chrono::milliseconds(10));
    freed_.wait_until(lock, wake);
    if (busy_ < threads_) break;
    if (std::chrono::system_clock::now() >= deadline) {
      result = Result::kDeadline;
      break;
    }
    if (cancelled && cancelled()) {
      result = Result::kCancelled;
      break;
    }
  }
  --waiting_;
  if (result == Result::kAdmitted) ++busy_;
  // Another waiter may be able to go now (several slots freed at once, or this one gave up).
  if (busy_ < threads_ && waiting_ > 0) freed_.notify_one();
  return result;
}

uint32_t Admission::TryAcquireMore(uint32_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (waiting_ > 0 || busy_ >= threads_) return 0;
  const uint32_t taken = std::min(n, threads_ - busy_);
  busy_ += taken;
  return taken;
}

void Admission::Release(uint32_t n) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    busy_ -= std::min(n, busy_);
  }
  freed_.notify_all();
}

uint32_t Admission::queued() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return waiting_;
}

uint32_t Admission::running() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return busy_;
}

}  // namespace rapidplan
