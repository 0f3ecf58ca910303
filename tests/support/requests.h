// Requests drawn from the built-in scenarios, for the end-to-end tests and the soak's hostile
// client (no GoogleTest here):
//   v1::PlanRequest request;
//   if (!testing::DrawScenarioRequest("stopping-prisms", 7, &request)) ...
#pragma once

#include <cstdint>

#include "kernels/planner.h"
#include "kernels/random.h"
#include "rapidplan/v1/planner.pb.h"
#include "scenes/scenarios.h"
#include "server/wire.h"

namespace rapidplan::testing {

// The scenario's problem drawn from `seed` (stopping-prisms: 100 candidates) as a Plan request;
// false for an unknown scenario.
inline bool DrawScenarioRequest(const char* scenario, uint64_t seed, v1::PlanRequest* request) {
  Random rng(seed);
  PlanProblem problem;
  if (!DrawScenarioProblem(scenario, rng, &problem)) return false;
  PlanProblemToProto(problem, request);
  return true;
}

// A Check request of `count` candidates of the scenario's problem drawn from `seed`, labelled by
// the ground truth when `ground_truth`; empty (no items) for an unknown scenario.
inline v1::CheckRequest DrawCheckRequest(const char* scenario, uint64_t seed, int count,
                                         bool ground_truth) {
  Random rng(seed);
  PlanProblem problem;
  v1::CheckRequest request;
  if (!DrawScenarioProblem(scenario, rng, &problem)) return request;
  v1::PlanRequest plan;
  PlanProblemToProto(problem, &plan);
  *request.mutable_gravity() = plan.gravity();
  *request.mutable_limits() = plan.limits();
  *request.mutable_convex() = plan.convex();
  request.set_ground_truth(ground_truth);
  for (int i = 0; i < count; ++i) {
    *request.add_items()->mutable_explicit_() =
        TrajectoryToProto(DrawCandidate(problem.initial, problem.sampler, rng));
  }
  return request;
}

}  // namespace rapidplan::testing
