// Batched SIMD kernels: the scalar kernels' steps over a TrajectoryBlock at once, with Highway
// dynamic dispatch (one binary; AVX-512, AVX2, SSE4, SSSE3 or the portable scalar fallback chosen
// at run time, never -march=native).
//
// Contract: every label here equals the scalar kernel's label for the same trajectory, candidate
// for candidate (tests/kernels/batch_kernels_test.cc holds each target to it). The lanes run the
// common case: coefficients and cost exactly as the scalar code computes them (same operations in
// the same order, no fused multiply-add: bitwise equal), and for the labels the scalar algorithm's
// first decisions (end points, the whole-interval bounds of the feasibility test, the midpoint and
// the separating-plane / Bernstein bounds of Algorithm 1's first section) with a safety margin far
// above rounding, so a lane decides only where the scalar code is certain to decide the same way.
// Every other lane is sent to the scalar kernel ("fallback"), and the fallbacks are counted.
//
// Example:
//   TrajectoryBlock block;  block.Assign(trajs, n);
//   Feasibility feasible[kBatchBlock];
//   BatchCounters counters;
//   CheckInputFeasibilityBlock(block, g_W, limits, nullptr, feasible, &counters);
//   printf("%s, %.3f of lanes fell back\n", SimdTargetName(), counters.FeasibilityFallbackFraction());
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "kernels/batch/trajectory_block.h"
#include "kernels/convex_obstacle.h"
#include "kernels/labels.h"

namespace rapidplan {

// Scenes up to this many obstacles take the batched scene check (its broad-phase test runs per
// obstacle in lanes); bigger ones are checked per candidate through ObstacleIndex's tree (the
// same labels). The planner and the batch labelling both use it.
inline constexpr size_t kBatchedSceneLimit = 16;

// (candidate, obstacle) pairs of a block and a group of up to kBatchBlock spheres and boxes, the
// unit the batched scene check follows Algorithm 1 on: pair p = slot * kBatchBlock + candidate.
inline constexpr int kBatchPairs = kBatchBlock * kBatchBlock;

// How many lanes the batched kernels settled and how many they sent to the scalar kernels.
struct BatchCounters {
  uint64_t feasibility_lanes = 0, feasibility_fallbacks = 0;
  // Per (candidate, obstacle) pair: pairs checked, and pairs that needed the scalar kernel for at
  // least one step (a section the lanes cannot follow, or an obstacle kind without lanes).
  uint64_t collision_lanes = 0, collision_fallbacks = 0;
  // Per section of Algorithm 1 (spheres and boxes): sections evaluated, and those of them the
  // scalar kernel expanded.
  uint64_t collision_sections = 0, collision_scalar_sections = 0;
  // Scene checks: (candidate, obstacle) pairs the broad-phase test skipped (not in the above).
  uint64_t broad_phase_skips = 0;

  double FeasibilityFallbackFraction() const {
    return feasibility_lanes ? double(feasibility_fallbacks) / double(feasibility_lanes) : 0.0;
  }
  double CollisionFallbackFraction() const {
    return collision_lanes ? double(collision_fallbacks) / double(collision_lanes) : 0.0;
  }
  double ScalarSectionFraction() const {
    return collision_sections ? double(collision_scalar_sections) / double(collision_sections) : 0.0;
  }
  void Add(const BatchCounters& o) {
    feasibility_lanes += o.feasibility_lanes;
    feasibility_fallbacks += o.feasibility_fallbacks;
    collision_lanes += o.collision_lanes;
    collision_fallbacks += o.collision_fallbacks;
    collision_sections += o.collision_sections;
    collision_scalar_sections += o.collision_scalar_sections;
    broad_phase_skips += o.broad_phase_skips;
  }
};

// TrajectorySectionBounds (kernels/convex_obstacle.h) of every lane of a block, and per lane a
// bound on their distance from the scalar ones (`tolerance`). The rest is derived from those for
// the touch test, so that it adds nothing per obstacle that it can add once per block: each bound
// plus the tolerance, and per axis the union of the sections' boxes (the least lo, the greatest
// hi + tolerance).
struct alignas(64) BlockSectionBounds {
  alignas(64) double lo[kBroadPhaseSections][3][kBatchBlock];
  alignas(64) double hi[kBroadPhaseSections][3][kBatchBlock];
  alignas(64) double tolerance[kBatchBlock];
  alignas(64) double lo_plus_tolerance[kBroadPhaseSections][3][kBatchBlock];
  alignas(64) double hi_plus_tolerance[kBroadPhaseSections][3][kBatchBlock];
  alignas(64) double union_lo[3][kBatchBlock];
  alignas(64) double union_hi_plus_tolerance[3][kBatchBlock];
};

// Name of the instruction set the dispatch uses on this machine (Highway's name: "AVX3" is
// AVX-512, then "AVX2", "SSE4", "SSSE3", and "SCALAR" the portable scalar fallback; EMU128 in
// builds that compile that one instead).
const char* SimdTargetName();

// Every target compiled in and supported by this CPU, best first, as Highway target bits; for
// tests and benchmarks that run each.
std::vector<int64_t> AvailableSimdTargets();
std::string SimdTargetName(int64_t target);
// Restricts the dispatch to `target` (one of AvailableSimdTargets()); 0 restores the default.
// Affects the whole process: for tests and benchmarks only, not while other threads dispatch.
void ForceSimdTargetForTest(int64_t target);

// MinJerkTrajectory for every lane: `out` gets the initial state, durations and coefficients.
// Pre-condition: ends.count in [1, kBatchBlock], lanes padded (EndBlock::PadLanes).
void GenerateBlock(const VehicleState& initial, const EndBlock& ends, TrajectoryBlock* out);

// Trajectory::Cost() of every lane.
void MinJerkCostBlock(const TrajectoryBlock& block, double cost[kBatchBlock]);

// CheckInputFeasibility of every lane with active[i] != 0 (all lanes below block.count when
// `active` is null); inactive lanes are left as they are.
void CheckInputFeasibilityBlock(const TrajectoryBlock& block, const Vec3& gravity,
                                const VehicleLimits& limits, const uint8_t* active,
                                Feasibility out[kBatchBlock], BatchCounters* counters);

// CheckCollision(traj, obstacle, ...) of every active lane. Spheres and oriented boxes (static or
// moving) run in lanes, Algorithm 1's recursion included (the sections the lanes cannot follow
// take the scalar kernel's own step); cylinders and polytopes run the scalar kernel per lane
// (counted as fallbacks).
void CheckCollisionBlock(const TrajectoryBlock& block, const ConvexObstacle& obstacle,
                         double vehicle_radius, double min_section_time, const uint8_t* active,
                         CollisionLabel out[kBatchBlock], BatchCounters* counters);

// CheckCollision(traj, scene, ...) of every active lane, its broad-phase test included: spheres
// and boxes in lanes, obstacle after obstacle, candidates leaving at their first collision, then
// the other kinds with the scalar kernel.
void CheckCollisionBlock(const TrajectoryBlock& block, const ConvexScene& scene,
                         double vehicle_radius, double min_section_time, const uint8_t* active,
                         CollisionLabel out[kBatchBlock], BatchCounters* counters);

}  // namespace rapidplan
