// The candidate search, Algorithm 3: draw minimum-jerk candidates, keep the cheapest one that is
// input-feasible, stays in the room and is collision-free.
//
// Order of the tests per candidate, cheapest first: cost against the best so far, then input
// feasibility, then the room bounds, then collision (the expensive step). The search stops at the
// time budget or the candidate count, whichever comes first, or when `should_stop` says so.
// With a candidate count and no time limit the result depends only on the problem and the seed.
//
// Example:
//   PlanProblem problem;          // initial state, gravity, limits, scene, sampler, cost, budget
//   PlanResult result = Plan(problem);
//   if (result.found) fly(result.best);
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "kernels/camera_frame.h"
#include "kernels/convex_obstacle.h"
#include "kernels/depth_image.h"
#include "kernels/labels.h"
#include "kernels/min_jerk.h"
#include "kernels/plan_diagnostics.h"
#include "kernels/pyramid.h"
#include "kernels/random.h"
#include "kernels/status.h"

namespace rapidplan {

enum class EndCondition { kAtRest, kFreeAcceleration, kFreeVelocityAndAcceleration };

// Where candidates end and how long they take. Every draw is uniform.
struct CandidateSampler {
  Vec3 end_position_min = Vec3::Zero();
  Vec3 end_position_max = Vec3::Zero();
  double duration_min = 1.0;
  double duration_max = 1.0;
  EndCondition end = EndCondition::kAtRest;
  // When set, the end velocity / acceleration are fixed to a draw from [min, max] per axis
  // (overriding what `end` says for that quantity).
  bool sample_end_velocity = false;
  Vec3 end_velocity_min = Vec3::Zero(), end_velocity_max = Vec3::Zero();
  bool sample_end_acceleration = false;
  Vec3 end_acceleration_min = Vec3::Zero(), end_acceleration_max = Vec3::Zero();
};

// What "best" means. Lower is better.
struct CostFunction {
  enum class Kind {
    kMinJerk,       // mean squared jerk
    kExploration,   // (6.6): -(d . (p(T) - p(0))) / T, progress along d per second, negated
    kGoalDistance,  // |p(T) - goal| + jerk_weight * mean squared jerk
  };
  Kind kind = Kind::kMinJerk;
  Vec3 direction = Vec3::UnitX();
  Vec3 goal = Vec3::Zero();
  double jerk_weight = 0.0;

  double Evaluate(const Trajectory& traj) const;
};

struct PlanBudget {
  double time_ms = 0.0;         // 0: no time limit
  uint64_t max_candidates = 0;  // 0: no count limit (then time_ms > 0)
  uint64_t seed = 0;
};

// A depth-image scene (chapter 6, RAPPIDS). With one, the whole problem is in the camera frame C
// of the image, focal point at the origin: `initial` is the vehicle's centre in C (a few cm from
// the focal point, say), `gravity` and the cost's vectors are in C. The check runs on the focal
// point's trajectory s_C(t) (starting at the origin) with the radius enlarged by |initial.position|
// so the sphere about s_C contains the vehicle's (section 6.2).
struct DepthPlanScene {
  std::shared_ptr<const DepthImage> image;
  // Candidates bring s_C to rest at a pixel drawn uniformly, deprojected to a depth drawn from
  // [target_depth_min, target_depth_max] (m); durations come from the CandidateSampler.
  double target_depth_min = 1.5, target_depth_max = 3.0;
  size_t max_pyramids = 0;          // 0: no cap
  double max_pyramid_time_ms = 0;   // 0: no limit of its own (the planning budget still applies)
  bool near_cut = true;             // PyramidChecker::Options::near_cut (false: the paper's pyramids)
};

// The pyramid checker's options for a depth scene: its caps, and the given (enlarged) radius and
// section time. Shared by the planner and batch labelling.
PyramidChecker::Options PyramidOptionsFor(const DepthPlanScene& depth, double vehicle_radius,
                                          double min_section_time);

struct PlanProblem {
  VehicleState initial;
  Vec3 gravity = Vec3(0, 0, -9.81);
  VehicleLimits limits;
  ConvexScene scene;                    // convex scenes
  std::optional<DepthPlanScene> depth;  // depth scenes: when set, `scene` is not used
  CandidateSampler sampler;             // depth scenes: only the durations are used
  CostFunction cost;
  PlanBudget budget;
  // The batched SIMD kernels (kernels/batch/) run by default; true forces the scalar reference
  // path, for comparison. Both give the same result and statistics for the same problem (the
  // batched labels equal the scalar ones; tests/kernels/batch_planner_test.cc).
  bool use_scalar_path = false;
  // Threads the search may use (convex scenes; a depth scene's search uses one, since its
  // pyramids are built lazily and shared by the candidates in order). Candidates are drawn in
  // order on the calling thread and evaluated a block per thread; the result for a fixed seed and
  // candidate count does not depend on the thread count (ties go to the earlier candidate), the
  // statistics do (how many a thread rejected by cost depends on what the others had found).
  // The team is std::threads woken per round by a condition variable, not OpenMP: a round is a
  // barrier the calling thread must pass to draw the next candidates in order, and a condition
  // variable sleeps while waiting whatever OMP_WAIT_POLICY says (a spinning OpenMP worker takes a
  // core that a concurrent call on a shared machine needs).
  int threads = 1;
};

struct PlanStats {
  uint64_t candidates = 0;
  uint64_t rejected_by_cost = 0;
  uint64_t infeasible = 0;
  uint64_t feasibility_undecided = 0;
  uint64_t out_of_bounds = 0;
  uint64_t colliding = 0;
  uint64_t collision_undecided = 0;
  uint64_t collision_free = 0;
  uint32_t pyramids = 0;  // depth scenes: pyramids built
  uint32_t threads = 0;   // the team that searched (1 for depth scenes, whatever was asked)
  // time_ms: the whole call. generate_ms: drawing, generating and costing candidates (a block
  // whose candidates all fail the cost test is all generation); feasibility_ms, collision_ms:
  // those stages. The three add up, over the team's threads, to the time spent searching: not the
  // set-up (index, pyramid checker), the waits between rounds or the should_stop polls (and not
  // up to 3 blocks that ended at the cost test just before a round or the count ended, which
  // read no clock: well under a microsecond each time).
  // pyramid_ms: depth scenes' inflation time (part of collision_ms).
  double time_ms = 0, generate_ms = 0, feasibility_ms = 0, collision_ms = 0, pyramid_ms = 0;
  // The SIMD target the batched kernels ran on (SimdTargetName(), e.g. "AVX3"), or "scalar" when
  // the scalar path was forced.
  std::string simd_target;
  // Batched path: candidates whose feasibility, and (candidate, obstacle) pairs whose collision
  // check, the lanes left to the scalar kernels.
  uint64_t feasibility_fallbacks = 0;
  uint64_t collision_fallbacks = 0;
  // Depth scenes: the colliding candidates by what decided them (PyramidChecker::Stats::
  // collides_by): occupied or unknown space, the field of view, no pyramid to hold the section,
  // the pyramid cap or time budget.
  uint64_t colliding_occupied = 0, colliding_left_field_of_view = 0, colliding_no_pyramid = 0,
           colliding_refused = 0;
};

struct PlanResult {
  bool found = false;
  Trajectory best;
  double cost = 0.0;
  PlanStats stats;
  // Warnings about a depth scene (DepthSceneWarnings) and, when nothing was found, why
  // (AppendNoPlanReasons).
  std::vector<Diagnostic> diagnostics;
  std::optional<DepthSceneSummary> depth_summary;  // depth scenes
  // Not ok when the problem could not be searched (ValidatePlanProblem's answer); nothing else
  // is then set.
  Status status;
};

// What Plan refuses before searching, whatever the caller validated (kernels/validate.cc, the
// rules the server's wire conversion applies, with its field paths): non-finite or out-of-range
// numbers in the state, gravity, limits, scene, sampler and cost (kernels/limits.h), a budget
// that would never stop (no time limit and no candidate count), a depth scene without an image.
// InvalidArgument naming the field, e.g. `sampler.duration.min exceeds sampler.duration.max`.
Status ValidatePlanProblem(const PlanProblem& problem);

// Draws one candidate from the sampler (the planner's own draw, exposed for tests and benchmarks).
Trajectory DrawCandidate(const VehicleState& initial, const CandidateSampler& sampler,
                         Random& rng);
// The same draw as its end state and duration (what DrawCandidate hands to MinJerkTrajectory).
void DrawCandidateEnd(const CandidateSampler& sampler, Random& rng, EndState* end,
                      double* duration);

// Algorithm 3 on the problem's convex or depth scene. `should_stop`, when given, is polled between
// blocks of candidates, at most every 100 us (for cancelled calls and deadlines). A problem that
// ValidatePlanProblem refuses returns at once with that status (Plan(PlanProblem{}) included).
PlanResult Plan(const PlanProblem& problem, const std::function<bool()>& should_stop = nullptr);

}  // namespace rapidplan
