// Fuzz target: a PlanRequest as the server receives it (bytes -> ParseFromArray), its validation
// and conversion to kernel types (server/wire.h, with the server's default limits), and, when
// the request is valid and small, a tiny Plan in process and the reply's conversion back: so the
// planner, feasibility, Algorithm 1 and Algorithm 2 see validated-but-adversarial problems.
//
// Small: at most 16 obstacles and 4096 depth pixels. The budget is replaced by a count of at
// most 32 candidates and no time limit (deterministic runs), pyramids are capped at 16 with no
// time limit, and at most 64 sample points are returned.
// RAPIDPLAN_FUZZ_VERBOSE=1 prints each input's validation result (to see what a seed reaches).
// Checked: no crash, hang or sanitizer report; a valid request converts back
// (PlanProblemToProto) into a request that validates again; the reply serializes.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "fuzz/request_target.h"
#include "kernels/planner.h"
#include "rapidplan/v1/planner.pb.h"
#include "server/wire.h"

namespace {

bool Small(const rapidplan::PlanProblem& p) {
  if (p.depth) {
    const rapidplan::DepthImage& image = *p.depth->image;
    return static_cast<uint64_t>(image.width()) * image.height() <= 4096;
  }
  return p.scene.obstacles.size() <= 16;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  rapidplan::fuzz::SilenceProtobufLogs();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  rapidplan::v1::PlanRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  const rapidplan::WireLimits limits;
  rapidplan::PlanProblem problem;
  rapidplan::ReplyFrame frame;
  const rapidplan::Status status = rapidplan::PlanProblemFromProto(request, limits, &problem, &frame);
  if (!rapidplan::fuzz::CheckValidation("fuzz_plan_request", status)) return 0;

  // The client's direction: the converted problem as a request must be valid too.
  rapidplan::v1::PlanRequest again;
  rapidplan::PlanProblemToProto(problem, &again);
  rapidplan::PlanProblem reparsed;
  const rapidplan::Status restatus = rapidplan::PlanProblemFromProto(again, limits, &reparsed);
  if (!restatus.ok()) {
    std::fprintf(stderr, "fuzz_plan_request: a valid request, converted to a problem and back, "
                 "is rejected: %s\n", restatus.message().c_str());
    std::abort();
  }

  if (!Small(problem)) return 0;
  const uint64_t asked = problem.budget.max_candidates;
  problem.budget.max_candidates = asked == 0 ? 32 : std::min<uint64_t>(asked, 32);
  problem.budget.time_ms = 0;
  if (problem.depth) {
    problem.depth->max_pyramids =
        problem.depth->max_pyramids == 0 ? 16 : std::min<size_t>(problem.depth->max_pyramids, 16);
    problem.depth->max_pyramid_time_ms = 0;
  }
  const rapidplan::PlanResult result = rapidplan::Plan(problem);
  if (result.stats.candidates > problem.budget.max_candidates) {
    std::fprintf(stderr, "fuzz_plan_request: %llu candidates for a budget of %llu\n",
                 static_cast<unsigned long long>(result.stats.candidates),
                 static_cast<unsigned long long>(problem.budget.max_candidates));
    std::abort();
  }
  rapidplan::v1::PlanResponse response;
  rapidplan::PlanResultToProto(result, std::min<uint32_t>(request.sample_points(), 64), frame,
                               &response);
  std::string bytes;
  if (!response.SerializeToString(&bytes)) {
    std::fprintf(stderr, "fuzz_plan_request: the reply does not serialize\n");
    std::abort();
  }
  return 0;
}
