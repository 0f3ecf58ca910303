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

#include "kernels/check_trajectories.h"
#include <google/protobuf/stubs/logging.h>

#include "rapidplan/v1/planner.pb.h"
#include "server/wire.h"

namespace {

using rapidplan::CheckProblem;

bool Small(const CheckProblem& p) {
  const bool truth = p.options.ground_truth;
  if (p.trajectories.size() > (truth ? 4u : 8u)) return false;
  if (p.depth) {
    const rapidplan::DepthImage& image = *p.depth->image;
    return static_cast<uint64_t>(image.width()) * image.height() <= (truth ? 1024u : 4096u);
  }
  size_t triangles = 0;
  for (const rapidplan::TriangleMesh& m : p.meshes) triangles += m.triangles.size();
  return p.scene.obstacles.size() <= 16 && triangles <= 256;
}

// The largest coordinate the problem reaches (trajectory samples, obstacle reference points).
double Extent(const CheckProblem& p) {
  double extent = 0;
  for (const rapidplan::Trajectory& t : p.trajectories) {
    for (int i = 0; i <= 64; ++i) extent = std::max(extent, t.Position(t.duration * i / 64).norm());
  }
  for (const rapidplan::ConvexObstacle& o : p.scene.obstacles) {
    extent = std::max({extent, o.center.norm(), o.half_extents.norm(), o.radius, o.height});
    if (o.moving) {
      for (const rapidplan::Trajectory& t : p.trajectories) {
        extent = std::max(extent, o.Displacement(t.duration).norm());
      }
    }
  }
  return extent;
}

}  // namespace

// protobuf logs every invalid UTF-8 string it parses; thousands of lines per second bury the
// fuzzer's own output.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  google::protobuf::SetLogHandler(nullptr);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  rapidplan::v1::CheckRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  const rapidplan::WireLimits limits;
  CheckProblem problem;
  rapidplan::ReplyFrame frame;
  const rapidplan::Status status =
      rapidplan::CheckProblemFromProto(request, limits, &problem, &frame);
  if (std::getenv("RAPIDPLAN_FUZZ_VERBOSE")) {
    std::fprintf(stderr, "%s\n", status.ok() ? "valid" : status.message().c_str());
  }
  if (!status.ok()) {
    if (status.message().empty()) {
      std::fprintf(stderr, "fuzz_check_request: a rejection without a message\n");
      std::abort();
    }
    return 0;
  }
  if (!Small(problem)) return 0;
  if (problem.depth) {
    problem.depth->max_pyramids =
        problem.depth->max_pyramids == 0 ? 16 : std::min<size_t>(problem.depth->max_pyramids, 16);
    problem.depth->max_pyramid_time_ms = 0;
  }

  // Beyond room scale the soundness contract is not asserted (below), and the ground truth on a
  // trajectory spanning ~1e10 m spends its whole query budget (10^6 distance queries: about 1 s
  // in a release build, a minute under the sanitizers, past the fuzzer's timeout); the server
  // bounds that by the call's deadline. Here the ground truth runs at room scale only.
  const bool room_scale = Extent(problem) <= 1e3 && problem.options.tolerance <= 1e-6;
  if (!room_scale) problem.options.ground_truth = false;
  // At room scale too a graze along a 256-triangle mesh can spend the whole budget (the input
  // fuzz/regressions/fuzz_check_request/ground-truth-query-budget-on-a-mesh: 14 s under the
  // sanitizers). 10^4 queries settle every ordinary item; an item that needs more ends UNDECIDED
  // (query_limit_reached), which the contract below does not assert on.
  problem.options.ground_truth_max_queries = 10000;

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
