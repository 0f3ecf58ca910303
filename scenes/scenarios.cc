#include "scenes/scenarios.h"

#include <cmath>
#include <cstdlib>
#include <memory>

#include <Eigen/Geometry>

#include "scenes/depth_scenarios.h"

namespace rapidplan {
namespace {

constexpr double kPi = 3.14159265358979323846;

void PaperDefaults(PlanProblem* problem) {
  problem->gravity = Vec3(0, 0, -9.81);
  problem->limits = VehicleLimits{5.0, 30.0, 20.0, 0.0, 0.002};
  problem->cost = CostFunction{};
  problem->budget = PlanBudget{0.0, 100, 0};
}

void DrawStoppingPrisms(Random& rng, PlanProblem* problem) {
  static const ConvexScene scene = StoppingPrismsScene();
  PaperDefaults(problem);
  problem->scene = scene;
  problem->initial.position = Vec3(-2.5, 0, 0);
  problem->initial.velocity = UniformIn(rng, Vec3(2, -2, -2), Vec3(8, 2, 2));
  problem->initial.acceleration = UniformIn(rng, Vec3(4, -2, -2), Vec3(10, 2, 2));
  CandidateSampler& s = problem->sampler;
  s = CandidateSampler{};
  s.end_position_min = Vec3::Constant(-2.5);
  s.end_position_max = Vec3::Constant(2.5);
  s.duration_min = 0.5;
  s.duration_max = 2.0;
  s.end = EndCondition::kAtRest;
  problem->budget.seed = rng.Next();
}

void DrawRandomSphere(Random& rng, PlanProblem* problem) {
  PaperDefaults(problem);
  const Vec3 lo = Vec3::Constant(-4), hi = Vec3::Constant(4);
  problem->initial.position = Vec3::Zero();
  problem->initial.velocity = UniformIn(rng, lo, hi);
  problem->initial.acceleration = UniformIn(rng, lo, hi);
  const Vec3 center = UniformIn(rng, lo, hi);
  const double radius = rng.Uniform(0.1, 1.5);
  problem->scene = ConvexScene{};
  problem->scene.obstacles.push_back(ConvexObstacle::MakeSphere(center, radius));
  CandidateSampler& s = problem->sampler;
  s = CandidateSampler{};
  s.end_position_min = lo;
  s.end_position_max = hi;
  s.duration_min = 0.2;
  s.duration_max = 4.0;
  s.sample_end_velocity = true;
  s.end_velocity_min = lo;
  s.end_velocity_max = hi;
  s.sample_end_acceleration = true;
  s.end_acceleration_min = lo;
  s.end_acceleration_max = hi;
  problem->budget.seed = rng.Next();
}

void DrawForest(Random& rng, PlanProblem* problem) {
  PaperDefaults(problem);
  problem->limits.radius = 0.25;
  problem->scene = ForestScene(100, rng);
  problem->initial.position = Vec3(0, 0, 1.5);
  problem->initial.velocity = Vec3(rng.Uniform(2, 6), rng.Uniform(-1, 1), 0);
  problem->initial.acceleration = Vec3::Zero();
  CandidateSampler& s = problem->sampler;
  s = CandidateSampler{};
  s.end_position_min = Vec3(2, -5, 1);
  s.end_position_max = Vec3(12, 5, 2);
  s.duration_min = 1.5;
  s.duration_max = 4.0;
  s.end = EndCondition::kAtRest;
  problem->budget.seed = rng.Next();
}

// Section 6.4: two strips at U(1.5, 3) m across a synthetic image, the state drawn in C.
void DrawRappids(int width, int height, Random& rng, PlanProblem* problem) {
  PaperDefaults(problem);
  problem->limits.radius = kRappidsVehicleRadius;
  problem->gravity = Vec3(0, 9.81, 0);  // z_C horizontal, y_C down
  const SyntheticDepthImage scene = RenderStripScene(RappidsIntrinsics(width, height), rng.Next());
  auto image = std::make_shared<DepthImage>();
  const Status s = DepthImage::FromFloat32(scene.intrinsics, scene.depth.data(), scene.depth.size(),
                                           DepthOptions{}, image.get());
  if (!s.ok()) std::abort();  // the generator's own images are always valid
  problem->scene = ConvexScene{};
  problem->depth = DepthPlanScene{image, 1.5, 3.0, 0, 0};
  problem->initial = DrawRappidsInitialState(rng);
  problem->sampler = CandidateSampler{};
  problem->sampler.duration_min = 2.0;
  problem->sampler.duration_max = 3.0;
  problem->budget.seed = rng.Next();
}

// Section 6.4's state and candidates, in a rendered forest (scenes/depth_scenarios.h).
void DrawRenderedForest(int width, int height, Random& rng, PlanProblem* problem) {
  DrawRappids(width, height, rng, problem);
  const RenderedWorld world = RenderForestWorld(RappidsIntrinsics(width, height), rng.Next());
  auto image = std::make_shared<DepthImage>();
  const Status s = DepthImage::FromFloat32(world.intrinsics, world.depth.data(), world.depth.size(),
                                           DepthOptions{}, image.get());
  if (!s.ok()) std::abort();
  problem->depth->image = image;
}

}  // namespace

std::vector<std::string> ScenarioNames() {
  return {"stopping-prisms", "random-sphere",   "forest",
          "rappids-160x120", "rappids-640x480", "rendered-forest-160x120"};
}

ConvexScene ForestScene(int trees, Random& rng) {
  // A constant density of 0.05 trees per m^2 on a square centred on the origin, with a clearing of
  // radius 1.5 m around the origin so the start is never inside a trunk.
  const double side = std::sqrt(trees / 0.05);
  ConvexScene scene;
  while (static_cast<int>(scene.obstacles.size()) < trees) {
    const Vec3 base(rng.Uniform(-side / 2, side / 2), rng.Uniform(-side / 2, side / 2), 0);
    if (base.head<2>().norm() < 1.5) continue;
    scene.obstacles.push_back(
        ConvexObstacle::MakeCylinder(base, Vec3::UnitZ(), rng.Uniform(0.1, 0.3), 10.0));
  }
  return scene;
}

bool DrawScenarioProblem(const std::string& name, Random& rng, PlanProblem* problem) {
  if (name == "stopping-prisms") {
    DrawStoppingPrisms(rng, problem);
    return true;
  }
  if (name == "random-sphere") {
    DrawRandomSphere(rng, problem);
    return true;
  }
  if (name == "forest") {
    DrawForest(rng, problem);
    return true;
  }
  if (name == "rappids-160x120") {
    DrawRappids(160, 120, rng, problem);
    return true;
  }
  if (name == "rappids-640x480") {
    DrawRappids(640, 480, rng, problem);
    return true;
  }
  if (name == "rendered-forest-160x120") {
    DrawRenderedForest(160, 120, rng, problem);
    return true;
  }
  return false;
}

Trajectory DrawRandomSphereTrajectory(Random& rng) {
  const VehicleState start{Vec3::Zero(), UniformIn(rng, -4, 4), UniformIn(rng, -4, 4)};
  EndState end;
  end.position = UniformIn(rng, -4, 4);
  end.velocity = UniformIn(rng, -4, 4);
  end.acceleration = UniformIn(rng, -4, 4);
  return MinJerkTrajectory(start, end, rng.Uniform(0.2, 4));
}

ConvexObstacle DrawRandomSphereObstacle(Random& rng) {
  const Vec3 center = UniformIn(rng, -4, 4);
  return ConvexObstacle::MakeSphere(center, rng.Uniform(0.1, 1.5));
}

ConvexScene StoppingPrismsScene() {
  // Vertical 0.5 x 0.5 x 5 m prisms standing across the start's path, and two tilted +-45 deg
  // about x, leaning across the far half of the end-position cube.
  const Vec3 half(0.25, 0.25, 2.5);
  const Eigen::Matrix3d upright = Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d tilt_pos = Eigen::AngleAxisd(kPi / 4, Vec3::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d tilt_neg = Eigen::AngleAxisd(-kPi / 4, Vec3::UnitX()).toRotationMatrix();
  ConvexScene scene;
  scene.obstacles = {
      ConvexObstacle::MakeBox(Vec3(-1.0, -1.0, 0.0), half, upright),
      ConvexObstacle::MakeBox(Vec3(-1.0, 1.0, 0.0), half, upright),
      ConvexObstacle::MakeBox(Vec3(0.25, 0.0, 0.0), half, upright),
      ConvexObstacle::MakeBox(Vec3(1.5, -1.0, 0.0), half, tilt_pos),
      ConvexObstacle::MakeBox(Vec3(1.5, 1.0, 0.0), half, tilt_neg),
  };
  return scene;
}

}  // namespace rapidplan
