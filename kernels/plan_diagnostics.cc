#include "kernels/plan_diagnostics.h"

#include <cstdio>
#include <string>

#include "kernels/planner.h"

namespace rapidplan {
namespace {

std::string Printf(const char* format, double a = 0, double b = 0, double c = 0, double d = 0) {
  char buffer[512];
  std::snprintf(buffer, sizeof buffer, format, a, b, c, d);
  return buffer;
}

double Percent(uint64_t part, uint64_t whole) { return whole ? 100.0 * part / whole : 0.0; }

// What bounds the known free space nearest the focal point, in words.
std::string NearestBound(const DepthImage& image) {
  const DepthOptions& o = image.options();
  switch (image.known_free_bound()) {
    case DepthImage::KnownFreeBound::kNearField:
      return Printf("the near field ends at fov_free_within %g m", o.fov_free_within);
    case DepthImage::KnownFreeBound::kMaxRange:
      return Printf("max_range is %g m", o.max_range);
    case DepthImage::KnownFreeBound::kPixel: break;
  }
  const std::string at = "pixel (" + std::to_string(image.nearest_pixel_col()) + ", " +
                         std::to_string(image.nearest_pixel_row()) + ")";
  switch (image.nearest_pixel_kind()) {
    case DepthImage::PixelKind::kReading:
      return at + Printf(" reads a surface at %g m", image.OccupiedFrom(image.nearest_pixel_col(),
                                                                        image.nearest_pixel_row()));
    case DepthImage::PixelKind::kTooClose:
      return at + " reads -inf (too close to measure): occupied from the lens, outside the "
                  "vehicle's own space";
    case DepthImage::PixelKind::kNoReturn:
      return at + Printf(" has no return: unknown from %g m (no_return and min_range decide where)",
                         image.OccupiedFrom(image.nearest_pixel_col(), image.nearest_pixel_row()));
    case DepthImage::PixelKind::kFilledHole:
      return at + Printf(" is in a sensor hole filled at its rim's nearest depth, %g m",
                         image.OccupiedFrom(image.nearest_pixel_col(), image.nearest_pixel_row()));
    case DepthImage::PixelKind::kNoDetection: break;
  }
  return at + Printf(" reads +inf (nothing within range): free to %g m", o.max_range);
}

}  // namespace

const char* ToString(DiagnosticCode code) {
  switch (code) {
    case DiagnosticCode::kStartNotFree: return "START_NOT_FREE";
    case DiagnosticCode::kMostlyBeyondMaxRange: return "MOSTLY_BEYOND_MAX_RANGE";
    case DiagnosticCode::kMostlyBelowMinRange: return "MOSTLY_BELOW_MIN_RANGE";
    case DiagnosticCode::kMostlyNoReturn: return "MOSTLY_NO_RETURN";
    case DiagnosticCode::kAllInfeasible: return "ALL_INFEASIBLE";
    case DiagnosticCode::kAllOutOfBounds: return "ALL_OUT_OF_BOUNDS";
    case DiagnosticCode::kAllLeftFieldOfView: return "ALL_LEFT_FIELD_OF_VIEW";
    case DiagnosticCode::kAllCollided: return "ALL_COLLIDED";
  }
  return "UNKNOWN";
}

DepthSceneSummary SummarizeDepthScene(const DepthImage& image, double checker_radius) {
  DepthSceneSummary out;
  out.counts = image.pixel_counts();
  out.known_free_radius = image.KnownFreeRadius();
  out.start_clearance = out.known_free_radius - checker_radius;
  return out;
}

std::vector<Diagnostic> DepthSceneWarnings(const DepthImage& image, double checker_radius) {
  std::vector<Diagnostic> out;
  const DepthPixelCounts& n = image.pixel_counts();
  const DepthOptions& o = image.options();
  const double free_radius = image.KnownFreeRadius();
  if (!(free_radius > checker_radius)) {
    out.push_back({DiagnosticCode::kStartNotFree,
                   Printf("the start is not in known free space: the checker's sphere about the "
                          "focal point (radius %.3g m: the vehicle radius, the camera's offset "
                          "and a margin) reaches %.3g m past the nearest occupied or unknown "
                          "space, %.3g m away, where ",
                          checker_radius, checker_radius - free_radius, free_radius) +
                       NearestBound(image) + "; no trajectory can be FREE"});
  }
  if (n.readings > 0 && 2 * n.readings_beyond_max_range > n.readings) {
    out.push_back({DiagnosticCode::kMostlyBeyondMaxRange,
                   Printf("%.1f %% of the readings lie beyond max_range (%g m): is depth_scale "
                          "(%g m per unit) right? (a frame in units of 1/5000 m needs 0.0002)",
                          Percent(n.readings_beyond_max_range, n.readings), o.max_range,
                          o.depth_scale)});
  }
  if (n.readings > 0 && 2 * n.readings_below_min_range > n.readings) {
    out.push_back({DiagnosticCode::kMostlyBelowMinRange,
                   Printf("%.1f %% of the readings lie nearer than min_range (%g m): is "
                          "depth_scale (%g m per unit) right?",
                          Percent(n.readings_below_min_range, n.readings), o.min_range,
                          o.depth_scale)});
  }
  const uint64_t unknown = n.no_return - n.holes_filled;
  if (2 * unknown > n.pixels) {
    out.push_back({DiagnosticCode::kMostlyNoReturn,
                   Printf("%.1f %% of the pixels have no return (%.1f %% filled as sensor holes); "
                          "the rest is unknown beyond the no_return rule's depth",
                          Percent(n.no_return, n.pixels), Percent(n.holes_filled, n.pixels))});
  }
  return out;
}

void AppendNoPlanReasons(const PlanStats& s, std::vector<Diagnostic>* out) {
  if (s.collision_free > 0 || s.candidates == 0) return;
  const uint64_t checked = s.colliding + s.collision_undecided;
  const uint64_t feasible_drawn = s.candidates - s.rejected_by_cost;
  if (checked == 0 && s.out_of_bounds == 0 && s.infeasible + s.feasibility_undecided > 0 &&
      s.infeasible + s.feasibility_undecided == feasible_drawn) {
    out->push_back({DiagnosticCode::kAllInfeasible,
                    Printf("all %.0f candidates break the thrust or body-rate limits (%.0f "
                           "infeasible, %.0f undecided): the limits, the durations or the "
                           "initial state ask too much",
                           double(s.candidates), double(s.infeasible),
                           double(s.feasibility_undecided))});
    return;
  }
  if (checked == 0 && s.out_of_bounds > 0) {
    out->push_back({DiagnosticCode::kAllOutOfBounds,
                    Printf("every feasible candidate (%.0f) leaves the room bounds",
                           double(s.out_of_bounds))});
    return;
  }
  if (s.colliding == 0) return;
  if (2 * s.colliding_left_field_of_view > s.colliding) {
    out->push_back({DiagnosticCode::kAllLeftFieldOfView,
                    Printf("no checked candidate is free, and %.0f of the %.0f collisions are "
                           "where the path leaves the camera's field of view (with the vehicle's "
                           "radius) beyond the near field: aim the candidates (initial state, "
                           "sampler, cost) into the image",
                           double(s.colliding_left_field_of_view), double(s.colliding))});
    return;
  }
  std::string message = Printf("every checked candidate collides or is undecided (%.0f collide, "
                               "%.0f undecided)",
                               double(s.colliding), double(s.collision_undecided));
  const uint64_t by_cause = s.colliding_left_field_of_view + s.colliding_occupied +
                            s.colliding_no_pyramid + s.colliding_refused;
  if (by_cause > 0) {
    message += Printf("; of the collisions %.0f met occupied or unknown space, %.0f left the "
                      "field of view, %.0f had no pyramid to hold them, %.0f hit the pyramid "
                      "cap or time budget",
                      double(s.colliding_occupied), double(s.colliding_left_field_of_view),
                      double(s.colliding_no_pyramid), double(s.colliding_refused));
  }
  out->push_back({DiagnosticCode::kAllCollided, message});
}

}  // namespace rapidplan
