#include "client/verify.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

#include <Eigen/Geometry>

#include "kernels/depth_ground_truth.h"
#include "kernels/feasibility.h"
#include "kernels/ground_truth.h"
#include "kernels/text.h"

namespace rapidplan {
namespace {

constexpr int kSamples = 1000;          // intervals of the sampled checks (1001 times)
constexpr double kStateTolerance = 1e-6;  // times (1 + |value|)
constexpr double kGroundTruthTolerance = 1e-6;  // m, the ground truth's default
constexpr std::size_t kExamples = 10;

std::string Str(const Vec3& v) { return Format("(%.9g, %.9g, %.9g)", v.x(), v.y(), v.z()); }

bool Near(const Vec3& a, const Vec3& b) {
  for (int i = 0; i < 3; ++i) {
    if (!(std::abs(a[i] - b[i]) <= kStateTolerance * (1 + std::abs(b[i])))) return false;
  }
  return true;
}

bool InBox(const Vec3& v, const Vec3& lo, const Vec3& hi) {
  for (int i = 0; i < 3; ++i) {
    const double slack = kStateTolerance * (1 + std::max(std::abs(lo[i]), std::abs(hi[i])));
    if (!(v[i] >= lo[i] - slack && v[i] <= hi[i] + slack)) return false;
  }
  return true;
}

void CheckBoundary(const PlanProblem& p, const Trajectory& traj, std::vector<Violation>* out) {
  const VehicleState& s = traj.initial;
  if (!Near(s.position, p.initial.position) || !Near(s.velocity, p.initial.velocity) ||
      !Near(s.acceleration, p.initial.acceleration)) {
    out->push_back({"initial_state",
                    "starts at p " + Str(s.position) + " v " + Str(s.velocity) + " a " +
                        Str(s.acceleration) + "; the request's state is p " +
                        Str(p.initial.position) + " v " + Str(p.initial.velocity) + " a " +
                        Str(p.initial.acceleration)});
  }
  const CandidateSampler& sampler = p.sampler;
  const double T = traj.duration;
  const double slack = kStateTolerance * (1 + sampler.duration_max);
  if (!(T >= sampler.duration_min - slack && T <= sampler.duration_max + slack)) {
    out->push_back({"duration", Format("duration %.9g s is outside [%g, %g] s", T,
                                       sampler.duration_min, sampler.duration_max)});
    if (!(T > 0) || !std::isfinite(T)) return;  // nothing below can be evaluated
  }
  const Vec3 p_T = traj.Position(T), v_T = traj.Velocity(T), a_T = traj.Acceleration(T);
  if (p.depth) {
    // The focal point (the centre minus its offset at the start) comes to rest at a pixel.
    const Vec3 focal_T = p_T - p.initial.position;
    const DepthImage& image = *p.depth->image;
    std::string problem;
    const double zs = kStateTolerance * (1 + p.depth->target_depth_max);
    if (!(focal_T.z() >= p.depth->target_depth_min - zs &&
          focal_T.z() <= p.depth->target_depth_max + zs)) {
      problem = Format("the focal point ends at depth %.9g m, outside [%g, %g] m", focal_T.z(),
                       p.depth->target_depth_min, p.depth->target_depth_max);
    } else {
      double u = 0, v = 0;
      image.Project(focal_T, &u, &v);
      const double ps = 1e-6 * (1 + image.width());
      if (!(u >= -0.5 - ps && u <= image.width() - 0.5 + ps && v >= -0.5 - ps &&
            v <= image.height() - 0.5 + ps)) {
        problem = Format("the focal point ends at pixel (%.6g, %.6g), outside the %d x %d image",
                         u, v, image.width(), image.height());
      }
    }
    if (problem.empty() && (!Near(v_T, Vec3::Zero()) || !Near(a_T, Vec3::Zero()))) {
      problem = "not at rest at the end: v " + Str(v_T) + " a " + Str(a_T);
    }
    if (!problem.empty()) out->push_back({"end_condition", problem});
    return;
  }
  std::string problem;
  if (!InBox(p_T, sampler.end_position_min, sampler.end_position_max)) {
    problem = "ends at " + Str(p_T) + ", outside the sampler box " + Str(sampler.end_position_min) +
              " .. " + Str(sampler.end_position_max);
  } else if (sampler.sample_end_velocity) {
    if (!InBox(v_T, sampler.end_velocity_min, sampler.end_velocity_max)) {
      problem = "end velocity " + Str(v_T) + " outside the sampled range";
    }
  } else if (sampler.end != EndCondition::kFreeVelocityAndAcceleration &&
             !Near(v_T, Vec3::Zero())) {
    problem = "end velocity " + Str(v_T) + " is not zero";
  }
  if (problem.empty()) {
    if (sampler.sample_end_acceleration) {
      if (!InBox(a_T, sampler.end_acceleration_min, sampler.end_acceleration_max)) {
        problem = "end acceleration " + Str(a_T) + " outside the sampled range";
      }
    } else if (sampler.end == EndCondition::kAtRest && !Near(a_T, Vec3::Zero())) {
      problem = "end acceleration " + Str(a_T) + " is not zero (at rest)";
    }
  }
  if (!problem.empty()) out->push_back({"end_condition", problem});
}

void CheckInputs(const PlanProblem& p, const Trajectory& traj, std::vector<Violation>* out) {
  const VehicleLimits& l = p.limits;
  for (int k = 0; k <= kSamples; ++k) {
    const double t = traj.duration * k / kSamples;
    const Vec3 f = traj.Acceleration(t) - p.gravity;
    const double thrust = f.norm();
    if (!(thrust >= l.thrust_min * (1 - 1e-6) - 1e-9 && thrust <= l.thrust_max * (1 + 1e-6))) {
      out->push_back({"input_limits", Format("thrust %.6g m/s^2 at t = %.6g s is outside [%g, %g]",
                                             thrust, t, l.thrust_min, l.thrust_max)});
      return;
    }
    const double rate = traj.Jerk(t).cross(f).norm() / (thrust * thrust);
    if (!(rate <= l.body_rate_max * (1 + 1e-6))) {
      out->push_back({"input_limits", Format("body rate %.6g rad/s at t = %.6g s exceeds %g", rate,
                                             t, l.body_rate_max)});
      return;
    }
  }
  if (CheckInputFeasibility(traj, p.gravity, l) == Feasibility::kInfeasible) {
    out->push_back({"input_limits", "the interval test proves a thrust or body-rate limit broken "
                                    "between the sampled times"});
  }
}

void CheckCollisionTruth(const PlanProblem& p, const Trajectory& traj, std::vector<Violation>* out) {
  GroundTruthResult r;
  bool left_fov = false;
  if (p.depth) {
    const DepthImage& image = *p.depth->image;
    const Trajectory s_C = FocalPointPath(traj);
    const double l = image.options().fov_free_within;
    for (int k = 0; k <= kSamples && !left_fov; ++k) {
      const double t = s_C.duration * k / kSamples;
      const Vec3 q = s_C.Position(t);
      if (q.norm() < l) continue;
      bool inside = q.z() > 0;
      if (inside) {
        double u = 0, v = 0;
        image.Project(q, &u, &v);
        inside = u >= -0.5 && u < image.width() - 0.5 && v >= -0.5 && v < image.height() - 0.5;
      }
      if (!inside) {
        left_fov = true;
        out->push_back({"left_field_of_view",
                        Format("the focal point is outside the field of view at t = %.6g s, "
                               "%.6g m from the camera (free only within %g m)",
                               t, q.norm(), l)});
      }
    }
    std::unique_ptr<DepthGroundTruth> truth;
    const Status s = DepthGroundTruth::Create(image, &truth);
    if (!s.ok()) {
      out->push_back({"verifier_error", "depth ground truth: " + s.message()});
      return;
    }
    r = truth->Check(s_C, FocalPointRadius(p.initial, p.limits.radius), kGroundTruthTolerance);
  } else {
    if (p.scene.has_bounds && !StaysInBox(traj, p.scene.bounds, p.limits.radius)) {
      out->push_back({"out_of_bounds", "the centre leaves the room (shrunk by the radius)"});
    }
    std::unique_ptr<GroundTruth> truth;
    const Status s = GroundTruth::Create(p.scene, {}, &truth);
    if (!s.ok()) {
      out->push_back({"verifier_error", "ground truth: " + s.message()});
      return;
    }
    r = truth->Check(traj, p.limits.radius, kGroundTruthTolerance);
  }
  if (r.label != CollisionLabel::kCollides) return;
  if (r.query_limit_reached || r.invalid_input) {
    out->push_back({"verifier_error", r.invalid_input ? "the ground truth found an invalid input"
                                                      : "the ground truth ran out of queries"});
    return;
  }
  if (left_fov) return;
  out->push_back({"collision", Format("the ground truth finds contact at t = %.6g s (clearance "
                                      "%.3g m)", r.first_contact_time, r.clearance)});
}

}  // namespace

const std::vector<std::string>& VerificationKinds() {
  static const std::vector<std::string> kinds = {
      "initial_state", "duration",           "end_condition", "input_limits",
      "out_of_bounds", "collision", "left_field_of_view", "verifier_error"};
  return kinds;
}

std::vector<Violation> VerifyPlanAnswer(const PlanProblem& problem, const Trajectory& traj) {
  std::vector<Violation> out;
  CheckBoundary(problem, traj, &out);
  if (!(traj.duration > 0) || !std::isfinite(traj.duration)) return out;
  CheckInputs(problem, traj, &out);
  CheckCollisionTruth(problem, traj, &out);
  return out;
}

uint64_t VerificationSummary::total_violations() const {
  uint64_t total = 0;
  for (const auto& [kind, count] : violations) total += count;
  return total;
}

Verifier::Verifier(int threads, std::size_t queue_capacity) : capacity_(queue_capacity) {
  for (const std::string& kind : VerificationKinds()) summary_.violations[kind] = 0;
  for (int i = 0; i < std::max(1, threads); ++i) threads_.emplace_back([this] { Loop(); });
}

Verifier::~Verifier() {
  if (!threads_.empty()) Finish();
}

void Verifier::Submit(std::shared_ptr<const PlanProblem> problem, const Trajectory& traj) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++summary_.submitted;
    if (queue_.size() >= capacity_) {
      ++summary_.skipped_queue_full;
      return;
    }
    queue_.push_back(Item{std::move(problem), traj});
    summary_.max_queue_depth = std::max<uint64_t>(summary_.max_queue_depth, queue_.size());
  }
  wake_.notify_one();
}

VerificationSummary Verifier::Finish() {
  const auto start = std::chrono::steady_clock::now();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  for (std::thread& t : threads_) t.join();
  threads_.clear();
  summary_.drain_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary_;
}

void Verifier::Loop() {
  for (;;) {
    Item item;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping and drained
      item = std::move(queue_.front());
      queue_.pop_front();
    }
    const std::vector<Violation> found = VerifyPlanAnswer(*item.problem, item.traj);
    std::lock_guard<std::mutex> lock(mutex_);
    ++summary_.checked;
    if (!found.empty()) ++summary_.failed_answers;
    for (const Violation& v : found) {
      ++summary_.violations[v.kind];
      if (summary_.examples.size() < kExamples) summary_.examples.push_back(v.kind + ": " + v.detail);
    }
  }
}

}  // namespace rapidplan
