// The batched SIMD kernels (kernels/batch/batch_kernels.h) as a fuzz oracle: a block whose lanes
// hold the fuzzed trajectory cut to durations T (k + 1) / 16 (the coefficients are those of the
// input; the last lane is the input itself), some lanes inactive, the block's count 1..16,
// labelled on every SIMD target this machine has (each forced in turn, the portable scalar
// fallback included) and compared lane for lane with the scalar kernel's labels, which the
// callers compute; lanes not labelled (inactive or beyond the count) must be left as they were.
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "kernels/batch/batch_kernels.h"

namespace rapidplan::fuzz {

struct BatchedBlock {
  std::vector<Trajectory> lanes;
  TrajectoryBlock block;
  uint8_t active[kBatchBlock];

  int count = kBatchBlock;

  // count_byte: the block's count, 16 for most values (0..15 of 0..255 give count 1..16), at
  // most max_count.
  BatchedBlock(const Trajectory& traj, uint8_t active_bits_low, uint8_t active_bits_high,
               uint8_t count_byte, int max_count = kBatchBlock) {
    if (count_byte < kBatchBlock) count = count_byte + 1;
    if (count > max_count) count = max_count;
    for (int k = 0; k < count; ++k) {
      Trajectory t = traj;
      t.duration = traj.duration * (k + 1) / count;
      lanes.push_back(t);
    }
    for (int k = 0; k < kBatchBlock; ++k) {
      const uint8_t bits = k < 8 ? active_bits_low : active_bits_high;
      active[k] = k == count - 1 || ((bits >> (k % 8)) & 1) ? 1 : 0;
    }
    block.Assign(lanes.data(), count);
  }

  // Lane k is labelled: active and within the count.
  bool Labelled(int k) const { return k < count && active[k]; }

  // Calls label(target_name) with each target forced; restores the dispatch afterwards.
  template <typename F>
  void OnEveryTarget(F&& label) const {
    for (int64_t target : AvailableSimdTargets()) {
      ForceSimdTargetForTest(target);
      label(SimdTargetName(target));
    }
    ForceSimdTargetForTest(0);
  }

  // The same with one target, picked by `pick` (over many inputs every target is covered): for
  // inputs whose scalar labels can cost seconds under the sanitizers.
  template <typename F>
  void OnOneTarget(uint8_t pick, F&& label) const {
    const std::vector<int64_t> targets = AvailableSimdTargets();
    const int64_t target = targets[pick % targets.size()];
    ForceSimdTargetForTest(target);
    label(SimdTargetName(target));
    ForceSimdTargetForTest(0);
  }
};

[[noreturn]] inline void UntouchedLaneWritten(const char* fuzzer, const std::string& target,
                                              int lane) {
  std::fprintf(stderr, "%s: the batched kernel wrote lane %d on %s, which it does not label\n",
               fuzzer, lane, target.c_str());
  std::abort();
}

[[noreturn]] inline void BatchedMismatch(const char* fuzzer, const char* what,
                                         const std::string& target, int lane, const char* got,
                                         const char* expected, double duration) {
  std::fprintf(stderr, "%s: batched %s differs from the scalar kernel's on %s, lane %d (T %.17g): "
               "%s vs %s\n", fuzzer, what, target.c_str(), lane, duration, got, expected);
  std::abort();
}

}  // namespace rapidplan::fuzz
