// Google Benchmark micro-benchmarks of the scalar kernels, per candidate:
// trajectory generation, input feasibility, the random-sphere check, the five-prism check.
// Inputs are drawn up front from the papers' distributions so the timed loop does only the kernel.
// Then 1 vs 2 threads for the two calls a server gives a team (BM_*Team/threads): a Check of 20,000
// five-prism trajectories and a 200,000-candidate convex Plan. Run them with OMP_WAIT_POLICY=passive,
// as the server does (server/main.cc).
#include <vector>

#include <benchmark/benchmark.h>

#include "kernels/check_trajectories.h"
#include "kernels/convex_obstacle.h"
#include "kernels/feasibility.h"
#include "kernels/obstacle_index.h"
#include "kernels/planner.h"
#include "kernels/polynomial_roots.h"
#include "kernels/random.h"
#include "scenes/depth_io.h"
#include "scenes/scenarios.h"

namespace rapidplan {
namespace {

constexpr int kInputs = 4096;

struct RandomSphereCase {
  Trajectory traj;
  ConvexObstacle sphere;
};

// Table 5.1's distribution, keeping input-feasible trajectories only (as the paper does).
std::vector<RandomSphereCase> RandomSphereCases() {
  Random rng(1);
  std::vector<RandomSphereCase> cases;
  while (cases.size() < kInputs) {
    const Trajectory traj = DrawRandomSphereTrajectory(rng);
    const ConvexObstacle sphere = DrawRandomSphereObstacle(rng);
    if (CheckInputFeasibility(traj, Vec3(0, 0, -9.81), VehicleLimits{}) == Feasibility::kFeasible) {
      cases.push_back({traj, sphere});
    }
  }
  return cases;
}

std::vector<Trajectory> StoppingCandidates() {
  Random rng(2);
  std::vector<Trajectory> out;
  PlanProblem problem;
  while (out.size() < kInputs) {
    DrawScenarioProblem("stopping-prisms", rng, &problem);
    for (int i = 0; i < 100 && out.size() < kInputs; ++i) {
      out.push_back(DrawCandidate(problem.initial, problem.sampler, rng));
    }
  }
  return out;
}

void BM_GenerateTrajectory(benchmark::State& state) {
  Random rng(3);
  std::vector<EndState> ends(kInputs);
  std::vector<double> durations(kInputs);
  for (int i = 0; i < kInputs; ++i) {
    ends[i].position = UniformIn(rng, -4, 4);
    ends[i].velocity = UniformIn(rng, -4, 4);
    ends[i].acceleration = UniformIn(rng, -4, 4);
    durations[i] = rng.Uniform(0.2, 4);
  }
  const VehicleState start{Vec3::Zero(), Vec3(1, 2, 3), Vec3(-1, 0, 1)};
  int i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(MinJerkTrajectory(start, ends[i], durations[i]));
    i = (i + 1) & (kInputs - 1);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_GenerateTrajectory);

void BM_InputFeasibility(benchmark::State& state) {
  const std::vector<Trajectory> trajs = StoppingCandidates();
  const VehicleLimits limits;
  int i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(CheckInputFeasibility(trajs[i], Vec3(0, 0, -9.81), limits));
    i = (i + 1) & (kInputs - 1);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_InputFeasibility);

void BM_RandomSphereCheck(benchmark::State& state) {
  const std::vector<RandomSphereCase> cases = RandomSphereCases();
  int i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(CheckCollision(cases[i].traj, cases[i].sphere, 0.0, 0.002));
    i = (i + 1) & (kInputs - 1);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_RandomSphereCheck);

void BM_FivePrismCheck(benchmark::State& state) {
  const std::vector<Trajectory> trajs = StoppingCandidates();
  const ConvexScene scene = StoppingPrismsScene();
  int i = 0;
  for (auto _ : state) {
    // Algorithm 1 on every obstacle (the scene check itself skips the ones its broad-phase
    // test shows untouched; that is BM_FivePrismCheckSceneTest).
    CollisionLabel label = CollisionLabel::kFree;
    for (const ConvexObstacle& obstacle : scene.obstacles) {
      label = CheckCollision(trajs[i], obstacle, 0.0, 0.002);
      if (label == CollisionLabel::kCollides) break;
    }
    benchmark::DoNotOptimize(label);
    i = (i + 1) & (kInputs - 1);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_FivePrismCheck);

// CheckCollision(traj, scene): the broad-phase test against each obstacle, then Algorithm 1 on
// the touched ones.
void BM_FivePrismCheckSceneTest(benchmark::State& state) {
  const std::vector<Trajectory> trajs = StoppingCandidates();
  const ConvexScene scene = StoppingPrismsScene();
  int i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(CheckCollision(trajs[i], scene, 0.0, 0.002));
    i = (i + 1) & (kInputs - 1);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_FivePrismCheckSceneTest);

// The same checks through the broad phase (kernels/obstacle_index.h), to choose the scene size
// above which the planner uses it.
void BM_FivePrismCheckBroadPhase(benchmark::State& state) {
  const std::vector<Trajectory> trajs = StoppingCandidates();
  const ConvexScene scene = StoppingPrismsScene();
  ObstacleIndex index(scene, 0.0);
  int i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(index.Check(trajs[i], 0.002));
    i = (i + 1) & (kInputs - 1);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_FivePrismCheckBroadPhase);

void BM_QuarticRoots(benchmark::State& state) {
  Random rng(4);
  std::vector<double> coefficients(5 * kInputs);
  for (double& c : coefficients) c = rng.Uniform(-10, 10);
  int i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(RealRootsInInterval(&coefficients[5 * i], 4, 0, 2));
    i = (i + 1) & (kInputs - 1);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_QuarticRoots);

// Batch labelling (Check's kernel, fast checker only) of 20,000 stopping-prism candidates by a
// team of state.range(0) threads.
void BM_FivePrismCheckTeam(benchmark::State& state) {
  CheckProblem problem;
  problem.scene = StoppingPrismsScene();
  problem.limits.radius = 0.0;
  problem.limits.min_section_time = 0.002;
  Random rng(5);
  PlanProblem plan;
  while (problem.trajectories.size() < 20000) {
    DrawScenarioProblem("stopping-prisms", rng, &plan);
    for (int i = 0; i < 100; ++i) {
      problem.trajectories.push_back(DrawCandidate(plan.initial, plan.sampler, rng));
    }
  }
  problem.threads = static_cast<int>(state.range(0));
  std::vector<TrajectoryCheck> results;
  for (auto _ : state) {
    benchmark::DoNotOptimize(CheckTrajectories(problem, &results).ok());
  }
  state.SetItemsProcessed(state.iterations() * problem.trajectories.size());
}
BENCHMARK(BM_FivePrismCheckTeam)->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

// A large-budget convex Plan (stopping prisms, 200,000 candidates, fixed seed) on a team of
// state.range(0) threads: the same result on each (tests/kernels/batch_planner_test.cc).
void BM_StoppingPlanTeam(benchmark::State& state) {
  Random rng(6);
  PlanProblem problem;
  DrawScenarioProblem("stopping-prisms", rng, &problem);
  problem.budget.time_ms = 0;
  problem.budget.max_candidates = 200000;
  problem.budget.seed = 6;
  problem.threads = static_cast<int>(state.range(0));
  PlanStats stats;
  for (auto _ : state) stats = Plan(problem).stats;
  state.SetItemsProcessed(state.iterations() * problem.budget.max_candidates);
  // The team's cost: candidates that got past the cost test (a thread prunes with the best found
  // before the round and its own, not the others').
  state.counters["past_cost"] = static_cast<double>(stats.candidates - stats.rejected_by_cost);
}
BENCHMARK(BM_StoppingPlanTeam)->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

// Interpreting a real frame (the TUM RGB-D desk, 640x480, 19 % no-return pixels): what a depth
// request costs before its planning budget starts. Arg 1: the hole rule on (the default); 0: off.
// Run from the repository's root (it reads scenes/examples/real/tum-desk-depth.png).
void BM_DepthImageFromRealFrame(benchmark::State& state) {
  DepthPixels16 png;
  if (!ReadDepthPng("scenes/examples/real/tum-desk-depth.png", &png).ok()) {
    state.SkipWithError("run from the repository's root: scenes/examples/real/ not found");
    return;
  }
  const CameraIntrinsics kinect{640, 480, 525, 525, 319.5, 239.5};
  DepthOptions options;
  options.depth_scale = 0.0002;
  if (state.range(0) == 0) options.hole_fill = DepthOptions::HoleFill::kNone;
  DepthImage image;
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        DepthImage::FromUint16(kinect, png.values.data(), png.values.size(), options, &image).ok());
  }
}
BENCHMARK(BM_DepthImageFromRealFrame)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace rapidplan

BENCHMARK_MAIN();
