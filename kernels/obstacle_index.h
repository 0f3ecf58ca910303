// Broad phase for scenes with many obstacles (a forest of cylinders, say): the static obstacles'
// bounding boxes, inflated by the vehicle radius, in a bounding-volume hierarchy. A trajectory is
// cut into a few sections whose bounding boxes query the hierarchy, and only the obstacles they
// touch run Algorithm 1, so a check's cost grows with the obstacles near the path rather than with
// the scene. Moving obstacles are always checked.
//
// A section's box comes from the path's Taylor expansion about the section's midpoint,
// x(m + s) = sum_k b_k s^k, |s| <= h: each axis stays within b_0 +- sum_{k>=1} |b_k| h^k. An
// obstacle whose inflated box misses every section box cannot be touched, so skipping it is sound.
//
// Costs: building is O(n log n) once per scene; a query costs kSections Taylor shifts plus the
// visited nodes.
//
// Example:
//   ObstacleIndex index(scene, limits.radius);
//   CollisionLabel label = index.Check(traj, limits.min_section_time);
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "kernels/convex_obstacle.h"

namespace rapidplan {

class ObstacleIndex {
 public:
  ObstacleIndex(const ConvexScene& scene, double vehicle_radius);

  // The same answer CheckCollision(traj, scene, ...) gives (which skips the same untouched
  // obstacles, testing each against every section box), checking only nearby obstacles.
  // Not thread-safe (it keeps scratch space): one index per thread.
  CollisionLabel Check(const Trajectory& traj, double min_section_time);

  // Obstacles Algorithm 1 ran on in the last Check (for statistics and tests).
  int last_checked() const { return last_checked_; }

  // Sections per trajectory for the query boxes (the scene check's).
  static constexpr int kSections = kBroadPhaseSections;

 private:
  struct Box {
    Eigen::Array3d lo, hi;
  };
  struct Node {
    Box box;
    int first, count;  // leaf: obstacles order_[first, first + count); inner: count = -1
    int left, right;
  };

  int Build(int first, int count);

  const ConvexScene& scene_;
  double vehicle_radius_;
  std::vector<Box> boxes_;     // per obstacle (static ones)
  std::vector<int> order_;     // static obstacle indices, grouped by leaf
  std::vector<int> moving_;    // indices of moving obstacles
  std::vector<Node> nodes_;
  std::vector<uint32_t> stamp_;  // per obstacle: the query that last visited it
  uint32_t query_ = 0;
  int last_checked_ = 0;
};

}  // namespace rapidplan
