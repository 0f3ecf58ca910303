#include "scenes/real_frames.h"

#include <memory>

#include "scenes/depth_io.h"

namespace rapidplan {

const std::vector<RealDepthFrame>& RealDepthFrames() {
  static const std::vector<RealDepthFrame> frames = [] {
    const CameraIntrinsics kinect{640, 480, 525, 525, 319.5, 239.5};
    std::vector<RealDepthFrame> out;
    out.push_back({"tum-desk", "tum-desk-depth.png", kinect, 0.0002, 1.0, 2.0});
    for (const char* n : {"00000", "00001", "00002"}) {
      out.push_back({std::string("redwood-") + n, std::string("redwood-") + n + "-depth.png",
                     kinect, 0.001, 0.6, 1.5});
    }
    return out;
  }();
  return frames;
}

VehicleLimits RealFrameVehicle() {
  VehicleLimits limits;
  limits.thrust_min = 5;
  limits.thrust_max = 30;
  limits.body_rate_max = 20;
  limits.radius = 0.25;
  limits.min_section_time = 0.002;
  return limits;
}

Status RealFrameProblem(const RealDepthFrame& frame, const std::string& directory,
                        DepthOptions options, const Vec3& velocity_C, PlanProblem* out) {
  options.depth_scale = frame.depth_scale;
  auto image = std::make_shared<DepthImage>();
  const Status status =
      LoadDepthImage(directory + "/" + frame.file, frame.intrinsics, options, image.get());
  if (!status.ok()) return status;
  image->ApplyOwnSpace(RealFrameVehicle().radius);  // the vehicle's centre at the focal point
  PlanProblem problem;
  problem.initial.velocity = velocity_C;
  problem.gravity = Vec3(0, 9.81, 0);
  problem.limits = RealFrameVehicle();
  DepthPlanScene depth;
  depth.image = image;
  depth.target_depth_min = frame.target_depth_min;
  depth.target_depth_max = frame.target_depth_max;
  problem.depth = depth;
  problem.sampler.duration_min = 1;
  problem.sampler.duration_max = 3;
  problem.budget.time_ms = 20;
  problem.budget.seed = 1;
  *out = std::move(problem);
  return Status::Ok();
}

}  // namespace rapidplan
