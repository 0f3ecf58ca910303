// Batch labelling, the reference-checker use: for each given trajectory, input feasibility, the
// fast checker's label (Algorithm 1, through the broad phase for large scenes), the room bounds,
// and optionally the exact ground truth (kernels/ground_truth.h), each timed.
//
// Example:
//   CheckProblem problem;  // scene, limits, gravity, trajectories, options
//   std::vector<TrajectoryCheck> results;
//   Status s = CheckTrajectories(problem, &results);
#pragma once

#include <functional>
#include <memory>
#include <vector>

#include "kernels/convex_obstacle.h"
#include "kernels/depth_ground_truth.h"
#include "kernels/ground_truth.h"
#include "kernels/labels.h"
#include "kernels/min_jerk.h"
#include "kernels/obstacle_index.h"
#include "kernels/planner.h"
#include "kernels/status.h"

namespace rapidplan {

struct CheckOptions {
  bool fast = true;           // run the fast checker
  bool ground_truth = false;  // run the exact ground truth
  double tolerance = 1e-6;    // m, the ground truth's contact tolerance
  // Distance evaluations the ground truth may spend per item (beyond them its label is COLLIDES,
  // query_limit_reached); > 0.
  int64_t ground_truth_max_queries = kGroundTruthMaxQueries;
};

struct CheckProblem {
  Vec3 gravity = Vec3(0, 0, -9.81);
  VehicleLimits limits;
  ConvexScene scene;
  std::vector<TriangleMesh> meshes;  // ground truth only
  // Depth scenes: when set, `scene` and `meshes` are not used, and the trajectories are in the
  // image's camera frame C. Each is checked as the focal point's path s_C(t) (its start moved to
  // the focal point) with the radius enlarged by its start's offset (section 6.2): the ground
  // truth with each item's own, the fast checker with the largest of the request (one radius, so
  // the pyramids are shared by all items; conservative for the others).
  std::optional<DepthPlanScene> depth;
  std::vector<Trajectory> trajectories;
  CheckOptions options;
  // Threads that label the trajectories (an OpenMP team, dynamic schedule across items; < 1 means
  // 1). The labels, in item order, do not depend on it. Depth scenes run the fast checker on the
  // calling thread, in item order (the pyramids are built lazily and shared, so a label depends on
  // the items before it), and only feasibility, the bounds and the ground truth on the team.
  int threads = 1;
  // The fast checker and feasibility run the batched SIMD kernels on convex scenes of up to
  // kBatchedSceneLimit obstacles, a block of kBatchBlock items at a time (the same labels), and
  // the depth checker's pyramid scan in lanes (PyramidChecker::Options::batched_scan); true
  // forces the scalar kernels, item by item (the server's --scalar-path).
  bool use_scalar_path = false;
};

struct TrajectoryCheck {
  Feasibility feasibility = Feasibility::kUndecided;
  double feasibility_us = 0;  // batched: the block's time, shared by its items
  bool fast_checked = false;
  CollisionLabel fast = CollisionLabel::kUndecided;
  double fast_us = 0;
  bool ground_truth_checked = false;
  GroundTruthResult ground_truth;
  double ground_truth_us = 0;
  bool bounds_checked = false;  // the scene has room bounds
  bool in_bounds = true;
};

// A depth scene's fast-checker radius: the vehicle radius enlarged by the largest start offset
// from the focal point (section 6.2), one radius for all items.
double DepthCheckRadius(const CheckProblem& problem);

// What a check builds from the scene, limits and options alone, kept between calls that share
// them (a LabelStream's chunks): the ground truth's scene, and the fast checker's obstacle index
// for convex scenes (one copy per thread of the team, added as a team needs them). Depth scenes'
// pyramids depend on the trajectories (the radius is the largest of the call's) and are built
// per call. Used by one call at a time.
struct PreparedCheck {
  std::unique_ptr<GroundTruth> truth;
  std::unique_ptr<DepthGroundTruth> depth_truth;
  std::vector<ObstacleIndex> indexes;
};

// Builds `prepared` for `problem`'s scene, limits and options (its trajectories are not used);
// refuses what ValidateCheckSetup refuses.
Status PrepareCheck(const CheckProblem& problem, PreparedCheck* prepared);

// What CheckTrajectories refuses, whatever the caller validated (kernels/validate.cc, with the
// wire contract's field paths; trajectories are `trajectories[i]`): non-finite or out-of-range
// numbers in gravity, limits, obstacles, meshes and trajectories (kernels/limits.h), meshes with
// the fast checker on (it cannot see them, so its FREE would be wrong), nothing to check, a
// depth scene without an image, a tolerance outside (0, 1] m. ValidateCheckSetup is all of it but
// the trajectories (what PrepareCheck needs).
Status ValidateCheckSetup(const CheckProblem& problem);
Status ValidateCheckProblem(const CheckProblem& problem);

// Labels every trajectory of a problem ValidateCheckProblem accepts (and refuses the others with
// its status). `should_stop` is polled before each trajectory
// (before each block of kBatchBlock when the batched kernels do all of a block's work) by
// whichever thread of the team takes it, one thread at a time (it need not be thread-safe, only callable from any
// thread); once it says stop no further item starts, the call returns an Aborted status and
// `results` holds what was done (with a team, not necessarily a prefix).
// `prepared`: from PrepareCheck on a problem with the same scene, limits and options, or null to
// build it for this call; the labels are the same either way.
Status CheckTrajectories(const CheckProblem& problem, std::vector<TrajectoryCheck>* results,
                         const std::function<bool()>& should_stop = nullptr,
                         PreparedCheck* prepared = nullptr);

}  // namespace rapidplan
