#include "kernels/check_trajectories.h"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <optional>
#include <string>

#include "kernels/batch/batch_kernels.h"
#include "kernels/depth_ground_truth.h"
#include "kernels/feasibility.h"
#include "kernels/obstacle_index.h"
#include "kernels/pyramid.h"
#include "kernels/field_checker.h"
#include "kernels/validate.h"

namespace rapidplan {
namespace {

using Clock = std::chrono::steady_clock;

double Microseconds(Clock::duration d) { return std::chrono::duration<double, std::micro>(d).count(); }

// should_stop shared by a team: polled by one thread at a time (whoever finds it free; the others
// go on without waiting), its answer kept for all.
class StopPoll {
 public:
  explicit StopPoll(const std::function<bool()>& should_stop) : should_stop_(should_stop) {}
  bool Stop() {
    if (stopped_.load(std::memory_order_relaxed)) return true;
    if (!should_stop_ || !mutex_.try_lock()) return false;
    const bool stop = should_stop_();
    mutex_.unlock();
    if (stop) stopped_.store(true, std::memory_order_relaxed);
    return stop;
  }
  bool stopped() const { return stopped_.load(); }

 private:
  const std::function<bool()>& should_stop_;
  std::mutex mutex_;
  std::atomic<bool> stopped_{false};
};

}  // namespace

namespace {

// Meshes (ground truth only): at least one triangle each, vertices within the geometry limit,
// indices in range (`meshes[i]`).
void CheckMeshes(const std::vector<TriangleMesh>& meshes, FieldChecker& check) {
  for (size_t m = 0; m < meshes.size() && check.ok(); ++m) {
    const TriangleMesh& mesh = meshes[m];
    const std::string path = "meshes[" + std::to_string(m) + "]";
    if (mesh.triangles.empty()) {
      check.Fail(path + ".triangles is empty; a mesh needs at least one triangle");
      return;
    }
    for (size_t i = 0; i < mesh.vertices_W.size() && check.ok(); ++i) {
      check.GeometryVector(mesh.vertices_W[i], path + ".vertices[" + std::to_string(i) + "]");
    }
    const int vertices = static_cast<int>(mesh.vertices_W.size());
    for (size_t i = 0; i < mesh.triangles.size() && check.ok(); ++i) {
      for (int k = 0; k < 3; ++k) {
        const int index = mesh.triangles[i][k];
        if (index < 0 || index >= vertices) {
          check.Fail(path + ".triangles[" + std::to_string(i) + "] has index " +
                     std::to_string(index) + "; the mesh has " + std::to_string(vertices) +
                     " vertices");
          break;
        }
      }
    }
  }
}

// What there is to check and with what, in O(1): the rules CheckTrajectories applies on every
// call, even with a scene prepared earlier.
void CheckWhatToCheck(const CheckProblem& p, FieldChecker& check) {
  if (check.ok() && p.depth && !p.depth->image) check.Fail("depth: the scene has no image");
  const CheckOptions& o = p.options;
  if (check.ok() && !o.fast && !o.ground_truth) {
    check.Fail("skip_fast is set and ground_truth is not: nothing to check");
  }
  // The fast checker cannot see meshes: a FREE from it would ignore them.
  if (check.ok() && o.fast && !p.depth && !p.meshes.empty()) {
    check.Fail("convex: the scene has meshes, which only the ground truth checks; set skip_fast");
  }
}

// Every trajectory: one branch-free pass, the detailed message only for the first bad one.
void CheckEachTrajectory(const CheckProblem& p, FieldChecker& check) {
  for (size_t i = 0; i < p.trajectories.size() && check.ok(); ++i) {
    if (!TrajectoryIsValid(p.trajectories[i])) {
      CheckTrajectory(p.trajectories[i], "trajectories[" + std::to_string(i) + "]", check);
    }
  }
}

// PrepareCheck on a problem whose setup is already validated.
Status PrepareValidated(const CheckProblem& problem, PreparedCheck* prepared) {
  *prepared = PreparedCheck{};
  if (problem.options.ground_truth) {
    const Status s = problem.depth
                         ? DepthGroundTruth::Create(*problem.depth->image, &prepared->depth_truth)
                         : GroundTruth::Create(problem.scene, problem.meshes, &prepared->truth);
    if (!s.ok()) return s;
  }
  if (problem.options.fast && !problem.depth) {
    prepared->indexes.emplace_back(problem.scene, problem.limits.radius);
  }
  return Status::Ok();
}

}  // namespace

Status ValidateCheckSetup(const CheckProblem& p) {
  FieldChecker check;
  check.Vector(p.gravity, "gravity");
  CheckVehicleLimits(p.limits, check);
  if (!p.depth) {
    CheckConvexScene(p.scene, check);
    CheckMeshes(p.meshes, check);
  }
  CheckWhatToCheck(p, check);
  const CheckOptions& o = p.options;
  if (o.ground_truth) {
    check.Positive(o.tolerance, "ground_truth_tolerance");
    if (check.ok() && o.tolerance > kMaxGroundTruthTolerance) {
      check.Fail("ground_truth_tolerance is " + FieldChecker::Format(o.tolerance) + " m; at most " +
                 FieldChecker::Format(kMaxGroundTruthTolerance) + " m");
    }
    if (check.ok() && !(o.ground_truth_max_queries > 0)) {
      check.Fail("ground_truth_max_queries must be positive, got " +
                 std::to_string(o.ground_truth_max_queries));
    }
  }
  return check.status();
}

Status ValidateCheckProblem(const CheckProblem& p) {
  if (Status setup = ValidateCheckSetup(p); !setup.ok()) return setup;
  FieldChecker check;
  CheckEachTrajectory(p, check);
  return check.status();
}

double DepthCheckRadius(const CheckProblem& problem) {
  double radius = problem.limits.radius;
  for (const Trajectory& t : problem.trajectories) {
    radius = std::max(radius, FocalPointRadius(t.initial, problem.limits.radius));
  }
  return radius;
}

Status PrepareCheck(const CheckProblem& problem, PreparedCheck* prepared) {
  *prepared = PreparedCheck{};
  if (Status valid = ValidateCheckSetup(problem); !valid.ok()) return valid;
  return PrepareValidated(problem, prepared);
}

namespace {

// One CheckTrajectories call over a validated problem and its prepared scene: the depth scenes'
// fast labels in item order on the calling thread, then the rest on an OpenMP team a block of
// kBatchBlock items at a time, batched or scalar as chosen once here.
class CheckRun {
 public:
  CheckRun(const CheckProblem& problem, PreparedCheck* prepared,
           const std::function<bool()>& should_stop, std::vector<TrajectoryCheck>* results);
  Status Run();

 private:
  // The fast label: through this thread's index, or (index null) the pyramids.
  void FastCheck(int i, ObstacleIndex* index);
  // What depends on no other item: feasibility (unless the batched block did it), the room
  // bounds, the ground truth (thread-safe).
  void IndependentChecks(int i, bool feasibility_done);
  // A block of kBatchBlock items from `first`: feasibility and the fast label in SIMD lanes (the
  // labels the scalar kernels give), then the per-item checks. Returns how many of its items it
  // finished (fewer when stopped).
  int CheckBlock(int first, ObstacleIndex* index);
  int CheckBlockScalar(int first, int count, ObstacleIndex* index);
  std::string StoppedMessage() const {
    return "stopped after " + std::to_string(done_.load()) + " trajectories";
  }

  const CheckProblem& problem_;
  const CheckOptions& options_;
  const VehicleLimits& limits_;
  std::vector<TrajectoryCheck>& results_;
  const int n_;
  const int team_;
  const GroundTruth* truth_;
  const DepthGroundTruth* depth_truth_;
  std::vector<ObstacleIndex>& indexes_;  // one per thread (scratch space)
  std::optional<PyramidChecker> pyramids_;
  bool fast_in_team_ = false, batched_ = false, batched_fast_ = false;
  // Inside one item's convex ground truth (up to ~1 s), every kStopPollQueries queries.
  StopPoll stop_;
  const std::function<bool()> stop_inside_item_;
  std::atomic<int> done_{0};
};

CheckRun::CheckRun(const CheckProblem& problem, PreparedCheck* prepared,
                   const std::function<bool()>& should_stop, std::vector<TrajectoryCheck>* results)
    : problem_(problem),
      options_(problem.options),
      limits_(problem.limits),
      results_(*results),
      n_(static_cast<int>(problem.trajectories.size())),
      team_(std::max(1, std::min(problem.threads, n_))),
      truth_(prepared->truth.get()),
      depth_truth_(prepared->depth_truth.get()),
      indexes_(prepared->indexes),
      stop_(should_stop),
      stop_inside_item_([this] { return stop_.Stop(); }) {
  if (options_.fast && problem.depth) {
    PyramidChecker::Options pyramid_options =
        PyramidOptionsFor(*problem.depth, DepthCheckRadius(problem), limits_.min_section_time);
    pyramid_options.batched_scan = !problem.use_scalar_path;
    pyramids_.emplace(*problem.depth->image, pyramid_options);
  } else if (options_.fast) {
    indexes_.reserve(team_);
    // Copying beats rebuilding.
    while (static_cast<int>(indexes_.size()) < team_) indexes_.push_back(indexes_[0]);
  }
  fast_in_team_ = options_.fast && !pyramids_;
  batched_ = !problem.depth && !problem.use_scalar_path;
  batched_fast_ =
      fast_in_team_ && batched_ && problem.scene.obstacles.size() <= kBatchedSceneLimit;
  results_.assign(problem.trajectories.size(), TrajectoryCheck{});
}

void CheckRun::FastCheck(int i, ObstacleIndex* index) {
  const Trajectory& traj = problem_.trajectories[i];
  TrajectoryCheck& r = results_[i];
  const Clock::time_point start = Clock::now();
  r.fast = index ? index->Check(traj, limits_.min_section_time)
                 : pyramids_->Check(FocalPointPath(traj));
  r.fast_us = Microseconds(Clock::now() - start);
  r.fast_checked = true;
}

void CheckRun::IndependentChecks(int i, bool feasibility_done) {
  const Trajectory& traj = problem_.trajectories[i];
  TrajectoryCheck& r = results_[i];
  if (!feasibility_done) {
    const Clock::time_point start = Clock::now();
    r.feasibility = CheckInputFeasibility(traj, problem_.gravity, limits_);
    r.feasibility_us = Microseconds(Clock::now() - start);
  }
  if (problem_.scene.has_bounds) {
    r.bounds_checked = true;
    r.in_bounds = StaysInBox(traj, problem_.scene.bounds, limits_.radius);
  }
  if (truth_ || depth_truth_) {
    const Clock::time_point start = Clock::now();
    // The depth ground truth with this item's own enlarged radius: exact for it, whatever the
    // other items are (the pyramids share the largest).
    r.ground_truth =
        truth_ ? truth_->Check(traj, limits_.radius, options_.tolerance,
                               options_.ground_truth_max_queries, &stop_inside_item_)
               : depth_truth_->Check(FocalPointPath(traj),
                                     FocalPointRadius(traj.initial, limits_.radius),
                                     options_.tolerance, options_.ground_truth_max_queries,
                                     &stop_inside_item_);
    r.ground_truth_us = Microseconds(Clock::now() - start);
    r.ground_truth_checked = true;
  }
}

int CheckRun::CheckBlockScalar(int first, int count, ObstacleIndex* index) {
  for (int i = first; i < first + count; ++i) {
    if (i > first && stop_.Stop()) return i - first;  // items can take milliseconds (the ground truth)
    if (fast_in_team_) FastCheck(i, index);
    IndependentChecks(i, false);
  }
  return count;
}

int CheckRun::CheckBlock(int first, ObstacleIndex* index) {
  const int count = std::min(kBatchBlock, n_ - first);
  if (!batched_) return CheckBlockScalar(first, count, index);
  TrajectoryBlock block;
  block.Assign(&problem_.trajectories[first], count);
  Feasibility feasibility[kBatchBlock];
  const Clock::time_point feasibility_start = Clock::now();
  CheckInputFeasibilityBlock(block, problem_.gravity, limits_, nullptr, feasibility, nullptr);
  const double feasibility_us = Microseconds(Clock::now() - feasibility_start) / count;
  if (batched_fast_) {
    const Clock::time_point start = Clock::now();
    CollisionLabel labels[kBatchBlock];
    CheckCollisionBlock(block, problem_.scene, limits_.radius, limits_.min_section_time, nullptr,
                        labels, nullptr);
    const double us = Microseconds(Clock::now() - start) / count;  // the block's time, shared
    for (int k = 0; k < count; ++k) {
      TrajectoryCheck& r = results_[first + k];
      r.fast = labels[k];
      r.fast_us = us;
      r.fast_checked = true;
    }
  }
  // Items with work of their own (the scalar fast check, the bounds, the ground truth) poll
  // before each; otherwise the block is done in well under a microsecond an item, and the poll
  // before the block is enough.
  const bool per_item_work = (fast_in_team_ && !batched_fast_) || problem_.scene.has_bounds ||
                             truth_ != nullptr;
  for (int k = 0; k < count; ++k) {
    if (k > 0 && per_item_work && stop_.Stop()) return k;
    const int i = first + k;
    results_[i].feasibility = feasibility[k];
    results_[i].feasibility_us = feasibility_us;
    if (fast_in_team_ && !batched_fast_) FastCheck(i, index);
    IndependentChecks(i, true);
  }
  return count;
}

Status CheckRun::Run() {
  if (pyramids_) {
    for (int i = 0; i < n_; ++i) {
      if (stop_.Stop()) return Status::Aborted(StoppedMessage());
      FastCheck(i, nullptr);
      done_.fetch_add(1, std::memory_order_relaxed);
    }
    done_ = 0;
  }
  const int blocks = (n_ + kBatchBlock - 1) / kBatchBlock;
  // Dynamic schedule: items differ by orders of magnitude (a grazing ground-truth query takes
  // milliseconds, most take microseconds). The caller sizes the team from the cores it may use,
  // and the server's OpenMP threads wait passively (server/main.cc), so the team never spins on a
  // core another call was given.
#pragma omp parallel for schedule(dynamic, 1) num_threads(team_) if (team_ > 1)
  for (int b = 0; b < blocks; ++b) {
    if (stop_.Stop()) continue;  // an OpenMP loop cannot break: the remaining blocks are skipped
    ObstacleIndex* index = fast_in_team_ ? &indexes_[omp_get_thread_num()] : nullptr;
    done_.fetch_add(CheckBlock(b * kBatchBlock, index), std::memory_order_relaxed);
  }
  if (stop_.stopped()) return Status::Aborted(StoppedMessage());
  return Status::Ok();
}

}  // namespace

Status CheckTrajectories(const CheckProblem& problem, std::vector<TrajectoryCheck>* results,
                         const std::function<bool()>& should_stop, PreparedCheck* prepared) {
  // Without a prepared scene, the whole problem is validated once; with one, its setup was
  // validated when it was prepared (PrepareCheck), and what to check and the trajectories are
  // validated on every call.
  PreparedCheck own;
  if (!prepared) {
    if (Status valid = ValidateCheckProblem(problem); !valid.ok()) return valid;
    if (Status s = PrepareValidated(problem, &own); !s.ok()) return s;
    prepared = &own;
  } else {
    FieldChecker check;
    CheckWhatToCheck(problem, check);
    CheckEachTrajectory(problem, check);
    if (!check.ok()) return check.status();
  }
  return CheckRun(problem, prepared, should_stop, results).Run();
}

}  // namespace rapidplan
