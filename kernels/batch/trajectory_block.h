// Structure-of-arrays blocks of candidate trajectories, the unit the batched kernels
// (kernels/batch/batch_kernels.h) work on: one array per coefficient and axis, kBatchBlock lanes.
//
// Convention: the same as kernels/min_jerk.h, lane i of every array belongs to candidate i; lanes
// at and beyond `count` hold a harmless copy of lane 0 (so SIMD code may read them) and their
// results are ignored.
//
// Example:
//   EndBlock ends;  ends.count = n;  ...          // end values and durations per candidate
//   TrajectoryBlock block;
//   GenerateBlock(initial, ends, &block);          // batch_kernels.h
//   Trajectory traj = block.Get(3);                // bitwise what MinJerkTrajectory gives
#pragma once

#include "kernels/min_jerk.h"

namespace rapidplan {

// Candidates per block: a multiple of the widest SIMD vector (8 doubles with AVX-512) times a
// small unroll, and the planner's block size.
inline constexpr int kBatchBlock = 16;

struct alignas(64) TrajectoryBlock {
  int count = 0;
  alignas(64) double duration[kBatchBlock];
  alignas(64) double p0[3][kBatchBlock];
  alignas(64) double v0[3][kBatchBlock];
  alignas(64) double a0[3][kBatchBlock];
  alignas(64) double alpha[3][kBatchBlock];
  alignas(64) double beta[3][kBatchBlock];
  alignas(64) double gamma[3][kBatchBlock];

  void Set(int i, const Trajectory& traj) {
    duration[i] = traj.duration;
    for (int k = 0; k < 3; ++k) {
      p0[k][i] = traj.initial.position[k];
      v0[k][i] = traj.initial.velocity[k];
      a0[k][i] = traj.initial.acceleration[k];
      alpha[k][i] = traj.alpha[k];
      beta[k][i] = traj.beta[k];
      gamma[k][i] = traj.gamma[k];
    }
  }

  Trajectory Get(int i) const {
    Trajectory traj;
    traj.duration = duration[i];
    for (int k = 0; k < 3; ++k) {
      traj.initial.position[k] = p0[k][i];
      traj.initial.velocity[k] = v0[k][i];
      traj.initial.acceleration[k] = a0[k][i];
      traj.alpha[k] = alpha[k][i];
      traj.beta[k] = beta[k][i];
      traj.gamma[k] = gamma[k][i];
    }
    return traj;
  }

  // Fills lanes [count, kBatchBlock) with copies of lane 0. Pre-condition: count >= 1.
  void PadLanes() {
    const Trajectory first = Get(0);
    for (int i = count; i < kBatchBlock; ++i) Set(i, first);
  }

  // Loads up to kBatchBlock trajectories (count = n) and pads the rest.
  void Assign(const Trajectory* trajs, int n) {
    count = n;
    for (int i = 0; i < n; ++i) Set(i, trajs[i]);
    PadLanes();
  }
};

// End conditions and durations of a block of candidates for GenerateBlock. The free flags are
// shared by the block (the planner's sampler fixes them per problem); the values are per lane.
struct alignas(64) EndBlock {
  int count = 0;
  alignas(64) double duration[kBatchBlock];
  alignas(64) double position[3][kBatchBlock];
  alignas(64) double velocity[3][kBatchBlock];
  alignas(64) double acceleration[3][kBatchBlock];
  bool free_position[3] = {false, false, false};
  bool free_velocity[3] = {false, false, false};
  bool free_acceleration[3] = {false, false, false};

  // Lane i from an EndState (whose flags must equal the block's) and a duration.
  void Set(int i, const EndState& end, double T) {
    duration[i] = T;
    for (int k = 0; k < 3; ++k) {
      position[k][i] = end.position[k];
      velocity[k][i] = end.velocity[k];
      acceleration[k][i] = end.acceleration[k];
    }
  }
  void SetFlags(const EndState& end) {
    for (int k = 0; k < 3; ++k) {
      free_position[k] = end.free_position[k];
      free_velocity[k] = end.free_velocity[k];
      free_acceleration[k] = end.free_acceleration[k];
    }
  }
  // Lane i as an EndState (the block's flags).
  EndState Get(int i) const {
    EndState end;
    for (int k = 0; k < 3; ++k) {
      end.position[k] = position[k][i];
      end.velocity[k] = velocity[k][i];
      end.acceleration[k] = acceleration[k][i];
      end.free_position[k] = free_position[k];
      end.free_velocity[k] = free_velocity[k];
      end.free_acceleration[k] = free_acceleration[k];
    }
    return end;
  }
  // Fills lanes [count, kBatchBlock) with copies of lane 0. Pre-condition: count >= 1.
  void PadLanes() {
    for (int i = count; i < kBatchBlock; ++i) {
      duration[i] = duration[0];
      for (int k = 0; k < 3; ++k) {
        position[k][i] = position[k][0];
        velocity[k][i] = velocity[k][0];
        acceleration[k][i] = acceleration[k][0];
      }
    }
  }
};

}  // namespace rapidplan
