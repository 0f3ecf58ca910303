// Diagnostics a caller can act on: why a plan found nothing, and what looks wrong with a depth
// image or a start, as codes with human messages. Computed by the kernels (Plan fills
// PlanResult::diagnostics; CheckTrajectories' callers use DepthSceneWarnings) so that every
// front end reports the same findings in the same words.
//
// Warnings about a depth scene (DepthSceneWarnings), whatever the plan found:
//   kStartNotFree         the checker's sphere about the focal point at t = 0 is not inside the
//                         known free space (KnownFreeRadius <= its radius): nothing can be FREE;
//   kMostlyBeyondMaxRange more than half of the readings lie beyond max_range (a wrong
//                         depth_scale, e.g. 0.001 on a frame in units of 1/5000 m);
//   kMostlyBelowMinRange  more than half of the readings lie nearer than min_range;
//   kMostlyNoReturn       more than half of the pixels have no return and are not filled holes.
// Why nothing was found (AppendNoPlanReasons, only when the plan found nothing):
//   kAllInfeasible        no candidate met the thrust and body-rate limits;
//   kAllOutOfBounds       every feasible candidate left the room (convex scenes);
//   kAllLeftFieldOfView   no check was FREE and most collisions were where the path (with the
//                         vehicle's radius) left the field of view beyond the near field;
//   kAllCollided          every collision check failed (the counts by cause in the message).
//
// Example:
//   PlanResult r = Plan(problem);
//   for (const Diagnostic& d : r.diagnostics) log(ToString(d.code), d.message);
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "kernels/depth_image.h"

namespace rapidplan {

struct PlanStats;

enum class DiagnosticCode {
  kStartNotFree,
  kMostlyBeyondMaxRange,
  kMostlyBelowMinRange,
  kMostlyNoReturn,
  kAllInfeasible,
  kAllOutOfBounds,
  kAllLeftFieldOfView,
  kAllCollided,
};

// "START_NOT_FREE", "MOSTLY_BEYOND_MAX_RANGE", ...: the wire enum's names without its prefix.
const char* ToString(DiagnosticCode code);

struct Diagnostic {
  DiagnosticCode code;
  std::string message;
};

// A depth scene's pixels and the room its start has, as replies report them.
struct DepthSceneSummary {
  DepthPixelCounts counts;
  double known_free_radius = 0;  // DepthImage::KnownFreeRadius()
  double start_clearance = 0;    // known_free_radius - checker radius; <= 0: not free
};
DepthSceneSummary SummarizeDepthScene(const DepthImage& image, double checker_radius);

// Warnings about `image` for a checker sphere of `checker_radius` (the vehicle radius enlarged by
// the camera's offset, plus the checker's margin) about the focal point.
std::vector<Diagnostic> DepthSceneWarnings(const DepthImage& image, double checker_radius);

// Appends why a search with these statistics found nothing (nothing when some candidate was
// collision-free or none was drawn).
void AppendNoPlanReasons(const PlanStats& stats, std::vector<Diagnostic>* out);

}  // namespace rapidplan
