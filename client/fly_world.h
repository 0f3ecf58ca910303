// Worlds for `rapidplan-client fly` (docs/flight.md): the obstacles a simulated vehicle flies
// through, the start, the goal region and the initial exploration direction, drawn from a seed.
//
//  - "tunnel": the U-shaped tunnel of the dissertation's section 6.5. Leg 1 runs along +x
//    (x in [0, 20], y in [0, 2.5]), the base of the U along -y (x in [20, 22.5], y in [-3.5, 2.5])
//    and leg 2 back along -x (x in [0, 20], y in [-3.5, -1]); every leg 2.5 m high (z in [0, 2.5]).
//    Floor, ceiling, outer walls, the end caps and the 1 m wall between the legs are boxes. In the
//    legs, seeded obstacles every few metres: boxes on the floor, floor-to-ceiling poles, standing
//    cylinders, plates hanging from the ceiling and a wall across the leg with a narrow gap; each
//    leaves a passage wider than 1 m. Start (1, 1.25, 1.25) facing +x; goal: the ball of radius
//    1.5 m about (2, -2.25, 1.25), the far end of leg 2. Following the paper, the exploration
//    direction turns right (+x, -y, -x) when the vehicle is stuck.
//  - "forest": vertical trunks on a 40 x 16 m strip (x in [0, 40], y in [-8, 8]) between a floor
//    and a ceiling 4 m up, a 2 m clearing around the start (0, 0, 1.5); the goal is the ball of
//    radius 1.5 m about (38, 0, 1.5); exploration along +x.
//  - a file name: an OBJ mesh (scenes/obj_mesh.h, metres, world frame, z up) as the obstacles,
//    with start, goal and direction from the flags (FlyWorldOverrides); meshes are rendered and
//    judged exactly like convex obstacles.
//
// Example:
//   FlyWorld world;
//   std::string error = MakeFlyWorld("tunnel", /*seed=*/7, {}, &world);
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "kernels/convex_obstacle.h"
#include "kernels/ground_truth.h"

namespace rapidplan {

struct FlyWorld {
  std::string name;
  ConvexScene obstacles_W;              // every solid: walls, floor, ceiling, obstacles
  std::vector<TriangleMesh> meshes_W;   // static meshes (OBJ worlds)
  Vec3 start = Vec3::Zero();            // the vehicle's centre at t = 0, at rest
  Vec3 goal = Vec3::Zero();             // centre of the goal region (a ball)
  double goal_radius = 1.5;             // m
  Vec3 initial_direction = Vec3::UnitX();  // horizontal unit vector: exploration and camera yaw
  // The way to the goal, for measuring progress: a polyline from the start to the goal (the
  // tunnel's centre line; a straight line elsewhere). Not given to the planner.
  std::vector<Vec3> route;
  // Axis-aligned extent of the world, for drawing (top and side views).
  Vec3 extent_min = Vec3::Zero(), extent_max = Vec3::Zero();
};

// Start, goal and direction given on the command line; a set value replaces the world's.
struct FlyWorldOverrides {
  std::optional<Vec3> start, goal, direction;
  std::optional<double> goal_radius;
};

// Length of the route, and how far along it the point nearest to p lies (m).
double RouteLength(const FlyWorld& world);
double RouteProgress(const FlyWorld& world, const Vec3& p);

// "tunnel", "forest" or the path of an OBJ file (which needs --start and --goal). Returns "" or an
// error message (an unreadable OBJ file, a start inside an obstacle).
std::string MakeFlyWorld(const std::string& spec, uint64_t seed, const FlyWorldOverrides& overrides,
                         FlyWorld* out);

}  // namespace rapidplan
