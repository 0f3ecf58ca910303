// The JSON scene format for convex obstacles (documented in scenes/README.md): read and write.
//
//   {
//     "obstacles": [
//       {"id": "ball", "sphere": {"center": [1, 0, 0], "radius": 0.5}},
//       {"box": {"center": [0, 2, 0], "half_extents": [0.25, 0.25, 2.5],
//                "orientation": [1, 0, 0, 0]},            // quaternion w, x, y, z; optional
//        "motion": [[0, 0, 3], [0, 0, -4.905]]}          // centre(t) = centre + sum m_k t^(k+1)
//     ],
//     "bounds": {"center": [0, 0, 0], "half_extents": [1.7, 2.7, 1.55]}  // optional room
//   }
//
//   Also "cylinder": {"base_center": [..], "axis": [0, 0, 1], "radius": r, "height": h} and
//   "polytope": {"planes": [{"normal": [..], "offset": o}, ..], "vertices": [[..], ..]}.
//
// Errors name the JSON path of the offending value: `obstacles[3].sphere.radius must be positive`.
#pragma once

#include <string>

#include "kernels/convex_obstacle.h"
#include "kernels/status.h"

namespace rapidplan {

Status ParseConvexSceneJson(const std::string& text, ConvexScene* scene);
Status LoadConvexSceneFile(const std::string& path, ConvexScene* scene);
std::string ConvexSceneToJson(const ConvexScene& scene);

}  // namespace rapidplan
