// Fuzz target: a CheckRequest as the server receives it (bytes -> ParseFromArray), its
// validation and conversion (server/wire.h, with the server's default limits), and, when the
// request is valid and small, the batch labelling in process (fast checker, bounds, and the
// Embree ground truth when asked) and the reply's conversion back.
//
// Small: at most 8 items (4 with the ground truth), 16 obstacles, 256 mesh triangles and 4096
// depth pixels (1024 with the ground truth).
// RAPIDPLAN_FUZZ_VERBOSE=1 prints each input's validation result (to see what a seed reaches).
// Checked: no crash, hang or sanitizer report; one result per item; the reply serializes; and the
// soundness contract between the two checkers: a FREE from the fast checker that the ground
// truth, at its default 1e-6 m tolerance and within its query budget, calls COLLIDES is a
// contradiction (only asserted at room scale, |positions| <= 1e3 m, where the 1e-6 m margins mean
// something in double precision).
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "fuzz/check_problem_bounds.h"
#include "fuzz/request_target.h"
#include "kernels/check_trajectories.h"
#include "rapidplan/v1/planner.pb.h"
#include "server/wire.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  rapidplan::fuzz::SilenceProtobufLogs();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  rapidplan::v1::CheckRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  const rapidplan::WireLimits limits;
  rapidplan::CheckProblem problem;
  rapidplan::ReplyFrame frame;
  const rapidplan::Status status =
      rapidplan::CheckProblemFromProto(request, limits, &problem, &frame);
  if (!rapidplan::fuzz::CheckValidation("fuzz_check_request", status)) return 0;
  if (!rapidplan::fuzz::SmallCheckProblem(problem)) return 0;
  // Beyond room scale the soundness contract is not asserted (below) and the ground truth does
  // not run (check_problem_bounds.h says why).
  const bool room_scale = rapidplan::fuzz::RoomScale(problem);
  if (!rapidplan::fuzz::BoundLabelling(room_scale, &problem)) return 0;

  std::vector<rapidplan::TrajectoryCheck> results;
  const rapidplan::Status checked = rapidplan::CheckTrajectories(problem, &results);
  if (!checked.ok()) {
    // A validated problem that the kernels reject is a disagreement between the two layers.
    std::fprintf(stderr, "fuzz_check_request: a validated request fails in the kernels: %s\n",
                 checked.message().c_str());
    std::abort();
  }
  if (results.size() != problem.trajectories.size()) {
    std::fprintf(stderr, "fuzz_check_request: %zu results for %zu items\n", results.size(),
                 problem.trajectories.size());
    std::abort();
  }
  for (size_t i = 0; i < results.size() && room_scale; ++i) {
    const rapidplan::TrajectoryCheck& r = results[i];
    if (r.fast_checked && r.fast == rapidplan::CollisionLabel::kFree && r.ground_truth_checked &&
        r.ground_truth.label == rapidplan::CollisionLabel::kCollides &&
        !r.ground_truth.query_limit_reached && !r.ground_truth.invalid_input) {
      std::fprintf(stderr, "fuzz_check_request: items[%zu]: the fast checker says FREE, the "
                   "ground truth COLLIDES (first contact at %.17g s, clearance %.17g m)\n", i,
                   r.ground_truth.first_contact_time, r.ground_truth.clearance);
      std::abort();
    }
  }
  rapidplan::v1::CheckResponse response;
  rapidplan::CheckResultsToProto(request, problem, frame, results, &response);
  std::string bytes;
  if (!response.SerializeToString(&bytes)) {
    std::fprintf(stderr, "fuzz_check_request: the reply does not serialize\n");
    std::abort();
  }
  return 0;
}
