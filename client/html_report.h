// `loadtest --report-html FILE`: one self-contained HTML file, charts as inline SVG drawn here, no
// script at all (it opens offline in any browser).
//
// Sections (each chart is an <svg> with the id in brackets):
//  - the summary table: settings, count, rate, latency percentiles, status codes, per-target
//    counts, planner statistics, verification counts;
//  - latency histogram [latency-histogram]: the log-bucketed histogram regrouped into ~40 bars of
//    equal width on a logarithmic latency axis; bar height = requests in that latency range;
//  - latency over time [latency-over-time]: p50 (blue) and p99 (red) of the requests that
//    completed in each time window, max as grey dots;
//  - throughput over time [throughput-over-time]: answers per second in each window (blue), errors
//    per second (red), and for open loop the schedule's target rate (dashed);
//  - candidates evaluated [candidates-distribution]: per OK response, bars on a log axis;
//  - schedule steps table (open loop step / line);
//  - depth scenarios: up to three depth images [depth-example-K] (near = bright, far = dark, as an
//    inline PNG data URI) with the returned trajectory's focal point projected onto the image
//    (green start, red end).
//
// Example:
//   std::ofstream("report.html") << LoadtestReportToHtml(report);
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "client/loadtest.h"

namespace rapidplan {

std::string LoadtestReportToHtml(const LoadtestReport& report);

// An 8-bit grayscale PNG (width x height, row-major) as a file's bytes; "" on failure.
std::string EncodeGray8Png(int width, int height, const std::vector<uint8_t>& pixels);
// The same for 8-bit RGB, three bytes a pixel.
std::string EncodeRgb8Png(int width, int height, const std::vector<uint8_t>& pixels);

std::string Base64(const std::string& bytes);
// `text` with &, <, > and " as HTML entities (for text and attribute values).
std::string HtmlEscape(const std::string& text);

}  // namespace rapidplan
