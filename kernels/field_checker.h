// Checks values at field paths, keeping the first failure: a validation then reads as a straight
// list of rules, and its error names the field, e.g. `state.velocity.x is NaN` or
// `limits.thrust_max must exceed limits.thrust_min`. The kernels' validators (kernels/validate.h)
// and the server's wire conversion share it, so the library and the service word every refusal
// alike. The limits it applies are kernels/limits.h's.
//
// Example:
//   FieldChecker check;
//   check.Positive(limits.thrust_max, "limits.thrust_max");
//   check.Vector(state.position, "state.position");
//   if (!check.ok()) return check.status();
#pragma once

#include <cmath>
#include <functional>
#include <string>

#include "kernels/limits.h"
#include "kernels/min_jerk.h"
#include "kernels/status.h"
#include "kernels/text.h"

namespace rapidplan {

class FieldChecker {
 public:
  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }

  void Fail(const std::string& message) {
    if (ok()) status_ = Status::InvalidArgument(message);
  }
  void Unimplemented(const std::string& message) {
    if (ok()) status_ = Status::Unimplemented(message);
  }
  // Long validations (thousands of obstacles or items) ask `stop` between entries; a stop ends
  // the validation with kAborted, the message the field path it stopped at.
  void SetStop(const std::function<bool()>* stop) { stop_ = stop; }
  void Poll(const std::string& where) {
    if (ok() && stop_ && *stop_ && (*stop_)()) status_ = Status::Aborted(where);
  }

  // Finite, and within kMaxMagnitude.
  double Finite(double value, const std::string& path) {
    if (std::isnan(value)) {
      Fail(path + " is NaN");
    } else if (std::isinf(value)) {
      Fail(path + " is infinite");
    } else if (std::abs(value) > kMaxMagnitude) {
      Fail(path + " is " + Format(value) + "; magnitudes above " + Format(kMaxMagnitude) +
           " are rejected");
    }
    return value;
  }
  double Positive(double value, const std::string& path) {
    Finite(value, path);
    if (ok() && !(value > 0)) Fail(path + " must be positive, got " + Format(value));
    return value;
  }
  double NonNegative(double value, const std::string& path) {
    Finite(value, path);
    if (ok() && value < 0) Fail(path + " must not be negative, got " + Format(value));
    return value;
  }
  Vec3 Vector(const Vec3& v, const std::string& path) {
    Finite(v.x(), path + ".x");
    Finite(v.y(), path + ".y");
    Finite(v.z(), path + ".z");
    return v;
  }
  Vec3 PositiveVector(const Vec3& v, const std::string& path) {
    Positive(v.x(), path + ".x");
    Positive(v.y(), path + ".y");
    Positive(v.z(), path + ".z");
    return v;
  }
  // Obstacle coordinates and sizes: finite and within kMaxGeometryCoordinate, so that a scene
  // one checker takes, every checker (the Embree ground truth included) takes.
  double Geometry(double value, const std::string& path) {
    Finite(value, path);
    if (ok() && std::abs(value) > kMaxGeometryCoordinate) {
      Fail(path + " is " + Format(value) + "; obstacle coordinates and sizes beyond " +
           Format(kMaxGeometryCoordinate) + " m are rejected");
    }
    return value;
  }
  double GeometryPositive(double value, const std::string& path) {
    Geometry(value, path);
    if (ok() && !(value > 0)) Fail(path + " must be positive, got " + Format(value));
    return value;
  }
  Vec3 GeometryVector(const Vec3& v, const std::string& path) {
    Geometry(v.x(), path + ".x");
    Geometry(v.y(), path + ".y");
    Geometry(v.z(), path + ".z");
    return v;
  }
  Vec3 GeometryPositiveVector(const Vec3& v, const std::string& path) {
    GeometryPositive(v.x(), path + ".x");
    GeometryPositive(v.y(), path + ".y");
    GeometryPositive(v.z(), path + ".z");
    return v;
  }
  // lo <= hi on every axis.
  void Range(const Vec3& lo, const Vec3& hi, const std::string& path) {
    static const char* kAxis[3] = {"x", "y", "z"};
    for (int i = 0; i < 3 && ok(); ++i) {
      if (lo[i] > hi[i]) Fail(path + ".min." + kAxis[i] + " exceeds " + path + ".max." + kAxis[i]);
    }
  }
  // A trajectory's duration: positive and at most `max_s`.
  double Duration(double duration, const std::string& path,
                  double max_s = kMaxTrajectoryDuration) {
    Positive(duration, path);
    if (ok() && duration > max_s) {
      Fail(path + " is " + Format(duration) + " s; the limit is " + Format(max_s) + " s");
    }
    return duration;
  }

  static std::string Format(double v) { return FormatG(v); }

 private:
  Status status_;
  const std::function<bool()>* stop_ = nullptr;
};

}  // namespace rapidplan
