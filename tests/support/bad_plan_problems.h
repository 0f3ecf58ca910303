// Plan problems with one fault each, and the refusal each must get: the kernels' own
// ValidatePlanProblem (tests/kernels/validate_test.cc) and the server's wire conversion of the
// same problem (tests/server/validation_parity_test.cc) must both refuse it with this message.
#pragma once

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "kernels/planner.h"
#include "kernels/polytope.h"

namespace rapidplan::testing {

struct BadPlanProblem {
  const char* name;
  std::function<void(PlanProblem*)> mutate;
  std::string message;  // the whole message (the kernel's), with the wire contract's field path
};

// Applied to a valid convex problem with `n` obstacles (scenario "stopping-prisms"); new
// obstacles go at index n.
inline std::vector<BadPlanProblem> BadPlanProblems(size_t n) {
  const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
  const std::string next = "convex.obstacles[" + std::to_string(n) + "]";
  auto add = [](PlanProblem* p, ConvexObstacle o) { p->scene.obstacles.push_back(std::move(o)); };
  return {
      {"nan position", [=](PlanProblem* p) { p->initial.position.x() = nan; },
       "state.position.x is NaN"},
      {"infinite velocity", [=](PlanProblem* p) { p->initial.velocity.y() = inf; },
       "state.velocity.y is infinite"},
      {"huge acceleration", [](PlanProblem* p) { p->initial.acceleration.z() = 1e13; },
       "state.acceleration.z is 1e+13; magnitudes above 1e+12 are rejected"},
      {"nan gravity", [=](PlanProblem* p) { p->gravity.z() = nan; }, "gravity.z is NaN"},
      {"negative thrust_min", [](PlanProblem* p) { p->limits.thrust_min = -1; },
       "limits.thrust_min must not be negative, got -1"},
      {"thrust_max below thrust_min", [](PlanProblem* p) { p->limits.thrust_max = 1; },
       "limits.thrust_max must exceed limits.thrust_min"},
      {"zero body rate", [](PlanProblem* p) { p->limits.body_rate_max = 0; },
       "limits.body_rate_max must be positive, got 0"},
      {"negative radius", [](PlanProblem* p) { p->limits.radius = -0.1; },
       "limits.radius must not be negative, got -0.1"},
      {"tiny min_section_time", [](PlanProblem* p) { p->limits.min_section_time = 1e-6; },
       "limits.min_section_time is 1e-06 s; at least 0.0001 s (a check's work grows like "
       "duration / min_section_time)"},
      {"negative sphere radius",
       [=](PlanProblem* p) { add(p, ConvexObstacle::MakeSphere(Vec3(1, 2, 3), -1)); },
       next + ".sphere.radius must be positive, got -1"},
      {"far sphere", [=](PlanProblem* p) { add(p, ConvexObstacle::MakeSphere(Vec3(2e9, 0, 0), 1)); },
       next + ".sphere.center.x is 2e+09; obstacle coordinates and sizes beyond 1e+09 m are "
              "rejected"},
      {"flat box",
       [=](PlanProblem* p) { add(p, ConvexObstacle::MakeBox(Vec3(1, 2, 3), Vec3(0, 1, 1))); },
       next + ".box.half_extents.x must be positive, got 0"},
      {"flat cylinder",
       [=](PlanProblem* p) {
         add(p, ConvexObstacle::MakeCylinder(Vec3(1, 2, 3), Vec3(0, 0, 1), 0.5, 0));
       },
       next + ".cylinder.height must be positive, got 0"},
      {"nan motion",
       [=](PlanProblem* p) {
         ConvexObstacle o = ConvexObstacle::MakeSphere(Vec3(1, 2, 3), 0.5);
         o.moving = true;
         o.motion[1] = Vec3(0, nan, 0);
         add(p, o);
       },
       next + ".motion.coefficients[1].y is NaN"},
      {"inverted end box",
       [](PlanProblem* p) { p->sampler.end_position_min.x() = p->sampler.end_position_max.x() + 1; },
       "sampler.box.min.x exceeds sampler.box.max.x"},
      {"zero duration", [](PlanProblem* p) { p->sampler.duration_min = 0; },
       "sampler.duration.min must be positive, got 0"},
      {"inverted durations",
       [](PlanProblem* p) { p->sampler.duration_min = p->sampler.duration_max + 1; },
       "sampler.duration.min exceeds sampler.duration.max"},
      {"long durations", [](PlanProblem* p) { p->sampler.duration_max = 100; },
       "sampler.duration.max is 100 s; the limit is 60 s"},
      {"inverted end velocity",
       [](PlanProblem* p) {
         p->sampler.sample_end_velocity = true;
         p->sampler.end_velocity_min = Vec3(0, 1, 0);
         p->sampler.end_velocity_max = Vec3(0, 0, 0);
       },
       "sampler.end_velocity.min.y exceeds sampler.end_velocity.max.y"},
      {"zero exploration direction",
       [](PlanProblem* p) {
         p->cost.kind = CostFunction::Kind::kExploration;
         p->cost.direction = Vec3::Zero();
       },
       "cost.exploration.direction must be non-zero"},
      {"nan goal",
       [=](PlanProblem* p) {
         p->cost.kind = CostFunction::Kind::kGoalDistance;
         p->cost.goal = Vec3(nan, 0, 0);
       },
       "cost.goal.goal.x is NaN"},
      {"negative jerk weight",
       [](PlanProblem* p) {
         p->cost.kind = CostFunction::Kind::kGoalDistance;
         p->cost.jerk_weight = -1;
       },
       "cost.goal.jerk_weight must not be negative, got -1"},
      {"nan budget", [=](PlanProblem* p) { p->budget.time_ms = nan; }, "budget.time_ms is NaN"},
      {"negative budget", [](PlanProblem* p) { p->budget.time_ms = -5; },
       "budget.time_ms must not be negative, got -5"},
      {"endless budget",
       [](PlanProblem* p) {
         p->budget.time_ms = 0;
         p->budget.max_candidates = 0;
       },
       "budget: set time_ms or max_candidates (both are 0, which would never stop)"},
  };
}

}  // namespace rapidplan::testing
