#include "client/fly_world.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>

#include "kernels/random.h"
#include "scenes/obj_mesh.h"

namespace rapidplan {
namespace {

// An axis-aligned box from its corners.
ConvexObstacle BoxBetween(const Vec3& lo, const Vec3& hi) {
  return ConvexObstacle::MakeBox((lo + hi) / 2, (hi - lo).cwiseAbs() / 2);
}

// The tunnel's legs in their own coordinates: s along the leg from its entrance, w across it
// (0 to 2.5 m) and h up. Leg 1 starts at x = 0 and runs along +x; leg 2 starts at x = 20 and runs
// along -x (its w axis from the middle wall outwards, mirrored, which the obstacles do not mind).
constexpr double kLegLength = 20, kWidth = 2.5, kHeight = 2.5, kWall = 0.3, kMiddle = 1.0;
struct Leg {
  int index;
  Vec3 At(double s, double w, double h) const {
    return index == 0 ? Vec3(s, w, h) : Vec3(kLegLength - s, -kMiddle - w, h);
  }
  // The world box spanning [s0, s1] x [w0, w1] x [h0, h1] in leg coordinates.
  ConvexObstacle Box(double s0, double s1, double w0, double w1, double h0, double h1) const {
    const Vec3 a = At(s0, w0, h0), b = At(s1, w1, h1);
    return BoxBetween(a.cwiseMin(b), a.cwiseMax(b));
  }
};

// One seeded obstacle at distance s along the leg; each leaves a passage at least 1 m wide (and
// 1.2 m high under a plate) for the vehicle.
void AddTunnelObstacle(const Leg& leg, double s, Random& rng, ConvexScene* scene) {
  const int kind = std::min(4, static_cast<int>(rng.Uniform() * 5));
  std::vector<ConvexObstacle>& out = scene->obstacles;
  switch (kind) {
    case 0: {  // a box on the floor against one side
      const double across = rng.Uniform(0.5, 1.0), along = rng.Uniform(0.4, 0.8);
      const double height = rng.Uniform(0.5, 1.5);
      const bool near_side = rng.Uniform() < 0.5;
      const double w0 = near_side ? 0.0 : kWidth - across;
      out.push_back(leg.Box(s, s + along, w0, w0 + across, 0, height));
      break;
    }
    case 1: {  // a pole from floor to ceiling
      const double r = rng.Uniform(0.04, 0.08), w = rng.Uniform(0.5, 2.0);
      out.push_back(ConvexObstacle::MakeCylinder(leg.At(s, w, 0), Vec3::UnitZ(), r, kHeight));
      break;
    }
    case 2: {  // a standing cylinder off the middle
      const double r = rng.Uniform(0.2, 0.4), height = rng.Uniform(0.8, kHeight);
      const double w = rng.Uniform() < 0.5 ? rng.Uniform(0.4, 0.9) : rng.Uniform(1.6, 2.1);
      out.push_back(ConvexObstacle::MakeCylinder(leg.At(s, w, 0), Vec3::UnitZ(), r, height));
      break;
    }
    case 3: {  // a plate hanging from the ceiling across the whole leg
      const double bottom = rng.Uniform(1.5, 1.9);
      out.push_back(leg.Box(s, s + 0.02, 0, kWidth, bottom, kHeight));
      break;
    }
    default: {  // a wall across the leg with a narrow gap of full height
      const double gap = rng.Uniform(1.0, 1.2), w0 = rng.Uniform(0, kWidth - gap);
      if (w0 > 0.01) out.push_back(leg.Box(s, s + 0.1, 0, w0, 0, kHeight));
      if (w0 + gap < kWidth - 0.01) out.push_back(leg.Box(s, s + 0.1, w0 + gap, kWidth, 0, kHeight));
      break;
    }
  }
}

void MakeTunnel(uint64_t seed, FlyWorld* world) {
  ConvexScene& scene = world->obstacles_W;
  const double x_end = kLegLength + kWidth;          // far end of the base
  const double y_min = -kMiddle - kWidth, y_max = kWidth;
  const Vec3 lo(-kWall, y_min - kWall, -kWall), hi(x_end + kWall, y_max + kWall, kHeight + kWall);
  scene.obstacles.push_back(BoxBetween(lo, Vec3(hi.x(), hi.y(), 0)));                    // floor
  scene.obstacles.push_back(BoxBetween(Vec3(lo.x(), lo.y(), kHeight), hi));              // ceiling
  scene.obstacles.push_back(BoxBetween(Vec3(lo.x(), y_max, 0), Vec3(hi.x(), hi.y(), kHeight)));
  scene.obstacles.push_back(BoxBetween(Vec3(lo.x(), lo.y(), 0), Vec3(hi.x(), y_min, kHeight)));
  scene.obstacles.push_back(BoxBetween(Vec3(x_end, lo.y(), 0), Vec3(hi.x(), hi.y(), kHeight)));
  scene.obstacles.push_back(BoxBetween(Vec3(lo.x(), lo.y(), 0), Vec3(0, hi.y(), kHeight)));
  scene.obstacles.push_back(BoxBetween(Vec3(0, -kMiddle, 0), Vec3(kLegLength, 0, kHeight)));
  Random rng(seed);
  for (int index = 0; index < 2; ++index) {
    const Leg leg{index};
    for (double s = 4.0 + rng.Uniform(0, 1); s < kLegLength - 2.0; s += rng.Uniform(2.5, 3.5)) {
      AddTunnelObstacle(leg, s, rng, &scene);
    }
  }
  world->start = Vec3(1.0, kWidth / 2, kHeight / 2);
  world->goal = Vec3(2.0, -kMiddle - kWidth / 2, kHeight / 2);
  world->goal_radius = 1.5;
  world->initial_direction = Vec3::UnitX();
  const double x_turn = kLegLength + kWidth / 2;
  world->route = {world->start, Vec3(x_turn, kWidth / 2, kHeight / 2),
                  Vec3(x_turn, -kMiddle - kWidth / 2, kHeight / 2), world->goal};
  world->extent_min = lo;
  world->extent_max = hi;
}

void MakeForest(uint64_t seed, FlyWorld* world) {
  ConvexScene& scene = world->obstacles_W;
  const double length = 40, half_width = 8, height = 4;
  world->start = Vec3(0, 0, 1.5);
  world->goal = Vec3(length - 2, 0, 1.5);
  world->goal_radius = 1.5;
  world->initial_direction = Vec3::UnitX();
  world->extent_min = Vec3(-2, -half_width, -0.3);
  world->extent_max = Vec3(length, half_width, height + 0.3);
  scene.obstacles.push_back(BoxBetween(world->extent_min, Vec3(length, half_width, 0)));
  scene.obstacles.push_back(BoxBetween(Vec3(-2, -half_width, height), world->extent_max));
  Random rng(seed);
  int trees = 0;
  while (trees < 60) {
    const Vec3 base(rng.Uniform(1, length), rng.Uniform(-half_width, half_width), 0);
    const double r = rng.Uniform(0.1, 0.25);
    const Vec3 level(base.x(), base.y(), 1.5);
    if ((level - world->start).norm() < 2 + r || (level - world->goal).norm() < 2 + r) continue;
    scene.obstacles.push_back(ConvexObstacle::MakeCylinder(base, Vec3::UnitZ(), r, height));
    ++trees;
  }
}

std::string MakeObjWorld(const std::string& path, FlyWorld* world) {
  TriangleMesh mesh;
  const Status s = ReadObjMeshFile(path, &mesh);
  if (!s.ok()) return "--world: " + s.message();
  if (mesh.triangles.empty()) return "--world: " + path + " has no faces";
  Vec3 lo = mesh.vertices_W[0], hi = lo;
  for (const Vec3& v : mesh.vertices_W) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  world->extent_min = lo;
  world->extent_max = hi;
  world->meshes_W.push_back(std::move(mesh));
  return "";
}

}  // namespace

double RouteLength(const FlyWorld& world) {
  double length = 0;
  for (size_t i = 1; i < world.route.size(); ++i) length += (world.route[i] - world.route[i - 1]).norm();
  return length;
}

double RouteProgress(const FlyWorld& world, const Vec3& p) {
  double best_distance = std::numeric_limits<double>::infinity(), best = 0, along = 0;
  for (size_t i = 1; i < world.route.size(); ++i) {
    const Vec3 a = world.route[i - 1], ab = world.route[i] - a;
    const double length = ab.norm();
    const double s = length > 0 ? std::clamp((p - a).dot(ab) / (length * length), 0.0, 1.0) : 0;
    const double d = (a + s * ab - p).norm();
    if (d < best_distance) {
      best_distance = d;
      best = along + s * length;
    }
    along += length;
  }
  return best;
}

std::string MakeFlyWorld(const std::string& spec, uint64_t seed, const FlyWorldOverrides& overrides,
                         FlyWorld* out) {
  FlyWorld world;
  world.name = spec;
  std::string error;
  if (spec == "tunnel") {
    MakeTunnel(seed, &world);
  } else if (spec == "forest") {
    MakeForest(seed, &world);
  } else {
    if (!overrides.start || !overrides.goal) {
      return "--world " + spec + ": an OBJ world needs --start and --goal";
    }
    error = MakeObjWorld(spec, &world);
    if (!error.empty()) return error;
  }
  if (overrides.start) world.start = *overrides.start;
  if (overrides.goal) world.goal = *overrides.goal;
  if (overrides.goal_radius) world.goal_radius = *overrides.goal_radius;
  if (overrides.direction) {
    Vec3 d = *overrides.direction;
    d.z() = 0;
    if (d.norm() < 1e-9) return "--direction must have a horizontal component";
    world.initial_direction = d.normalized();
  }
  const bool tunnel_route = spec == "tunnel" && !overrides.start && !overrides.goal;
  if (!tunnel_route) world.route = {world.start, world.goal};
  // The drawing extent covers the start and the goal as well.
  const Vec3 r = Vec3::Constant(world.goal_radius);
  world.extent_min = world.extent_min.cwiseMin(world.start).cwiseMin(world.goal - r);
  world.extent_max = world.extent_max.cwiseMax(world.start).cwiseMax(world.goal + r);
  *out = std::move(world);
  return "";
}

}  // namespace rapidplan
