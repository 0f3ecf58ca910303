// Fuzz target: the convex scene JSON format (scenes/scene_json.h) on arbitrary text.
//
// Checked: parsing never crashes or throws; an accepted scene has only finite values, positive
// sizes and unit-length rotations (what the format promises the kernels), and writing it
// (ConvexSceneToJson) gives text that parses again into the same number and kinds of obstacles.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "kernels/convex_obstacle.h"
#include "scenes/scene_json.h"

namespace {

using rapidplan::ConvexObstacle;
using rapidplan::ConvexScene;

[[noreturn]] void Fail(const std::string& what, const std::string& text) {
  std::fprintf(stderr, "fuzz_scene_json: %s\n  scene: %.2000s\n", what.c_str(), text.c_str());
  std::abort();
}

void CheckObstacle(const ConvexObstacle& o, const std::string& text) {
  if (!o.center.allFinite() || !o.R_WB.allFinite()) Fail("a non-finite obstacle", text);
  const double orthogonality = (o.R_WB.transpose() * o.R_WB - Eigen::Matrix3d::Identity()).norm();
  if (orthogonality > 1e-6) Fail("an obstacle rotation that is not orthonormal", text);
  for (const rapidplan::Vec3& m : o.motion) {
    if (!m.allFinite()) Fail("a non-finite motion coefficient", text);
  }
  switch (o.kind) {
    case ConvexObstacle::Kind::kSphere:
      if (!(o.radius > 0) || !std::isfinite(o.radius)) Fail("a sphere radius not positive", text);
      break;
    case ConvexObstacle::Kind::kBox:
      if (!(o.half_extents.minCoeff() > 0) || !o.half_extents.allFinite()) {
        Fail("box half extents not positive", text);
      }
      break;
    case ConvexObstacle::Kind::kCylinder:
      if (!(o.radius > 0) || !(o.height > 0) || !std::isfinite(o.radius) ||
          !std::isfinite(o.height)) {
        Fail("a cylinder size not positive", text);
      }
      break;
    case ConvexObstacle::Kind::kPolytope:
      if (!o.polytope) Fail("a polytope obstacle without a polytope", text);
      break;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  ConvexScene scene;
  if (!rapidplan::ParseConvexSceneJson(text, &scene).ok()) return 0;
  for (const ConvexObstacle& o : scene.obstacles) CheckObstacle(o, text);
  if (scene.has_bounds && (!scene.bounds.center.allFinite() ||
                           !(scene.bounds.half_extents.minCoeff() > 0))) {
    Fail("bounds not finite and positive", text);
  }

  const std::string written = rapidplan::ConvexSceneToJson(scene);
  ConvexScene again;
  const rapidplan::Status reread = rapidplan::ParseConvexSceneJson(written, &again);
  if (!reread.ok()) Fail("the written scene does not parse: " + reread.message() + "\n  written: " + written, text);
  if (again.obstacles.size() != scene.obstacles.size() || again.has_bounds != scene.has_bounds) {
    Fail("the written scene parses into a different scene", text);
  }
  for (size_t i = 0; i < scene.obstacles.size(); ++i) {
    if (again.obstacles[i].kind != scene.obstacles[i].kind ||
        again.obstacles[i].moving != scene.obstacles[i].moving) {
      Fail("obstacle " + std::to_string(i) + " changed kind after writing and reading", text);
    }
  }
  return 0;
}
