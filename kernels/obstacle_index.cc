#include "kernels/obstacle_index.h"

#include <algorithm>
#include <cmath>

namespace rapidplan {
namespace {

constexpr int kLeafSize = 4;

// Axis-aligned bounds of the obstacle at rest, inflated by r.
void Bounds(const ConvexObstacle& o, double r, Eigen::Array3d* lo, Eigen::Array3d* hi) {
  Eigen::Array3d extent;
  Eigen::Array3d center = o.center.array();
  switch (o.kind) {
    case ConvexObstacle::Kind::kSphere:
      extent.setConstant(o.radius);
      break;
    case ConvexObstacle::Kind::kBox:
      extent = o.R_WB.cwiseAbs() * o.half_extents;
      break;
    case ConvexObstacle::Kind::kCylinder: {
      // Disk of radius R perpendicular to a: its extent along axis i is R sqrt(1 - a_i^2).
      const Vec3 a = o.R_WB.col(2);
      const Vec3 mid = o.center + a * (o.height / 2);
      center = mid.array();
      for (int i = 0; i < 3; ++i) {
        extent[i] = std::abs(a[i]) * o.height / 2 + o.radius * std::sqrt(std::max(0.0, 1 - a[i] * a[i]));
      }
      break;
    }
    case ConvexObstacle::Kind::kPolytope: {
      Eigen::Array3d vlo = Eigen::Array3d::Constant(INFINITY), vhi = -vlo;
      for (const Vec3& v : o.polytope->vertices()) {
        vlo = vlo.min(v.array());
        vhi = vhi.max(v.array());
      }
      center = (vlo + vhi) / 2;
      extent = (vhi - vlo) / 2;
      break;
    }
  }
  // The contact margin too, so the broad phase never drops what Algorithm 1 would flag.
  const double inflate = r + kContactMargin;
  *lo = center - extent - inflate;
  *hi = center + extent + inflate;
}

bool Overlaps(const Eigen::Array3d& lo_a, const Eigen::Array3d& hi_a, const Eigen::Array3d& lo_b,
              const Eigen::Array3d& hi_b) {
  return (lo_a <= hi_b).all() && (lo_b <= hi_a).all();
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
    Bounds(scene.obstacles[i], vehicle_radius, &boxes_[i].lo, &boxes_[i].hi);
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

  Vec3 c[6];
  traj.PositionCoefficients(c);
  const double h = traj.duration / (2 * kSections);
  int stack[64];
  for (int section = 0; section < kSections; ++section) {
    const double mid = (2 * section + 1) * h;
    Vec3 b[6];
    for (int k = 0; k < 6; ++k) b[k] = c[k];
    for (int i = 0; i < 5; ++i) {
      for (int j = 4; j >= i; --j) b[j] += mid * b[j + 1];
    }
    Eigen::Array3d reach = Eigen::Array3d::Zero();
    double h_power = 1;
    for (int k = 1; k < 6; ++k) {
      h_power *= h;
      reach += b[k].array().abs() * h_power;
    }
    reach = reach * (1 + 1e-12) + 1e-12;  // rounding in the bound itself
    const Eigen::Array3d lo = b[0].array() - reach, hi = b[0].array() + reach;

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
