// rapidplan-bench-batch: the batched SIMD kernels against the scalar ones, in one run, and their
// scaling from 1 to N threads.
//
// For each kernel (generation, cost, input feasibility, the random-sphere check, the five-prism
// check, the depth-image check at 160x120 (Table 6.1's checking phase with near-cut and with
// whole pyramids, and its first pass with the inflations), and the planner's candidates evaluated
// in 1 / 5 / 10 / 30 ms at 640x480) it prints and writes scalar_ns_per_candidate, batched_ns_per_candidate, their
// ratio, the SIMD target, the fallback fraction and the thread scaling. Scalar and batched are
// timed alternately in slices (a shared machine's noise hits both), and the median of the
// repetitions is reported. Kernels that are not batched report batched = scalar.
//
//   rapidplan-bench-batch [--json FILE] [--seconds S] [--threads N]
//                         [--verify-cases N [--verify-target NAME] [--verify-only]]
//
// --seconds bounds the timing (default 30; the planner rows take what is left), --threads the
// scaling run (default: the hardware threads). --verify-cases first compares batched and scalar
// labels (and generation / cost bitwise) on N random cases per checker (feasibility, random
// sphere, five prisms, the depth image at 160x120), on every SIMD target this
// machine has, each forced in turn, Highway's portable scalar fallback (SCALAR or EMU128)
// included; the scalar answers are computed once per case. --verify-target NAME (e.g. AVX2) verifies that target
// only; --verify-only stops after the verification, with exit code 1 on any mismatch.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "kernels/batch/batch_kernels.h"
#include "kernels/convex_obstacle.h"
#include "kernels/feasibility.h"
#include "kernels/obstacle_index.h"
#include "kernels/planner.h"
#include "kernels/pyramid.h"
#include "kernels/random.h"
#include "scenes/scenarios.h"

namespace rapidplan {
namespace {

using json = nlohmann::ordered_json;
using Clock = std::chrono::steady_clock;

constexpr int kInputs = 4096;  // per kernel; a multiple of kBatchBlock
constexpr int kBlocks = kInputs / kBatchBlock;
constexpr int kRepetitions = 5;

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

// Runs `pass` (which processes some candidates and returns how many) until `seconds` passed;
// returns ns per candidate.
double NsPerCandidate(const std::function<uint64_t()>& pass, double seconds) {
  const Clock::time_point start = Clock::now();
  uint64_t done = 0;
  double elapsed = 0;
  do {
    done += pass();
    elapsed = Seconds(Clock::now() - start);
  } while (elapsed < seconds);
  return 1e9 * elapsed / double(done);
}

// The same over `threads` threads at once, each running its own pass: ns per candidate of the
// combined throughput.
double NsPerCandidateThreads(const std::function<uint64_t()>& pass, double seconds, int threads) {
  std::atomic<uint64_t> done{0};
  const Clock::time_point start = Clock::now();
  std::vector<std::thread> workers;
  for (int t = 0; t < threads; ++t) {
    workers.emplace_back([&] {
      uint64_t mine = 0;
      do {
        mine += pass();
      } while (Seconds(Clock::now() - start) < seconds);
      done += mine;
    });
  }
  for (std::thread& w : workers) w.join();
  return 1e9 * Seconds(Clock::now() - start) / double(done.load());
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

struct Row {
  std::string kernel;
  bool batched = true;
  double scalar_ns = 0, batched_ns = 0, ratio = 0;
  double fallback_fraction = 0;
  double scalar_ns_n = 0, batched_ns_n = 0;  // with N threads
  std::string note;
};

volatile double g_sink = 0;  // keeps results alive

// Times scalar and batched passes alternately, then the thread scaling of both.
Row Compare(const std::string& kernel, const std::function<uint64_t()>& scalar,
            const std::function<uint64_t()>& batched, double seconds, int threads) {
  Row row;
  row.kernel = kernel;
  const double slice = seconds / (2 * kRepetitions + 4);
  std::vector<double> s, b, r;
  for (int k = 0; k < kRepetitions; ++k) {
    s.push_back(NsPerCandidate(scalar, slice));
    b.push_back(NsPerCandidate(batched, slice));
    r.push_back(s.back() / b.back());
  }
  row.scalar_ns = Median(s);
  row.batched_ns = Median(b);
  row.ratio = Median(r);
  row.scalar_ns_n = NsPerCandidateThreads(scalar, 2 * slice, threads);
  row.batched_ns_n = NsPerCandidateThreads(batched, 2 * slice, threads);
  return row;
}

// ------------------------------------------------------------------ inputs

struct GenerationInputs {
  VehicleState start{Vec3::Zero(), Vec3(1, 2, 3), Vec3(-1, 0, 1)};
  std::vector<EndState> ends;
  std::vector<double> durations;
  std::vector<EndBlock> blocks;
};

GenerationInputs MakeGenerationInputs() {
  GenerationInputs in;
  Random rng(3);
  in.ends.resize(kInputs);
  in.durations.resize(kInputs);
  in.blocks.resize(kBlocks);
  for (int i = 0; i < kInputs; ++i) {
    in.ends[i].position = UniformIn(rng, -4, 4);
    in.ends[i].velocity = UniformIn(rng, -4, 4);
    in.ends[i].acceleration = UniformIn(rng, -4, 4);
    in.durations[i] = rng.Uniform(0.2, 4);
    EndBlock& b = in.blocks[i / kBatchBlock];
    b.count = kBatchBlock;
    b.Set(i % kBatchBlock, in.ends[i], in.durations[i]);
  }
  return in;
}

std::vector<Trajectory> StoppingCandidates(uint64_t seed, int count) {
  Random rng(seed);
  std::vector<Trajectory> out;
  PlanProblem problem;
  while (static_cast<int>(out.size()) < count) {
    DrawScenarioProblem("stopping-prisms", rng, &problem);
    for (int i = 0; i < 100 && static_cast<int>(out.size()) < count; ++i) {
      out.push_back(DrawCandidate(problem.initial, problem.sampler, rng));
    }
  }
  return out;
}

// Table 5.1's distribution, input-feasible trajectories only (as the paper and the micro
// benchmark do); one sphere per block of kBatchBlock trajectories (the batched kernel checks a
// block against one obstacle, as the planner does), the scalar kernel checks the same pairs.
void RandomSphereCases(uint64_t seed, int count, std::vector<Trajectory>* trajs,
                       std::vector<ConvexObstacle>* spheres) {
  Random rng(seed);
  while (static_cast<int>(trajs->size()) < count) {
    const Trajectory traj = DrawRandomSphereTrajectory(rng);
    if (trajs->size() % kBatchBlock == 0) spheres->push_back(DrawRandomSphereObstacle(rng));
    if (CheckInputFeasibility(traj, Vec3(0, 0, -9.81), VehicleLimits{}) == Feasibility::kFeasible) {
      trajs->push_back(traj);
    }
  }
}

std::vector<TrajectoryBlock> Blocks(const std::vector<Trajectory>& trajs) {
  std::vector<TrajectoryBlock> blocks(trajs.size() / kBatchBlock);
  for (size_t b = 0; b < blocks.size(); ++b) blocks[b].Assign(&trajs[b * kBatchBlock], kBatchBlock);
  return blocks;
}

// ------------------------------------------------------------------ verification

// Per SIMD target: cases compared and mismatches per checker, and the fallback counters.
constexpr int kVerifiedCheckers = 5;
struct TargetTally {
  uint64_t checked[kVerifiedCheckers] = {}, mismatches[kVerifiedCheckers] = {};
  uint64_t depth_scenes = 0, depth_scene_mismatches = 0;  // pyramids and counters compared
  BatchCounters counters;
};

// The depth-image check (Algorithm 2) in a verification round: section 6.4 scenes at 160x120 with
// the planner's options, except that the pyramids are capped by count instead of by the clock (so
// that both sides build the same ones); each scene's trajectories are checked twice, inflating
// (the first pass) and then with the pyramids frozen (Table 6.1's checking phase). The scenes of a
// round alternate near-cut and whole pyramids.
constexpr int kDepthVerifyScenes = 2;
constexpr int kDepthVerifyTrajectories = kInputs / (2 * kDepthVerifyScenes);  // 2 checks each
constexpr size_t kDepthVerifyPyramids = 200;
// Section 6.4's trajectories for a depth scene as the planner checks them: s_C from the camera's
// origin to rest at a pixel drawn uniformly, deprojected to a depth drawn from the scene's range,
// durations from the sampler.
std::vector<Trajectory> DepthSceneTrajectories(const PlanProblem& problem, int count, Random& rng) {
  const DepthPlanScene& depth = *problem.depth;
  const DepthImage& image = *depth.image;
  VehicleState start = problem.initial;
  start.position.setZero();
  std::vector<Trajectory> trajs;
  for (int i = 0; i < count; ++i) {
    const double u = rng.Uniform(-0.5, image.width() - 0.5);
    const double v = rng.Uniform(-0.5, image.height() - 0.5);
    const double z = rng.Uniform(depth.target_depth_min, depth.target_depth_max);
    const double duration = rng.Uniform(problem.sampler.duration_min, problem.sampler.duration_max);
    trajs.push_back(MinJerkTrajectory(start, EndState::AtRest(image.Deproject(u, v, z)), duration));
  }
  return trajs;
}

// The planner's pyramid options for a depth scene.
PyramidChecker::Options DepthSceneOptions(const PlanProblem& problem) {
  return PyramidOptionsFor(*problem.depth, FocalPointRadius(problem.initial, problem.limits.radius),
                           problem.limits.min_section_time);
}

// One checker's walk through a scene: its labels (first pass, then checking phase), the pyramids
// it built and its counters (all but the inflations' wall-clock time).
struct DepthWalk {
  std::vector<CollisionLabel> labels;
  std::vector<Pyramid> pyramids;
  PyramidChecker::Stats stats;
};
struct DepthVerifyScene {
  PlanProblem problem;
  std::vector<Trajectory> trajs;
  PyramidChecker::Options options;
  DepthWalk scalar;  // the scalar scan's
};

DepthWalk CheckDepthScene(const DepthVerifyScene& scene, bool batched) {
  PyramidChecker::Options options = scene.options;
  options.batched_scan = batched;
  PyramidChecker checker(*scene.problem.depth->image, options);
  DepthWalk walk;
  for (const Trajectory& t : scene.trajs) walk.labels.push_back(checker.Check(t));
  checker.StopInflating();
  for (const Trajectory& t : scene.trajs) walk.labels.push_back(checker.Check(t));
  walk.pyramids = checker.pyramids();
  walk.stats = checker.stats();
  return walk;
}

// The same pyramids, bit for bit, and the same counters.
bool SameWalk(const DepthWalk& a, const DepthWalk& b) {
  if (a.pyramids.size() != b.pyramids.size()) return false;
  for (size_t i = 0; i < a.pyramids.size(); ++i) {
    const Pyramid &p = a.pyramids[i], &q = b.pyramids[i];
    for (int f = 0; f < 4; ++f) {
      if (p.normal[f] != q.normal[f]) return false;
    }
    if (std::memcmp(&p.depth, &q.depth, sizeof p.depth) != 0 || std::memcmp(&p.near, &q.near, sizeof p.near) != 0 ||
        p.u_min != q.u_min || p.u_max != q.u_max || p.v_min != q.v_min || p.v_max != q.v_max ||
        p.col_min != q.col_min || p.col_max != q.col_max || p.row_min != q.row_min ||
        p.row_max != q.row_max) {
      return false;
    }
  }
  const PyramidChecker::Stats &s = a.stats, &t = b.stats;
  return s.checks == t.checks && s.sections == t.sections && s.pyramids_built == t.pyramids_built &&
         s.inflations_failed == t.inflations_failed && s.inflations_refused == t.inflations_refused &&
         s.inflations_interrupted == t.inflations_interrupted && s.strip_queries == t.strip_queries &&
         s.failure_cache_hits == t.failure_cache_hits && s.near_ball_sections == t.near_ball_sections &&
         s.near_cut_pyramids == t.near_cut_pyramids && s.end_points_first == t.end_points_first &&
         std::equal(std::begin(s.collides_by), std::end(s.collides_by), std::begin(t.collides_by));
}

// One round's cases and their scalar answers, computed once and compared with every target.
struct VerifyRound {
  VehicleState start;
  std::vector<EndBlock> ends;
  std::vector<Trajectory> generated;  // MinJerkTrajectory, per candidate
  std::vector<double> costs;
  std::vector<TrajectoryBlock> stopping, sphere;
  std::vector<ConvexObstacle> spheres;  // one per sphere block
  std::vector<Feasibility> feasibility;
  std::vector<CollisionLabel> prism_labels, sphere_labels;
  std::vector<DepthVerifyScene> depth;
};

VerifyRound MakeVerifyRound(uint64_t r, const ConvexScene& prisms, const Vec3& g,
                            const VehicleLimits& limits) {
  VerifyRound round;
  Random rng(1000 + r);
  round.start = VehicleState{UniformIn(rng, -4, 4), UniformIn(rng, -4, 4), UniformIn(rng, -4, 4)};
  round.ends.resize(kBlocks);
  for (int b = 0; b < kBlocks; ++b) {
    // Every combination of free end position / velocity / acceleration, block by block.
    EndState flags;
    flags.free_position.setConstant(b & 4);
    flags.free_velocity.setConstant(b & 2);
    flags.free_acceleration.setConstant(b & 1);
    EndBlock& ends = round.ends[b];
    ends.count = kBatchBlock;
    ends.SetFlags(flags);
    for (int i = 0; i < kBatchBlock; ++i) {
      EndState e = flags;
      e.position = UniformIn(rng, -4, 4);
      e.velocity = UniformIn(rng, -4, 4);
      e.acceleration = UniformIn(rng, -4, 4);
      ends.Set(i, e, rng.Uniform(0.05, 5));
      round.generated.push_back(MinJerkTrajectory(round.start, ends.Get(i), ends.duration[i]));
      round.costs.push_back(round.generated.back().Cost());
    }
  }
  const std::vector<Trajectory> trajs = StoppingCandidates(2000 + r, kInputs);
  std::vector<Trajectory> sphere_trajs;
  RandomSphereCases(3000 + r, kInputs, &sphere_trajs, &round.spheres);
  round.stopping = Blocks(trajs);
  round.sphere = Blocks(sphere_trajs);
  for (int i = 0; i < kInputs; ++i) {
    round.feasibility.push_back(CheckInputFeasibility(trajs[i], g, limits));
    round.prism_labels.push_back(CheckCollision(trajs[i], prisms, 0.0, 0.002));
    round.sphere_labels.push_back(
        CheckCollision(sphere_trajs[i], round.spheres[i / kBatchBlock], 0.0, 0.002));
  }
  Random depth_rng(4000 + r);
  round.depth.resize(kDepthVerifyScenes);
  for (int s = 0; s < kDepthVerifyScenes; ++s) {
    DepthVerifyScene& scene = round.depth[s];
    DrawScenarioProblem("rappids-160x120", depth_rng, &scene.problem);
    scene.trajs = DepthSceneTrajectories(scene.problem, kDepthVerifyTrajectories, depth_rng);
    scene.options = DepthSceneOptions(scene.problem);
    scene.options.inflation_budget = PyramidChecker::Clock::duration::zero();
    scene.options.max_pyramids = kDepthVerifyPyramids;
    scene.options.near_cut = s % 2 == 0;
    scene.scalar = CheckDepthScene(scene, false);
  }
  return round;
}

// The batched kernels on the target the dispatch uses now, against the round's scalar answers.
void VerifyOnTarget(const VerifyRound& round, const ConvexScene& prisms, const Vec3& g,
                    const VehicleLimits& limits, TargetTally* tally) {
  for (int b = 0; b < kBlocks; ++b) {
    TrajectoryBlock out;
    GenerateBlock(round.start, round.ends[b], &out);
    double cost[kBatchBlock];
    MinJerkCostBlock(out, cost);
    Feasibility f[kBatchBlock];
    CheckInputFeasibilityBlock(round.stopping[b], g, limits, nullptr, f, &tally->counters);
    CollisionLabel prism[kBatchBlock], sphere[kBatchBlock];
    CheckCollisionBlock(round.stopping[b], prisms, 0.0, 0.002, nullptr, prism, &tally->counters);
    CheckCollisionBlock(round.sphere[b], round.spheres[b], 0.0, 0.002, nullptr, sphere,
                        &tally->counters);
    for (int i = 0; i < kBatchBlock; ++i) {
      const int n = b * kBatchBlock + i;
      const Trajectory& want = round.generated[n];
      const Trajectory got = out.Get(i);
      ++tally->checked[0];
      tally->mismatches[0] += want.alpha != got.alpha || want.beta != got.beta ||
                              want.gamma != got.gamma ||
                              std::memcmp(&round.costs[n], &cost[i], sizeof(double)) != 0;
      ++tally->checked[1];
      tally->mismatches[1] += f[i] != round.feasibility[n];
      ++tally->checked[2];
      tally->mismatches[2] += sphere[i] != round.sphere_labels[n];
      ++tally->checked[3];
      tally->mismatches[3] += prism[i] != round.prism_labels[n];
    }
  }
  for (const DepthVerifyScene& scene : round.depth) {
    const DepthWalk batched = CheckDepthScene(scene, true);
    for (size_t i = 0; i < batched.labels.size(); ++i) {
      ++tally->checked[4];
      tally->mismatches[4] += batched.labels[i] != scene.scalar.labels[i];
    }
    // Other pyramids or another walk through them is a failure too, whatever the labels.
    ++tally->depth_scenes;
    tally->depth_scene_mismatches += !SameWalk(batched, scene.scalar);
  }
}

// Batched against scalar labels on `cases` random cases per checker, on every SIMD target compiled
// in and supported here (each forced in turn, the portable scalar fallback included), or on
// `only_target` alone when it is not empty.
json Verify(uint64_t cases, const std::string& only_target, uint64_t* total_mismatches) {
  const uint64_t rounds = (cases + kInputs - 1) / kInputs;
  const Vec3 g(0, 0, -9.81);
  const VehicleLimits limits;
  const ConvexScene prisms = StoppingPrismsScene();
  std::vector<int64_t> targets;
  for (int64_t t : AvailableSimdTargets()) {
    if (only_target.empty() || SimdTargetName(t) == only_target) targets.push_back(t);
  }
  if (targets.empty()) {
    std::fprintf(stderr, "--verify-target %s is not among this machine's targets\n",
                 only_target.c_str());
    std::exit(2);
  }
  std::vector<TargetTally> tallies(targets.size());
  uint64_t depth_free = 0, depth_labels = 0;  // the scalar depth labels, to show they are mixed
  const Clock::time_point start = Clock::now();
  for (uint64_t r = 0; r < rounds; ++r) {
    const VerifyRound round = MakeVerifyRound(r, prisms, g, limits);
    for (const DepthVerifyScene& scene : round.depth) {
      for (CollisionLabel label : scene.scalar.labels) depth_free += label == CollisionLabel::kFree;
      depth_labels += scene.scalar.labels.size();
    }
    for (size_t t = 0; t < targets.size(); ++t) {
      ForceSimdTargetForTest(targets[t]);
      VerifyOnTarget(round, prisms, g, limits, &tallies[t]);
    }
    ForceSimdTargetForTest(0);
  }
  const char* names[kVerifiedCheckers] = {"generation_and_cost_bitwise", "feasibility",
                                          "random_sphere", "five_prism", "depth_image_160x120"};
  json out = json::array();
  *total_mismatches = 0;
  for (size_t t = 0; t < targets.size(); ++t) {
    const TargetTally& tally = tallies[t];
    json entry = {{"simd_target", SimdTargetName(targets[t])}};
    for (int k = 0; k < kVerifiedCheckers; ++k) {
      entry[names[k]] = {{"cases", tally.checked[k]}, {"mismatches", tally.mismatches[k]}};
      *total_mismatches += tally.mismatches[k];
      std::printf("verify %-10s %-28s %10llu cases, %llu mismatches\n",
                  SimdTargetName(targets[t]).c_str(), names[k],
                  (unsigned long long)tally.checked[k], (unsigned long long)tally.mismatches[k]);
    }
    entry["depth_image_160x120"]["scenes"] = tally.depth_scenes;
    entry["depth_image_160x120"]["scenes_with_other_pyramids_or_counters"] = tally.depth_scene_mismatches;
    *total_mismatches += tally.depth_scene_mismatches;
    std::printf("verify %-10s %-28s %10llu scenes, %llu with other pyramids or counters\n",
                SimdTargetName(targets[t]).c_str(), "depth_image_160x120",
                (unsigned long long)tally.depth_scenes, (unsigned long long)tally.depth_scene_mismatches);
    entry["feasibility_fallback_fraction"] = tally.counters.FeasibilityFallbackFraction();
    entry["collision_fallback_fraction"] = tally.counters.CollisionFallbackFraction();
    entry["collision_scalar_section_fraction"] = tally.counters.ScalarSectionFraction();
    out.push_back(entry);
  }
  std::printf("verify: depth-image checks %.1f %% FREE; %llu mismatches in all, %.0f s\n",
              100.0 * double(depth_free) / double(std::max<uint64_t>(1, depth_labels)),
              (unsigned long long)*total_mismatches, Seconds(Clock::now() - start));
  std::fflush(stdout);
  return out;
}

// ------------------------------------------------------------------ planner rows

struct PlannerFigures {
  double mean = 0, median = 0;
  int scenes = 0;
};

PlannerFigures PlannerCandidates(double budget_ms, bool scalar, int scenes, uint64_t seed) {
  Random rng(seed);
  std::vector<double> counts;
  for (int k = 0; k < scenes; ++k) {
    PlanProblem problem;
    DrawScenarioProblem("rappids-640x480", rng, &problem);
    problem.budget = PlanBudget{budget_ms, 0, rng.Next()};
    problem.use_scalar_path = scalar;
    counts.push_back(double(Plan(problem).stats.candidates));
  }
  PlannerFigures f;
  f.scenes = scenes;
  for (double c : counts) f.mean += c / counts.size();
  f.median = Median(counts);
  return f;
}

}  // namespace
}  // namespace rapidplan

int main(int argc, char** argv) {
  using namespace rapidplan;
  std::string json_path;
  double seconds = 30;
  int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  uint64_t verify_cases = 0;
  std::string verify_target;
  bool verify_only = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", arg.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (arg == "--json") json_path = value();
    else if (arg == "--seconds") seconds = std::stod(value());
    else if (arg == "--threads") threads = std::stoi(value());
    else if (arg == "--verify-cases") verify_cases = std::stoull(value());
    else if (arg == "--verify-target") verify_target = value();
    else if (arg == "--verify-only") verify_only = true;
    else {
      std::fprintf(stderr,
                   "usage: rapidplan-bench-batch [--json FILE] [--seconds S] [--threads N] "
                   "[--verify-cases N [--verify-target NAME] [--verify-only]]\n");
      return arg == "--help" || arg == "-h" ? 0 : 2;
    }
  }
  if (seconds <= 0 || threads < 1) {
    std::fprintf(stderr, "--seconds must be positive and --threads at least 1\n");
    return 2;
  }
  json out;
  out["simd_target"] = SimdTargetName();
  json targets = json::array();
  for (int64_t t : AvailableSimdTargets()) targets.push_back(SimdTargetName(t));
  out["available_targets"] = targets;
  out["threads"] = threads;
  out["block"] = kBatchBlock;
  std::printf("SIMD target %s, %d threads for the scaling columns, block of %d candidates\n",
              SimdTargetName(), threads, kBatchBlock);
  uint64_t mismatches = 0;
  if (verify_cases > 0) out["verify"] = Verify(verify_cases, verify_target, &mismatches);
  if (verify_only) {
    if (!json_path.empty()) {
      std::ofstream f(json_path);
      f << out.dump(2) << "\n";
    }
    return mismatches == 0 ? 0 : 1;
  }

  // --seconds bounds the timing rows; the verification above does not count against it.
  const Clock::time_point run_start = Clock::now();
  // Time shares: the kernel rows and the depth rows take 60 %, the planner rows the rest.
  const double kernel_seconds = 0.6 * seconds / 8;
  std::vector<Row> rows;
  const Vec3 g(0, 0, -9.81);
  const VehicleLimits limits;

  {
    const GenerationInputs in = MakeGenerationInputs();
    auto scalar = [&]() -> uint64_t {
      double sum = 0;
      for (int i = 0; i < kInputs; ++i) sum += MinJerkTrajectory(in.start, in.ends[i], in.durations[i]).alpha.x();
      g_sink = g_sink + sum;
      return kInputs;
    };
    auto batched = [&]() -> uint64_t {
      TrajectoryBlock block;
      double sum = 0;
      for (const EndBlock& e : in.blocks) {
        GenerateBlock(in.start, e, &block);
        sum += block.alpha[0][0];
      }
      g_sink = g_sink + sum;
      return kInputs;
    };
    rows.push_back(Compare("generate", scalar, batched, kernel_seconds, threads));
  }
  const std::vector<Trajectory> stopping = StoppingCandidates(2, kInputs);
  const std::vector<TrajectoryBlock> stopping_blocks = Blocks(stopping);
  {
    auto scalar = [&]() -> uint64_t {
      double sum = 0;
      for (const Trajectory& t : stopping) sum += t.Cost();
      g_sink = g_sink + sum;
      return kInputs;
    };
    auto batched = [&]() -> uint64_t {
      double cost[kBatchBlock], sum = 0;
      for (const TrajectoryBlock& b : stopping_blocks) {
        MinJerkCostBlock(b, cost);
        sum += cost[0];
      }
      g_sink = g_sink + sum;
      return kInputs;
    };
    rows.push_back(Compare("cost", scalar, batched, kernel_seconds / 2, threads));
  }
  {
    BatchCounters counters;
    auto scalar = [&]() -> uint64_t {
      int feasible = 0;
      for (const Trajectory& t : stopping) feasible += CheckInputFeasibility(t, g, limits) == Feasibility::kFeasible;
      g_sink = g_sink + feasible;
      return kInputs;
    };
    auto batched = [&]() -> uint64_t {
      Feasibility f[kBatchBlock];
      int feasible = 0;
      BatchCounters local;
      for (const TrajectoryBlock& b : stopping_blocks) {
        CheckInputFeasibilityBlock(b, g, limits, nullptr, f, &local);
        feasible += f[0] == Feasibility::kFeasible;
      }
      g_sink = g_sink + feasible;
      return kInputs;
    };
    Row row = Compare("feasibility", scalar, batched, kernel_seconds, threads);
    Feasibility f[kBatchBlock];
    for (const TrajectoryBlock& b : stopping_blocks) CheckInputFeasibilityBlock(b, g, limits, nullptr, f, &counters);
    row.fallback_fraction = counters.FeasibilityFallbackFraction();
    row.note = "stopping-prisms candidates";
    rows.push_back(row);
  }
  {
    std::vector<Trajectory> trajs;
    std::vector<ConvexObstacle> spheres;
    RandomSphereCases(1, kInputs, &trajs, &spheres);
    const std::vector<TrajectoryBlock> blocks = Blocks(trajs);
    auto scalar = [&]() -> uint64_t {
      int free = 0;
      for (int i = 0; i < kInputs; ++i) {
        free += CheckCollision(trajs[i], spheres[i / kBatchBlock], 0.0, 0.002) == CollisionLabel::kFree;
      }
      g_sink = g_sink + free;
      return kInputs;
    };
    auto batched = [&]() -> uint64_t {
      CollisionLabel l[kBatchBlock];
      int free = 0;
      for (int b = 0; b < kBlocks; ++b) {
        CheckCollisionBlock(blocks[b], spheres[b], 0.0, 0.002, nullptr, l, nullptr);
        free += l[0] == CollisionLabel::kFree;
      }
      g_sink = g_sink + free;
      return kInputs;
    };
    Row row = Compare("random_sphere", scalar, batched, kernel_seconds, threads);
    BatchCounters counters;
    CollisionLabel l[kBatchBlock];
    for (int b = 0; b < kBlocks; ++b) CheckCollisionBlock(blocks[b], spheres[b], 0.0, 0.002, nullptr, l, &counters);
    row.fallback_fraction = counters.CollisionFallbackFraction();
    char note[200];
    std::snprintf(note, sizeof note,
                  "Table 5.1 cases, input-feasible; one sphere per block of 16; %.2f sections a "
                  "pair, %.1f %% of them expanded by the scalar kernel",
                  double(counters.collision_sections) / double(counters.collision_lanes),
                  100 * counters.ScalarSectionFraction());
    row.note = note;
    rows.push_back(row);
  }
  {
    const ConvexScene prisms = StoppingPrismsScene();
    ObstacleIndex index(prisms, 0.0);
    auto scalar = [&]() -> uint64_t {
      int free = 0;
      for (const Trajectory& t : stopping) free += CheckCollision(t, prisms, 0.0, 0.002) == CollisionLabel::kFree;
      g_sink = g_sink + free;
      return kInputs;
    };
    auto batched = [&]() -> uint64_t {
      CollisionLabel l[kBatchBlock];
      int free = 0;
      for (const TrajectoryBlock& b : stopping_blocks) {
        CheckCollisionBlock(b, prisms, 0.0, 0.002, nullptr, l, nullptr);
        free += l[0] == CollisionLabel::kFree;
      }
      g_sink = g_sink + free;
      return kInputs;
    };
    Row row = Compare("five_prism", scalar, batched, kernel_seconds, threads);
    BatchCounters counters;
    CollisionLabel l[kBatchBlock];
    for (const TrajectoryBlock& b : stopping_blocks) CheckCollisionBlock(b, prisms, 0.0, 0.002, nullptr, l, &counters);
    row.fallback_fraction = counters.CollisionFallbackFraction();
    // The scalar broad phase (what the scalar planner runs for this scene), for reference.
    auto broad = [&]() -> uint64_t {
      int free = 0;
      for (const Trajectory& t : stopping) free += index.Check(t, 0.002) == CollisionLabel::kFree;
      g_sink = g_sink + free;
      return kInputs;
    };
    const double broad_ns = NsPerCandidate(broad, kernel_seconds / 4);
    char note[300];
    const double pairs = double(counters.collision_lanes + counters.broad_phase_skips);
    std::snprintf(note, sizeof note,
                  "the scene check, its broad-phase test included (%.0f %% of pairs skipped); "
                  "%.2f sections a checked pair, %.1f %% expanded by the scalar kernel; "
                  "ObstacleIndex takes %.0f ns (batched is %.1fx faster)",
                  100 * double(counters.broad_phase_skips) / pairs,
                  double(counters.collision_sections) / double(counters.collision_lanes),
                  100 * counters.ScalarSectionFraction(), broad_ns, broad_ns / row.batched_ns);
    row.note = note;
    rows.push_back(row);
  }
  {
    // The depth-image check at 160x120 in Table 6.1's setting, on kDepthScenes section 6.4 scenes
    // of 1000 trajectories each (end points 1.5-3 m deep anywhere in the image, 2-3 s): pyramids
    // are built within 1.81 ms while the 1000 are checked a first time, then the 1000 are checked
    // with those pyramids, inflation stopped. Table 6.1 times that second phase ("the average
    // time required to check a single trajectory for collisions using the generated pyramids");
    // the rows depth_160x120 (near-cut pyramids, the default) and depth_160x120_whole (the
    // paper's pyramids) time it, depth_160x120_with_inflation times the first pass (a fresh
    // checker each pass: the inflations included). Scalar: Pyramid::Contains one pyramid at a
    // time; batched: the containment scan in lanes (PyramidTable); the rest of Algorithm 2 is
    // the scalar code on both sides.
    constexpr int kDepthScenes = 20;
    struct DepthScene {
      PlanProblem problem;
      std::vector<Trajectory> trajs;
      PyramidChecker::Options options;
    };
    std::vector<DepthScene> depth_scenes(kDepthScenes);
    Random rng(7);
    for (DepthScene& scene : depth_scenes) {
      DrawScenarioProblem("rappids-160x120", rng, &scene.problem);
      scene.trajs = DepthSceneTrajectories(scene.problem, 1000, rng);
      scene.options = DepthSceneOptions(scene.problem);
      scene.options.inflation_budget = std::chrono::microseconds(1810);
    }
    // Checking phase: per scene, the pyramids are built once with the budget; every other checker
    // (the scalar scan's, one per thread slot) gets that many as its cap and no budget, which
    // builds the same pyramids (the same checks in the same order, cut by the count instead of the
    // clock), so both sides check against identical pyramids.
    for (bool near_cut : {true, false}) {
      const int slots = threads + 1;
      std::vector<std::unique_ptr<PyramidChecker>> checkers[2];  // [batched][slot * scenes + scene]
      double pyramids = 0, free = 0, sections = 0;
      for (int scene_index = 0; scene_index < kDepthScenes; ++scene_index) {
        const DepthScene& scene = depth_scenes[scene_index];
        PyramidChecker::Options options = scene.options;
        options.near_cut = near_cut;
        auto first = std::make_unique<PyramidChecker>(*scene.problem.depth->image, options);
        for (const Trajectory& t : scene.trajs) first->Check(t);
        options.inflation_budget = PyramidChecker::Clock::duration::zero();
        options.max_pyramids = std::max<size_t>(1, first->pyramids().size());
        pyramids += first->pyramids().size();
        for (int batched = 0; batched < 2; ++batched) {
          checkers[batched].resize(static_cast<size_t>(slots) * kDepthScenes);
          for (int slot = 0; slot < slots; ++slot) {
            std::unique_ptr<PyramidChecker> c;
            if (batched == 1 && slot == 0) {
              c = std::move(first);
            } else {
              options.batched_scan = batched == 1;
              c = std::make_unique<PyramidChecker>(*scene.problem.depth->image, options);
              for (const Trajectory& t : scene.trajs) c->Check(t);
            }
            c->StopInflating();
            checkers[batched][static_cast<size_t>(slot) * kDepthScenes + scene_index] = std::move(c);
          }
        }
        const PyramidChecker& a = *checkers[1][scene_index];
        const PyramidChecker& b = *checkers[0][scene_index];
        if (a.pyramids().size() != b.pyramids().size()) {
          std::fprintf(stderr, "depth scene %d: %zu pyramids against %zu\n", scene_index,
                       a.pyramids().size(), b.pyramids().size());
        }
      }
      // Each pass claims a free slot (at most `threads` passes run at once).
      std::mutex slot_mutex;
      std::vector<int> free_slots;
      for (int slot = 0; slot < slots; ++slot) free_slots.push_back(slot);
      auto pass = [&](int batched) -> uint64_t {
        int slot;
        {
          std::lock_guard<std::mutex> lock(slot_mutex);
          slot = free_slots.back();
          free_slots.pop_back();
        }
        int labels_free = 0;
        for (int scene_index = 0; scene_index < kDepthScenes; ++scene_index) {
          PyramidChecker& c = *checkers[batched][static_cast<size_t>(slot) * kDepthScenes + scene_index];
          for (const Trajectory& t : depth_scenes[scene_index].trajs) labels_free += c.Check(t) == CollisionLabel::kFree;
        }
        g_sink = g_sink + labels_free;
        std::lock_guard<std::mutex> lock(slot_mutex);
        free_slots.push_back(slot);
        return static_cast<uint64_t>(kDepthScenes) * 1000;
      };
      // Labels and sections of one pass, both sides (they must agree).
      int mismatches = 0;
      for (int scene_index = 0; scene_index < kDepthScenes; ++scene_index) {
        PyramidChecker& a = *checkers[1][scene_index];
        PyramidChecker& b = *checkers[0][scene_index];
        const uint64_t before = a.stats().sections;
        for (const Trajectory& t : depth_scenes[scene_index].trajs) {
          const CollisionLabel la = a.Check(t), lb = b.Check(t);
          mismatches += la != lb;
          free += la == CollisionLabel::kFree;
        }
        sections += double(a.stats().sections - before);
      }
      Row row = Compare(near_cut ? "depth_160x120" : "depth_160x120_whole", [&] { return pass(0); },
                        [&] { return pass(1); }, kernel_seconds, threads);
      char note[400];
      std::snprintf(note, sizeof note,
                    "Table 6.1's checking phase, %s pyramids: %d scenes, %.1f pyramids a scene "
                    "built within 1.81 ms, %.1f %% FREE, %.2f sections a check, %d label "
                    "mismatches; batched: the containment scan and the faces' Bernstein test in lanes, the rest scalar",
                    near_cut ? "near-cut" : "whole", kDepthScenes, pyramids / kDepthScenes,
                    100 * free / (1000.0 * kDepthScenes), sections / (1000.0 * kDepthScenes),
                    mismatches);
      row.note = note;
      rows.push_back(row);
    }
    // The first pass, inflations included: a fresh checker per pass, one scene per pass in turn.
    std::atomic<int> next_scene{0};
    auto first_pass = [&](bool batched) -> uint64_t {
      const DepthScene& scene = depth_scenes[next_scene++ % kDepthScenes];
      PyramidChecker::Options options = scene.options;
      options.batched_scan = batched;
      PyramidChecker checker(*scene.problem.depth->image, options);
      int labels_free = 0;
      for (const Trajectory& t : scene.trajs) labels_free += checker.Check(t) == CollisionLabel::kFree;
      g_sink = g_sink + labels_free;
      return scene.trajs.size();
    };
    Row row = Compare("depth_160x120_with_inflation", [&] { return first_pass(false); },
                      [&] { return first_pass(true); }, kernel_seconds, threads);
    row.note = "the first pass: pyramids built within 1.81 ms while the 1000 are checked (a fresh "
               "checker each pass), near-cut pyramids";
    rows.push_back(row);
  }

  json kernels = json::array();
  std::printf("\n%-15s %12s %12s %8s %9s %14s %14s  %s\n", "kernel", "scalar_ns", "batched_ns",
              "ratio", "fallback", "scalar_xN", "batched_xN", "note");
  for (const Row& r : rows) {
    const double s_scale = r.scalar_ns / r.scalar_ns_n, b_scale = r.batched_ns / r.batched_ns_n;
    std::printf("%-15s %12.1f %12.1f %7.2fx %8.4f %6.1f ns %4.2fx %6.1f ns %4.2fx  %s\n",
                r.kernel.c_str(), r.scalar_ns, r.batched_ns, r.ratio, r.fallback_fraction,
                r.scalar_ns_n, s_scale, r.batched_ns_n, b_scale, r.note.c_str());
    kernels.push_back({{"kernel", r.kernel},
                       {"batched", r.batched},
                       {"scalar_ns_per_candidate", r.scalar_ns},
                       {"batched_ns_per_candidate", r.batched_ns},
                       {"ratio", r.ratio},
                       {"simd_target", r.batched ? SimdTargetName() : "scalar"},
                       {"fallback_fraction", r.fallback_fraction},
                       {"threads",
                        {{"n", threads},
                         {"scalar_ns_per_candidate_1", r.scalar_ns},
                         {"scalar_ns_per_candidate_n", r.scalar_ns_n},
                         {"scalar_speedup", s_scale},
                         {"batched_ns_per_candidate_1", r.batched_ns},
                         {"batched_ns_per_candidate_n", r.batched_ns_n},
                         {"batched_speedup", b_scale}}},
                       {"note", r.note}});
  }
  out["kernels"] = kernels;

  // Planner rows: scenes alternate between the paths; as many as the remaining time allows.
  const double left = seconds - Seconds(Clock::now() - run_start);
  const double budgets[4] = {1, 5, 10, 30};
  const double total_budget_ms = 2 * (1 + 5 + 10 + 30);
  const int scenes = std::max(3, static_cast<int>(1000 * left / (total_budget_ms * 1.3)));
  json planner = json::array();
  std::printf("\nplanner at 640x480 (rappids-640x480), %d scenes per budget and path\n", scenes);
  std::printf("%-8s %14s %14s %14s %14s %8s\n", "budget", "scalar_mean", "scalar_median",
              "batched_mean", "batched_median", "ratio");
  for (double budget : budgets) {
    const PlannerFigures s = PlannerCandidates(budget, true, scenes, 11);
    const PlannerFigures b = PlannerCandidates(budget, false, scenes, 11);
    std::printf("%5.0f ms %14.0f %14.0f %14.0f %14.0f %7.2fx\n", budget, s.mean, s.median, b.mean,
                b.median, b.mean / s.mean);
    planner.push_back({{"budget_ms", budget},
                       {"scenes", scenes},
                       {"scalar_mean_candidates", s.mean},
                       {"scalar_median_candidates", s.median},
                       {"batched_mean_candidates", b.mean},
                       {"batched_median_candidates", b.median},
                       {"scalar_ns_per_candidate", 1e6 * budget / s.mean},
                       {"batched_ns_per_candidate", 1e6 * budget / b.mean},
                       {"ratio", b.mean / s.mean},
                       {"simd_target", SimdTargetName()}});
  }
  out["planner_640x480"] = planner;
  out["seconds"] = Seconds(Clock::now() - run_start);
  if (!json_path.empty()) {
    std::ofstream f(json_path);
    f << out.dump(2) << "\n";
    if (!f) {
      std::fprintf(stderr, "cannot write %s\n", json_path.c_str());
      return 1;
    }
  }
  return mismatches == 0 ? 0 : 1;
}
