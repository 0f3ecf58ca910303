// The README's library example: one Plan around a sphere with rapidplan::core alone. Exit status
// 0 when a collision-free trajectory was found, 1 otherwise.
#include <cstdio>

#include "kernels/planner.h"

int main() {
  rapidplan::PlanProblem problem;  // at rest at the origin; default limits, gravity -z
  problem.scene.obstacles.push_back(rapidplan::ConvexObstacle::MakeSphere({1.5, 0, 0}, 0.5));
  problem.limits.radius = 0.2;
  problem.sampler.end_position_min = rapidplan::Vec3(2, -1, -0.5);
  problem.sampler.end_position_max = rapidplan::Vec3(3, 1, 0.5);
  problem.sampler.duration_min = 1, problem.sampler.duration_max = 2;
  problem.budget.max_candidates = 10000;
  const rapidplan::PlanResult result = rapidplan::Plan(problem);  // result.found, .best, .stats
  if (!result.status.ok()) {
    std::fprintf(stderr, "refused: %s\n", result.status.message().c_str());
    return 1;
  }
  std::printf("found %d after %llu candidates, %llu collision-free, cost %.4g\n", result.found,
              static_cast<unsigned long long>(result.stats.candidates),
              static_cast<unsigned long long>(result.stats.collision_free), result.cost);
  return result.found ? 0 : 1;
}
