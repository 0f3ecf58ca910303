#include "kernels/conservative_advancement.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <utility>

namespace rapidplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Bound on |w(t)| for t in [lo, hi]: per axis the Taylor expansion about the midpoint, each term
// bounded by its absolute value (kernels/ground_truth.h), widened by a relative 1e-9 against
// rounding.
double SpeedBound(const VelocityQuartic& w, double lo, double hi) {
  const double mid = 0.5 * (lo + hi);
  const double half = 0.5 * (hi - lo) * (1 + 1e-9);
  Vec3 b[5];
  for (int k = 0; k < 5; ++k) b[k] = w.c[k];
  for (int i = 0; i < 4; ++i) {
    for (int j = 3; j >= i; --j) b[j] += mid * b[j + 1];
  }
  Vec3 bound = b[4].cwiseAbs();
  for (int k = 3; k >= 0; --k) bound = bound * half + b[k].cwiseAbs();
  return bound.norm() * (1 + 1e-9);
}

bool ValidInput(const Trajectory& traj, double vehicle_radius, double tolerance,
                int64_t max_queries) {
  return traj.initial.position.allFinite() && traj.initial.velocity.allFinite() &&
         traj.initial.acceleration.allFinite() && traj.alpha.allFinite() &&
         traj.beta.allFinite() && traj.gamma.allFinite() && std::isfinite(traj.duration) &&
         traj.duration >= 0 && std::isfinite(vehicle_radius) && vehicle_radius >= 0 &&
         std::isfinite(tolerance) && tolerance > 0 && max_queries > 0;
}

// The piecewise-constant speed bounds V_k of every group over the sections of [0, duration].
class SpeedSchedule {
 public:
  SpeedSchedule(const std::vector<VelocityQuartic>& group_velocities, double duration)
      : duration_(duration),
        section_(duration / kSpeedSections),
        bound_(group_velocities.size() * kSpeedSections) {
    for (size_t g = 0; g < group_velocities.size(); ++g) {
      for (int k = 0; k < kSpeedSections; ++k) {
        bound_[g * kSpeedSections + k] =
            SpeedBound(group_velocities[g], k * section_, SectionEnd(k));
      }
    }
  }

  // The first time after t at which group g's clearance, c at t, could have fallen to 0.
  double SafeUntil(size_t g, double t, double c) const {
    const double* bound = &bound_[g * kSpeedSections];
    for (int k = SectionOf(t); k < kSpeedSections; ++k) {
      const double end = SectionEnd(k);
      const double budget = bound[k] * std::max(0.0, end - t);
      if (budget >= c) return t + c / bound[k];
      c -= budget;
      t = end;
    }
    return kInf;
  }

  // Upper bound on how far group g's clearance can change over [a, b].
  double TravelBound(size_t g, double a, double b) const {
    const double* bound = &bound_[g * kSpeedSections];
    double travel = 0;
    for (int k = SectionOf(a); k < kSpeedSections && a < b; ++k) {
      const double end = std::min(b, SectionEnd(k));
      travel += bound[k] * std::max(0.0, end - a);
      a = end;
    }
    return travel;
  }

 private:
  int SectionOf(double t) const {
    return section_ > 0 ? std::min(kSpeedSections - 1, static_cast<int>(t / section_)) : 0;
  }
  double SectionEnd(int k) const {
    return k + 1 == kSpeedSections ? duration_ : (k + 1) * section_;
  }

  double duration_;
  double section_;
  std::vector<double> bound_;  // bound_[g * kSpeedSections + k]: V_k of group g
};

// An interval (a, b) between consecutive queries of one group, with the certified lower bound on
// the clearance between them: c >= max(c_a - travel(a, t), c_b - travel(t, b)), whose minimum over
// t is (c_a + c_b - travel(a, b)) / 2.
struct Interval {
  double lower_bound;
  size_t group;
  double a, c_a, b, c_b;
  bool operator>(const Interval& other) const { return lower_bound > other.lower_bound; }
};

}  // namespace

VelocityQuartic VelocityQuartic::Of(const Trajectory& traj) {
  VelocityQuartic w;
  w.c[0] = traj.initial.velocity;
  w.c[1] = traj.initial.acceleration;
  w.c[2] = traj.gamma / 2;
  w.c[3] = traj.beta / 6;
  w.c[4] = traj.alpha / 24;
  return w;
}

GroundTruthResult CheckByConservativeAdvancement(
    const Trajectory& traj, const std::vector<VelocityQuartic>& group_velocities,
    const GroupSignedDistance& signed_distance, double vehicle_radius, double tolerance,
    int64_t max_queries, const std::function<bool()>* stop) {
  GroundTruthResult result;
  auto stopped = [&] {
    return stop && *stop && result.queries > 0 && result.queries % kStopPollQueries == 0 && (*stop)();
  };
  if (!ValidInput(traj, vehicle_radius, tolerance, max_queries)) {
    result.invalid_input = true;
    return result;
  }
  const double duration = traj.duration;
  const size_t group_count = group_velocities.size();
  const SpeedSchedule schedule(group_velocities, duration);
  auto clearance_at = [&](size_t g, double t) {
    ++result.queries;
    return signed_distance(g, traj.Position(t), t) - vehicle_radius;
  };
  auto make_interval = [&](size_t g, double a, double c_a, double b, double c_b) {
    return Interval{0.5 * (c_a + c_b - schedule.TravelBound(g, a, b)), g, a, c_a, b, c_b};
  };
  // Only intervals that could hold a value below the minimum found so far are kept, for the
  // refinement below.
  std::priority_queue<Interval, std::vector<Interval>, std::greater<Interval>> open;
  std::vector<double> last_t(group_count, 0.0), last_c(group_count, kInf);

  // Events (time, group), earliest first: every group is proven out of contact up to its event.
  using Event = std::pair<double, size_t>;
  std::priority_queue<Event, std::vector<Event>, std::greater<Event>> events;
  for (size_t g = 0; g < group_count; ++g) events.push({0.0, g});
  while (!events.empty()) {
    const auto [t, g] = events.top();
    events.pop();
    if (result.queries >= max_queries || stopped()) {
      result.query_limit_reached = true;
      result.first_contact_time = t;
      return result;
    }
    const double c = clearance_at(g, t);
    result.clearance = std::min(result.clearance, c);
    if (!(c > tolerance)) {
      result.clearance = c;
      result.first_contact_time = t;
      return result;
    }
    if (last_c[g] < kInf) {
      const Interval interval = make_interval(g, last_t[g], last_c[g], t, c);
      if (interval.lower_bound < result.clearance) open.push(interval);
    }
    last_t[g] = t;
    last_c[g] = c;
    if (t < duration) events.push({std::min(duration, schedule.SafeUntil(g, t, c)), g});
  }
  result.label = CollisionLabel::kFree;
  result.clearance_lower_bound = kInf;

  // The label is settled; now certify the reported minimum. Advancement steps are as long as the
  // clearance allows, so a dip between two queries can hide a smaller minimum (down to half the
  // smaller of the two values). Branch and bound on the Lipschitz bound: split the interval with
  // the lowest lower bound where its two cones meet (Piyavskii's point) until every lower bound is
  // within kClearanceAccuracy of the minimum found (or the tolerance, if larger), or the budget is
  // spent; the bracket [clearance_lower_bound, clearance] is valid either way. The budget (as many
  // queries as the advancement took, plus 64) keeps the refinement from multiplying the cost where
  // the path runs parallel to a face at a small clearance: there every interval needs ~8 splits.
  constexpr double kClearanceAccuracy = 0.01;
  const int64_t refinement_end = std::min(max_queries, 2 * result.queries + 64);
  while (!open.empty()) {
    const Interval top = open.top();
    const double slack = std::max(kClearanceAccuracy * result.clearance, tolerance);
    if (top.lower_bound >= result.clearance - slack || result.queries >= refinement_end ||
        stopped()) {
      break;
    }
    open.pop();
    const double length = top.b - top.a;
    const double travel = schedule.TravelBound(top.group, top.a, top.b);
    double fraction = travel > 0 ? 0.5 + (top.c_a - top.c_b) / (2 * travel) : 0.5;
    fraction = std::clamp(fraction, 0.1, 0.9);
    const double t = top.a + fraction * length;
    if (!(t > top.a && t < top.b)) {
      result.clearance_lower_bound = std::min(result.clearance_lower_bound, top.lower_bound);
      continue;
    }
    const double c = clearance_at(top.group, t);
    result.clearance = std::min(result.clearance, c);
    open.push(make_interval(top.group, top.a, top.c_a, t, c));
    open.push(make_interval(top.group, t, c, top.b, top.c_b));
  }
  result.clearance_lower_bound = std::min({result.clearance_lower_bound, result.clearance,
                                           open.empty() ? kInf : open.top().lower_bound});
  return result;
}

}  // namespace rapidplan
