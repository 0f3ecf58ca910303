// Plans on a 16-bit depth PNG with the installed library: the vehicle hovers at the camera's
// focal point, candidates come to rest 0.6-1.5 m deep. Usage: plan_on_frame FRAME.png
// (a 640x480 frame with the Kinect's default intrinsics, millimetres).
#include <cstdio>
#include <memory>

#include "kernels/planner.h"
#include "scenes/depth_io.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: plan_on_frame FRAME.png\n");
    return 2;
  }
  using namespace rapidplan;
  auto image = std::make_shared<DepthImage>();
  const CameraIntrinsics kinect{640, 480, 525, 525, 319.5, 239.5};
  Status status = LoadDepthImage(argv[1], kinect, DepthOptions{}, image.get());
  if (!status.ok()) {
    std::fprintf(stderr, "error: %s\n", status.message().c_str());
    return 1;
  }
  image->ApplyOwnSpace(0.25);  // the vehicle's sphere about the focal point
  PlanProblem problem;
  problem.gravity = Vec3(0, 9.81, 0);  // camera frame: y down
  problem.limits.radius = 0.25;
  problem.depth = DepthPlanScene{image, 0.6, 1.5};
  problem.sampler.duration_min = 1;
  problem.sampler.duration_max = 3;
  problem.budget.max_candidates = 100000;
  const PlanResult result = Plan(problem);
  std::printf("found: %s, %llu candidates, %u pyramids\n", result.found ? "yes" : "no",
              static_cast<unsigned long long>(result.stats.candidates), result.stats.pyramids);
  for (const Diagnostic& d : result.diagnostics) {
    std::printf("%s: %s\n", ToString(d.code), d.message.c_str());
  }
  return result.found ? 0 : 1;
}
