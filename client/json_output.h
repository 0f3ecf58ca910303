// The client's machine-readable outputs: `plan --json` and `loadtest --report-json`. Kept apart
// from the commands so that the JSON library is compiled in this one file.
//
// Vectors are arrays [x, y, z]; times in milliseconds carry `_ms`, in seconds `_s`.
#pragma once

#include <string>

#include "client/loadtest.h"
#include "client/plan_command.h"
#include "rapidplan/v1/planner.pb.h"

namespace rapidplan {

// A diagnostic code as the client prints it: the wire name without "DIAGNOSTIC_"
// (e.g. "START_NOT_FREE"), the same word the kernels use.
std::string DiagnosticName(v1::DiagnosticCode code);

// One object on one line: found, cost, duration, trajectory (initial state, alpha, beta, gamma), end_state,
// stats, samples, and the request's seed and budget, so the query can be repeated.
std::string PlanResponseToJson(const PlanOptions& options, const v1::PlanResponse& response);

// One object, indented: count, total_s, rps, status_codes, errors, latency_ms, planner, settings.
std::string LoadtestReportToJson(const LoadtestReport& report);

}  // namespace rapidplan
