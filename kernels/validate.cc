#include "kernels/validate.h"

#include "kernels/planner.h"

#include <cmath>
#include <string>

#include <Eigen/LU>

namespace rapidplan {
namespace {

// R_WB of a box or cylinder: a rotation (the wire builds it from a unit quaternion).
void CheckRotation(const Eigen::Matrix3d& R, const std::string& path, FieldChecker& check) {
  if (!check.ok()) return;
  const bool rotation = R.allFinite() &&
                        (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <=
                            1e-6 &&
                        R.determinant() > 0;
  if (!rotation) check.Fail(path + " must be a rotation (orthonormal, determinant +1)");
}

void CheckObstacle(const ConvexObstacle& o, const std::string& path, FieldChecker& check) {
  switch (o.kind) {
    case ConvexObstacle::Kind::kSphere:
      check.GeometryVector(o.center, path + ".sphere.center");
      check.GeometryPositive(o.radius, path + ".sphere.radius");
      break;
    case ConvexObstacle::Kind::kBox:
      check.GeometryVector(o.center, path + ".box.center");
      check.GeometryPositiveVector(o.half_extents, path + ".box.half_extents");
      CheckRotation(o.R_WB, path + ".box.orientation", check);
      break;
    case ConvexObstacle::Kind::kCylinder:
      check.GeometryVector(o.center, path + ".cylinder.base_center");
      if (check.ok() && !(std::abs(o.R_WB.col(2).norm() - 1) <= 1e-6)) {
        check.Fail(path + ".cylinder.axis must be non-zero");
      }
      CheckRotation(o.R_WB, path + ".cylinder.R_WB", check);
      check.GeometryPositive(o.radius, path + ".cylinder.radius");
      check.GeometryPositive(o.height, path + ".cylinder.height");
      break;
    case ConvexObstacle::Kind::kPolytope: {
      const std::string p = path + ".polytope";
      if (!o.polytope) {
        check.Fail(p + " is missing (build it with Polytope::Create)");
        return;
      }
      const Polytope& poly = *o.polytope;
      if (poly.normals().size() > static_cast<size_t>(kMaxPolytopeElements) ||
          poly.vertices().size() > static_cast<size_t>(kMaxPolytopeElements)) {
        check.Fail(p + " has " + std::to_string(poly.normals().size()) + " planes and " +
                   std::to_string(poly.vertices().size()) + " vertices; the limit is " +
                   std::to_string(kMaxPolytopeElements) + " of each");
        return;
      }
      for (size_t i = 0; i < poly.offsets().size() && check.ok(); ++i) {
        check.Finite(poly.offsets()[i], p + ".planes[" + std::to_string(i) + "].offset");
      }
      for (size_t i = 0; i < poly.vertices().size() && check.ok(); ++i) {
        check.GeometryVector(poly.vertices()[i], p + ".vertices[" + std::to_string(i) + "]");
      }
      break;
    }
    default:
      check.Fail(path + ": unknown shape kind " + std::to_string(static_cast<int>(o.kind)));
      return;
  }
  if (o.moving) {
    for (int k = 0; k < kMaxMotionCoefficients && check.ok(); ++k) {
      check.Vector(o.motion[k], path + ".motion.coefficients[" + std::to_string(k) + "]");
    }
  }
}

}  // namespace

void CheckVehicleState(const VehicleState& state, const std::string& path, FieldChecker& check) {
  check.Vector(state.position, path + ".position");
  check.Vector(state.velocity, path + ".velocity");
  check.Vector(state.acceleration, path + ".acceleration");
}

void CheckVehicleLimits(const VehicleLimits& l, FieldChecker& check) {
  check.NonNegative(l.thrust_min, "limits.thrust_min");
  check.Positive(l.thrust_max, "limits.thrust_max");
  if (check.ok() && !(l.thrust_max > l.thrust_min)) {
    check.Fail("limits.thrust_max must exceed limits.thrust_min");
  }
  check.Positive(l.body_rate_max, "limits.body_rate_max");
  check.NonNegative(l.radius, "limits.radius");
  check.Positive(l.min_section_time, "limits.min_section_time");
  if (check.ok() && l.min_section_time < kMinSectionTimeFloor) {
    check.Fail("limits.min_section_time is " + FieldChecker::Format(l.min_section_time) +
               " s; at least " + FieldChecker::Format(kMinSectionTimeFloor) +
               " s (a check's work grows like duration / min_section_time)");
  }
}

void CheckConvexScene(const ConvexScene& scene, FieldChecker& check) {
  for (size_t i = 0; i < scene.obstacles.size() && check.ok(); ++i) {
    const std::string path = "convex.obstacles[" + std::to_string(i) + "]";
    if (i % 256 == 0) check.Poll(path);
    CheckObstacle(scene.obstacles[i], path, check);
  }
  if (scene.has_bounds) {
    check.GeometryVector(scene.bounds.center, "convex.bounds.center");
    check.GeometryPositiveVector(scene.bounds.half_extents, "convex.bounds.half_extents");
    CheckRotation(scene.bounds.R_WB, "convex.bounds.orientation", check);
  }
}

bool TrajectoryIsValid(const Trajectory& t) {
  const double values[] = {t.initial.position.x(), t.initial.position.y(), t.initial.position.z(),
                           t.initial.velocity.x(), t.initial.velocity.y(), t.initial.velocity.z(),
                           t.initial.acceleration.x(), t.initial.acceleration.y(),
                           t.initial.acceleration.z(), t.alpha.x(), t.alpha.y(), t.alpha.z(),
                           t.beta.x(), t.beta.y(), t.beta.z(), t.gamma.x(), t.gamma.y(),
                           t.gamma.z()};
  bool ok = true;
  for (double v : values) ok &= std::abs(v) <= kMaxMagnitude;  // false for NaN
  return ok && t.duration > 0 && t.duration <= kMaxTrajectoryDuration;
}

void CheckTrajectory(const Trajectory& traj, const std::string& path, FieldChecker& check) {
  if (!check.ok() || TrajectoryIsValid(traj)) return;
  CheckVehicleState(traj.initial, path + ".initial", check);
  check.Vector(traj.alpha, path + ".alpha");
  check.Vector(traj.beta, path + ".beta");
  check.Vector(traj.gamma, path + ".gamma");
  check.Duration(traj.duration, path + ".duration");
}

Status ValidateVehicleLimits(const VehicleLimits& limits) {
  FieldChecker check;
  CheckVehicleLimits(limits, check);
  return check.status();
}

Status ValidateConvexScene(const ConvexScene& scene) {
  FieldChecker check;
  CheckConvexScene(scene, check);
  return check.status();
}

Status ValidateTrajectory(const Trajectory& traj, const std::string& path) {
  FieldChecker check;
  CheckTrajectory(traj, path, check);
  return check.status();
}

namespace {

void CheckSampler(const PlanProblem& p, FieldChecker& check) {
  const CandidateSampler& s = p.sampler;
  if (p.depth) {
    check.Positive(p.depth->target_depth_min, "sampler.pixel.depth.min");
    check.Positive(p.depth->target_depth_max, "sampler.pixel.depth.max");
    if (check.ok() && p.depth->target_depth_min > p.depth->target_depth_max) {
      check.Fail("sampler.pixel.depth.min exceeds sampler.pixel.depth.max");
    }
  } else {
    check.Vector(s.end_position_min, "sampler.box.min");
    check.Vector(s.end_position_max, "sampler.box.max");
    check.Range(s.end_position_min, s.end_position_max, "sampler.box");
  }
  check.Positive(s.duration_min, "sampler.duration.min");
  check.Positive(s.duration_max, "sampler.duration.max");
  if (check.ok() && s.duration_min > s.duration_max) {
    check.Fail("sampler.duration.min exceeds sampler.duration.max");
  }
  if (check.ok() && s.duration_max > kMaxTrajectoryDuration) {
    check.Fail("sampler.duration.max is " + FieldChecker::Format(s.duration_max) +
               " s; the limit is " + FieldChecker::Format(kMaxTrajectoryDuration) + " s");
  }
  switch (s.end) {
    case EndCondition::kAtRest:
    case EndCondition::kFreeAcceleration:
    case EndCondition::kFreeVelocityAndAcceleration: break;
    default:
      check.Fail("sampler.end: unknown value " + std::to_string(static_cast<int>(s.end)));
  }
  if (s.sample_end_velocity) {
    check.Vector(s.end_velocity_min, "sampler.end_velocity.min");
    check.Vector(s.end_velocity_max, "sampler.end_velocity.max");
    check.Range(s.end_velocity_min, s.end_velocity_max, "sampler.end_velocity");
  }
  if (s.sample_end_acceleration) {
    check.Vector(s.end_acceleration_min, "sampler.end_acceleration.min");
    check.Vector(s.end_acceleration_max, "sampler.end_acceleration.max");
    check.Range(s.end_acceleration_min, s.end_acceleration_max, "sampler.end_acceleration");
  }
}

void CheckCost(const CostFunction& cost, FieldChecker& check) {
  switch (cost.kind) {
    case CostFunction::Kind::kMinJerk: break;
    case CostFunction::Kind::kExploration:
      check.Vector(cost.direction, "cost.exploration.direction");
      if (check.ok() && cost.direction.norm() == 0) {
        check.Fail("cost.exploration.direction must be non-zero");
      }
      break;
    case CostFunction::Kind::kGoalDistance:
      check.Vector(cost.goal, "cost.goal.goal");
      check.NonNegative(cost.jerk_weight, "cost.goal.jerk_weight");
      break;
    default: check.Fail("cost: unknown kind " + std::to_string(static_cast<int>(cost.kind)));
  }
}

}  // namespace

Status ValidatePlanProblem(const PlanProblem& p) {
  FieldChecker check;
  CheckVehicleState(p.initial, "state", check);
  check.Vector(p.gravity, "gravity");
  CheckVehicleLimits(p.limits, check);
  if (p.depth) {
    if (check.ok() && !p.depth->image) check.Fail("depth: the scene has no image");
    check.NonNegative(p.depth->max_pyramid_time_ms, "budget.max_pyramid_time_ms");
  } else {
    CheckConvexScene(p.scene, check);
  }
  CheckSampler(p, check);
  CheckCost(p.cost, check);
  check.NonNegative(p.budget.time_ms, "budget.time_ms");
  if (check.ok() && p.budget.time_ms == 0 && p.budget.max_candidates == 0) {
    check.Fail("budget: set time_ms or max_candidates (both are 0, which would never stop)");
  }
  return check.status();
}

}  // namespace rapidplan
