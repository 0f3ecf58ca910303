#include "kernels/obstacle_index.h"

#include <algorithm>
#include <cmath>

namespace rapidplan {
namespace {

constexpr int kLeafSize = 4;

bool Overlaps(const Eigen::Array3d& lo_a, const Eigen::Array3d& hi_a, const Eigen::Array3d& lo_b,
              const Eigen::Array3d& hi_b) {
  return BoxesOverlap(lo_a, hi_a, lo_b, hi_b);
}

}  // namespace

ObstacleIndex::ObstacleIndex(const ConvexScene& scene, double vehicle_radius)
    : scene_(scene), vehicle_radius_(vehicle_radius) {
  const int n = static_cast<int>(scene.obstacles.size());
  boxes_.resize(n);
  stamp_.assign(n, 0);
  for (int i = 0; i < n; ++i) {
    if (scene.obstacles[i].moving) {
      moving_.push_back(i);
      continue;
    }
    InflatedBounds(scene.obstacles[i], vehicle_radius, &boxes_[i].lo, &boxes_[i].hi);
    order_.push_back(i);
  }
  if (!order_.empty()) {
    nodes_.reserve(2 * order_.size() / kLeafSize + 2);
    Build(0, static_cast<int>(order_.size()));
  }
}

int ObstacleIndex::Build(int first, int count) {
  Node node;
  node.box.lo.setConstant(INFINITY);
  node.box.hi.setConstant(-INFINITY);
  for (int k = first; k < first + count; ++k) {
    node.box.lo = node.box.lo.min(boxes_[order_[k]].lo);
    node.box.hi = node.box.hi.max(boxes_[order_[k]].hi);
  }
  const int index = static_cast<int>(nodes_.size());
  nodes_.push_back(node);
  if (count <= kLeafSize) {
    nodes_[index].first = first;
    nodes_[index].count = count;
    nodes_[index].left = nodes_[index].right = -1;
    return index;
  }
  // Median split of box centres along the longest axis.
  int axis;
  (node.box.hi - node.box.lo).maxCoeff(&axis);
  const int half = count / 2;
  std::nth_element(order_.begin() + first, order_.begin() + first + half,
                   order_.begin() + first + count, [&](int a, int b) {
                     return boxes_[a].lo[axis] + boxes_[a].hi[axis] <
                            boxes_[b].lo[axis] + boxes_[b].hi[axis];
                   });
  const int left = Build(first, half);
  const int right = Build(first + half, count - half);
  nodes_[index].first = 0;
  nodes_[index].count = -1;
  nodes_[index].left = left;
  nodes_[index].right = right;
  return index;
}

CollisionLabel ObstacleIndex::Check(const Trajectory& traj, double min_section_time) {
  if (++query_ == 0) {  // the stamp wrapped: forget every visit
    std::fill(stamp_.begin(), stamp_.end(), 0);
    query_ = 1;
  }
  last_checked_ = 0;
  bool undecided = false;
  auto check = [&](int i) {
    ++last_checked_;
    const CollisionLabel l =
        CheckCollision(traj, scene_.obstacles[i], vehicle_radius_, min_section_time);
    undecided |= l == CollisionLabel::kUndecided;
    return l == CollisionLabel::kCollides;
  };
  for (int i : moving_) {
    if (check(i)) return CollisionLabel::kCollides;
  }
  if (nodes_.empty()) return undecided ? CollisionLabel::kUndecided : CollisionLabel::kFree;

  // The scene check's own section boxes (kernels/convex_obstacle.h), so the answers are its.
  const SectionBounds sections = TrajectorySectionBounds(traj);
  int stack[64];
  for (int section = 0; section < kSections; ++section) {
    const Eigen::Array3d& lo = sections.lo[section];
    const Eigen::Array3d& hi = sections.hi[section];

    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const Node& node = nodes_[stack[--top]];
      if (!Overlaps(lo, hi, node.box.lo, node.box.hi)) continue;
      if (node.count < 0) {
        stack[top++] = node.left;
        stack[top++] = node.right;
        continue;
      }
      for (int k = node.first; k < node.first + node.count; ++k) {
        const int i = order_[k];
        if (stamp_[i] == query_ || !Overlaps(lo, hi, boxes_[i].lo, boxes_[i].hi)) continue;
        stamp_[i] = query_;
        if (check(i)) return CollisionLabel::kCollides;
      }
    }
  }
  return undecided ? CollisionLabel::kUndecided : CollisionLabel::kFree;
}

}  // namespace rapidplan
