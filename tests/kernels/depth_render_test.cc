// Depth rendering (kernels/depth_render.h): depths against closed forms, supersampling, misses,
// noise and dropout statistics, bad options; and the depth planner's FREE labels on rendered
// images, checked against both the image and the world it was rendered from.
#include "kernels/depth_render.h"

#include <cmath>
#include <cstring>
#include <memory>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "kernels/depth_ground_truth.h"
#include "kernels/ground_truth.h"
#include "kernels/pyramid.h"
#include "scenes/depth_scenarios.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

const CameraIntrinsics kCamera{64, 48, 50, 52, 31.5, 23.5};

std::vector<float> Render(const ConvexScene& world, const RenderOptions& options = {},
                          const CameraPose& camera = ForwardCamera(Vec3::Zero())) {
  std::vector<float> depth;
  const Status s = RenderDepth(world, {}, camera, kCamera, options, &depth);
  EXPECT_OK(s);
  return depth;
}

TEST(DepthRenderTest, AWallFacingTheCameraReadsItsDistanceEverywhere) {
  ConvexScene world;
  world.obstacles.push_back(ConvexObstacle::MakeBox(Vec3(3.25, 0, 0), Vec3(0.25, 20, 20)));
  for (float z : Render(world)) EXPECT_NEAR(z, 3.0, 1e-5);
}

TEST(DepthRenderTest, SpheresCylindersAndBoxesMatchTheirClosedForms) {
  const CameraPose camera = ForwardCamera(Vec3::Zero());
  ConvexScene world;
  world.obstacles.push_back(ConvexObstacle::MakeSphere(Vec3(4, 0, 0), 1.0));
  std::vector<float> depth = Render(world);
  // The centre pixel's ray (31.5, 23.5 is between pixels: use the exact ray of pixel 31, 23).
  auto ray_W = [&](int col, int row) {
    return Vec3(camera.R_WC * Vec3((col - kCamera.cx) / kCamera.fx, (row - kCamera.cy) / kCamera.fy, 1));
  };
  int hits = 0;
  for (int row = 0; row < 48; ++row) {
    for (int col = 0; col < 64; ++col) {
      const Vec3 d = ray_W(col, row);
      // |t d - c|^2 = R^2, smaller root.
      const Vec3 c(4, 0, 0);
      const double a = d.squaredNorm(), b = -d.dot(c), q = c.squaredNorm() - 1.0;
      const double disc = b * b - a * q;
      const float z = depth[row * 64 + col];
      if (disc < 0) {
        EXPECT_EQ(z, 10.0f);
      } else {
        ++hits;
        EXPECT_NEAR(z, (-b - std::sqrt(disc)) / a, 1e-6);
      }
    }
  }
  EXPECT_GT(hits, 100);

  // A vertical cylinder straight ahead: the centre column meets it at x = 4 - R.
  ConvexScene trunk;
  trunk.obstacles.push_back(ConvexObstacle::MakeCylinder(Vec3(4, 0, -5), Vec3::UnitZ(), 0.5, 10));
  depth = Render(trunk);
  const Vec3 d = ray_W(31, 23);  // nearly straight ahead
  const double lateral = std::hypot(d.y(), 0.0);
  EXPECT_NEAR(depth[23 * 64 + 31], (4 - std::sqrt(0.25 - lateral * lateral * 16)) / 1.0, 2e-3);

  // Random oriented boxes: Embree's hits against the slab method in the box frame.
  Random rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const Vec3 center(rng.Uniform(2, 6), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    const Vec3 half(rng.Uniform(0.1, 1), rng.Uniform(0.1, 1), rng.Uniform(0.1, 1));
    const Eigen::Matrix3d R =
        (Eigen::AngleAxisd(rng.Uniform(0, 3), Vec3::UnitZ()) *
         Eigen::AngleAxisd(rng.Uniform(0, 3), Vec3::UnitX()))
            .toRotationMatrix();
    ConvexScene box;
    box.obstacles.push_back(ConvexObstacle::MakeBox(center, half, R));
    depth = Render(box);
    for (int row = 0; row < 48; row += 3) {
      for (int col = 0; col < 64; col += 3) {
        const Vec3 o_B = R.transpose() * (-center), d_B = R.transpose() * ray_W(col, row);
        double enter = -1e300, exit = 1e300;
        for (int i = 0; i < 3; ++i) {
          double t0 = (-half[i] - o_B[i]) / d_B[i], t1 = (half[i] - o_B[i]) / d_B[i];
          if (t0 > t1) std::swap(t0, t1);
          enter = std::max(enter, t0);
          exit = std::min(exit, t1);
        }
        const float z = depth[row * 64 + col];
        if (enter <= exit && enter > 0) {
          // Within float precision, or a graze of an edge that float rounding may miss.
          if (std::abs(z - enter) > 1e-4) EXPECT_LT(exit - enter, 1e-3) << col << " " << row;
        } else if (!(enter <= exit)) {
          if (z != 10.0f) EXPECT_LT(std::abs(z - enter), 1e-3) << col << " " << row;
        }
      }
    }
  }
}

TEST(DepthRenderTest, MissesReadTheBackgroundAndSupersamplingKeepsTheNearest) {
  ConvexScene empty;
  RenderOptions options;
  for (float z : Render(empty, options)) EXPECT_EQ(z, 10.0f);
  options.background = RenderOptions::Background::kNoReturn;
  for (float z : Render(empty, options)) EXPECT_TRUE(std::isnan(z));  // REP 118 no return

  // A thin pole between pixel centres: one ray per pixel can miss it, 3 x 3 rays spanning each
  // pixel's square (edges included) cannot.
  ConvexScene pole;
  // At 5 m a pixel is 0.1 m wide; a 1 cm pole halfway between the columns 40 and 41.
  const double y = -(40.5 - kCamera.cx) / kCamera.fx * 5;
  pole.obstacles.push_back(ConvexObstacle::MakeCylinder(Vec3(5, y, -5), Vec3::UnitZ(), 0.005, 10));
  const std::vector<float> one = Render(pole);
  options = RenderOptions{};
  options.samples_per_axis = 3;
  const std::vector<float> nine = Render(pole, options);
  int seen_one = 0, seen_nine = 0;
  for (int i = 0; i < 64 * 48; ++i) {
    seen_one += one[i] < 10;
    seen_nine += nine[i] < 10;
    EXPECT_LE(nine[i], one[i]);
  }
  EXPECT_EQ(seen_one, 0);
  EXPECT_GE(seen_nine, 48);
}

TEST(DepthRenderTest, NoiseAndDropoutHaveTheirStatistics) {
  ConvexScene world;
  world.obstacles.push_back(ConvexObstacle::MakeBox(Vec3(2.25, 0, 0), Vec3(0.25, 20, 20)));
  RenderOptions options;
  options.noise_sigma0 = 0.002;
  options.noise_sigma2 = 0.002;  // sigma(2 m) = 0.01 m
  options.dropout = 0.25;
  options.seed = 9;
  const std::vector<float> depth = Render(world, options);
  double sum = 0, sum2 = 0;
  int valid = 0, dropped = 0;
  for (float z : depth) {
    if (std::isnan(z)) {
      ++dropped;
      continue;
    }
    ++valid;
    sum += z - 2.0;
    sum2 += (z - 2.0) * (z - 2.0);
  }
  const double mean = sum / valid, sigma = std::sqrt(sum2 / valid - mean * mean);
  EXPECT_NEAR(mean, 0, 0.002);
  EXPECT_NEAR(sigma, 0.01, 0.001);
  EXPECT_NEAR(double(dropped) / depth.size(), 0.25, 0.03);
  const std::vector<float> again = Render(world, options);  // seeded: the same bits (NaN too)
  ASSERT_EQ(again.size(), depth.size());
  EXPECT_EQ(std::memcmp(again.data(), depth.data(), depth.size() * sizeof(float)), 0);
}

TEST(DepthRenderTest, BadOptionsAreRefusedByName) {
  std::vector<float> depth;
  RenderOptions options;
  options.samples_per_axis = 0;
  Status s = RenderDepth({}, {}, ForwardCamera(Vec3::Zero()), kCamera, options, &depth);
  EXPECT_NE(s.message().find("samples_per_axis"), std::string::npos) << s.message();
  options = RenderOptions{};
  options.dropout = std::nan("");
  s = RenderDepth({}, {}, ForwardCamera(Vec3::Zero()), kCamera, options, &depth);
  EXPECT_NE(s.message().find("dropout"), std::string::npos) << s.message();
  CameraIntrinsics bad = kCamera;
  bad.fx = 0;
  s = RenderDepth({}, {}, ForwardCamera(Vec3::Zero()), bad, {}, &depth);
  EXPECT_NE(s.message().find("fx"), std::string::npos) << s.message();
  CameraPose skew = ForwardCamera(Vec3::Zero());
  skew.R_WC(0, 0) = 2;
  s = RenderDepth({}, {}, skew, kCamera, {}, &depth);
  EXPECT_NE(s.message().find("R_WC"), std::string::npos) << s.message();
  TriangleMesh broken;
  broken.vertices_W = {Vec3::Zero()};
  broken.triangles = {Eigen::Vector3i(0, 0, 3)};
  s = RenderDepth({}, {broken}, ForwardCamera(Vec3::Zero()), kCamera, {}, &depth);
  EXPECT_NE(s.message().find("meshes[0].triangles[0]"), std::string::npos) << s.message();
}

// The depth planner on rendered forests. Against the image (the checker's contract) FREE is never
// contradicted. Against the world, an image samples each pixel's frustum at one ray (or s x s),
// so FREE may be contradicted only by what fits between rays: the world clearance of a FREE
// trajectory stays above r minus the width of a pixel's footprint at the candidates' depths.
TEST(DepthRenderTest, FreeOnRenderedImagesHoldsAgainstTheImageAndNearlyAgainstTheWorld) {
  const CameraIntrinsics camera = RappidsIntrinsics(160, 120);
  const double r = 0.2;
  int free = 0, checked = 0, world_contradicted = 0;
  double worst_world_clearance = 1e300;
  for (int scene = 0; scene < 8; ++scene) {
    RenderOptions options;
    options.samples_per_axis = scene % 2 ? 3 : 1;
    const RenderedWorld world = RenderForestWorld(camera, 100 + scene, options);
    DepthImage image;
    ASSERT_OK(DepthImage::FromFloat32(camera, world.depth.data(), world.depth.size(), {}, &image));
    std::unique_ptr<DepthGroundTruth> image_truth;
    ASSERT_OK(DepthGroundTruth::Create(image, &image_truth));
    std::unique_ptr<GroundTruth> world_truth;
    ASSERT_OK(GroundTruth::Create(world.world_W, {}, &world_truth));
    PyramidChecker::Options checker_options;
    checker_options.vehicle_radius = r;
    PyramidChecker checker(image, checker_options);
    Random rng(scene);
    const VehicleState start = DrawRappidsInitialState(rng);
    for (int c = 0; c < 150; ++c) {
      const Trajectory s_C = DrawRappidsCandidate(camera, start, rng).trajectory;
      ++checked;
      if (checker.Check(s_C) != CollisionLabel::kFree) continue;
      ++free;
      EXPECT_EQ(image_truth->Check(s_C, r, 1e-6).label, CollisionLabel::kFree);
      const GroundTruthResult in_world = world_truth->Check(ToWorld(s_C, world.camera), 0.0, 1e-6);
      worst_world_clearance = std::min(worst_world_clearance, in_world.clearance);
      world_contradicted += in_world.clearance < r;
    }
  }
  std::printf("[ rendered ] %d of %d FREE; against the world %d within r, worst clearance %.4f m\n",
              free, checked, world_contradicted, worst_world_clearance);
  EXPECT_GT(free, 50);
  // A pixel at 3 m is 3 / 96.66 = 3.1 cm wide.
  EXPECT_GT(worst_world_clearance, r - 0.05);
}

}  // namespace
}  // namespace rapidplan
