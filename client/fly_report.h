// Reports of `rapidplan-client fly` (docs/flight.md, "Report").
//
// JSON (FlyReportToJson), one object: the summary over flights at the top level (`flights` the
// number of flights, `collisions`, `goal_reached_fraction`, `stage_success_fraction` pooled over
// every stage of every flight, `top_speed_mps`, `mean_speed_mps` = total distance / total time,
// latency percentiles over every stage, candidates and pyramids per stage and per successful
// stage, fallbacks, `min_clearance_m`, the diagnostics and the colliding candidates by cause), the
// settings, and `flight_rows`: one object per flight with the same quantities for that flight.
//
// HTML (FlyReportToHtml): self-contained, no script. Sections, each chart an <svg> with the id in
// brackets:
//  - summary and per-flight tables, the failures by cause;
//  - [top-view] and [side-view]: every flight's path over flight 0's world (paths coloured by
//    speed as <polyline class="path">, collisions as red crosses, fallback stages as orange
//    dots, the start and the goal region); [top-view-K] flight K over its own world, K < 3;
//  - [speed-over-time]: every flight's speed (m/s) against simulated time;
//  - [stage-success-over-time]: the share of stages with a collision-free trajectory per second
//    of simulated time, over all flights;
//  - [depth-frame-K]: a few of flight 0's depth frames (near bright, no return black) with the
//    trajectory planned on that frame drawn on it (<polyline class="trajectory">).
#pragma once

#include <string>

#include "client/fly.h"

namespace rapidplan {

std::string FlyReportToJson(const FlyReport& report);
std::string FlyReportToHtml(const FlyReport& report);
// A few lines for the terminal.
std::string FlySummaryText(const FlyReport& report);

}  // namespace rapidplan
