// Fuzz target: the trajectory-list JSON format (scenes/trajectory_json.h) on arbitrary text.
//
// Checked: parsing never crashes or throws; every accepted entry has a finite, positive duration
// and finite values, and resolving it (the minimum-jerk primitive for generated entries) does
// not crash.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "scenes/trajectory_json.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<rapidplan::TrajectoryEntry> entries;
  if (!rapidplan::ParseTrajectoriesJson(text, &entries).ok()) return 0;
  for (const rapidplan::TrajectoryEntry& e : entries) {
    const bool finite = std::isfinite(e.duration) && e.initial.position.allFinite() &&
                        e.initial.velocity.allFinite() && e.initial.acceleration.allFinite() &&
                        e.end.position.allFinite() && e.end.velocity.allFinite() &&
                        e.end.acceleration.allFinite() &&
                        e.explicit_trajectory.alpha.allFinite() &&
                        e.explicit_trajectory.beta.allFinite() &&
                        e.explicit_trajectory.gamma.allFinite();
    if (!finite || !(e.duration > 0)) {
      std::fprintf(stderr, "fuzz_trajectory_json: an accepted entry is not finite or has a "
                   "duration <= 0\n  input: %.2000s\n", text.c_str());
      std::abort();
    }
    const rapidplan::Trajectory t = e.Resolve();
    (void)t.Cost();
    (void)t.Position(t.duration);
  }
  return 0;
}
