// The batched SIMD kernels (kernels/batch/batch_kernels.h) as a fuzz oracle: a block whose lanes
// hold the fuzzed trajectory cut to durations T (k + 1) / 16 (the coefficients are those of the
// input; lane 15 is the input itself), some lanes inactive, labelled on every SIMD target this
// machine has (each forced in turn, the portable scalar fallback included) and compared lane for
// lane with the scalar kernel's labels, which the callers compute.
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

  BatchedBlock(const Trajectory& traj, uint8_t active_bits_low, uint8_t active_bits_high) {
    for (int k = 0; k < kBatchBlock; ++k) {
      Trajectory t = traj;
      t.duration = traj.duration * (k + 1) / kBatchBlock;
      lanes.push_back(t);
      const uint8_t bits = k < 8 ? active_bits_low : active_bits_high;
      active[k] = k == kBatchBlock - 1 || ((bits >> (k % 8)) & 1) ? 1 : 0;
    }
    block.Assign(lanes.data(), kBatchBlock);
  }

  // Calls label(target_name) with each target forced; restores the dispatch afterwards.
  template <typename F>
  void OnEveryTarget(F&& label) const {
    for (int64_t target : AvailableSimdTargets()) {
      ForceSimdTargetForTest(target);
      label(SimdTargetName(target));
    }
    ForceSimdTargetForTest(0);
  }
};

[[noreturn]] inline void BatchedMismatch(const char* fuzzer, const char* what,
                                         const std::string& target, int lane, const char* got,
                                         const char* expected, double duration) {
  std::fprintf(stderr, "%s: batched %s differs from the scalar kernel's on %s, lane %d (T %.17g): "
               "%s vs %s\n", fuzzer, what, target.c_str(), lane, duration, got, expected);
  std::abort();
}

}  // namespace rapidplan::fuzz
