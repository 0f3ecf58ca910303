#include "kernels/check_trajectories.h"

#include <algorithm>
#include <chrono>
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

}  // namespace

Status CheckTrajectories(const CheckProblem& problem, std::vector<TrajectoryCheck>* results,
                         const std::function<bool()>& should_stop) {
  const CheckOptions& options = problem.options;
  const VehicleLimits& limits = problem.limits;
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
  std::optional<ObstacleIndex> index;
  std::optional<PyramidChecker> pyramids;
  if (options.fast && problem.depth) {
    pyramids.emplace(*problem.depth->image,
                     PyramidOptionsFor(*problem.depth, radius, limits.min_section_time));
  } else if (options.fast) {
    index.emplace(problem.scene, limits.radius);
  }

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
    Trajectory s_C = traj;  // depth scenes: the focal point's path
    s_C.initial.position.setZero();
    if (options.fast) {
      const Clock::time_point start = Clock::now();
      r.fast = pyramids ? pyramids->Check(s_C) : index->Check(traj, limits.min_section_time);
      r.fast_us = Microseconds(Clock::now() - start);
      r.fast_checked = true;
    }
    if (truth || depth_truth) {
      const Clock::time_point start = Clock::now();
      // The depth ground truth with this item's own enlarged radius: exact for it, whatever the
      // other items are (the pyramids share the largest).
      r.ground_truth =
          truth ? truth->Check(traj, limits.radius, options.tolerance)
                : depth_truth->Check(s_C, limits.radius + traj.initial.position.norm(), options.tolerance);
      r.ground_truth_us = Microseconds(Clock::now() - start);
      r.ground_truth_checked = true;
    }
  }
  return Status::Ok();
}

}  // namespace rapidplan
