// `loadtest --verify`: re-checks every trajectory a server returned, locally and independently of
// the server's answer, on the same problem the client sent.
//
// Violation kinds (each counted separately):
//   initial_state       the trajectory does not start at the request's state (position, velocity,
//                       acceleration within 1e-6 (1 + |value|))
//   duration            the duration lies outside the sampler's [duration.min, duration.max]
//   end_condition       the end state breaks the sampler: convex scenes, end position outside the
//                       sampler box, end velocity / acceleration not zero (at rest) or outside the
//                       sampled ranges; depth scenes, the focal point's end not at rest, not at a
//                       depth in [target_depth_min, target_depth_max] or not projecting into the
//                       image
//   input_limits        thrust outside [thrust_min, thrust_max] or body rate above body_rate_max at
//                       one of 1001 evenly spaced times (tolerance 1e-6 relative), or the kernels'
//                       interval test proves it INFEASIBLE
//   out_of_bounds       convex scenes with room bounds: the centre leaves the room (shrunk by the
//                       radius)
//   collision           the exact ground truth (kernels/ground_truth.h, or for depth scenes
//                       kernels/depth_ground_truth.h on the focal point's path with the radius
//                       enlarged by the centre's offset) labels it COLLIDES (a ground truth that
//                       ran out of queries is counted as verifier_error instead)
//   left_field_of_view  depth scenes: at one of 1001 evenly spaced times the focal point is outside
//                       the camera's field of view (behind it or projecting outside the image)
//                       farther than fov_free_within from the focal point, i.e. in unknown space
//                       (the ground truth's COLLIDES is then counted here, not as collision)
//   verifier_error      the ground truth could not be built or ran out of its query budget
// A trajectory that leaves the field of view and also collides counts once per kind found, except
// as said above.
//
// Example:
//   std::vector<Violation> v = VerifyPlanAnswer(problem, trajectory);
//   for (const Violation& x : v) std::printf("%s: %s\n", x.kind.c_str(), x.detail.c_str());
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "kernels/min_jerk.h"
#include "kernels/planner.h"

namespace rapidplan {

struct Violation {
  std::string kind;    // one of VerificationKinds()
  std::string detail;  // human-readable, with numbers
};

// Every kind, in report order.
const std::vector<std::string>& VerificationKinds();

// Verifies `traj` (the server's answer, in the problem's frame) against `problem`.
std::vector<Violation> VerifyPlanAnswer(const PlanProblem& problem, const Trajectory& traj);

struct VerificationSummary {
  uint64_t submitted = 0;      // answers with a trajectory handed to the verifier
  uint64_t checked = 0;        // verified
  uint64_t skipped_queue_full = 0;  // not verified: the queue was full (the verifier fell behind)
  uint64_t max_queue_depth = 0;
  uint64_t failed_answers = 0;      // checked answers with at least one violation
  std::map<std::string, uint64_t> violations;  // kind -> count (every kind listed, 0 included)
  std::vector<std::string> examples;           // the first few violations, "kind: detail"
  double drain_s = 0;  // how long the verifier still ran after the load ended

  uint64_t total_violations() const;
};

// A pool of threads that verify answers off the request path. Submit never blocks: when the
// bounded queue is full the answer is counted as skipped (the verifier fell behind the load).
class Verifier {
 public:
  Verifier(int threads, std::size_t queue_capacity);
  ~Verifier();
  Verifier(const Verifier&) = delete;
  Verifier& operator=(const Verifier&) = delete;

  void Submit(std::shared_ptr<const PlanProblem> problem, const Trajectory& traj);
  // Waits until every queued answer is checked, stops the threads and returns the counts.
  VerificationSummary Finish();

 private:
  struct Item {
    std::shared_ptr<const PlanProblem> problem;
    Trajectory traj;
  };
  void Loop();

  const std::size_t capacity_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<Item> queue_;
  bool stopping_ = false;
  VerificationSummary summary_;
  std::vector<std::thread> threads_;
};

}  // namespace rapidplan
