#include "kernels/planner.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <limits>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "kernels/batch/batch_kernels.h"
#include "kernels/feasibility.h"
#include "kernels/obstacle_index.h"
#include "kernels/pyramid.h"
#include "kernels/validate.h"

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
// it pays from two obstacles on (the five-prism check); a lone obstacle gains nothing from it.
constexpr size_t kBroadPhaseThreshold = 1;
// How often the caller's should_stop is polled: bounds how late a cancelled call stops.
constexpr std::chrono::microseconds kPollInterval(100);

}  // namespace

PyramidChecker::Options PyramidOptionsFor(const DepthPlanScene& depth, double vehicle_radius,
                                          double min_section_time) {
  PyramidChecker::Options options;
  options.vehicle_radius = vehicle_radius;
  options.max_pyramids = depth.max_pyramids;
  options.min_section_time = min_section_time;
  options.near_cut = depth.near_cut;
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

namespace {

// One thread's share of the search: its statistics, its best candidate so far, its scratch.
struct SearchState {
  PlanStats stats;
  BatchCounters counters;
  Clock::duration generate{0}, feasibility{0}, collision{0};
  // Where the next block's time starts: the end of this thread's previous clocked block (or the
  // start of its round), so that a block whose candidates all fail the cost test reads the clock
  // at most once (every kCheapBlocksPerClockRead-th such block in a row).
  Clock::time_point block_start;
  // Blocks in a row that ended at the cost test without reading the clock (see process_block).
  int unclocked_blocks = 0;
  double best_cost = std::numeric_limits<double>::infinity();
  bool found = false;
  Trajectory best;
  uint64_t best_index = 0;  // the candidate's number in the draw order (ties between threads)
  std::optional<ObstacleIndex> index;
  // Scratch of one block, kept here rather than on the stack of each block: a Trajectory's
  // constructor zeroes it, and zeroing 16 of them per block took a third of the time of a block
  // that ends at the cost test (what most blocks do once a good candidate is known).
  TrajectoryBlock block;
  Trajectory candidate[kBlock];
};

// threads - 1 workers that run job(t) once per Run() (the caller runs job(0)); they wait on a
// condition variable between rounds (passive: no spinning on a shared machine).
class RoundPool {
 public:
  RoundPool(int threads, std::function<void(int)> job) : job_(std::move(job)) {
    for (int t = 1; t < threads; ++t) workers_.emplace_back([this, t] { Work(t); });
  }
  ~RoundPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    start_.notify_all();
    for (std::thread& w : workers_) w.join();
  }
  void Run() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++round_;
      pending_ = static_cast<int>(workers_.size());
    }
    start_.notify_all();
    job_(0);
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [this] { return pending_ == 0; });
  }

 private:
  void Work(int t) {
    uint64_t seen = 0;
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        start_.wait(lock, [&] { return stop_ || round_ != seen; });
        if (stop_) return;
        seen = round_;
      }
      job_(t);
      std::lock_guard<std::mutex> lock(mutex_);
      if (--pending_ == 0) done_.notify_one();
    }
  }
  std::function<void(int)> job_;
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_, done_;
  uint64_t round_ = 0;
  int pending_ = 0;
  bool stop_ = false;
};

// Blocks per thread in a round of the multi-threaded search: the first round's, then twice the
// previous round's up to the most. A round ends at a barrier, and a worker woken at its start may
// take tens of microseconds to run (a VM, a shared core), about what a round of 64 candidates costs
// once most are rejected by cost: later rounds grow so that this wait is a small part of them.
// Small first rounds share the first bests found soon (a thread prunes only by the best found
// before the round and its own).
constexpr int kFirstBlocksPerThread = 4;
// Blocks in a row that end at the cost test per clock read (process_block).
constexpr int kCheapBlocksPerClockRead = 4;
constexpr int kMostBlocksPerThread = 128;

}  // namespace

namespace {

// One Plan call's search (Algorithm 3): candidates drawn in order from one generator, a block of
// kBlock at a time, each block through cost, feasibility, room bounds and collision, against the
// best found so far; on one thread, or on a team in rounds. The scalar or batched kernels are
// chosen once, here, for the whole call; both take the same decisions in the same order, so the
// results and statistics agree.
class CandidateSearch {
 public:
  CandidateSearch(const PlanProblem& problem, const std::function<bool()>& should_stop,
                  Clock::time_point start);
  PlanResult Run();

 private:
  // Draws the next block (up to kBlock candidates, fewer at the count limit) in the order of the
  // generator's draws; false when the count is reached.
  bool DrawBlock(EndBlock* ends);
  void DrawDepthEnds(int n, EndBlock* ends);
  // Evaluates one block of candidates numbered first_index.. against s's best so far. Returns
  // the time it ended, or Clock::time_point::min() for a block that read no clock.
  Clock::time_point ProcessBlock(const EndBlock& ends, uint64_t first_index, SearchState& s);
  void GenerateAndCost(const EndBlock& ends, SearchState& s, double* cost) const;
  // The collision stage: room bounds and collision for the feasible candidates still cheaper
  // than s's best, in order, the FREE ones becoming the best.
  void CheckCandidates(int n, const double* cost, const bool* feasible, uint64_t first_index,
                       SearchState& s);
  // Algorithm 1 (through the broad phase for bigger scenes) or Algorithm 2 on the focal point's
  // path.
  CollisionLabel CheckCollisionOf(SearchState& s, const Trajectory& candidate);
  // The deadline, or should_stop (polled every kPollInterval, on the calling thread only).
  bool StopRequested(Clock::time_point now);
  void SearchOnOneThread(PlanResult* result);
  void SearchInRounds(PlanResult* result);
  void CollectStats(PlanResult* result) const;

  const PlanProblem& problem_;
  const std::function<bool()>& should_stop_;
  const VehicleLimits& limits_;
  const Clock::time_point start_;
  const bool timed_;
  const Clock::time_point deadline_;
  const int threads_;
  const bool batched_;
  const bool batched_collision_;
  Random rng_;
  uint64_t drawn_ = 0;
  Clock::time_point next_poll_;
  std::optional<PyramidChecker> pyramids_;
  std::vector<SearchState> states_;
};

CandidateSearch::CandidateSearch(const PlanProblem& problem,
                                 const std::function<bool()>& should_stop, Clock::time_point start)
    : problem_(problem),
      should_stop_(should_stop),
      limits_(problem.limits),
      start_(start),
      timed_(problem.budget.time_ms > 0),
      deadline_(start + std::chrono::duration_cast<Clock::duration>(
                            std::chrono::duration<double, std::milli>(
                                timed_ ? problem.budget.time_ms : 0))),
      threads_(problem.depth ? 1 : std::max(1, problem.threads)),
      batched_(!problem.use_scalar_path),
      batched_collision_(batched_ && !problem.depth &&
                         problem.scene.obstacles.size() <= kBatchedSceneLimit),
      rng_(problem.budget.seed),
      next_poll_(start),
      states_(threads_) {
  if (problem.depth) {
    PyramidChecker::Options options = PyramidOptionsFor(
        *problem.depth, FocalPointRadius(problem.initial, limits_.radius), limits_.min_section_time);
    if (timed_) options.deadline = deadline_;
    options.batched_scan = batched_;
    pyramids_.emplace(*problem.depth->image, options);
  }
  if (!problem.depth && problem.scene.obstacles.size() > kBroadPhaseThreshold) {
    for (SearchState& s : states_) s.index.emplace(problem.scene, limits_.radius);
  }
}

CollisionLabel CandidateSearch::CheckCollisionOf(SearchState& s, const Trajectory& candidate) {
  if (pyramids_) return pyramids_->Check(FocalPointPath(candidate));
  if (s.index) return s.index->Check(candidate, limits_.min_section_time);
  return CheckCollision(candidate, problem_.scene, limits_.radius, limits_.min_section_time);
}

bool CandidateSearch::DrawBlock(EndBlock* ends) {
  const uint64_t max_candidates = problem_.budget.max_candidates;
  int n = kBlock;
  if (max_candidates > 0) n = static_cast<int>(std::min<uint64_t>(kBlock, max_candidates - drawn_));
  if (n == 0) return false;
  ends->count = n;
  if (problem_.depth) {
    DrawDepthEnds(n, ends);
  } else {
    for (int i = 0; i < n; ++i) {
      EndState end;
      double duration;
      DrawCandidateEnd(problem_.sampler, rng_, &end, &duration);
      if (i == 0) ends->SetFlags(end);
      ends->Set(i, end, duration);
    }
  }
  ends->PadLanes();
  drawn_ += n;
  return true;
}

// A pixel, a depth and a duration per candidate; the focal point comes to rest at the
// deprojected target, the centre (offset from it) with it. Written straight into the block:
// building an EndState per candidate cost more than generating the candidate.
void CandidateSearch::DrawDepthEnds(int n, EndBlock* ends) {
  const DepthImage& image = *problem_.depth->image;
  double u[kBlock], v[kBlock], z[kBlock];
  for (int i = 0; i < n; ++i) {
    u[i] = rng_.Uniform(-0.5, image.width() - 0.5);
    v[i] = rng_.Uniform(-0.5, image.height() - 0.5);
    z[i] = rng_.Uniform(problem_.depth->target_depth_min, problem_.depth->target_depth_max);
    ends->duration[i] = rng_.Uniform(problem_.sampler.duration_min, problem_.sampler.duration_max);
  }
  for (int i = 0; i < n; ++i) {
    const Vec3 p = image.Deproject(u[i], v[i], z[i]) + problem_.initial.position;
    for (int k = 0; k < 3; ++k) {
      ends->position[k][i] = p[k];
      ends->velocity[k][i] = 0.0;
      ends->acceleration[k][i] = 0.0;
    }
  }
  ends->SetFlags(EndState());  // at rest: nothing free
}

void CandidateSearch::GenerateAndCost(const EndBlock& ends, SearchState& s, double* cost) const {
  const int n = ends.count;
  if (batched_) {
    GenerateBlock(problem_.initial, ends, &s.block);
    if (problem_.cost.kind == CostFunction::Kind::kMinJerk) {
      MinJerkCostBlock(s.block, cost);
    } else {
      for (int i = 0; i < n; ++i) cost[i] = problem_.cost.Evaluate(s.block.Get(i));
    }
  } else {
    for (int i = 0; i < n; ++i) {
      s.candidate[i] = MinJerkTrajectory(problem_.initial, ends.Get(i), ends.duration[i]);
      cost[i] = problem_.cost.Evaluate(s.candidate[i]);
    }
  }
}

Clock::time_point CandidateSearch::ProcessBlock(const EndBlock& ends, uint64_t first_index,
                                                SearchState& s) {
  const int n = ends.count;
  PlanStats& stats = s.stats;
  double cost[kBlock];
  bool feasible[kBlock];
  uint8_t active[kBlock];
  Feasibility feasibility_label[kBlock];
  // The clock is read at the stages' ends only where the stages have work: a read costs as much
  // as generating and costing a block of candidates on a VM, and most blocks end at the cost test
  // once a good candidate is known. t0 is the previous block's end (drawing this block's end
  // states counts as generation; polling should_stop does not, see StopRequested).
  const Clock::time_point t0 = s.block_start;
  GenerateAndCost(ends, s, cost);
  bool any_active = false;
  for (int i = 0; i < n; ++i) {
    active[i] = cost[i] < s.best_cost;
    any_active = any_active || active[i];
    if (!active[i]) ++stats.rejected_by_cost;
  }
  if (!any_active) {  // nothing to check: the block was generation and cost only
    stats.candidates += n;
    // Read the clock every kCheapBlocksPerClockRead such blocks in a row (the deadline may then
    // pass by at most 3 such blocks, a microsecond or two). An unread block returns
    // Clock::time_point::min(), which no deadline or poll test takes for late (it is only ever
    // compared); its time goes into the next read's generation time, or is not counted when the
    // candidate count or a team's round ends first.
    if (++s.unclocked_blocks < kCheapBlocksPerClockRead) return Clock::time_point::min();
    s.unclocked_blocks = 0;
    const Clock::time_point t3 = Clock::now();
    s.generate += t3 - t0;
    s.block_start = t3;
    return t3;
  }
  s.unclocked_blocks = 0;
  const Clock::time_point t1 = Clock::now();
  if (batched_) {
    CheckInputFeasibilityBlock(s.block, problem_.gravity, limits_, active, feasibility_label,
                               &s.counters);
  } else {
    for (int i = 0; i < n; ++i) {
      if (active[i]) {
        feasibility_label[i] = CheckInputFeasibility(s.candidate[i], problem_.gravity, limits_);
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
  CheckCandidates(n, cost, feasible, first_index, s);
  const Clock::time_point t3 = Clock::now();
  s.generate += t1 - t0;
  s.feasibility += t2 - t1;
  s.collision += t3 - t2;
  s.block_start = t3;
  stats.candidates += n;
  return t3;
}

void CandidateSearch::CheckCandidates(int n, const double* cost, const bool* feasible,
                                      uint64_t first_index, SearchState& s) {
  PlanStats& stats = s.stats;
  Trajectory* const candidate = s.candidate;
  uint8_t active[kBlock];
  CollisionLabel collision_label[kBlock];
  bool in_bounds[kBlock];
  if (batched_) {
    for (int i = 0; i < n; ++i) {
      if (feasible[i]) candidate[i] = s.block.Get(i);
    }
  }
  if (batched_collision_) {
    // Labels of every candidate the sequential pass below may check (the best cost only falls
    // within a block, so this is a superset), in one batched call.
    for (int i = 0; i < kBlock; ++i) {
      active[i] = i < n && feasible[i] && cost[i] < s.best_cost;
      if (active[i]) {
        in_bounds[i] = !problem_.scene.has_bounds ||
                       StaysInBox(candidate[i], problem_.scene.bounds, limits_.radius);
        active[i] = in_bounds[i];
      }
    }
    CheckCollisionBlock(s.block, problem_.scene, limits_.radius, limits_.min_section_time, active,
                        collision_label, &s.counters);
  }
  for (int i = 0; i < n; ++i) {
    if (!feasible[i]) continue;
    // Compared again: an earlier candidate of this block may have lowered the best cost.
    if (!(cost[i] < s.best_cost)) {
      ++stats.rejected_by_cost;
      continue;
    }
    const bool stays =
        batched_collision_ ? in_bounds[i]
                           : !problem_.scene.has_bounds ||
                                 StaysInBox(candidate[i], problem_.scene.bounds, limits_.radius);
    if (!stays) {
      ++stats.out_of_bounds;
      continue;
    }
    switch (batched_collision_ ? collision_label[i] : CheckCollisionOf(s, candidate[i])) {
      case CollisionLabel::kFree:
        ++stats.collision_free;
        s.best_cost = cost[i];
        s.found = true;
        s.best = candidate[i];
        s.best_index = first_index + i;
        break;
      case CollisionLabel::kCollides: ++stats.colliding; break;
      case CollisionLabel::kUndecided: ++stats.collision_undecided; break;
    }
  }
}

bool CandidateSearch::StopRequested(Clock::time_point now) {
  if (timed_ && now >= deadline_) return true;
  if (should_stop_ && now >= next_poll_) {
    if (should_stop_()) return true;
    next_poll_ = now + kPollInterval;
    // should_stop may take ~10 us (gRPC's IsCancelled): not the next block's generation time.
    // Only the calling thread polls, and its state is states_[0] on one thread and in a team.
    states_[0].block_start = Clock::now();
  }
  return false;
}

void CandidateSearch::SearchOnOneThread(PlanResult* result) {
  SearchState& s = states_[0];
  s.block_start = Clock::now();  // not the set-up (index, pyramid checker)
  EndBlock ends;
  for (;;) {
    const uint64_t first_index = drawn_;
    if (!DrawBlock(&ends)) break;
    if (StopRequested(ProcessBlock(ends, first_index, s))) break;
  }
  result->found = s.found;
  result->best = s.best;
  result->cost = s.best_cost;
}

// Rounds of blocks drawn in order (kFirstBlocksPerThread .. kMostBlocksPerThread per thread).
// Each thread takes the round's blocks from a shared counter (so in increasing order) and
// evaluates them against the best found before the round and its own since; the round's best
// joins the overall best, earlier candidates winning ties. A candidate cheaper than everything
// found before it is never rejected by cost, whichever thread takes it, so the result does not
// depend on the team. Double-buffered: the calling thread first draws the next round (drawing is
// sequential: one generator, in candidate order) while the others start on this one, then joins
// them; the others' wake-up at the start of a round overlaps the draw too. The calling thread
// polls should_stop between its blocks, as on one thread.
void CandidateSearch::SearchInRounds(PlanResult* result) {
  std::vector<EndBlock> rounds[2];
  std::vector<uint64_t> first_index[2];
  int blocks[2] = {0, 0};
  int round_blocks = threads_ * kFirstBlocksPerThread;
  auto draw_round = [&](int k) {
    rounds[k].resize(round_blocks);
    first_index[k].resize(round_blocks);
    round_blocks = std::min(2 * round_blocks, threads_ * kMostBlocksPerThread);
    blocks[k] = 0;
    while (blocks[k] < static_cast<int>(rounds[k].size())) {
      first_index[k][blocks[k]] = drawn_;
      if (!DrawBlock(&rounds[k][blocks[k]])) break;
      ++blocks[k];
    }
  };
  int current = 0;
  std::atomic<int> next_block{0};
  std::atomic<bool> stop_all{false};
  double best_cost = std::numeric_limits<double>::infinity();
  uint64_t best_index = 0;
  RoundPool pool(threads_, [&](int t) {
    if (t == 0) draw_round(1 - current);
    states_[t].block_start = Clock::now();  // not the wait between rounds
    for (;;) {
      if (stop_all.load(std::memory_order_relaxed)) return;
      const int b = next_block.fetch_add(1, std::memory_order_relaxed);
      if (b >= blocks[current]) break;
      const Clock::time_point now =
          ProcessBlock(rounds[current][b], first_index[current][b], states_[t]);
      if (t == 0 ? StopRequested(now) : timed_ && now >= deadline_) {
        stop_all = true;
        return;
      }
    }
  });
  draw_round(current);
  while (blocks[current] > 0) {
    for (SearchState& s : states_) {
      s.best_cost = best_cost;
      s.found = false;
    }
    next_block = 0;
    pool.Run();
    for (SearchState& s : states_) {
      if (!s.found) continue;
      if (!result->found || s.best_cost < best_cost ||
          (s.best_cost == best_cost && s.best_index < best_index)) {
        result->found = true;
        best_cost = s.best_cost;
        best_index = s.best_index;
        result->best = s.best;
        result->cost = s.best_cost;
      }
    }
    if (stop_all || StopRequested(Clock::now())) break;
    current = 1 - current;
  }
}

void CandidateSearch::CollectStats(PlanResult* result) const {
  PlanStats& stats = result->stats;
  Clock::duration generate{0}, feasibility{0}, collision{0};
  BatchCounters counters;
  for (const SearchState& s : states_) {
    const PlanStats& t = s.stats;
    stats.candidates += t.candidates;
    stats.rejected_by_cost += t.rejected_by_cost;
    stats.infeasible += t.infeasible;
    stats.feasibility_undecided += t.feasibility_undecided;
    stats.out_of_bounds += t.out_of_bounds;
    stats.colliding += t.colliding;
    stats.collision_undecided += t.collision_undecided;
    stats.collision_free += t.collision_free;
    generate += s.generate;
    feasibility += s.feasibility;
    collision += s.collision;
    counters.Add(s.counters);
  }
  stats.threads = static_cast<uint32_t>(threads_);
  stats.simd_target = batched_ ? SimdTargetName() : "scalar";
  stats.feasibility_fallbacks = counters.feasibility_fallbacks;
  stats.collision_fallbacks = counters.collision_fallbacks;
  stats.generate_ms = Milliseconds(generate);
  stats.feasibility_ms = Milliseconds(feasibility);
  stats.collision_ms = Milliseconds(collision);
  if (pyramids_) {
    const PyramidChecker::Stats& p = pyramids_->stats();
    stats.pyramids = static_cast<uint32_t>(p.pyramids_built);
    stats.pyramid_ms = Milliseconds(p.inflation_time);
    auto by = [&](InflationStatus cause) { return p.collides_by[static_cast<int>(cause)]; };
    stats.colliding_occupied = by(InflationStatus::kQueryOccupied);
    stats.colliding_left_field_of_view = by(InflationStatus::kOutsideFieldOfView);
    stats.colliding_no_pyramid = by(InflationStatus::kNoValidPyramid);
    stats.colliding_refused = by(InflationStatus::kCapReached) +
                              by(InflationStatus::kBudgetExhausted) +
                              by(InflationStatus::kInterrupted);
    const double checker_radius =
        FocalPointRadius(problem_.initial, limits_.radius) + PyramidChecker::kClearanceMargin;
    result->diagnostics = DepthSceneWarnings(*problem_.depth->image, checker_radius);
    result->depth_summary = SummarizeDepthScene(*problem_.depth->image, checker_radius);
  }
}

PlanResult CandidateSearch::Run() {
  PlanResult result;
  if (threads_ == 1) {
    SearchOnOneThread(&result);
  } else {
    SearchInRounds(&result);
  }
  if (!result.found) result.cost = 0.0;
  CollectStats(&result);
  if (!result.found) AppendNoPlanReasons(result.stats, &result.diagnostics);
  result.stats.time_ms = Milliseconds(Clock::now() - start_);
  return result;
}

}  // namespace

PlanResult Plan(const PlanProblem& problem, const std::function<bool()>& should_stop) {
  const Clock::time_point start = Clock::now();
  if (Status valid = ValidatePlanProblem(problem); !valid.ok()) {
    PlanResult refused;
    refused.status = std::move(valid);
    return refused;
  }
  return CandidateSearch(problem, should_stop, start).Run();
}

}  // namespace rapidplan
