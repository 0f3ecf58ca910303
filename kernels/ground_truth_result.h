// The answer of an exact (ground-truth) checker: the label, the clearance with its certified lower
// bound, the first contact time and the query count. Both ground truths answer with it:
// GroundTruth (convex scenes, kernels/ground_truth.h, which states what each field means) and
// DepthGroundTruth (depth images, kernels/depth_ground_truth.h); both fill it through
// CheckByConservativeAdvancement (kernels/conservative_advancement.h).
//
// Example:
//   GroundTruthResult r = truth->Check(traj, /*vehicle_radius=*/0.26, /*tolerance=*/1e-6);
//   if (r.label == CollisionLabel::kFree) {
//     report(r.clearance_lower_bound, r.clearance);  // the true minimum lies in between
//   } else if (!r.invalid_input) {
//     report(r.first_contact_time, r.queries);
//   }
#pragma once

#include <cstdint>
#include <limits>

#include "kernels/labels.h"

namespace rapidplan {

// Default query budget of one Check; when the advancement spends it the answer is a conservative
// COLLIDES (the clearance refinement after a FREE answer stops at it instead).
inline constexpr int64_t kGroundTruthMaxQueries = 1'000'000;

struct GroundTruthResult {
  CollisionLabel label = CollisionLabel::kCollides;  // kFree or kCollides, never kUndecided
  double clearance = std::numeric_limits<double>::infinity();  // m; +inf with no obstacles
  // FREE: the true minimum clearance is >= this (and <= clearance); otherwise -inf.
  double clearance_lower_bound = -std::numeric_limits<double>::infinity();
  double first_contact_time = std::numeric_limits<double>::quiet_NaN();  // s; NaN when FREE
  int64_t queries = 0;               // distance evaluations (Embree point queries, analytic shapes)
  bool query_limit_reached = false;  // COLLIDES only because the budget ran out at first_contact_time
  bool invalid_input = false;        // COLLIDES only because an input was not finite / out of range
};

}  // namespace rapidplan
