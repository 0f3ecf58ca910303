// The papers' Monte Carlo scenarios as planning problems drawn from a seeded generator.
//
//  - "stopping-prisms" (section 5.4): five 0.5 x 0.5 x 5 m prisms, two of them tilted by +-45 deg;
//    start at (-2.5, 0, 0) with v ~ (U(2, 8), U(-2, 2), U(-2, 2)) m/s and
//    a ~ (U(4, 10), U(-2, 2), U(-2, 2)) m/s^2; candidates end at rest at U(-2.5, 2.5)^3 after
//    T ~ U(0.5, 2) s. The dissertation shows the prisms only in Figure 5.2 and gives no coordinates;
//    the layout here is ours (scenes/examples/stopping-prisms.json is the same scene).
//  - "random-sphere" (section 5.4, Table 5.1): start at the origin with v, a ~ U(-4, 4)^3; one
//    sphere with centre ~ U(-4, 4)^3 and radius ~ U(0.1, 1.5); candidates end at U(-4, 4)^3 with
//    velocity and acceleration ~ U(-4, 4)^3 after T ~ U(0.2, 4) s.
//  - "forest": 100 vertical cylinders (trunks of radius U(0.1, 0.3) m, 10 m tall) at 0.05 trees
//    per m^2 around the start (0, 0, 1.5), v ~ (U(2, 6), U(-1, 1), 0) m/s; candidates end at rest
//    in [2, 12] x [-5, 5] x [1, 2] after T ~ U(1.5, 4) s; vehicle radius 0.25 m. Not from the
//    paper: it exercises the broad phase (kernels/obstacle_index.h).
//  - "rappids-160x120", "rappids-640x480" (section 6.4): a synthetic depth image of two 20 cm
//    strips at U(1.5, 3) m over a background at the 10 m max range (scenes/depth_scenarios.h);
//    the state in the camera frame C: v ~ (U(-1, 1), U(-1, 1), U(0, 4)) m/s, a = (0, U(-5, 5), 0)
//    m/s^2, gravity (0, 9.81, 0) (y_C down); candidates end at rest at a pixel drawn uniformly,
//    deprojected to U(1.5, 3) m, after T ~ U(2, 3) s; vehicle radius kRappidsVehicleRadius (the
//    dissertation does not give one).
//  - "rendered-forest-160x120": the same state and candidates in front of a forest of trunks and
//    boxes rendered by ray casting (RenderForestWorld in scenes/depth_scenarios.h).
// All: thrust in [5, 30] m/s^2, body rate <= 20 rad/s, t_min = 2 ms, a point vehicle (radius 0)
// as in the paper (forest: 0.25 m), gravity (0, 0, -9.81), a budget of 100 candidates (the
// paper's batch size).
#pragma once

#include <string>
#include <vector>

#include "kernels/planner.h"
#include "kernels/random.h"

namespace rapidplan {

inline constexpr double kRappidsVehicleRadius = 0.2;  // m

// Names of the built-in scenarios, for --help and error messages.
std::vector<std::string> ScenarioNames();

// Draws one problem of the named scenario; false for an unknown name.
bool DrawScenarioProblem(const std::string& name, Random& rng, PlanProblem* problem);

// One trajectory of the random-sphere distribution (Table 5.1): from the origin with velocity and
// acceleration ~ U(-4, 4)^3 to an end position, velocity and acceleration ~ U(-4, 4)^3, T ~ U(0.2, 4) s.
Trajectory DrawRandomSphereTrajectory(Random& rng);
// Its obstacle: centre ~ U(-4, 4)^3, radius ~ U(0.1, 1.5).
ConvexObstacle DrawRandomSphereObstacle(Random& rng);

// The fixed scene of the stopping-prisms scenario.
ConvexScene StoppingPrismsScene();

// `trees` vertical cylinders at 0.05 per m^2 around the origin (a 1.5 m clearing at the origin).
ConvexScene ForestScene(int trees, Random& rng);

}  // namespace rapidplan
