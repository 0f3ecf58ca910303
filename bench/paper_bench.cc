// rapidplan-bench-paper: the Monte Carlo experiments of chapter 5, reproduced with the scalar
// kernels on one thread.
//
//   random-sphere    Table 5.1: label fractions and mean collision-check time per label, over
//                    input-feasible random trajectories against one random sphere.
//   stopping-prisms  Section 5.4 / Figure 5.2: batches of 100 stopping candidates from one state
//                    through five prisms; mean time to the first collision-free candidate,
//                    per-stage mean times, fraction collision-free.
//
// Times per label are measured by timing each label's group of cases as one loop (a clock read
// costs about as much as a short check), after a first pass that labels every case.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "kernels/convex_obstacle.h"
#include "kernels/feasibility.h"
#include "kernels/planner.h"
#include "kernels/random.h"
#include "scenes/scenarios.h"

namespace rapidplan {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

double Microseconds(Clock::duration d) { return std::chrono::duration<double, std::micro>(d).count(); }

Vec3 Draw(Random& rng, double lo, double hi) {
  return Vec3(rng.Uniform(lo, hi), rng.Uniform(lo, hi), rng.Uniform(lo, hi));
}

// Keeps the optimiser from dropping a loop whose results are otherwise unused.
volatile int g_sink = 0;

json RandomSphere(uint64_t trials, uint64_t seed) {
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
  std::vector<Case> cases;
  std::vector<Case> by_label[3];
  for (uint64_t done = 0; done < trials;) {
    cases.clear();
    while (cases.size() < chunk && done + cases.size() < trials) {
      EndState end;
      end.position = Draw(rng, -4, 4);
      end.velocity = Draw(rng, -4, 4);
      end.acceleration = Draw(rng, -4, 4);
      const VehicleState start{Vec3::Zero(), Draw(rng, -4, 4), Draw(rng, -4, 4)};
      const Trajectory traj = MinJerkTrajectory(start, end, rng.Uniform(0.2, 4));
      const ConvexObstacle sphere = ConvexObstacle::MakeSphere(Draw(rng, -4, 4), rng.Uniform(0.1, 1.5));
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
    }
    done += cases.size();
  }
  const double n = double(count[0] + count[1] + count[2]);
  json labels = json::object();
  const char* names[3] = {"FREE", "COLLIDES", "UNDECIDED"};
  for (int l = 0; l < 3; ++l) {
    labels[names[l]] = {{"count", count[l]},
                        {"fraction", count[l] / n},
                        {"mean_us", count[l] ? total_us[l] / count[l] : 0.0}};
  }
  return {{"experiment", "random-sphere"},
          {"trials", uint64_t(n)},
          {"drawn_including_infeasible", drawn},
          {"labels", labels},
          {"mean_check_us", (total_us[0] + total_us[1] + total_us[2]) / n},
          {"paper", {{"FREE", {{"fraction", 0.9599}, {"mean_us", 1.44}}},
                     {"COLLIDES", {{"fraction", 0.0401}, {"mean_us", 1.36}}},
                     {"UNDECIDED", {{"fraction", 0.0001}, {"mean_us", 11.59}}}}}};
}

json StoppingPrisms(uint64_t batches, uint64_t seed) {
  Random rng(seed);
  PlanProblem problem;
  const int kBatch = 100;
  std::vector<Trajectory> candidates(kBatch);
  std::vector<Feasibility> feasible(kBatch);
  double first_free_us = 0, generate_us = 0, feasibility_us = 0, collision_us = 0;
  uint64_t with_free = 0, generated = 0, feasibility_checked = 0, collision_checked = 0,
           collision_free = 0;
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
        if (CheckCollision(c, problem.scene, 0.0, problem.limits.min_section_time) ==
            CollisionLabel::kFree) {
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
      const CollisionLabel l = CheckCollision(candidates[i], problem.scene, 0.0, problem.limits.min_section_time);
      collision_free += l == CollisionLabel::kFree;
      ++collision_checked;
      sink += static_cast<int>(l);
    }
    Clock::time_point t3 = Clock::now();
    g_sink = sink;
    generate_us += Microseconds(t1 - t0);
    feasibility_us += Microseconds(t2 - t1);
    collision_us += Microseconds(t3 - t2);
    generated += kBatch;
    feasibility_checked += kBatch;
  }
  return {{"experiment", "stopping-prisms"},
          {"batches", batches},
          {"batch_size", kBatch},
          {"mean_time_to_first_free_us", with_free ? first_free_us / with_free : 0.0},
          {"batches_with_a_free_candidate", double(with_free) / batches},
          {"mean_generate_us", generate_us / generated},
          {"mean_feasibility_us", feasibility_us / feasibility_checked},
          {"mean_collision_us", collision_checked ? collision_us / collision_checked : 0.0},
          {"collision_free_fraction", collision_checked ? double(collision_free) / collision_checked : 0.0},
          {"paper", {{"mean_time_to_first_free_us", 14.6}, {"mean_generate_us", 0.1},
                     {"mean_feasibility_us", 0.5}, {"mean_collision_us", 7.7},
                     {"collision_free_fraction", 0.602}}}};
}

}  // namespace
}  // namespace rapidplan

int main(int argc, char** argv) {
  std::string experiment = "all";
  uint64_t trials = 1000000;
  uint64_t seed = 1;
  std::string json_path;
  CLI::App app{
      "rapidplan-bench-paper: chapter 5's Monte Carlo experiments on one thread, scalar kernels.\n"
      "Experiments: random-sphere (Table 5.1), stopping-prisms (section 5.4), all."};
  app.add_option("--experiment", experiment, "which experiment")
      ->check(CLI::IsMember({"random-sphere", "stopping-prisms", "all"}))
      ->capture_default_str();
  app.add_option("--trials", trials,
                 "random-sphere: trajectories; stopping-prisms: batches of 100 (a tenth of it)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--seed", seed, "generator seed")->capture_default_str();
  app.add_option("--json", json_path, "also write the results to this JSON file");
  CLI11_PARSE(app, argc, argv);

  nlohmann::json results = nlohmann::json::array();
  if (experiment == "random-sphere" || experiment == "all") {
    results.push_back(rapidplan::RandomSphere(trials, seed));
  }
  if (experiment == "stopping-prisms" || experiment == "all") {
    results.push_back(rapidplan::StoppingPrisms(std::max<uint64_t>(1, trials / 10), seed));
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
