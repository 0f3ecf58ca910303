// `loadtest --scenario-file SPEC.json`: a load-test scenario from files instead of a built-in one:
// a convex scene JSON file (scenes/README.md) or a folder (or list) of depth images, plus the
// distribution the initial states are drawn from. The format is documented in docs/client.md
// ("Scenario files"). Paths in the spec are relative to the spec file's folder.
//
//   {
//     "name": "room-random-starts",
//     "scene": "room.json",                       // or "depth": {...} below
//     "state": {"position": {"min": [-1, -1, 1], "max": [1, 1, 1.5]},
//               "velocity": [1, 0, 0],            // a fixed vector, or {"min": .., "max": ..}
//               "acceleration": [0, 0, 0]},
//     "gravity": [0, 0, -9.81],
//     "limits": {"thrust_min": 5, "thrust_max": 30, "body_rate_max": 20, "radius": 0.1,
//                "min_section_time": 0.002},
//     "sampler": {"end_min": [-2, -2, 0.5], "end_max": [2, 2, 2], "duration": [0.5, 2],
//                 "end": "at-rest"},
//     "budget": {"time_ms": 0, "max_candidates": 100}
//   }
//   depth: {"images": "frames/" (every *.png / *.rpdepth in it, by name) or ["a.png", ...],
//           "intrinsics": [W, H, fx, fy, cx, cy], "depth_scale": 0.001, "min_range": 0.1,
//           "max_range": 10, "fov_free_within": 1,
//           "no_return": "unknown-beyond-near-field" | "unknown" | "free-to-max-range",
//           "hole_fill": "nearest-rim" | "none", "max_hole_width": 32,
//           "target_depth": [1.5, 3]}   ("no_return_free": true is "free-to-max-range")
// The client interprets the images with these rules (kernels/depth_image.h) and sends each as
// the float image of where its occupied space starts, the same known free space.
// Request i uses image i mod N (sorted by file name); its state is then in that camera's frame C.
// Every field but the scene has the defaults shown (the built-in scenarios' vehicle; sampler box:
// the scene's bounds or [-2.5, 2.5]^3; state: at rest at the origin). Unknown keys are errors.
//
// Example:
//   ScenarioSpec spec;
//   std::string error = LoadScenarioSpec("specs/room.json", &spec);
//   if (error.empty()) { Random rng(seed); PlanProblem p; DrawSpecProblem(spec, rng, &p); }
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "kernels/planner.h"
#include "kernels/random.h"

namespace rapidplan {

struct StateRange {
  Vec3 min = Vec3::Zero(), max = Vec3::Zero();  // equal for a fixed vector
};

struct ScenarioSpec {
  std::string name;
  std::string path;  // the spec file
  ConvexScene scene;
  std::vector<std::shared_ptr<const DepthImage>> images;  // depth scenarios (non-empty)
  std::vector<std::string> image_paths;
  double target_depth_min = 1.5, target_depth_max = 3.0;
  StateRange position, velocity, acceleration;
  Vec3 gravity = Vec3(0, 0, -9.81);
  VehicleLimits limits;
  CandidateSampler sampler;
  PlanBudget budget{0.0, 100, 0};
};

// Reads and checks the spec; returns "" or a message naming the file and the field, e.g.
// "spec.json: limits.thrust_max must exceed limits.thrust_min".
std::string LoadScenarioSpec(const std::string& path, ScenarioSpec* spec);

// Draws request `index`'s problem (the image is index mod N).
void DrawSpecProblem(const ScenarioSpec& spec, uint64_t index, Random& rng, PlanProblem* problem);

}  // namespace rapidplan
