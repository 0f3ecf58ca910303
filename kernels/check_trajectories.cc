#include "kernels/check_trajectories.h"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <optional>
#include <string>

#include "kernels/depth_ground_truth.h"
#include "kernels/feasibility.h"
#include "kernels/obstacle_index.h"
#include "kernels/pyramid.h"

namespace rapidplan {
namespace {

using Clock = std::chrono::steady_clock;

double Microseconds(Clock::duration d) { return std::chrono::duration<double, std::micro>(d).count(); }

// should_stop shared by a team: polled by one thread at a time (whoever finds it free; the others
// go on without waiting), its answer kept for all.
class StopPoll {
 public:
  explicit StopPoll(const std::function<bool()>& should_stop) : should_stop_(should_stop) {}
  bool Stop() {
    if (stopped_.load(std::memory_order_relaxed)) return true;
    if (!should_stop_ || !mutex_.try_lock()) return false;
    const bool stop = should_stop_();
    mutex_.unlock();
    if (stop) stopped_.store(true, std::memory_order_relaxed);
    return stop;
  }
  bool stopped() const { return stopped_.load(); }

 private:
  const std::function<bool()>& should_stop_;
  std::mutex mutex_;
  std::atomic<bool> stopped_{false};
};

}  // namespace

Status CheckTrajectories(const CheckProblem& problem, std::vector<TrajectoryCheck>* results,
                         const std::function<bool()>& should_stop) {
  const CheckOptions& options = problem.options;
  const VehicleLimits& limits = problem.limits;
  const int n = static_cast<int>(problem.trajectories.size());
  const int team = std::max(1, std::min(problem.threads, n));
  double radius = limits.radius;
  if (problem.depth) {
    for (const Trajectory& t : problem.trajectories) {
      radius = std::max(radius, limits.radius + t.initial.position.norm());
    }
  }
  std::unique_ptr<GroundTruth> truth;
  std::unique_ptr<DepthGroundTruth> depth_truth;
  if (options.ground_truth) {
    const Status s = problem.depth ? DepthGroundTruth::Create(*problem.depth->image, &depth_truth)
                                   : GroundTruth::Create(problem.scene, problem.meshes, &truth);
    if (!s.ok()) return s;
  }
  std::optional<PyramidChecker> pyramids;
  std::vector<ObstacleIndex> indexes;  // one per thread (an index keeps scratch space)
  if (options.fast && problem.depth) {
    pyramids.emplace(*problem.depth->image,
                     PyramidOptionsFor(*problem.depth, radius, limits.min_section_time));
  } else if (options.fast) {
    indexes.reserve(team);
    indexes.emplace_back(problem.scene, limits.radius);
    for (int t = 1; t < team; ++t) indexes.push_back(indexes[0]);  // copying beats rebuilding
  }

  results->assign(problem.trajectories.size(), TrajectoryCheck{});
  // Depth scenes: the focal point's path.
  auto focal_path = [](const Trajectory& traj) {
    Trajectory s_C = traj;
    s_C.initial.position.setZero();
    return s_C;
  };
  // The fast label: through this thread's index, or (index null) the pyramids.
  auto fast_check = [&](int i, ObstacleIndex* index) {
    const Trajectory& traj = problem.trajectories[i];
    TrajectoryCheck& r = (*results)[i];
    const Clock::time_point start = Clock::now();
    r.fast = index ? index->Check(traj, limits.min_section_time) : pyramids->Check(focal_path(traj));
    r.fast_us = Microseconds(Clock::now() - start);
    r.fast_checked = true;
  };
  // What depends on no other item: feasibility, the room bounds, the ground truth (thread-safe).
  auto independent_checks = [&](int i) {
    const Trajectory& traj = problem.trajectories[i];
    TrajectoryCheck& r = (*results)[i];
    r.feasibility = CheckInputFeasibility(traj, problem.gravity, limits);
    if (problem.scene.has_bounds) {
      r.bounds_checked = true;
      r.in_bounds = StaysInBox(traj, problem.scene.bounds, limits.radius);
    }
    if (truth || depth_truth) {
      const Clock::time_point start = Clock::now();
      // The depth ground truth with this item's own enlarged radius: exact for it, whatever the
      // other items are (the pyramids share the largest).
      r.ground_truth =
          truth ? truth->Check(traj, limits.radius, options.tolerance,
                               options.ground_truth_max_queries)
                : depth_truth->Check(focal_path(traj), limits.radius + traj.initial.position.norm(),
                                     options.tolerance, options.ground_truth_max_queries);
      r.ground_truth_us = Microseconds(Clock::now() - start);
      r.ground_truth_checked = true;
    }
  };

  StopPoll stop(should_stop);
  std::atomic<int> done{0};
  auto stopped_message = [&] { return "stopped after " + std::to_string(done.load()) + " trajectories"; };
  if (pyramids) {
    for (int i = 0; i < n; ++i) {
      if (stop.Stop()) return Status::Aborted(stopped_message());
      fast_check(i, nullptr);
      done.fetch_add(1, std::memory_order_relaxed);
    }
    done = 0;
  }
  const bool fast_in_team = options.fast && !pyramids;
  // Dynamic schedule: items differ by orders of magnitude (a grazing ground-truth query takes
  // milliseconds, most take microseconds). The caller sizes the team from the cores it may use,
  // and the server's OpenMP threads wait passively (server/main.cc), so the team never spins on a
  // core another call was given.
#pragma omp parallel for schedule(dynamic, 16) num_threads(team) if (team > 1)
  for (int i = 0; i < n; ++i) {
    if (stop.Stop()) continue;  // an OpenMP loop cannot break: the remaining items are skipped
    if (fast_in_team) fast_check(i, &indexes[omp_get_thread_num()]);
    independent_checks(i);
    done.fetch_add(1, std::memory_order_relaxed);
  }
  if (stop.stopped()) return Status::Aborted(stopped_message());
  return Status::Ok();
}

}  // namespace rapidplan
