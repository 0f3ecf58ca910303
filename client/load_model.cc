#include "client/load_model.h"

#include <algorithm>
#include <cmath>

namespace rapidplan {

double LoadSchedule::RateAt(double t_s) const {
  double rate = start;
  if (kind == Kind::kStep) rate = start + step * std::floor(t_s / step_duration);
  if (kind == Kind::kLine) rate = start + step * t_s / step_duration;
  if (kind != Kind::kConst && end > 0) {
    rate = step >= 0 ? std::min(rate, end) : std::max(rate, end);
  }
  return rate;
}

double LoadSchedule::NaturalDuration() const {
  if (kind == Kind::kConst || end <= 0 || step == 0) return 0;
  const double steps = (end - start) / step;
  if (steps < 0) return 0;
  if (kind == Kind::kStep) return (std::ceil(steps - 1e-9) + 1) * step_duration;
  return (steps + 1) * step_duration;
}

std::string LoadSchedule::Validate() const {
  if (!(start > 0)) return "--rate / --load-start must be positive";
  if (kind == Kind::kConst) return "";
  if (!(step_duration > 0)) return "--load-step-duration must be positive";
  if (step == 0) return "--load-step must be non-zero for a step or line schedule";
  if (end < 0) return "--load-end must not be negative";
  if (end > 0 && (end - start) * step < 0) {
    return "--load-end lies the other way from --load-start than --load-step goes";
  }
  if (step < 0 && !(end > 0)) {
    return "--load-step is negative: give --load-end > 0 so the rate stays positive";
  }
  return "";
}

bool LoadSchedule::ParseKind(const std::string& name, Kind* kind) {
  if (name == "const") *kind = Kind::kConst;
  else if (name == "step") *kind = Kind::kStep;
  else if (name == "line") *kind = Kind::kLine;
  else return false;
  return true;
}

const char* LoadSchedule::KindName(Kind kind) {
  switch (kind) {
    case Kind::kConst: return "const";
    case Kind::kStep: return "step";
    case Kind::kLine: return "line";
  }
  return "?";
}

ArrivalSchedule::ArrivalSchedule(const LoadSchedule& schedule, bool poisson, uint64_t seed)
    : schedule_(schedule), poisson_(poisson), rng_(seed) {}

double ArrivalSchedule::Next() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (first_) {
    first_ = false;
    return t_;
  }
  double gap = 1.0;
  if (poisson_) gap = -std::log1p(-rng_.Uniform());  // Exp(1); Uniform() is in [0, 1)
  t_ += gap / std::max(schedule_.RateAt(t_), 1e-9);
  return t_;
}

}  // namespace rapidplan
