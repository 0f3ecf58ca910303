#include "kernels/planner.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <optional>

#include "kernels/batch/batch_kernels.h"
#include "kernels/feasibility.h"
#include "kernels/obstacle_index.h"
#include "kernels/pyramid.h"

namespace rapidplan {
namespace {

using Clock = std::chrono::steady_clock;

double Milliseconds(Clock::duration d) {
  return std::chrono::duration<double, std::milli>(d).count();
}

// Candidates go through the stages a block at a time so each stage is timed once per block rather
// than once per candidate (a clock read costs about as much as generating a candidate).
constexpr int kBlock = kBatchBlock;
// Scenes with more obstacles than this go through the broad phase (kernels/obstacle_index.h):
// it already makes the five-prism check 2.4x faster (bench/RESULTS.md); a lone obstacle gains
// nothing from it.
constexpr size_t kBroadPhaseThreshold = 1;
// Scenes up to this many obstacles run the batched collision kernel over all of them (the lanes
// settle a (candidate, obstacle) pair in a few dozen flops); bigger ones go through the broad phase
// per candidate.
constexpr size_t kBatchedSceneLimit = 16;
// How often the caller's should_stop is polled: bounds how late a cancelled call stops.
constexpr std::chrono::microseconds kPollInterval(100);

}  // namespace

PyramidChecker::Options PyramidOptionsFor(const DepthPlanScene& depth, double vehicle_radius,
                                          double min_section_time) {
  PyramidChecker::Options options;
  options.vehicle_radius = vehicle_radius;
  options.max_pyramids = depth.max_pyramids;
  options.min_section_time = min_section_time;
  if (depth.max_pyramid_time_ms > 0) {
    options.inflation_budget = std::chrono::duration_cast<PyramidChecker::Clock::duration>(
        std::chrono::duration<double, std::milli>(depth.max_pyramid_time_ms));
  }
  return options;
}

double CostFunction::Evaluate(const Trajectory& traj) const {
  switch (kind) {
    case Kind::kMinJerk:
      return traj.Cost();
    case Kind::kExploration:
      return -direction.dot(traj.Position(traj.duration) - traj.initial.position) / traj.duration;
    case Kind::kGoalDistance:
      return (traj.Position(traj.duration) - goal).norm() + jerk_weight * traj.Cost();
  }
  return traj.Cost();
}

void DrawCandidateEnd(const CandidateSampler& sampler, Random& rng, EndState* end_out,
                      double* duration) {
  EndState& end = *end_out;
  end = EndState();
  end.position = UniformIn(rng, sampler.end_position_min, sampler.end_position_max);
  *duration = rng.Uniform(sampler.duration_min, sampler.duration_max);
  switch (sampler.end) {
    case EndCondition::kAtRest:
      break;
    case EndCondition::kFreeAcceleration:
      end.free_acceleration.setConstant(true);
      break;
    case EndCondition::kFreeVelocityAndAcceleration:
      end.free_velocity.setConstant(true);
      end.free_acceleration.setConstant(true);
      break;
  }
  if (sampler.sample_end_velocity) {
    end.velocity = UniformIn(rng, sampler.end_velocity_min, sampler.end_velocity_max);
    end.free_velocity.setConstant(false);
  }
  if (sampler.sample_end_acceleration) {
    end.acceleration = UniformIn(rng, sampler.end_acceleration_min, sampler.end_acceleration_max);
    end.free_acceleration.setConstant(false);
  }
}

Trajectory DrawCandidate(const VehicleState& initial, const CandidateSampler& sampler,
                         Random& rng) {
  EndState end;
  double duration;
  DrawCandidateEnd(sampler, rng, &end, &duration);
  return MinJerkTrajectory(initial, end, duration);
}

PlanResult Plan(const PlanProblem& problem, const std::function<bool()>& should_stop) {
  const Clock::time_point start = Clock::now();
  const bool timed = problem.budget.time_ms > 0;
  const Clock::time_point deadline =
      start + std::chrono::duration_cast<Clock::duration>(
                  std::chrono::duration<double, std::milli>(timed ? problem.budget.time_ms : 0));
  const uint64_t max_candidates = problem.budget.max_candidates;
  const VehicleLimits& limits = problem.limits;

  Random rng(problem.budget.seed);
  PlanResult result;
  PlanStats& stats = result.stats;
  double best_cost = std::numeric_limits<double>::infinity();
  Clock::duration generate{0}, feasibility{0}, collision{0};

  // The collision check of a candidate: Algorithm 1 (through the broad phase for bigger scenes) or
  // Algorithm 2 on the focal point's trajectory.
  std::optional<ObstacleIndex> index;
  std::optional<PyramidChecker> pyramids;
  if (problem.depth) {
    PyramidChecker::Options options = PyramidOptionsFor(
        *problem.depth, limits.radius + problem.initial.position.norm(), limits.min_section_time);
    if (timed) options.deadline = deadline;
    pyramids.emplace(*problem.depth->image, options);
  } else if (problem.scene.obstacles.size() > kBroadPhaseThreshold) {
    index.emplace(problem.scene, limits.radius);
  }
  auto check_collision = [&](const Trajectory& candidate) {
    if (pyramids) {
      Trajectory s_C = candidate;
      s_C.initial.position.setZero();
      return pyramids->Check(s_C);
    }
    if (index) return index->Check(candidate, limits.min_section_time);
    return CheckCollision(candidate, problem.scene, limits.radius, limits.min_section_time);
  };
  // One candidate's end state and duration, in the order of the generator's draws.
  auto draw = [&](EndState* end, double* duration) {
    if (!problem.depth) {
      DrawCandidateEnd(problem.sampler, rng, end, duration);
      return;
    }
    const DepthImage& image = *problem.depth->image;
    const double u = rng.Uniform(-0.5, image.width() - 0.5);
    const double v = rng.Uniform(-0.5, image.height() - 0.5);
    const double z = rng.Uniform(problem.depth->target_depth_min, problem.depth->target_depth_max);
    *duration = rng.Uniform(problem.sampler.duration_min, problem.sampler.duration_max);
    // The focal point comes to rest at the target; the centre, offset from it, with it.
    *end = EndState::AtRest(image.Deproject(u, v, z) + problem.initial.position);
  };

  // The batched path works on structure-of-arrays blocks; both paths take the same decisions in
  // the same order, so results and statistics agree.
  const bool batched = !problem.use_scalar_path;
  stats.simd_target = batched ? SimdTargetName() : "scalar";
  const bool batched_collision = batched && !problem.depth &&
                                 problem.scene.obstacles.size() <= kBatchedSceneLimit;
  BatchCounters counters;
  TrajectoryBlock block;
  EndBlock ends;
  uint8_t active[kBlock];
  Feasibility feasibility_label[kBlock];
  CollisionLabel collision_label[kBlock];
  bool in_bounds[kBlock];

  Clock::time_point next_poll = start;
  Trajectory candidate[kBlock];
  double cost[kBlock];
  bool feasible[kBlock];
  for (;;) {
    int n = kBlock;
    if (max_candidates > 0) {
      n = static_cast<int>(std::min<uint64_t>(kBlock, max_candidates - stats.candidates));
      if (n == 0) break;
    }
    const Clock::time_point t0 = Clock::now();
    if (batched) {
      ends.count = n;
      for (int i = 0; i < n; ++i) {
        EndState end;
        double duration;
        draw(&end, &duration);
        if (i == 0) ends.SetFlags(end);
        ends.Set(i, end, duration);
      }
      ends.PadLanes();
      GenerateBlock(problem.initial, ends, &block);
      if (problem.cost.kind == CostFunction::Kind::kMinJerk) {
        MinJerkCostBlock(block, cost);
      } else {
        for (int i = 0; i < n; ++i) cost[i] = problem.cost.Evaluate(block.Get(i));
      }
    } else {
      for (int i = 0; i < n; ++i) {
        EndState end;
        double duration;
        draw(&end, &duration);
        candidate[i] = MinJerkTrajectory(problem.initial, end, duration);
        cost[i] = problem.cost.Evaluate(candidate[i]);
      }
    }
    const Clock::time_point t1 = Clock::now();
    for (int i = 0; i < n; ++i) {
      active[i] = cost[i] < best_cost;
      if (!active[i]) ++stats.rejected_by_cost;
    }
    if (batched) {
      CheckInputFeasibilityBlock(block, problem.gravity, limits, active, feasibility_label,
                                 &counters);
    } else {
      for (int i = 0; i < n; ++i) {
        if (active[i]) {
          feasibility_label[i] = CheckInputFeasibility(candidate[i], problem.gravity, limits);
        }
      }
    }
    for (int i = 0; i < n; ++i) {
      feasible[i] = false;
      if (!active[i]) continue;
      switch (feasibility_label[i]) {
        case Feasibility::kFeasible: feasible[i] = true; break;
        case Feasibility::kInfeasible: ++stats.infeasible; break;
        case Feasibility::kUndecided: ++stats.feasibility_undecided; break;
      }
    }
    const Clock::time_point t2 = Clock::now();
    if (batched) {
      for (int i = 0; i < n; ++i) {
        if (feasible[i]) candidate[i] = block.Get(i);
      }
    }
    if (batched_collision) {
      // Labels of every candidate the sequential pass below may check (the best cost only falls
      // within a block, so this is a superset), in one batched call.
      for (int i = 0; i < kBlock; ++i) {
        active[i] = i < n && feasible[i] && cost[i] < best_cost;
        if (active[i]) {
          in_bounds[i] = !problem.scene.has_bounds ||
                         StaysInBox(candidate[i], problem.scene.bounds, limits.radius);
          active[i] = in_bounds[i];
        }
      }
      CheckCollisionBlock(block, problem.scene, limits.radius, limits.min_section_time, active,
                          collision_label, &counters);
    }
    for (int i = 0; i < n; ++i) {
      if (!feasible[i]) continue;
      // Compared again: an earlier candidate of this block may have lowered the best cost.
      if (!(cost[i] < best_cost)) {
        ++stats.rejected_by_cost;
        continue;
      }
      const bool stays = batched_collision ? in_bounds[i]
                                           : !problem.scene.has_bounds ||
                                                 StaysInBox(candidate[i], problem.scene.bounds,
                                                            limits.radius);
      if (!stays) {
        ++stats.out_of_bounds;
        continue;
      }
      switch (batched_collision ? collision_label[i] : check_collision(candidate[i])) {
        case CollisionLabel::kFree:
          ++stats.collision_free;
          best_cost = cost[i];
          result.found = true;
          result.best = candidate[i];
          result.cost = cost[i];
          break;
        case CollisionLabel::kCollides: ++stats.colliding; break;
        case CollisionLabel::kUndecided: ++stats.collision_undecided; break;
      }
    }
    const Clock::time_point t3 = Clock::now();
    generate += t1 - t0;
    feasibility += t2 - t1;
    collision += t3 - t2;
    stats.candidates += n;
    if (timed && t3 >= deadline) break;
    // should_stop may be costly (gRPC's IsCancelled takes ~10 us): poll it every kPollInterval.
    if (should_stop && t3 >= next_poll) {
      if (should_stop()) break;
      next_poll = t3 + kPollInterval;
    }
  }
  stats.feasibility_fallbacks = counters.feasibility_fallbacks;
  stats.collision_fallbacks = counters.collision_fallbacks;
  stats.generate_ms = Milliseconds(generate);
  stats.feasibility_ms = Milliseconds(feasibility);
  stats.collision_ms = Milliseconds(collision);
  if (pyramids) {
    stats.pyramids = static_cast<uint32_t>(pyramids->stats().pyramids_built);
    stats.pyramid_ms = Milliseconds(pyramids->stats().inflation_time);
  }
  stats.time_ms = Milliseconds(Clock::now() - start);
  return result;
}

}  // namespace rapidplan
