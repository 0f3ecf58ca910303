// End to end on real depth frames (scenes/examples/real/): a real rapidplan-server on loopback
// plans on each frame as the camera wrote it (PNG16), every returned trajectory is checked by the
// server's own ground truth and by one of the measured surfaces alone (no hole rule, no-returns
// free, no range limit), and each depth rule and warning is seen to change the answer.
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "scenes/real_frames.h"
#include "tests/support/server_calls.h"
#include "tests/support/server_process.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

using testing::ServerProcess;

std::string ReadBytes(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::ostringstream out;
  out << file.rdbuf();
  return out.str();
}

void SetIntrinsics(const CameraIntrinsics& k, v1::DepthImage* image) {
  v1::CameraIntrinsics* in = image->mutable_intrinsics();
  in->set_width(k.width);
  in->set_height(k.height);
  in->set_fx(k.fx);
  in->set_fy(k.fy);
  in->set_cx(k.cx);
  in->set_cy(k.cy);
}

// The frame as its camera wrote it, with the server's default depth options.
v1::DepthScene FrameScene(const RealDepthFrame& frame) {
  v1::DepthScene scene;
  v1::DepthImage* image = scene.mutable_image();
  SetIntrinsics(frame.intrinsics, image);
  image->set_encoding(v1::DEPTH_ENCODING_PNG16);
  image->set_depth_scale(frame.depth_scale);
  image->set_data(ReadBytes(RAPIDPLAN_SOURCE_DIR "/scenes/examples/real/" + frame.file));
  EXPECT_GT(image->data().size(), 1000u) << frame.file;
  return scene;
}

void SetLimits(v1::VehicleLimits* limits) {
  const VehicleLimits v = RealFrameVehicle();
  limits->set_thrust_min(v.thrust_min);
  limits->set_thrust_max(v.thrust_max);
  limits->set_body_rate_max(v.body_rate_max);
  limits->set_radius(v.radius);
  limits->set_min_section_time(v.min_section_time);
}

// Hovering (or moving at `speed` along z_C) at the focal point, candidates at rest at the frame's
// target depths, a count-only budget (the answer does not depend on the machine's speed).
v1::PlanRequest FramePlan(const RealDepthFrame& frame, const v1::DepthScene& scene, double speed,
                          uint64_t seed) {
  v1::PlanRequest request;
  request.set_state_frame(v1::FRAME_CAMERA);
  request.mutable_state()->mutable_velocity()->set_z(speed);
  request.mutable_gravity()->set_y(9.81);
  SetLimits(request.mutable_limits());
  *request.mutable_depth() = scene;
  request.mutable_sampler()->mutable_pixel()->mutable_depth()->set_min(frame.target_depth_min);
  request.mutable_sampler()->mutable_pixel()->mutable_depth()->set_max(frame.target_depth_max);
  request.mutable_sampler()->mutable_duration()->set_min(1);
  request.mutable_sampler()->mutable_duration()->set_max(3);
  request.mutable_budget()->set_max_candidates(100000);
  request.mutable_budget()->set_seed(seed);
  return request;
}

bool HasDiagnostic(const google::protobuf::RepeatedPtrField<v1::Diagnostic>& diagnostics,
                   v1::DiagnosticCode code) {
  for (const v1::Diagnostic& d : diagnostics) {
    if (d.code() == code) return true;
  }
  return false;
}

class RealDepthTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(server_.address().empty());
    stub_ = v1::Planner::NewStub(
        grpc::CreateChannel(server_.address(), grpc::InsecureChannelCredentials()));
  }

  // Checks `trajectory` (camera frame) against `scene` with the ground truth only.
  v1::CheckResult GroundTruth(const v1::DepthScene& scene, const v1::Trajectory& trajectory) {
    v1::CheckRequest request;
    request.set_state_frame(v1::FRAME_CAMERA);
    request.mutable_gravity()->set_y(9.81);
    SetLimits(request.mutable_limits());
    *request.mutable_depth() = scene;
    *request.add_items()->mutable_explicit_() = trajectory;
    request.mutable_items(0)->mutable_explicit_()->set_frame(v1::FRAME_CAMERA);
    request.set_ground_truth(true);
    grpc::ClientContext context;
    context.set_deadline(testing::In(std::chrono::seconds(60)));
    v1::CheckResponse response;
    const grpc::Status status = stub_->Check(&context, request, &response);
    EXPECT_OK(status);
    return response.results_size() ? response.results(0) : v1::CheckResult();
  }

  ServerProcess server_{RAPIDPLAN_SERVER_BINARY};
  std::unique_ptr<v1::Planner::Stub> stub_;
};

// The acceptance case, end to end: every frame, hovering and at 1 m/s along z, default
// options: a trajectory is found, the server's ground truth of the same image agrees, and it
// passes behind no surface the sensor measured.
TEST_F(RealDepthTest, EveryFramePlansAndNoPlanPassesBehindAMeasuredSurface) {
  for (const RealDepthFrame& frame : RealDepthFrames()) {
    const v1::DepthScene scene = FrameScene(frame);
    v1::DepthScene measured_only = scene;
    measured_only.set_no_return(v1::NO_RETURN_FREE_TO_MAX_RANGE);
    measured_only.set_hole_fill(v1::HOLE_FILL_NONE);
    measured_only.set_max_range(100);
    measured_only.set_fov_free_within(100);
    for (double speed : {0.0, 1.0}) {
      for (uint64_t seed = 1; seed <= 3; ++seed) {
        SCOPED_TRACE(::testing::Message() << frame.name << ", " << speed << " m/s, seed " << seed);
        v1::PlanResponse response;
        const grpc::Status status =
            testing::CallPlan(stub_.get(), FramePlan(frame, scene, speed, seed), &response);
        ASSERT_OK(status);
        ASSERT_TRUE(response.found());
        EXPECT_GT(response.depth_frame().no_return(), 0u);  // real frames have holes
        EXPECT_GT(response.depth_frame().start_clearance(), 0);
        EXPECT_FALSE(HasDiagnostic(response.diagnostics(), v1::DIAGNOSTIC_START_NOT_FREE));
        const v1::CheckResult same = GroundTruth(scene, response.trajectory());
        EXPECT_EQ(same.ground_truth(), v1::LABEL_FREE) << "clearance " << same.clearance();
        EXPECT_EQ(same.fast(), v1::LABEL_FREE);
        const v1::CheckResult measured = GroundTruth(measured_only, response.trajectory());
        EXPECT_EQ(measured.ground_truth(), v1::LABEL_FREE) << "clearance " << measured.clearance();
      }
    }
  }
}

// The strict rule (no-return pixels unknown from min_range, no hole rule) is what every real
// frame planned nothing under: the reply now says why.
TEST_F(RealDepthTest, TheStrictRuleSaysTheStartIsNotFree) {
  const RealDepthFrame& frame = RealDepthFrames()[0];
  v1::DepthScene scene = FrameScene(frame);
  scene.set_no_return(v1::NO_RETURN_UNKNOWN);
  scene.set_hole_fill(v1::HOLE_FILL_NONE);
  v1::PlanResponse response;
  ASSERT_OK(testing::CallPlan(stub_.get(), FramePlan(frame, scene, 0, 1), &response));
  EXPECT_FALSE(response.found());
  EXPECT_LE(response.depth_frame().start_clearance(), 0);
  EXPECT_TRUE(HasDiagnostic(response.diagnostics(), v1::DIAGNOSTIC_START_NOT_FREE));
  EXPECT_TRUE(HasDiagnostic(response.diagnostics(), v1::DIAGNOSTIC_ALL_COLLIDED));
  for (const v1::Diagnostic& d : response.diagnostics()) EXPECT_FALSE(d.message().empty());
  // Check reports the same warning and the frame's pixels.
  v1::CheckRequest check;
  check.set_state_frame(v1::FRAME_CAMERA);
  SetLimits(check.mutable_limits());
  *check.mutable_depth() = scene;
  v1::Trajectory* item = check.add_items()->mutable_explicit_();
  item->set_duration(1);
  item->mutable_alpha()->set_z(1);
  grpc::ClientContext context;
  v1::CheckResponse checked;
  ASSERT_OK(stub_->Check(&context, check, &checked));
  EXPECT_TRUE(HasDiagnostic(checked.diagnostics(), v1::DIAGNOSTIC_START_NOT_FREE));
  EXPECT_EQ(checked.depth_frame().pixels(), 640u * 480);
  EXPECT_EQ(checked.results(0).fast(), v1::LABEL_COLLIDES);
}

// The hole rule is what plans on the TUM frame: without it nothing is found in the same budget.
TEST_F(RealDepthTest, TheHoleRuleFillsTheFramesSmallHoles) {
  const RealDepthFrame& frame = RealDepthFrames()[0];
  v1::DepthScene scene = FrameScene(frame);
  v1::PlanResponse filled, unfilled;
  ASSERT_OK(testing::CallPlan(stub_.get(), FramePlan(frame, scene, 0, 1), &filled));
  scene.set_hole_fill(v1::HOLE_FILL_NONE);
  ASSERT_OK(testing::CallPlan(stub_.get(), FramePlan(frame, scene, 0, 1), &unfilled));
  EXPECT_GT(filled.depth_frame().holes_filled(), 0u);
  EXPECT_EQ(unfilled.depth_frame().holes_filled(), 0u);
  EXPECT_TRUE(filled.found());
  EXPECT_FALSE(unfilled.found());
  EXPECT_TRUE(HasDiagnostic(unfilled.diagnostics(), v1::DIAGNOSTIC_ALL_COLLIDED));
}

// A frame in units of 1/5000 m read as millimetres: most readings lie beyond max_range.
TEST_F(RealDepthTest, AWrongDepthScaleIsWarnedAbout) {
  const RealDepthFrame& frame = RealDepthFrames()[0];
  v1::DepthScene scene = FrameScene(frame);
  scene.mutable_image()->set_depth_scale(0.001);
  v1::PlanResponse response;
  ASSERT_OK(testing::CallPlan(stub_.get(), FramePlan(frame, scene, 0, 1), &response));
  EXPECT_TRUE(HasDiagnostic(response.diagnostics(), v1::DIAGNOSTIC_MOSTLY_BEYOND_MAX_RANGE));
  scene.mutable_image()->set_depth_scale(0.000002);  // 100x too small: most below min_range
  ASSERT_OK(testing::CallPlan(stub_.get(), FramePlan(frame, scene, 0, 1), &response));
  EXPECT_TRUE(HasDiagnostic(response.diagnostics(), v1::DIAGNOSTIC_MOSTLY_BELOW_MIN_RANGE));
}

// REP 118 float codes, end to end: +inf is nothing within range (free to max_range), -inf is too
// close (occupied outside the vehicle's own space), NaN is no return.
TEST_F(RealDepthTest, Rep118FloatCodesAreReadAsTheStandardSays) {
  const CameraIntrinsics k{64, 48, 60, 60, 31.5, 23.5};
  const RealDepthFrame frame{"codes", "", k, 1, 1, 2};
  auto scene_of = [&](float value) {
    v1::DepthScene scene;
    SetIntrinsics(k, scene.mutable_image());
    scene.mutable_image()->set_encoding(v1::DEPTH_ENCODING_FLOAT32);
    const std::vector<float> pixels(64 * 48, value);
    scene.mutable_image()->set_data(
        std::string(reinterpret_cast<const char*>(pixels.data()), pixels.size() * sizeof(float)));
    return scene;
  };
  v1::PlanResponse response;
  ASSERT_TRUE(testing::CallPlan(stub_.get(),
                                FramePlan(frame, scene_of(std::numeric_limits<float>::infinity()), 0, 1),
                                &response).ok());
  EXPECT_TRUE(response.found());
  EXPECT_EQ(response.depth_frame().no_detection(), 64u * 48);
  ASSERT_OK(testing::CallPlan(stub_.get(), FramePlan(frame, scene_of(25.0f), 0, 1), &response));
  EXPECT_TRUE(response.found());  // beyond max_range (10 m): free to it
  EXPECT_EQ(response.depth_frame().readings_beyond_max_range(), 64u * 48);
  EXPECT_TRUE(HasDiagnostic(response.diagnostics(), v1::DIAGNOSTIC_MOSTLY_BEYOND_MAX_RANGE));
  ASSERT_TRUE(testing::CallPlan(stub_.get(),
                                FramePlan(frame, scene_of(-std::numeric_limits<float>::infinity()), 0, 1),
                                &response).ok());
  EXPECT_FALSE(response.found());
  EXPECT_EQ(response.depth_frame().too_close(), 64u * 48);
  EXPECT_TRUE(HasDiagnostic(response.diagnostics(), v1::DIAGNOSTIC_START_NOT_FREE));
  v1::DepthScene no_return = scene_of(std::numeric_limits<float>::quiet_NaN());
  ASSERT_OK(testing::CallPlan(stub_.get(), FramePlan(frame, no_return, 0, 1), &response));
  EXPECT_EQ(response.depth_frame().no_return(), 64u * 48);
  EXPECT_TRUE(HasDiagnostic(response.diagnostics(), v1::DIAGNOSTIC_MOSTLY_NO_RETURN));
  EXPECT_FALSE(response.found());  // all unknown beyond the near field; targets 1-2 m deep
}

TEST_F(RealDepthTest, BadDepthRulesAreRefusedByName) {
  const RealDepthFrame& frame = RealDepthFrames()[1];
  struct Case {
    void (*edit)(v1::DepthScene*);
    const char* message;
  };
  const Case cases[] = {
      {[](v1::DepthScene* s) { s->set_hole_fill(static_cast<v1::HoleFill>(7)); },
       "depth.hole_fill: unknown value 7"},
      {[](v1::DepthScene* s) { s->set_max_hole_width(5000); },
       "depth.max_hole_width is 5000 pixels; at most 4096"},
      {[](v1::DepthScene* s) { s->set_no_return(static_cast<v1::NoReturn>(9)); },
       "depth.no_return: unknown value 9"},
  };
  for (const Case& c : cases) {
    v1::DepthScene scene = FrameScene(frame);
    c.edit(&scene);
    v1::PlanResponse response;
    const grpc::Status status = testing::CallPlan(stub_.get(), FramePlan(frame, scene, 0, 1), &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find(c.message), std::string::npos) << status.error_message();
  }
}

// PlanStream replies carry the same diagnostics as Plan.
TEST_F(RealDepthTest, StreamRepliesCarryTheDiagnostics) {
  const RealDepthFrame& frame = RealDepthFrames()[0];
  v1::DepthScene scene = FrameScene(frame);
  scene.set_no_return(v1::NO_RETURN_UNKNOWN);
  scene.set_hole_fill(v1::HOLE_FILL_NONE);
  grpc::ClientContext context;
  context.set_deadline(testing::In(std::chrono::seconds(30)));
  auto stream = stub_->PlanStream(&context);
  v1::PlanRequest request = FramePlan(frame, scene, 0, 1);
  request.mutable_budget()->set_max_candidates(2000);
  request.set_frame_id(7);
  ASSERT_TRUE(stream->Write(request));
  stream->WritesDone();
  v1::PlanResponse reply;
  ASSERT_TRUE(stream->Read(&reply));
  EXPECT_EQ(reply.frame_id(), 7u);
  EXPECT_TRUE(HasDiagnostic(reply.diagnostics(), v1::DIAGNOSTIC_START_NOT_FREE));
  EXPECT_EQ(reply.depth_frame().pixels(), 640u * 480);
  while (stream->Read(&reply)) {
  }
  EXPECT_OK(stream->Finish());
}

}  // namespace
}  // namespace rapidplan
