// The three-valued answers every checker gives, and the vehicle limits they check against.
//
// Soundness contract: a fast checker may answer COLLIDES (or INFEASIBLE) for a
// trajectory that is in fact fine, which makes it conservative; it never answers FREE (FEASIBLE) for
// one that the exact check rejects. UNDECIDED means a section got shorter than the minimum section
// time before the check could settle it (the paper's "indeterminable").
#pragma once

namespace rapidplan {

enum class Feasibility { kFeasible, kInfeasible, kUndecided };
enum class CollisionLabel { kFree, kCollides, kUndecided };

inline const char* ToString(Feasibility f) {
  switch (f) {
    case Feasibility::kFeasible: return "FEASIBLE";
    case Feasibility::kInfeasible: return "INFEASIBLE";
    case Feasibility::kUndecided: return "UNDECIDED";
  }
  return "?";
}

inline const char* ToString(CollisionLabel l) {
  switch (l) {
    case CollisionLabel::kFree: return "FREE";
    case CollisionLabel::kCollides: return "COLLIDES";
    case CollisionLabel::kUndecided: return "UNDECIDED";
  }
  return "?";
}

// Physical limits of the vehicle, SI units. Thrust is mass-normalised (m/s^2; hover is |g|).
struct VehicleLimits {
  double thrust_min = 5.0;         // m/s^2, >= 0
  double thrust_max = 30.0;        // m/s^2, > thrust_min
  double body_rate_max = 20.0;     // rad/s, > 0
  double radius = 0.0;             // m, radius of a sphere containing the vehicle, >= 0
  double min_section_time = 0.002; // s, sections shorter than this answer UNDECIDED, > 0
};

}  // namespace rapidplan
