// Why a plan found nothing, in the kernels' words: each reason from a search that really had it.
#include "kernels/plan_diagnostics.h"

#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/planner.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

bool Has(const PlanResult& r, DiagnosticCode code) {
  for (const Diagnostic& d : r.diagnostics) {
    if (d.code == code) return !d.message.empty();
  }
  return false;
}

// A wall at `depth` m filling a 64x48 image; the vehicle hovers at the focal point.
PlanProblem WallProblem(float depth) {
  const CameraIntrinsics k{64, 48, 60, 60, 31.5, 23.5};
  const std::vector<float> pixels(64 * 48, depth);
  auto image = std::make_shared<DepthImage>();
  EXPECT_OK(DepthImage::FromFloat32(k, pixels.data(), pixels.size(), {}, image.get()));
  PlanProblem p;
  p.gravity = Vec3(0, 9.81, 0);
  p.limits.radius = 0.2;
  DepthPlanScene scene;
  scene.image = image;
  scene.target_depth_min = 1;
  scene.target_depth_max = 2;
  p.depth = scene;
  p.sampler.duration_min = 1;
  p.sampler.duration_max = 2;
  p.budget.max_candidates = 400;
  return p;
}

TEST(PlanDiagnosticsTest, EveryCandidateInfeasible) {
  PlanProblem p = WallProblem(8);
  p.limits.thrust_max = 6;  // below hover thrust (9.81)
  const PlanResult r = Plan(p);
  EXPECT_FALSE(r.found);
  EXPECT_TRUE(Has(r, DiagnosticCode::kAllInfeasible));
  EXPECT_FALSE(Has(r, DiagnosticCode::kAllCollided));
}

TEST(PlanDiagnosticsTest, EveryCandidateLeavesTheFieldOfView) {
  PlanProblem p = WallProblem(8);
  p.initial.velocity = Vec3(-12, 0, 0);  // flung sideways out of the image, far beyond l
  p.limits.thrust_max = 1e4;
  p.limits.body_rate_max = 1e4;
  const PlanResult r = Plan(p);
  EXPECT_FALSE(r.found);
  EXPECT_GT(r.stats.colliding, 0u);
  EXPECT_GT(2 * r.stats.colliding_left_field_of_view, r.stats.colliding);
  EXPECT_TRUE(Has(r, DiagnosticCode::kAllLeftFieldOfView));
}

TEST(PlanDiagnosticsTest, EveryCandidateCollidesWithTheCausesCounted) {
  PlanProblem p = WallProblem(1.1f);  // the targets are behind the wall
  const PlanResult r = Plan(p);
  EXPECT_FALSE(r.found);
  EXPECT_TRUE(Has(r, DiagnosticCode::kAllCollided));
  EXPECT_EQ(r.stats.colliding_occupied + r.stats.colliding_left_field_of_view +
                r.stats.colliding_no_pyramid + r.stats.colliding_refused,
            r.stats.colliding);
  EXPECT_GT(r.stats.colliding_occupied, 0u);
}

TEST(PlanDiagnosticsTest, EveryCandidateLeavesTheRoom) {
  PlanProblem p;
  p.limits.radius = 0.1;
  p.scene.has_bounds = true;
  p.scene.bounds.half_extents = Vec3(1, 1, 1);
  p.sampler.end_position_min = Vec3(3, 3, 3);  // every end outside the room
  p.sampler.end_position_max = Vec3(4, 4, 4);
  p.sampler.duration_min = 2;
  p.sampler.duration_max = 3;
  p.budget.max_candidates = 200;
  const PlanResult r = Plan(p);
  EXPECT_FALSE(r.found);
  EXPECT_TRUE(Has(r, DiagnosticCode::kAllOutOfBounds));
}

TEST(PlanDiagnosticsTest, AFoundPlanHasNoReasonAndAFreeStartNoWarning) {
  PlanProblem p = WallProblem(8);
  const PlanResult r = Plan(p);
  EXPECT_TRUE(r.found);
  EXPECT_TRUE(r.diagnostics.empty());
  ASSERT_TRUE(r.depth_summary.has_value());
  EXPECT_NEAR(r.depth_summary->known_free_radius, 1.0, 1e-12);  // l: the wall is farther
  EXPECT_NEAR(r.depth_summary->start_clearance, 1.0 - 0.2 - 1e-6, 1e-9);
}

// The kernels refuse what would never end or cannot be searched, whatever the caller checked.
TEST(PlanValidationTest, PlanRefusesAProblemThatWouldNeverStop) {
  const PlanResult empty = Plan(PlanProblem{});
  EXPECT_EQ(empty.status.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(empty.status.message().find("budget: set time_ms or max_candidates"), std::string::npos);
  EXPECT_FALSE(empty.found);
  EXPECT_EQ(empty.stats.candidates, 0u);
  PlanProblem no_image = WallProblem(8);
  no_image.depth->image = nullptr;
  EXPECT_NE(Plan(no_image).status.message().find("no image"), std::string::npos);
  PlanProblem backwards = WallProblem(8);
  backwards.sampler.duration_min = 3;
  EXPECT_NE(Plan(backwards).status.message().find("sampler.duration"), std::string::npos);
  EXPECT_OK(Plan(WallProblem(8)).status);
}

}  // namespace
}  // namespace rapidplan
