#include "kernels/check_trajectories.h"

#include <chrono>
#include <optional>
#include <string>

#include "kernels/feasibility.h"
#include "kernels/obstacle_index.h"

namespace rapidplan {
namespace {

using Clock = std::chrono::steady_clock;

double Microseconds(Clock::duration d) { return std::chrono::duration<double, std::micro>(d).count(); }

}  // namespace

Status CheckTrajectories(const CheckProblem& problem, std::vector<TrajectoryCheck>* results,
                         const std::function<bool()>& should_stop) {
  const CheckOptions& options = problem.options;
  const VehicleLimits& limits = problem.limits;
  std::unique_ptr<GroundTruth> truth;
  if (options.ground_truth) {
    Status s = GroundTruth::Create(problem.scene, problem.meshes, &truth);
    if (!s.ok()) return s;
  }
  std::optional<ObstacleIndex> index;
  if (options.fast) index.emplace(problem.scene, limits.radius);

  results->assign(problem.trajectories.size(), TrajectoryCheck{});
  for (size_t i = 0; i < problem.trajectories.size(); ++i) {
    if (should_stop && should_stop()) return Status::Aborted("stopped after " + std::to_string(i) + " trajectories");
    const Trajectory& traj = problem.trajectories[i];
    TrajectoryCheck& r = (*results)[i];
    r.feasibility = CheckInputFeasibility(traj, problem.gravity, limits);
    if (problem.scene.has_bounds) {
      r.bounds_checked = true;
      r.in_bounds = StaysInBox(traj, problem.scene.bounds, limits.radius);
    }
    if (options.fast) {
      const Clock::time_point start = Clock::now();
      r.fast = index->Check(traj, limits.min_section_time);
      r.fast_us = Microseconds(Clock::now() - start);
      r.fast_checked = true;
    }
    if (truth) {
      const Clock::time_point start = Clock::now();
      r.ground_truth = truth->Check(traj, limits.radius, options.tolerance);
      r.ground_truth_us = Microseconds(Clock::now() - start);
      r.ground_truth_checked = true;
    }
  }
  return Status::Ok();
}

}  // namespace rapidplan
