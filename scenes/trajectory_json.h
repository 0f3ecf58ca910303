// The JSON trajectory-list format that `rapidplan-client check` reads (documented in
// scenes/README.md): each entry is either an explicit polynomial or end conditions from which the
// minimum-jerk primitive generates one.
//
//   {"trajectories": [
//     {"initial": {"position": [0, 0, 0], "velocity": [1, 0, 0], "acceleration": [0, 0, 0]},
//      "alpha": [0, 0, 0], "beta": [0, 0, 0], "gamma": [0, 0, 0], "duration": 2.0},
//     {"initial": {"position": [0, 0, 0]},
//      "end": {"position": [2, 1, 0], "free_velocity": [false, false, true]}, "duration": 1.5}
//   ]}
//
// Missing vectors are zero, missing flags false. Errors name the JSON path:
// `trajectories[2].duration must be positive`.
#pragma once

#include <string>
#include <vector>

#include "kernels/min_jerk.h"
#include "kernels/status.h"

namespace rapidplan {

struct TrajectoryEntry {
  bool generated = false;  // true: from `end`, false: explicit coefficients
  VehicleState initial;
  EndState end;            // generated entries
  Trajectory explicit_trajectory;  // explicit entries
  double duration = 0;

  // The trajectory the entry stands for (generated entries run the primitive).
  Trajectory Resolve() const;
};

Status ParseTrajectoriesJson(const std::string& text, std::vector<TrajectoryEntry>* entries);
Status LoadTrajectoriesFile(const std::string& path, std::vector<TrajectoryEntry>* entries);

}  // namespace rapidplan
