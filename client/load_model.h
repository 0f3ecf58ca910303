// Open-loop arrival schedules: when request i of a load test is due, for a constant rate or a
// step / line schedule (like ghz's --load-schedule), with constant or Poisson inter-arrival
// gaps. Deterministic: the same settings and seed give the same times.
//
// Rate r(t) (requests/s at t seconds into the run):
//   const: r = start
//   step:  r = start + step * floor(t / step_duration), clamped at end (when end > 0)
//   line:  r = start + step * t / step_duration, clamped at end (when end > 0)
// Arrivals: t_0 = 0 and t_{i+1} = t_i + gap / r(t_i), gap = 1 (constant) or Exp(1) (Poisson,
// drawn from Random(seed)). The schedule's own length (for step / line without --duration) is
// the time the rate reaches `end` plus one step_duration.
//
// Example:
//   ArrivalSchedule schedule(LoadSchedule{...}, /*poisson=*/true, /*seed=*/1);
//   double t = schedule.Next();   // seconds after the start; thread-safe
#pragma once

#include <cstdint>
#include <mutex>
#include <string>

#include "kernels/random.h"

namespace rapidplan {

struct LoadSchedule {
  enum class Kind { kConst, kStep, kLine };
  Kind kind = Kind::kConst;
  double start = 0;          // requests/s at t = 0 (> 0)
  double step = 0;           // step / line: change per step_duration (may be negative)
  double end = 0;            // step / line: the rate stops changing here (0: never)
  double step_duration = 1;  // s

  double RateAt(double t_s) const;
  // step / line with an end: the time the rate reaches `end`, plus one step_duration; else 0.
  double NaturalDuration() const;
  // Returns a usage message naming the flag, or "".
  std::string Validate() const;
  static bool ParseKind(const std::string& name, Kind* kind);
  static const char* KindName(Kind kind);
};

class ArrivalSchedule {
 public:
  ArrivalSchedule(const LoadSchedule& schedule, bool poisson, uint64_t seed);
  // The next arrival time (s after the start), in increasing order; thread-safe.
  double Next();

 private:
  LoadSchedule schedule_;
  bool poisson_;
  Random rng_;
  double t_ = 0;
  bool first_ = true;
  std::mutex mutex_;
};

}  // namespace rapidplan
