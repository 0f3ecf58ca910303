// The central property at ctest scale for the depth checker: over 10^4 section 6.4 trajectories
// (and 10^4 more with near-cut pyramids), no FREE label of the pyramid checker is contradicted by
// the exact, occlusion- and field-of-view-aware ground truth (kernels/depth_ground_truth.h).
// rapidplan-bench-paper runs the same property over 10^7 trajectories (bench/RESULTS.md).
#include <cstdio>
#include <memory>

#include <gtest/gtest.h>

#include "kernels/depth_ground_truth.h"
#include "kernels/depth_image.h"
#include "kernels/pyramid.h"
#include "kernels/random.h"
#include "scenes/depth_scenarios.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

constexpr double kRadius = 0.2;        // the paper bench's vehicle radius
constexpr double kTolerance = 1e-6;    // the ground truth's default

struct Tally {
  int free = 0, checked = 0, contradicted = 0, truth_free = 0;
};

Tally CheckScenes(uint64_t seed, int scenes, int per_scene, bool near_cut, int max_pyramids) {
  Tally tally;
  Random rng(seed);
  for (int s = 0; s < scenes; ++s) {
    const SyntheticDepthImage synthetic = RenderStripScene(RappidsIntrinsics(160, 120), rng.Next());
    DepthImage image;
    EXPECT_TRUE(DepthImage::FromFloat32(synthetic.intrinsics, synthetic.depth.data(),
                                        synthetic.depth.size(), DepthOptions{}, &image)
                    .ok());
    std::unique_ptr<DepthGroundTruth> truth;
    EXPECT_OK(DepthGroundTruth::Create(image, &truth));
    PyramidChecker::Options options;
    options.vehicle_radius = kRadius;
    options.near_cut = near_cut;
    options.max_pyramids = max_pyramids;
    PyramidChecker checker(image, options);
    const VehicleState start = DrawRappidsInitialState(rng);
    for (int c = 0; c < per_scene; ++c) {
      const Trajectory s_C = DrawRappidsCandidate(synthetic.intrinsics, start, rng).trajectory;
      const CollisionLabel fast = checker.Check(s_C);
      const CollisionLabel exact = truth->Check(s_C, kRadius, kTolerance).label;
      ++tally.checked;
      tally.free += fast == CollisionLabel::kFree;
      tally.truth_free += exact == CollisionLabel::kFree;
      if (fast == CollisionLabel::kFree && exact == CollisionLabel::kCollides) {
        ++tally.contradicted;
        ADD_FAILURE() << "seed " << seed << " scene " << s << " candidate " << c
                      << ": FREE, but the ground truth finds a collision";
      }
    }
  }
  return tally;
}

TEST(RappidsSoundness, NoFreeLabelIsContradictedOverTenThousandTrajectories) {
  for (bool near_cut : {false, true}) {
    // Caps 0 (none) and 3 alternate by scene batch, so capped checkers are covered too.
    Tally total;
    for (int batch = 0; batch < 4; ++batch) {
      const Tally t = CheckScenes(1000 + batch + (near_cut ? 100 : 0), 25, 100, near_cut, batch % 2 ? 3 : 0);
      total.free += t.free;
      total.checked += t.checked;
      total.contradicted += t.contradicted;
      total.truth_free += t.truth_free;
    }
    std::printf("[ near-cut %d ] %d trajectories, %d FREE, %d free by the ground truth, %d "
                "contradicted\n",
                near_cut, total.checked, total.free, total.truth_free, total.contradicted);
    EXPECT_EQ(total.checked, 10000);
    EXPECT_EQ(total.contradicted, 0);
    EXPECT_GT(total.free, 300);  // the property is not vacuous
  }
}

}  // namespace
}  // namespace rapidplan
