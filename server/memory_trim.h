// Gives the allocator's free memory back to the kernel now and then. The server keeps freed
// buffers in malloc's heaps (main.cc: M_TRIM_THRESHOLD 1 GiB, so a Label call's buffers are not
// re-faulted on every call), and glibc keeps a heap per thread group (up to 8 x cores): what a
// burst frees (a flood of a thousand connections allocates ~100 kB each; large requests) stays
// resident in whichever heaps served it, and the RSS climbs towards the sum of every heap's
// peak. A thread here looks every `period` and, when more than `free_threshold` bytes are free
// in the heaps, calls malloc_trim(0), which returns the free pages of every heap.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <mutex>
#include <thread>

namespace rapidplan {

class FreeMemoryTrimmer {
 public:
  FreeMemoryTrimmer(std::chrono::milliseconds period, size_t free_threshold);
  ~FreeMemoryTrimmer();  // stops the thread and waits for it

  FreeMemoryTrimmer(const FreeMemoryTrimmer&) = delete;
  FreeMemoryTrimmer& operator=(const FreeMemoryTrimmer&) = delete;

 private:
  void Run();

  const std::chrono::milliseconds period_;
  const size_t free_threshold_;
  std::mutex mutex_;
  std::condition_variable stop_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace rapidplan
