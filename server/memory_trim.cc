#include "server/memory_trim.h"

#include <malloc.h>

namespace rapidplan {

FreeMemoryTrimmer::FreeMemoryTrimmer(std::chrono::milliseconds period, size_t free_threshold)
    : period_(period), free_threshold_(free_threshold), thread_([this] { Run(); }) {}

FreeMemoryTrimmer::~FreeMemoryTrimmer() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  stop_.notify_all();
  thread_.join();
}

void FreeMemoryTrimmer::Run() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stop_.wait_for(lock, period_, [this] { return stopping_; })) {
    lock.unlock();
    // mallinfo2 walks every heap, as malloc_trim does; fordblks counts their free bytes.
    if (mallinfo2().fordblks > free_threshold_) malloc_trim(0);
    lock.lock();
  }
}

}  // namespace rapidplan
