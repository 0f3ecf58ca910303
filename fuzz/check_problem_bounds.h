// What the labelling fuzz targets (fuzz_check_request, fuzz_label_request) share: which validated
// problems are small enough to label in process, how far a problem reaches, and the bounds it is
// labelled under.
//
//   if (!SmallCheckProblem(problem)) return 0;
//   const bool room_scale = RoomScale(problem);
//   if (!BoundLabelling(room_scale, &problem)) return 0;
//   // CheckTrajectories(problem, ...); assert the soundness contract only when room_scale
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>

#include "kernels/check_trajectories.h"

namespace rapidplan::fuzz {

// At most 8 items (4 with the ground truth), 16 obstacles, 256 mesh triangles and 4096 depth
// pixels (1024 with the ground truth).
inline bool SmallCheckProblem(const CheckProblem& p) {
  const bool truth = p.options.ground_truth;
  if (p.trajectories.size() > (truth ? 4u : 8u)) return false;
  if (p.depth) {
    const DepthImage& image = *p.depth->image;
    return static_cast<uint64_t>(image.width()) * image.height() <= (truth ? 1024u : 4096u);
  }
  size_t triangles = 0;
  for (const TriangleMesh& m : p.meshes) triangles += m.triangles.size();
  return p.scene.obstacles.size() <= 16 && triangles <= 256;
}

// The largest coordinate the problem reaches (trajectory samples, obstacle reference points).
inline double CheckProblemExtent(const CheckProblem& p) {
  double extent = 0;
  for (const Trajectory& t : p.trajectories) {
    for (int i = 0; i <= 64; ++i) extent = std::max(extent, t.Position(t.duration * i / 64).norm());
  }
  for (const ConvexObstacle& o : p.scene.obstacles) {
    extent = std::max({extent, o.center.norm(), o.half_extents.norm(), o.radius, o.height});
    if (o.moving) {
      for (const Trajectory& t : p.trajectories) {
        extent = std::max(extent, o.Displacement(t.duration).norm());
      }
    }
  }
  return extent;
}

// Room scale: |positions| <= 1e3 m and a tolerance of at most 1e-6 m, where the 1e-6 m margins of
// the soundness contract mean something in double precision.
inline bool RoomScale(const CheckProblem& p) {
  return CheckProblemExtent(p) <= 1e3 && p.options.tolerance <= 1e-6;
}

// At most 16 pyramids and no pyramid time limit; the ground truth at room scale only, with 10^4
// queries an item. Beyond room scale the ground truth on a trajectory spanning ~1e10 m spends
// its whole query budget (10^6 distance queries: a minute under the sanitizers, past the
// fuzzer's timeout; the server bounds that by the call's deadline). At room scale too a graze
// along a 256-triangle mesh can spend the whole budget (the input
// fuzz/regressions/fuzz_check_request/ground-truth-query-budget-on-a-mesh); 10^4 queries settle
// every ordinary item, and an item that needs more ends with query_limit_reached, which the
// contract does not assert on. Returns false when nothing is left to check (a skip_fast request
// beyond room scale), which the kernels refuse: the input is then done.
inline bool BoundLabelling(bool room_scale, CheckProblem* p) {
  if (p->depth) {
    p->depth->max_pyramids =
        p->depth->max_pyramids == 0 ? 16 : std::min<size_t>(p->depth->max_pyramids, 16);
    p->depth->max_pyramid_time_ms = 0;
  }
  if (!room_scale) p->options.ground_truth = false;
  p->options.ground_truth_max_queries = 10000;
  return p->options.fast || p->options.ground_truth;
}

}  // namespace rapidplan::fuzz
