// rapidplan-bench-paper: chapter 5's Monte Carlo experiments, reproduced with the scalar kernels
// on one thread, every fast label cross-checked by the Embree ground truth.
//
//   random-sphere    Table 5.1: label fractions and mean collision-check time per label, over
//                    input-feasible random trajectories against one random sphere.
//   stopping-prisms  Section 5.4 / Figure 5.2: batches of 100 stopping candidates from one state
//                    through five prisms; mean time to the first collision-free candidate (as the
//                    planner runs: broad phase on), per-stage mean times (collision with and
//                    without the broad phase), fraction collision-free.
//   projectile       Section 5.6: a ball thrown at a hovering vehicle; candidates evaluated in a
//                    15 ms budget and the fraction of throws with a verified avoidance trajectory.
//   forest           Cost of one collision check as the forest grows (10, 100, 1000 trees), with
//                    and without the broad phase.
//
// Every experiment reports `contradicted_free`: FREE labels of the fast checker that the ground
// truth finds in collision (the soundness contract says 0), and `conservative_collides`: fast
// COLLIDES labels the ground truth finds free.
//
// Times per label are measured by timing each label's group of cases as one loop (a clock read
// costs about as much as a short check), after a first pass that labels every case.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "kernels/convex_obstacle.h"
#include "kernels/depth_ground_truth.h"
#include "kernels/depth_image.h"
#include "kernels/feasibility.h"
#include "kernels/ground_truth.h"
#include "kernels/obstacle_index.h"
#include "kernels/planner.h"
#include "kernels/pyramid.h"
#include "kernels/random.h"
#include "scenes/depth_io.h"
#include "scenes/depth_scenarios.h"
#include "scenes/real_frames.h"
#include "scenes/scenarios.h"

namespace rapidplan {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

constexpr double kTolerance = 1e-6;  // ground-truth contact tolerance (m)

double Microseconds(Clock::duration d) { return std::chrono::duration<double, std::micro>(d).count(); }

// The bench builds its own inputs: a step that fails is a bug in it, reported and fatal.
void Must(const Status& status) {
  if (!status.ok()) {
    std::fprintf(stderr, "rapidplan-bench-paper: %s\n", status.message().c_str());
    std::exit(1);
  }
}

// Keeps the optimiser from dropping a loop whose results are otherwise unused.
volatile int g_sink = 0;

// Cross-check counts of fast labels against the ground truth.
struct Soundness {
  uint64_t checked = 0, contradicted_free = 0, conservative_collides = 0;
  double ground_truth_us = 0;

  void Add(CollisionLabel fast, const GroundTruth& truth, const Trajectory& traj, double radius) {
    const Clock::time_point start = Clock::now();
    const GroundTruthResult r = truth.Check(traj, radius, kTolerance);
    ground_truth_us += Microseconds(Clock::now() - start);
    ++checked;
    contradicted_free += fast == CollisionLabel::kFree && r.label == CollisionLabel::kCollides;
    conservative_collides += fast == CollisionLabel::kCollides && r.label == CollisionLabel::kFree;
    if (fast == CollisionLabel::kFree && r.label == CollisionLabel::kCollides) {
      std::fprintf(stderr, "CONTRADICTED FREE: clearance %.3g at t = %.6f of T = %.17g\n", r.clearance,
                   r.first_contact_time, traj.duration);
      const Trajectory& t = traj;
      std::fprintf(stderr, "  p0 %.17g %.17g %.17g v0 %.17g %.17g %.17g a0 %.17g %.17g %.17g\n",
                   t.initial.position.x(), t.initial.position.y(), t.initial.position.z(),
                   t.initial.velocity.x(), t.initial.velocity.y(), t.initial.velocity.z(),
                   t.initial.acceleration.x(), t.initial.acceleration.y(), t.initial.acceleration.z());
      std::fprintf(stderr, "  alpha %.17g %.17g %.17g beta %.17g %.17g %.17g gamma %.17g %.17g %.17g\n",
                   t.alpha.x(), t.alpha.y(), t.alpha.z(), t.beta.x(), t.beta.y(), t.beta.z(),
                   t.gamma.x(), t.gamma.y(), t.gamma.z());
    }
  }
  json ToJson() const {
    return {{"ground_truth_checked", checked},
            {"contradicted_free", contradicted_free},
            {"conservative_collides", conservative_collides},
            {"mean_ground_truth_us", checked ? ground_truth_us / checked : 0.0}};
  }
};

std::unique_ptr<GroundTruth> MakeTruth(const ConvexScene& scene) {
  std::unique_ptr<GroundTruth> truth;
  const Status s = GroundTruth::Create(scene, {}, &truth);
  if (!s.ok()) {
    std::fprintf(stderr, "ground truth: %s\n", s.message().c_str());
    std::exit(1);
  }
  return truth;
}

json RandomSphere(uint64_t trials, uint64_t seed, bool cross_check) {
  Random rng(seed);
  const VehicleLimits limits;  // thrust [5, 30], 20 rad/s, t_min 2 ms
  const Vec3 gravity(0, 0, -9.81);
  struct Case {
    Trajectory traj;
    ConvexObstacle sphere;
  };
  // Cases are drawn and timed in chunks so memory stays bounded for 10^8 trials.
  const uint64_t chunk = 1 << 16;
  uint64_t count[3] = {0, 0, 0}, drawn = 0;
  double total_us[3] = {0, 0, 0};
  Soundness soundness;
  std::vector<Case> cases;
  std::vector<Case> by_label[3];
  for (uint64_t done = 0; done < trials;) {
    cases.clear();
    while (cases.size() < chunk && done + cases.size() < trials) {
      const Trajectory traj = DrawRandomSphereTrajectory(rng);
      const ConvexObstacle sphere = DrawRandomSphereObstacle(rng);
      ++drawn;
      if (CheckInputFeasibility(traj, gravity, limits) == Feasibility::kFeasible) {
        cases.push_back({traj, sphere});
      }
    }
    for (auto& group : by_label) group.clear();
    for (const Case& c : cases) {
      by_label[static_cast<int>(CheckCollision(c.traj, c.sphere, 0.0, limits.min_section_time))]
          .push_back(c);
    }
    for (int l = 0; l < 3; ++l) {
      const Clock::time_point start = Clock::now();
      int sink = 0;
      for (const Case& c : by_label[l]) {
        sink += static_cast<int>(CheckCollision(c.traj, c.sphere, 0.0, limits.min_section_time));
      }
      total_us[l] += Microseconds(Clock::now() - start);
      g_sink = sink;
      count[l] += by_label[l].size();
      if (!cross_check) continue;
      for (const Case& c : by_label[l]) {
        ConvexScene scene;
        scene.obstacles.push_back(c.sphere);
        soundness.Add(static_cast<CollisionLabel>(l), *MakeTruth(scene), c.traj, 0.0);
      }
    }
    done += cases.size();
    std::fprintf(stderr, "\rrandom-sphere: %llu / %llu", (unsigned long long)done,
                 (unsigned long long)trials);
  }
  std::fprintf(stderr, "\n");
  const double n = double(count[0] + count[1] + count[2]);
  json labels = json::object();
  const char* names[3] = {"FREE", "COLLIDES", "UNDECIDED"};
  for (int l = 0; l < 3; ++l) {
    labels[names[l]] = {{"count", count[l]},
                        {"fraction", count[l] / n},
                        {"mean_us", count[l] ? total_us[l] / count[l] : 0.0}};
  }
  json out = {{"experiment", "random-sphere"},
              {"trials", uint64_t(n)},
              {"drawn_including_infeasible", drawn},
              {"labels", labels},
              {"mean_check_us", (total_us[0] + total_us[1] + total_us[2]) / n},
              {"paper", {{"FREE", {{"fraction", 0.9599}, {"mean_us", 1.44}}},
                         {"COLLIDES", {{"fraction", 0.0401}, {"mean_us", 1.36}}},
                         {"UNDECIDED", {{"fraction", 0.0001}, {"mean_us", 11.59}}}}}};
  out.update(soundness.ToJson());
  return out;
}

json StoppingPrisms(uint64_t batches, uint64_t seed, bool cross_check) {
  Random rng(seed);
  PlanProblem problem;
  const std::unique_ptr<GroundTruth> truth = MakeTruth(StoppingPrismsScene());
  const ConvexScene prisms = StoppingPrismsScene();
  ObstacleIndex index(prisms, 0.0);  // the planner's broad phase (kernels/planner.cc)
  Soundness soundness;
  const int kBatch = 100;
  std::vector<Trajectory> candidates(kBatch);
  std::vector<Feasibility> feasible(kBatch);
  std::vector<CollisionLabel> labels(kBatch);
  double first_free_us = 0, generate_us = 0, feasibility_us = 0, collision_us = 0, broad_phase_us = 0;
  uint64_t with_free = 0, generated = 0, collision_checked = 0, collision_free = 0;
  for (uint64_t b = 0; b < batches; ++b) {
    DrawScenarioProblem("stopping-prisms", rng, &problem);
    Random batch_rng(problem.budget.seed);
    // Time to the first collision-free candidate, as a planner would run: generate, check inputs,
    // check collision, stop at the first acceptable one.
    {
      Random r = batch_rng;
      const Clock::time_point start = Clock::now();
      for (int i = 0; i < kBatch; ++i) {
        const Trajectory c = DrawCandidate(problem.initial, problem.sampler, r);
        if (CheckInputFeasibility(c, problem.gravity, problem.limits) != Feasibility::kFeasible) continue;
        if (index.Check(c, problem.limits.min_section_time) == CollisionLabel::kFree) {
          first_free_us += Microseconds(Clock::now() - start);
          ++with_free;
          break;
        }
      }
    }
    // Per-stage times over the whole batch, each stage as one timed loop.
    Clock::time_point t0 = Clock::now();
    for (int i = 0; i < kBatch; ++i) candidates[i] = DrawCandidate(problem.initial, problem.sampler, batch_rng);
    Clock::time_point t1 = Clock::now();
    for (int i = 0; i < kBatch; ++i) {
      feasible[i] = CheckInputFeasibility(candidates[i], problem.gravity, problem.limits);
    }
    Clock::time_point t2 = Clock::now();
    int sink = 0;
    for (int i = 0; i < kBatch; ++i) {
      if (feasible[i] != Feasibility::kFeasible) continue;
      labels[i] = CheckCollision(candidates[i], problem.scene, 0.0, problem.limits.min_section_time);
      collision_free += labels[i] == CollisionLabel::kFree;
      ++collision_checked;
      sink += static_cast<int>(labels[i]);
    }
    Clock::time_point t3 = Clock::now();
    for (int i = 0; i < kBatch; ++i) {
      if (feasible[i] == Feasibility::kFeasible) sink += static_cast<int>(index.Check(candidates[i], problem.limits.min_section_time));
    }
    Clock::time_point t4 = Clock::now();
    broad_phase_us += Microseconds(t4 - t3);
    g_sink = sink;
    generate_us += Microseconds(t1 - t0);
    feasibility_us += Microseconds(t2 - t1);
    collision_us += Microseconds(t3 - t2);
    generated += kBatch;
    if (cross_check) {
      for (int i = 0; i < kBatch; ++i) {
        if (feasible[i] == Feasibility::kFeasible) soundness.Add(labels[i], *truth, candidates[i], 0.0);
      }
    }
    if (b % 1000 == 0) {
      std::fprintf(stderr, "\rstopping-prisms: %llu / %llu", (unsigned long long)b,
                   (unsigned long long)batches);
    }
  }
  std::fprintf(stderr, "\n");
  json out = {{"experiment", "stopping-prisms"},
              {"batches", batches},
              {"batch_size", kBatch},
              {"mean_time_to_first_free_us", with_free ? first_free_us / with_free : 0.0},
              {"batches_with_a_free_candidate", double(with_free) / batches},
              {"mean_generate_us", generate_us / generated},
              {"mean_feasibility_us", feasibility_us / generated},
              {"mean_collision_us", collision_checked ? collision_us / collision_checked : 0.0},
              {"mean_collision_broad_phase_us",
               collision_checked ? broad_phase_us / collision_checked : 0.0},
              {"collision_free_fraction",
               collision_checked ? double(collision_free) / collision_checked : 0.0},
              {"paper", {{"mean_time_to_first_free_us", 14.6}, {"mean_generate_us", 0.1},
                         {"mean_feasibility_us", 0.5}, {"mean_collision_us", 7.7},
                         {"collision_free_fraction", 0.602}}}};
  out.update(soundness.ToJson());
  return out;
}

// Section 5.6: the vehicle hovers at the origin; a ball (radius 0.2 m, so 0.4 m from the
// vehicle's 0.2 m sphere is contact: "40 cm separation") is thrown from 3-4 m away to pass
// through the vehicle's position 0.4-0.7 s later. Avoidance candidates end at rest in a
// 3.2 x 5.2 x 1 m box around the vehicle, T in [0.5, 2] s; 15 ms budget. The answer is verified
// by the ground truth with the ball moving.
json Projectile(uint64_t throws, uint64_t seed) {
  Random rng(seed);
  const double budget_ms = 15.0;
  uint64_t found = 0, verified = 0;
  double candidates = 0;
  std::vector<double> per_throw;
  for (uint64_t k = 0; k < throws; ++k) {
    PlanProblem p;
    p.limits = VehicleLimits{5.0, 30.0, 20.0, 0.2, 0.002};
    p.initial.position = Vec3::Zero();
    const double heading = rng.Uniform(0, 2 * 3.14159265358979);
    const double distance = rng.Uniform(3, 4);
    const Vec3 from(distance * std::cos(heading), distance * std::sin(heading), rng.Uniform(-0.5, 0.5));
    const double flight = rng.Uniform(0.4, 0.7);
    const Vec3 v0 = (-from - 0.5 * p.gravity * flight * flight) / flight;
    ConvexObstacle ball = ConvexObstacle::MakeSphere(from, 0.2);
    ball.moving = true;
    ball.motion[0] = v0;
    ball.motion[1] = 0.5 * p.gravity;
    p.scene.obstacles.push_back(ball);
    p.sampler.end_position_min = Vec3(-1.6, -2.6, -0.5);
    p.sampler.end_position_max = Vec3(1.6, 2.6, 0.5);
    p.sampler.duration_min = 0.5;
    p.sampler.duration_max = 2.0;
    p.budget = PlanBudget{budget_ms, 0, rng.Next()};
    const PlanResult r = Plan(p);
    candidates += r.stats.candidates;
    per_throw.push_back(r.stats.candidates);
    if (!r.found) continue;
    ++found;
    const std::unique_ptr<GroundTruth> truth = MakeTruth(p.scene);
    verified += truth->Check(r.best, p.limits.radius, kTolerance).label == CollisionLabel::kFree;
  }
  std::sort(per_throw.begin(), per_throw.end());
  return {{"experiment", "projectile"},
          {"throws", throws},
          {"budget_ms", budget_ms},
          {"mean_candidates_in_budget", candidates / throws},
          {"median_candidates_in_budget", per_throw[per_throw.size() / 2]},
          {"found_fraction", double(found) / throws},
          {"verified_free_fraction", double(verified) / throws},
          {"contradicted_free", found - verified},
          {"paper", {{"candidates_in_15_ms", 2371}}}};
}

// One collision check against forests of growing size (constant density, so about the same
// number of trees near the path), brute force against the broad phase, on the forest scenario's
// candidates, over 20 forests per size; every label cross-checked.
json Forest(uint64_t trials, uint64_t seed, bool cross_check) {
  const int kForests = 20;
  json sizes = json::array();
  Soundness soundness;
  for (int trees : {10, 100, 1000}) {
    Random rng(seed + trees);
    double brute_us = 0, broad_us = 0;
    uint64_t visited = 0, disagree = 0, free = 0, count = 0;
    for (int f = 0; f < kForests; ++f) {
      PlanProblem problem;
      DrawScenarioProblem("forest", rng, &problem);
      problem.scene = ForestScene(trees, rng);
      const double radius = problem.limits.radius;
      std::vector<Trajectory> trajs;
      for (uint64_t i = 0; i < trials / kForests; ++i) {
        trajs.push_back(DrawCandidate(problem.initial, problem.sampler, rng));
      }
      ObstacleIndex index(problem.scene, radius);
      std::vector<CollisionLabel> labels(trajs.size());
      const Clock::time_point t0 = Clock::now();
      for (size_t i = 0; i < trajs.size(); ++i) {
        labels[i] = CheckCollision(trajs[i], problem.scene, radius, problem.limits.min_section_time);
      }
      const Clock::time_point t1 = Clock::now();
      for (size_t i = 0; i < trajs.size(); ++i) {
        disagree += index.Check(trajs[i], problem.limits.min_section_time) != labels[i];
        visited += index.last_checked();
      }
      const Clock::time_point t2 = Clock::now();
      brute_us += Microseconds(t1 - t0);
      broad_us += Microseconds(t2 - t1);
      for (CollisionLabel l : labels) free += l == CollisionLabel::kFree;
      count += trajs.size();
      if (cross_check) {
        const std::unique_ptr<GroundTruth> truth = MakeTruth(problem.scene);
        for (size_t i = 0; i < trajs.size(); ++i) soundness.Add(labels[i], *truth, trajs[i], radius);
      }
    }
    sizes.push_back({{"trees", trees},
                     {"brute_force_us", brute_us / count},
                     {"broad_phase_us", broad_us / count},
                     {"mean_obstacles_checked", double(visited) / count},
                     {"free_fraction", double(free) / count},
                     {"labels_differing", disagree}});
  }
  json out = {{"experiment", "forest"}, {"forests_per_size", kForests},
              {"trials_per_size", trials / kForests * kForests}, {"sizes", sizes}};
  out.update(soundness.ToJson());
  return out;
}

// ---------- chapter 6 (RAPPIDS) ----------

// One section 6.4 scene: the synthetic strips image and a state drawn in C.
struct RappidsScene {
  PlanProblem problem;  // depth scene, state, limits, sampler
  std::vector<Trajectory> candidates;
};

RappidsScene DrawRappidsScene(int width, int height, Random& rng, int candidates) {
  RappidsScene scene;
  DrawScenarioProblem(width == 160 ? "rappids-160x120" : "rappids-640x480", rng, &scene.problem);
  if (width != 160 && width != 640) {
    // Other sizes: the same scene at this resolution, focal length scaled with the width.
    const SyntheticDepthImage image = RenderStripScene(RappidsIntrinsics(width, height), rng.Next());
    auto depth = std::make_shared<DepthImage>();
    Must(DepthImage::FromFloat32(image.intrinsics, image.depth.data(), image.depth.size(),
                                 DepthOptions{}, depth.get()));
    scene.problem.depth->image = depth;
  }
  const DepthImage& image = *scene.problem.depth->image;
  for (int i = 0; i < candidates; ++i) {
    const double u = rng.Uniform(-0.5, width - 0.5), v = rng.Uniform(-0.5, height - 0.5);
    const double z = rng.Uniform(1.5, 3.0);
    scene.candidates.push_back(MinJerkTrajectory(scene.problem.initial,
                                                 EndState::AtRest(image.Deproject(u, v, z)),
                                                 rng.Uniform(2.0, 3.0)));
  }
  return scene;
}

// The pyramid checker's additions to the paper's method, off for comparison.
struct PyramidExtras {
  bool near_ball = true, near_cut = true;
  double fov_free_within = 0;  // > 0: the scenes' l (m) instead of the default 1 m
};

// The same image with l = fov_free_within (the paper does not state its l; this measures how much
// of the conservativeness is the field-of-view rule).
std::shared_ptr<const DepthImage> WithFovFreeWithin(const DepthImage& image, double l) {
  const CameraIntrinsics& k = image.intrinsics();
  std::vector<float> depth;
  for (int row = 0; row < k.height; ++row) {
    depth.insert(depth.end(), image.OccupiedFromRow(row), image.OccupiedFromRow(row) + k.width);
  }
  DepthOptions options = image.options();
  options.fov_free_within = l;
  auto out = std::make_shared<DepthImage>();
  const Status status = DepthImage::FromFloat32(k, depth.data(), depth.size(), options, out.get());
  if (!status.ok()) {
    std::fprintf(stderr, "--fov-free-within: %s\n", status.message().c_str());
    std::exit(2);
  }
  return out;
}

// Figure 6.4: the share of COLLIDES labels the ground truth finds free, against the pyramid cap;
// the same scenes (seeded) for every cap.
json RappidsConservativeness(uint64_t scenes, uint64_t seed, int width, int height, const PyramidExtras& extras) {
  const int kTrajectories = 1000;
  std::vector<int> caps;
  for (int c = 1; c <= 15; ++c) caps.push_back(c);
  caps.push_back(0);  // uncapped
  std::vector<uint64_t> collides(caps.size(), 0), wrongly(caps.size(), 0), contradicted(caps.size(), 0);
  Random rng(seed);
  for (uint64_t k = 0; k < scenes; ++k) {
    RappidsScene scene = DrawRappidsScene(width, height, rng, kTrajectories);
    if (extras.fov_free_within > 0) {
      scene.problem.depth->image = WithFovFreeWithin(*scene.problem.depth->image, extras.fov_free_within);
    }
    const double radius = scene.problem.limits.radius;
    std::unique_ptr<DepthGroundTruth> truth;
    Must(DepthGroundTruth::Create(*scene.problem.depth->image, &truth));
    std::vector<CollisionLabel> exact;
    for (const Trajectory& t : scene.candidates) exact.push_back(truth->Check(t, radius, kTolerance).label);
    for (size_t c = 0; c < caps.size(); ++c) {
      PyramidChecker::Options options;
      options.vehicle_radius = radius;
      options.max_pyramids = caps[c];
      options.near_ball = extras.near_ball;
    options.near_cut = extras.near_cut;
      PyramidChecker checker(*scene.problem.depth->image, options);
      for (size_t i = 0; i < scene.candidates.size(); ++i) {
        const CollisionLabel fast = checker.Check(scene.candidates[i]);
        if (fast != CollisionLabel::kFree) {
          ++collides[c];
          wrongly[c] += exact[i] == CollisionLabel::kFree;
        }
        contradicted[c] += fast == CollisionLabel::kFree && exact[i] == CollisionLabel::kCollides;
      }
    }
    std::fprintf(stderr, "\rrappids-conservativeness: %llu / %llu scenes", (unsigned long long)k + 1,
                 (unsigned long long)scenes);
  }
  std::fprintf(stderr, "\n");
  json rows = json::array();
  uint64_t total_contradicted = 0;
  for (size_t c = 0; c < caps.size(); ++c) {
    rows.push_back({{"max_pyramids", caps[c]},
                    {"collides_labels", collides[c]},
                    {"ground_truth_free_among_them", wrongly[c]},
                    {"conservativeness", collides[c] ? double(wrongly[c]) / collides[c] : 0.0},
                    {"contradicted_free", contradicted[c]}});
    total_contradicted += contradicted[c];
  }
  return {{"experiment", "rappids-conservativeness"}, {"width", width}, {"height", height},
          {"near_ball", extras.near_ball}, {"near_cut", extras.near_cut},
          {"fov_free_within_m", scenes > 0 && extras.fov_free_within > 0 ? extras.fov_free_within : 1.0},
          {"scenes", scenes}, {"trajectories_per_scene", kTrajectories}, {"caps", rows},
          {"contradicted_free", total_contradicted},
          {"paper", {{"conservativeness_range", "4-8 %"}}},
          {"public_implementation_this_machine", "3-9 % at 160x120"}};
}

// Table 6.1: collision-check time per trajectory with a 1.81 ms pyramid-generation budget.
json RappidsCheckTime(uint64_t scenes, uint64_t seed, int width, int height, const PyramidExtras& extras) {
  const int kTrajectories = 1000;
  Random rng(seed);
  double total_us = 0, inflation_us = 0;
  uint64_t checks = 0, pyramids = 0, contradicted = 0, free = 0;
  for (uint64_t k = 0; k < scenes; ++k) {
    const RappidsScene scene = DrawRappidsScene(width, height, rng, kTrajectories);
    const double radius = scene.problem.limits.radius;
    PyramidChecker::Options options;
    options.vehicle_radius = radius;
    options.inflation_budget = std::chrono::microseconds(1810);
    options.near_ball = extras.near_ball;
    options.near_cut = extras.near_cut;
    PyramidChecker checker(*scene.problem.depth->image, options);
    std::vector<CollisionLabel> labels(scene.candidates.size());
    const Clock::time_point start = Clock::now();
    for (size_t i = 0; i < scene.candidates.size(); ++i) labels[i] = checker.Check(scene.candidates[i]);
    total_us += Microseconds(Clock::now() - start);
    inflation_us += Microseconds(checker.stats().inflation_time);
    pyramids += checker.stats().pyramids_built;
    checks += scene.candidates.size();
    std::unique_ptr<DepthGroundTruth> truth;
    Must(DepthGroundTruth::Create(*scene.problem.depth->image, &truth));
    for (size_t i = 0; i < scene.candidates.size(); ++i) {
      free += labels[i] == CollisionLabel::kFree;
      contradicted += labels[i] == CollisionLabel::kFree &&
                      truth->Check(scene.candidates[i], radius, kTolerance).label == CollisionLabel::kCollides;
    }
  }
  return {{"experiment", "rappids-check-time"}, {"width", width}, {"height", height},
          {"scenes", scenes}, {"near_ball", extras.near_ball}, {"near_cut", extras.near_cut}, {"pyramid_budget_ms", 1.81},
          {"mean_check_us_including_inflation", total_us / checks},
          {"mean_check_us_excluding_inflation", (total_us - inflation_us) / checks},
          {"mean_pyramids_per_scene", double(pyramids) / scenes},
          {"free_fraction", double(free) / checks},
          {"contradicted_free", contradicted},
          {"paper", {{"mean_check_us", 1.20}, {"kd_tree_methods_us", "48-56"}}},
          {"public_implementation_this_machine_us", 0.5}};
}

// Rendered worlds (not in the paper): section 6.4's state and candidates in front of forests of
// trunks and boxes rendered by ray casting (scenes/depth_scenarios.h), under five sensor models
// (dropped pixels are no-return, NaN; the default depth options fill them as sensor holes).
// Every FREE label is checked against the image (the checker's contract: must be 0) and against
// the world it was rendered from (what the image's sampling and noise cost: reported).
json RappidsRendered(uint64_t scenes, uint64_t seed, int width, int height) {
  const int kTrajectories = 1000;
  struct Model {
    const char* name;
    int samples;
    double sigma0, sigma2, dropout;
  };
  const Model models[] = {{"centre ray", 1, 0, 0, 0},
                          {"3x3 rays, nearest", 3, 0, 0, 0},
                          {"centre ray + noise 1 mm + 2 mm/m^2, 0.1 % dropout", 1, 0.001, 0.002, 0.001},
                          {"centre ray + noise 5 mm + 5 mm/m^2", 1, 0.005, 0.005, 0},
                          {"centre ray + noise 1 mm + 2 mm/m^2, 1 % dropout", 1, 0.001, 0.002, 0.01}};
  const CameraIntrinsics camera = RappidsIntrinsics(width, height);
  const double radius = kRappidsVehicleRadius;
  json rows = json::array();
  uint64_t total_contradicted_image = 0;
  for (const Model& model : models) {
    uint64_t checks = 0, free = 0, contradicted_image = 0, collides_world = 0;
    double worst_clearance = std::numeric_limits<double>::infinity();
    Random rng(seed);
    for (uint64_t k = 0; k < scenes; ++k) {
      RenderOptions options;
      options.samples_per_axis = model.samples;
      options.noise_sigma0 = model.sigma0;
      options.noise_sigma2 = model.sigma2;
      options.dropout = model.dropout;
      options.seed = rng.Next();
      const RenderedWorld world = RenderForestWorld(camera, rng.Next(), options);
      DepthImage image;
      Must(DepthImage::FromFloat32(camera, world.depth.data(), world.depth.size(), DepthOptions{},
                                   &image));
      std::unique_ptr<DepthGroundTruth> image_truth;
      Must(DepthGroundTruth::Create(image, &image_truth));
      std::unique_ptr<GroundTruth> world_truth;
      Must(GroundTruth::Create(world.world_W, {}, &world_truth));
      PyramidChecker::Options checker_options;
      checker_options.vehicle_radius = radius;
      PyramidChecker checker(image, checker_options);
      const VehicleState start = DrawRappidsInitialState(rng);
      for (int i = 0; i < kTrajectories; ++i) {
        const Trajectory s_C = DrawRappidsCandidate(camera, start, rng).trajectory;
        ++checks;
        if (checker.Check(s_C) != CollisionLabel::kFree) continue;
        ++free;
        contradicted_image +=
            image_truth->Check(s_C, radius, kTolerance).label == CollisionLabel::kCollides;
        const GroundTruthResult in_world =
            world_truth->Check(ToWorld(s_C, world.camera), radius, kTolerance);
        collides_world += in_world.label == CollisionLabel::kCollides;
        worst_clearance = std::min(worst_clearance, in_world.clearance);
      }
      std::fprintf(stderr, "\rrappids-rendered (%s): %llu / %llu scenes", model.name,
                   (unsigned long long)k + 1, (unsigned long long)scenes);
    }
    std::fprintf(stderr, "\n");
    total_contradicted_image += contradicted_image;
    rows.push_back({{"sensor_model", model.name},
                    {"checks", checks},
                    {"free_fraction", double(free) / checks},
                    {"contradicted_free_by_image", contradicted_image},
                    {"contradicted_free_by_world", collides_world},
                    {"worst_world_clearance_of_free_m", free ? worst_clearance : 0.0}});
  }
  return {{"experiment", "rappids-rendered"}, {"width", width}, {"height", height},
          {"scenes", scenes}, {"trajectories_per_scene", kTrajectories}, {"vehicle_radius", radius},
          {"models", rows}, {"contradicted_free", total_contradicted_image}};
}

// Figure 6.5: candidates the planner evaluates within a budget, mean and median over scenes.
json RappidsBudget(uint64_t scenes, uint64_t seed, int width, int height,
                   const std::vector<double>& budgets_ms, bool near_cut) {
  json rows = json::array();
  for (double budget : budgets_ms) {
    Random rng(seed);
    std::vector<double> counts;
    uint64_t found = 0, verified = 0;
    for (uint64_t k = 0; k < scenes; ++k) {
      RappidsScene scene = DrawRappidsScene(width, height, rng, 0);
      scene.problem.depth->near_cut = near_cut;
      scene.problem.budget = PlanBudget{budget, 0, rng.Next()};
      const PlanResult r = Plan(scene.problem);
      counts.push_back(r.stats.candidates);
      if (!r.found) continue;
      ++found;
      std::unique_ptr<DepthGroundTruth> truth;
      Must(DepthGroundTruth::Create(*scene.problem.depth->image, &truth));
      const Trajectory s_C = FocalPointPath(r.best);
      verified += truth->Check(s_C, FocalPointRadius(scene.problem.initial, scene.problem.limits.radius),
                               kTolerance).label == CollisionLabel::kFree;
    }
    std::sort(counts.begin(), counts.end());
    double mean = 0;
    for (double c : counts) mean += c / counts.size();
    rows.push_back({{"budget_ms", budget}, {"mean_candidates", mean},
                    {"median_candidates", counts[counts.size() / 2]},
                    {"found_fraction", double(found) / scenes},
                    {"contradicted_free", found - verified}});
    std::fprintf(stderr, "rappids-budget: %g ms done\n", budget);
  }
  return {{"experiment", "rappids-budget"}, {"width", width}, {"height", height}, {"near_cut", near_cut},
          {"scenes", scenes}, {"budgets", rows},
          {"public_implementation_this_machine",
           {{"mean", {420, 10000, 29000, 140000, 260000}}, {"median_1_5_10_30_ms", {40, 600, 3900, 117000}}}}};
}

// Real frames (not in the paper): the frames of scenes/examples/real/ under the no-return
// policies, hovering and at 1 m/s along z_C. Per frame, policy and speed: the share of `seeds`
// plans (20 ms budget, radius 0.25 m) that found a trajectory, their candidates and pyramids;
// every returned trajectory is checked by the ground truth of the interpreted image (must be 0
// contradicted) and of the measured surfaces alone (no hole rule, no-returns free, no range or
// field-of-view limit: 0 means no plan passes behind anything the sensor saw). Conservativeness:
// `kConservativenessChecks` candidates drawn as the planner draws them, fast label against the
// interpreted image's ground truth.
json RealFrames(const std::string& directory, uint64_t seeds, uint64_t seed) {
  struct Policy {
    const char* name;
    DepthOptions::NoReturn no_return;
    DepthOptions::HoleFill hole_fill;
  };
  const Policy policies[] = {
      {"default: near field + holes (32 px)", DepthOptions::NoReturn::kUnknownBeyondNearField,
       DepthOptions::HoleFill::kNearestRim},
      {"near field, no hole fill", DepthOptions::NoReturn::kUnknownBeyondNearField,
       DepthOptions::HoleFill::kNone},
      {"strict: unknown from min_range", DepthOptions::NoReturn::kUnknown,
       DepthOptions::HoleFill::kNone},
      {"free to max range", DepthOptions::NoReturn::kFreeToMaxRange, DepthOptions::HoleFill::kNone},
  };
  constexpr int kConservativenessChecks = 1000;
  json rows = json::array();
  uint64_t total_contradicted = 0, total_behind_measured = 0;
  for (const RealDepthFrame& frame : RealDepthFrames()) {
    // The measured surfaces alone.
    DepthOptions measured_only;
    measured_only.no_return = DepthOptions::NoReturn::kFreeToMaxRange;
    measured_only.hole_fill = DepthOptions::HoleFill::kNone;
    measured_only.max_range = 1000;
    measured_only.fov_free_within = 1000;
    PlanProblem measured_problem;
    if (!RealFrameProblem(frame, directory, measured_only, Vec3::Zero(), &measured_problem).ok()) {
      std::fprintf(stderr, "real-frames: cannot read %s/%s\n", directory.c_str(), frame.file.c_str());
      std::exit(1);
    }
    std::unique_ptr<DepthGroundTruth> measured_truth;
    Must(DepthGroundTruth::Create(*measured_problem.depth->image, &measured_truth));
    for (const Policy& policy : policies) {
      DepthOptions options;
      options.no_return = policy.no_return;
      options.hole_fill = policy.hole_fill;
      PlanProblem base;
      Must(RealFrameProblem(frame, directory, options, Vec3::Zero(), &base));
      const DepthImage& image = *base.depth->image;
      std::unique_ptr<DepthGroundTruth> truth;
      Must(DepthGroundTruth::Create(image, &truth));
      const double radius = base.limits.radius;
      // Conservativeness on candidates drawn as the planner draws them, hovering.
      Random draw(seed);
      PyramidChecker checker(image, PyramidOptionsFor(*base.depth, radius, base.limits.min_section_time));
      uint64_t truth_free = 0, fast_free = 0, contradicted_checks = 0;
      for (int i = 0; i < kConservativenessChecks; ++i) {
        const double u = draw.Uniform(-0.5, image.width() - 0.5);
        const double v = draw.Uniform(-0.5, image.height() - 0.5);
        const double z = draw.Uniform(frame.target_depth_min, frame.target_depth_max);
        const double T = draw.Uniform(base.sampler.duration_min, base.sampler.duration_max);
        const Trajectory s_C =
            MinJerkTrajectory(base.initial, EndState::AtRest(image.Deproject(u, v, z)), T);
        const bool fast = checker.Check(s_C) == CollisionLabel::kFree;
        const bool exact = truth->Check(s_C, radius, kTolerance).label == CollisionLabel::kFree;
        truth_free += exact;
        fast_free += fast;
        contradicted_checks += fast && !exact;
      }
      total_contradicted += contradicted_checks;
      json speeds = json::array();
      for (double speed : {0.0, 1.0}) {
        uint64_t found = 0, contradicted = 0, behind_measured = 0;
        std::vector<double> candidates;
        double pyramids = 0;
        for (uint64_t k = 0; k < seeds; ++k) {
          PlanProblem problem = base;
          problem.initial.velocity = Vec3(0, 0, speed);
          problem.budget.seed = seed + k;
          const PlanResult r = Plan(problem);
          candidates.push_back(double(r.stats.candidates));
          pyramids += r.stats.pyramids;
          if (!r.found) continue;
          ++found;
          const Trajectory s_C = FocalPointPath(r.best);
          contradicted += truth->Check(s_C, radius, kTolerance).label == CollisionLabel::kCollides;
          behind_measured +=
              measured_truth->Check(s_C, radius, kTolerance).label == CollisionLabel::kCollides;
        }
        std::sort(candidates.begin(), candidates.end());
        double mean = 0;
        for (double c : candidates) mean += c / candidates.size();
        total_contradicted += contradicted;
        total_behind_measured += behind_measured;
        speeds.push_back({{"speed_mps", speed}, {"found_fraction", double(found) / seeds},
                          {"mean_candidates", mean},
                          {"median_candidates", candidates[candidates.size() / 2]},
                          {"mean_pyramids", pyramids / seeds},
                          {"contradicted_free", contradicted},
                          {"behind_measured_surface", behind_measured}});
      }
      const DepthPixelCounts& n = image.pixel_counts();
      rows.push_back({{"frame", frame.name}, {"policy", policy.name},
                      {"no_return_fraction", double(n.no_return) / n.pixels},
                      {"holes_filled_fraction", double(n.holes_filled) / n.pixels},
                      {"known_free_radius_m", image.KnownFreeRadius()},
                      {"ground_truth_free_fraction", double(truth_free) / kConservativenessChecks},
                      {"fast_free_fraction", double(fast_free) / kConservativenessChecks},
                      {"conservativeness",
                       truth_free ? double(truth_free - (fast_free - contradicted_checks)) / truth_free : 0.0},
                      {"contradicted_free_checks", contradicted_checks},
                      {"plans", speeds}});
      std::fprintf(stderr, "real-frames: %s, %s done\n", frame.name.c_str(), policy.name);
    }
  }
  return {{"experiment", "real-frames"}, {"seeds", seeds}, {"budget_ms", 20},
          {"vehicle_radius", RealFrameVehicle().radius}, {"rows", rows},
          {"contradicted_free", total_contradicted},
          {"behind_measured_surface", total_behind_measured}};
}

}  // namespace
}  // namespace rapidplan

int main(int argc, char** argv) {
  std::string experiment = "all";
  uint64_t trials = 1000000;
  uint64_t seed = 1;
  bool no_ground_truth = false;
  std::string json_path;
  CLI::App app{
      "rapidplan-bench-paper: chapters 5 and 6's Monte Carlo experiments on one thread, scalar\n"
      "kernels, every fast label cross-checked by the Embree ground truth.\n"
      "Experiments: random-sphere (Table 5.1), stopping-prisms (section 5.4), projectile\n"
      "(section 5.6), forest (broad phase, 10 / 100 / 1000 trees), rappids-conservativeness\n"
      "(Figure 6.4), rappids-check-time (Table 6.1), rappids-budget (Figure 6.5),\n"
      "rappids-rendered (ray-cast forests under five sensor models, labels against the image\n"
      "and the world), real-frames (the real depth frames of scenes/examples/real under the\n"
      "no-return policies), all."};
  app.add_option("--experiment", experiment, "which experiment")
      ->check(CLI::IsMember({"random-sphere", "stopping-prisms", "projectile", "forest",
                             "rappids-conservativeness", "rappids-check-time", "rappids-budget",
                             "rappids-rendered", "real-frames", "all"}))
      ->capture_default_str();
  app.add_option("--trials", trials,
                 "random-sphere: trajectories; stopping-prisms: batches of 100 (a tenth of it); "
                 "projectile: throws (a thousandth); forest: checks per size (a hundredth); "
                 "rappids-conservativeness / -check-time / -rendered: scenes of 1000 trajectories (a "
                 "thousandth); rappids-budget: scenes per budget (a ten-thousandth)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--seed", seed, "generator seed")->capture_default_str();
  app.add_flag("--no-ground-truth", no_ground_truth, "skip the ground-truth cross-check (faster)");
  bool no_near_ball = false, no_near_cut = false;
  app.add_flag("--no-near-ball", no_near_ball,
               "rappids-conservativeness / -check-time: without the near ball (kernels/pyramid.cc), "
               "for comparison");
  app.add_flag("--no-near-cut", no_near_cut,
               "rappids-conservativeness / -check-time / -budget: whole pyramids only, without the near-cut "
               "ones (kernels/pyramid.cc), for comparison");
  double fov_free_within = 0;
  app.add_option("--fov-free-within", fov_free_within,
                 "rappids-conservativeness: the scenes' l in m (free space outside the field of "
                 "view within l of the camera; default 1 m; the paper does not state its l)")
      ->check(CLI::PositiveNumber);
  app.add_option("--json", json_path, "also write the results to this JSON file");
  int width = 0, height = 0;
  std::vector<double> budgets_ms = {1, 5, 10, 30, 50};
  app.add_option("--width", width,
                 "rappids-*: image width (160 or 640 are the paper's; other sizes scale f). "
                 "Default: 160 for conservativeness and check time, 640 for the budget")
      ->check(CLI::PositiveNumber);
  app.add_option("--height", height, "rappids-*: image height (default: 3/4 of the width)")
      ->check(CLI::PositiveNumber);
  app.add_option("--budgets-ms", budgets_ms, "rappids-budget: planning budgets (ms)")
      ->capture_default_str();
  std::string real_frames_dir = "scenes/examples/real";
  app.add_option("--real-frames-dir", real_frames_dir,
                 "real-frames: the directory of the frames (scenes/examples/real/README.md)")
      ->capture_default_str();
  uint64_t real_frame_seeds = 50;
  app.add_option("--real-frame-seeds", real_frame_seeds, "real-frames: plans per frame, policy and speed")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  const bool cross_check = !no_ground_truth;
  nlohmann::json results = nlohmann::json::array();
  auto wants = [&](const char* name) { return experiment == name || experiment == "all"; };
  if (wants("random-sphere")) results.push_back(rapidplan::RandomSphere(trials, seed, cross_check));
  if (wants("stopping-prisms")) {
    results.push_back(rapidplan::StoppingPrisms(std::max<uint64_t>(1, trials / 10), seed, cross_check));
  }
  if (wants("projectile")) results.push_back(rapidplan::Projectile(std::max<uint64_t>(10, trials / 1000), seed));
  if (wants("forest")) results.push_back(rapidplan::Forest(std::max<uint64_t>(100, trials / 100), seed, cross_check));
  // Chapter 6: scenes of 1000 trajectories each, so --trials / 1000 scenes (at least 10).
  const uint64_t scenes = std::max<uint64_t>(10, trials / 1000);
  auto size = [&](int default_width, int* w, int* h) {
    *w = width ? width : default_width;
    *h = height ? height : *w * 3 / 4;
  };
  int w, h;
  if (wants("rappids-conservativeness")) {
    size(160, &w, &h);
    results.push_back(rapidplan::RappidsConservativeness(scenes, seed, w, h,
                                                         {!no_near_ball, !no_near_cut, fov_free_within}));
  }
  if (wants("rappids-check-time")) {
    size(160, &w, &h);
    results.push_back(rapidplan::RappidsCheckTime(scenes, seed, w, h, {!no_near_ball, !no_near_cut}));
  }
  if (wants("rappids-rendered")) {
    size(160, &w, &h);
    results.push_back(rapidplan::RappidsRendered(scenes, seed, w, h));
  }
  if (wants("real-frames")) {
    results.push_back(rapidplan::RealFrames(real_frames_dir, real_frame_seeds, seed));
  }
  if (wants("rappids-budget")) {
    size(640, &w, &h);
    results.push_back(rapidplan::RappidsBudget(std::max<uint64_t>(10, trials / 10000), seed, w, h, budgets_ms, !no_near_cut));
  }
  std::printf("%s\n", results.dump(2).c_str());
  if (!json_path.empty()) {
    std::ofstream out(json_path);
    out << results.dump(2) << "\n";
    if (!out) {
      std::fprintf(stderr, "cannot write %s\n", json_path.c_str());
      return 1;
    }
  }
  return 0;
}
