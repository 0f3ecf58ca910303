// End to end: the real rapidplan-server binary on a loopback socket, called over gRPC.
#include <signal.h>

#include <chrono>
#include <functional>

#include <Eigen/Geometry>
#include <thread>

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <gtest/gtest.h>

#include "kernels/camera_frame.h"
#include "kernels/depth_ground_truth.h"
#include "kernels/feasibility.h"
#include "kernels/planner.h"
#include "rapidplan/v1/planner.grpc.pb.h"
#include "scenes/scenarios.h"
#include "server/wire.h"
#include "tests/support/bad_requests.h"
#include "tests/support/requests.h"
#include "tests/support/server_calls.h"
#include "tests/support/server_process.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

using testing::ServerProcess;

class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(server_.address().empty()) << "rapidplan-server did not start";
    channel_ = grpc::CreateChannel(server_.address(), grpc::InsecureChannelCredentials());
    stub_ = v1::Planner::NewStub(channel_);
  }

  v1::PlanRequest StoppingRequest(uint64_t seed) {
    v1::PlanRequest request;
    EXPECT_TRUE(testing::DrawScenarioRequest("stopping-prisms", seed, &request));
    return request;
  }

  grpc::Status Call(const v1::PlanRequest& request, v1::PlanResponse* response,
                    std::chrono::milliseconds deadline = std::chrono::seconds(10)) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + deadline);
    return stub_->Plan(&context, request, response);
  }

  ServerProcess server_{RAPIDPLAN_SERVER_BINARY, {"--threads", "2"}};
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Planner::Stub> stub_;
};

// The answer is checked against the kernels' own checks: ends where asked, at rest, input-feasible,
// collision-free, and the cheapest the same problem gives in process.
TEST_F(ServerTest, PlanAnswersAreVerifiedAgainstTheKernels) {
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    const v1::PlanRequest request = StoppingRequest(seed);
    v1::PlanResponse response;
    const grpc::Status status = Call(request, &response);
    ASSERT_OK(status);
    PlanProblem problem;
    ASSERT_OK(PlanProblemFromProto(request, WireLimits{}, &problem));
    const PlanResult local = Plan(problem);
    ASSERT_EQ(response.found(), local.found) << "seed " << seed;
    EXPECT_EQ(response.stats().candidates(), 100u);
    if (!response.found()) continue;
    const Trajectory traj = TrajectoryFromProto(response.trajectory());
    EXPECT_EQ(response.cost(), local.cost);
    EXPECT_LT((traj.Position(0) - problem.initial.position).norm(), 1e-12);
    EXPECT_LT((traj.Velocity(0) - problem.initial.velocity).norm(), 1e-12);
    const Vec3 end = traj.Position(traj.duration);
    EXPECT_TRUE((end.array() >= -2.5 - 1e-9).all() && (end.array() <= 2.5 + 1e-9).all());
    EXPECT_LT(traj.Velocity(traj.duration).norm(), 1e-9);
    EXPECT_LT(traj.Acceleration(traj.duration).norm(), 1e-9);
    EXPECT_EQ(CheckInputFeasibility(traj, problem.gravity, problem.limits), Feasibility::kFeasible);
    EXPECT_EQ(CheckCollision(traj, problem.scene, 0, 0.002), CollisionLabel::kFree);
    for (int k = 0; k <= 2000; ++k) {
      const Vec3 p = traj.Position(traj.duration * k / 2000);
      for (const ConvexObstacle& o : problem.scene.obstacles) ASSERT_GT(o.Distance(p), 0);
    }
  }
}

TEST_F(ServerTest, SamplesFollowTheTrajectory) {
  v1::PlanRequest request = StoppingRequest(4);
  request.set_sample_points(11);
  request.set_frame_id(77);
  v1::PlanResponse response;
  ASSERT_OK(Call(request, &response));
  ASSERT_TRUE(response.found());
  EXPECT_EQ(response.frame_id(), 77u);
  ASSERT_EQ(response.samples_size(), 11);
  const Trajectory traj = TrajectoryFromProto(response.trajectory());
  const Vec3 last(response.samples(10).x(), response.samples(10).y(), response.samples(10).z());
  EXPECT_LT((last - traj.Position(traj.duration)).norm(), 1e-12);
}

TEST_F(ServerTest, MalformedRequestsAreRejectedWithTheFieldNamed) {
  for (const auto& bad : testing::BadPlanRequests()) {
    v1::PlanRequest request = StoppingRequest(1);
    bad.mutate(&request);
    v1::PlanResponse response;
    const grpc::Status status = Call(request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT)
        << bad.message << ": " << status.error_message();
    EXPECT_NE(status.error_message().find(bad.message), std::string::npos)
        << "expected \"" << bad.message << "\", got \"" << status.error_message() << "\"";
  }
  // The server is still healthy after all of that.
  v1::PlanResponse response;
  EXPECT_OK(Call(StoppingRequest(2), &response));
}

v1::CheckRequest CheckRequestFor(const PlanProblem& problem) {
  v1::PlanRequest plan;
  PlanProblemToProto(problem, &plan);
  v1::CheckRequest request;
  *request.mutable_gravity() = plan.gravity();
  *request.mutable_limits() = plan.limits();
  *request.mutable_convex() = plan.convex();
  request.set_ground_truth(true);
  return request;
}

// The reference-checker use end to end: explicit and generated trajectories through the prisms,
// labelled by the fast checker and the ground truth; no FREE label is contradicted.
TEST_F(ServerTest, CheckLabelsTrajectoriesWithTheGroundTruth) {
  Random rng(3);
  PlanProblem problem;
  ASSERT_TRUE(DrawScenarioProblem("stopping-prisms", rng, &problem));
  v1::CheckRequest request = CheckRequestFor(problem);
  std::vector<Trajectory> explicit_trajectories;
  for (int i = 0; i < 300; ++i) {
    const Trajectory t = DrawCandidate(problem.initial, problem.sampler, rng);
    if (i % 2) {
      explicit_trajectories.push_back(t);
      *request.add_items()->mutable_explicit_() = TrajectoryToProto(t);
    } else {
      v1::GeneratedTrajectory* g = request.add_items()->mutable_generated();
      *g->mutable_initial() = TrajectoryToProto(t).initial();
      const Vec3 end = t.Position(t.duration);
      g->mutable_spec()->mutable_end_position()->set_x(end.x());
      g->mutable_spec()->mutable_end_position()->set_y(end.y());
      g->mutable_spec()->mutable_end_position()->set_z(end.z());
      g->mutable_spec()->set_duration(t.duration);
    }
  }
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  v1::CheckResponse response;
  const grpc::Status status = stub_->Check(&context, request, &response);
  ASSERT_OK(status);
  ASSERT_EQ(response.results_size(), 300);
  int free = 0, collides = 0;
  for (int i = 0; i < 300; ++i) {
    const v1::CheckResult& r = response.results(i);
    ASSERT_NE(r.ground_truth(), v1::LABEL_NOT_CHECKED);
    EXPECT_FALSE(r.fast() == v1::LABEL_FREE && r.ground_truth() == v1::LABEL_COLLIDES) << "item " << i;
    EXPECT_EQ(r.bounds(), v1::LABEL_NOT_CHECKED);  // the prisms scene has no room
    free += r.ground_truth() == v1::LABEL_FREE;
    collides += r.ground_truth() == v1::LABEL_COLLIDES;
    if (r.ground_truth() == v1::LABEL_COLLIDES) {
      EXPECT_LE(r.clearance(), 1e-6);
      EXPECT_GE(r.first_contact_time(), 0);
    } else {
      EXPECT_GT(r.clearance(), 0);
    }
    // Generated items come back with the trajectory they stand for.
    EXPECT_EQ(r.has_trajectory(), i % 2 == 0) << "item " << i;
    if (i % 2 == 0) {
      const Trajectory t = TrajectoryFromProto(r.trajectory());
      EXPECT_LT(t.Velocity(t.duration).norm(), 1e-9);
    } else {
      // The server's fast label is the kernel's own.
      EXPECT_EQ(static_cast<int>(r.fast()) - 1,
                static_cast<int>(CheckCollision(explicit_trajectories[i / 2], problem.scene, 0, 0.002)));
    }
  }
  EXPECT_GT(free, 20);
  EXPECT_GT(collides, 20);
}

TEST_F(ServerTest, MalformedCheckRequestsAreRejectedWithTheFieldNamed) {
  Random rng(3);
  PlanProblem problem;
  ASSERT_TRUE(DrawScenarioProblem("stopping-prisms", rng, &problem));
  const Trajectory t = DrawCandidate(problem.initial, problem.sampler, rng);
  for (const auto& [mutate, expected] : testing::BadCheckRequests()) {
    v1::CheckRequest request = CheckRequestFor(problem);
    *request.add_items()->mutable_explicit_() = TrajectoryToProto(t);
    mutate(&request);
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    v1::CheckResponse response;
    const grpc::Status status = stub_->Check(&context, request, &response);
    EXPECT_FALSE(status.ok()) << expected;
    EXPECT_NE(status.error_message().find(expected), std::string::npos)
        << "expected \"" << expected << "\", got \"" << status.error_message() << "\"";
  }
}

// Depth scenes end to end: the synthetic images of section 6.4, planned over gRPC; every
// returned trajectory is verified by the depth ground truth in process.
TEST_F(ServerTest, DepthPlansAreVerifiedByTheDepthGroundTruth) {
  Random rng(11);
  int found = 0;
  for (int k = 0; k < 12; ++k) {
    PlanProblem problem;
    ASSERT_TRUE(DrawScenarioProblem("rappids-160x120", rng, &problem));
    v1::PlanRequest request;
    PlanProblemToProto(problem, &request);
    v1::PlanResponse response;
    const grpc::Status status = Call(request, &response);
    ASSERT_OK(status);
    EXPECT_EQ(response.stats().candidates(), 100u);
    if (!response.found()) continue;
    ++found;
    EXPECT_EQ(response.trajectory().frame(), v1::FRAME_CAMERA);
    EXPECT_GT(response.stats().pyramids(), 0u);
    Trajectory s_C = TrajectoryFromProto(response.trajectory());
    EXPECT_LT((s_C.Velocity(0) - problem.initial.velocity).norm(), 1e-12);
    s_C = FocalPointPath(s_C);  // the focal point's path, as the planner checked it
    std::unique_ptr<DepthGroundTruth> truth;
    ASSERT_OK(DepthGroundTruth::Create(*problem.depth->image, &truth));
    const GroundTruthResult r =
        truth->Check(s_C, FocalPointRadius(problem.initial, problem.limits.radius), 1e-6);
    EXPECT_EQ(r.label, CollisionLabel::kFree) << "problem " << k << " clearance " << r.clearance;
  }
  EXPECT_GT(found, 0);
}

// A world-frame state with the camera's pose: the same problem as in C, answered in W.
TEST_F(ServerTest, DepthPlanInTheWorldFrameMatchesTheCameraFrame) {
  // A draw the planner finds a trajectory for (about 40 % of them do).
  Random rng(12);
  PlanProblem problem;
  v1::PlanRequest in_camera;
  v1::PlanResponse answer_C;
  for (int k = 0; k < 30 && !answer_C.found(); ++k) {
    ASSERT_TRUE(DrawScenarioProblem("rappids-160x120", rng, &problem));
    PlanProblemToProto(problem, &in_camera);
    ASSERT_OK(Call(in_camera, &answer_C));
  }
  ASSERT_TRUE(answer_C.found());
  // Camera looking along +x of W (z_C = x_W, x_C = -y_W, y_C = -z_W), focal point at (1, 2, 3).
  CameraPose camera;
  camera.R_WC << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  camera.p_WC = Vec3(1, 2, 3);
  v1::PlanRequest in_world = in_camera;
  in_world.set_state_frame(v1::FRAME_WORLD);
  const Trajectory start_C{problem.initial, Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), 1.0};
  const Trajectory start_W = ToWorld(start_C, camera);
  *in_world.mutable_state() = TrajectoryToProto(start_W).initial();
  const Vec3 g_W = camera.R_WC * problem.gravity;
  in_world.mutable_gravity()->set_x(g_W.x()), in_world.mutable_gravity()->set_y(g_W.y());
  in_world.mutable_gravity()->set_z(g_W.z());
  const Eigen::Quaterniond q(camera.R_WC);
  auto* pose = in_world.mutable_depth()->mutable_camera_in_world();
  pose->mutable_orientation()->set_w(q.w()), pose->mutable_orientation()->set_x(q.x());
  pose->mutable_orientation()->set_y(q.y()), pose->mutable_orientation()->set_z(q.z());
  pose->mutable_position()->set_x(1), pose->mutable_position()->set_y(2), pose->mutable_position()->set_z(3);
  v1::PlanResponse answer_W;
  const grpc::Status status = Call(in_world, &answer_W);
  ASSERT_OK(status);
  ASSERT_TRUE(answer_W.found());
  EXPECT_EQ(answer_W.trajectory().frame(), v1::FRAME_WORLD);
  const Trajectory expected_W = ToWorld(TrajectoryFromProto(answer_C.trajectory()), camera);
  const Trajectory got_W = TrajectoryFromProto(answer_W.trajectory());
  for (double t : {0.0, 0.5, 1.0, got_W.duration}) {
    EXPECT_LT((got_W.Position(t) - expected_W.Position(t)).norm(), 1e-6) << t;
  }
}

TEST_F(ServerTest, DepthCheckAgreesWithTheGroundTruthAndRejectsBadImages) {
  Random rng(13);
  PlanProblem problem;
  ASSERT_TRUE(DrawScenarioProblem("rappids-160x120", rng, &problem));
  v1::PlanRequest plan;
  PlanProblemToProto(problem, &plan);
  v1::CheckRequest request;
  request.set_state_frame(v1::FRAME_CAMERA);
  *request.mutable_gravity() = plan.gravity();
  *request.mutable_limits() = plan.limits();
  *request.mutable_depth() = plan.depth();
  request.set_ground_truth(true);
  Random draws(5);
  for (int i = 0; i < 200; ++i) {
    const double u = draws.Uniform(0, 159), v = draws.Uniform(0, 119), z = draws.Uniform(1.5, 3);
    const Trajectory t = MinJerkTrajectory(
        problem.initial, EndState::AtRest(problem.depth->image->Deproject(u, v, z)), draws.Uniform(2, 3));
    *request.add_items()->mutable_explicit_() = TrajectoryToProto(t);
    request.mutable_items(i)->mutable_explicit_()->set_frame(v1::FRAME_CAMERA);
  }
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  v1::CheckResponse response;
  const grpc::Status status = stub_->Check(&context, request, &response);
  ASSERT_OK(status);
  int free = 0;
  for (const v1::CheckResult& r : response.results()) {
    EXPECT_FALSE(r.fast() == v1::LABEL_FREE && r.ground_truth() == v1::LABEL_COLLIDES);
    free += r.fast() == v1::LABEL_FREE;
  }
  EXPECT_GT(free, 0);

  for (const auto& [mutate, expected] : testing::BadDepthPlanRequests()) {
    v1::PlanRequest r = plan;
    mutate(&r);
    v1::PlanResponse answer;
    const grpc::Status s = Call(r, &answer);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << expected << ": " << s.error_message();
    EXPECT_NE(s.error_message().find(expected), std::string::npos)
        << "expected \"" << expected << "\", got \"" << s.error_message() << "\"";
  }
}

TEST_F(ServerTest, TooManyObstaclesStatesTheLimit) {
  v1::PlanRequest request = StoppingRequest(1);
  for (int i = 0; i < 10001; ++i) {
    auto* s = request.mutable_convex()->add_obstacles()->mutable_sphere();
    s->mutable_center()->set_x(100 + i);
    s->set_radius(0.1);
  }
  v1::PlanResponse response;
  const grpc::Status status = Call(request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("the limit is 10000"), std::string::npos)
      << status.error_message();
}

TEST_F(ServerTest, DeadlineBoundsTheBudget) {
  v1::PlanRequest request = StoppingRequest(1);
  request.mutable_budget()->set_max_candidates(0);
  request.mutable_budget()->set_time_ms(10000);
  v1::PlanResponse response;
  // A 1 s deadline against a 10 s budget: the answer comes (OK) with the planning cut short of
  // the deadline. Generous on purpose: on a loaded shared machine a 200 ms deadline was missed.
  const grpc::Status status = Call(request, &response, std::chrono::milliseconds(1000));
  EXPECT_OK(status);
  EXPECT_LT(response.stats().time_ms(), 1000);
}

TEST_F(ServerTest, HealthAndServerInfo) {
  grpc::ClientContext context;
  v1::ServerInfo info;
  ASSERT_OK(stub_->GetServerInfo(&context, v1::GetServerInfoRequest(), &info));
  EXPECT_EQ(info.threads(), 2u);
  EXPECT_FALSE(info.version().empty());
  EXPECT_EQ(info.limits().max_obstacles(), 10000u);
  EXPECT_EQ(info.limits().max_image_pixels(), 1u << 22);

  std::string bytes;
  EXPECT_OK(testing::HealthCheck(channel_, &bytes));
  EXPECT_EQ(bytes, std::string("\x08\x01", 2));  // status: SERVING
}

// The server listens on loopback unless told otherwise (it has no authentication yet).
TEST(ServerStart, NonLoopbackAddressNeedsAllowRemote) {
  const auto [code, output] = testing::RunServerToExit(RAPIDPLAN_SERVER_BINARY, "--listen 0.0.0.0:0");
  EXPECT_EQ(code, 2) << output;
  EXPECT_NE(output.find("pass --allow-remote"), std::string::npos) << output;
}

// SIGTERM while a call is in flight: the call finishes with its answer, then the server exits 0.
TEST_F(ServerTest, SigtermLetsCallsInFlightFinish) {
  v1::PlanRequest request = StoppingRequest(1);
  request.mutable_budget()->set_max_candidates(0);
  request.mutable_budget()->set_time_ms(700);
  grpc::Status status;
  v1::PlanResponse response;
  std::thread caller([&] { status = Call(request, &response); });
  std::this_thread::sleep_for(std::chrono::milliseconds(250));
  kill(server_.pid(), SIGTERM);
  caller.join();
  EXPECT_OK(status);
  EXPECT_GT(response.stats().candidates(), 0u);
  ASSERT_TRUE(server_.WaitForExit(std::chrono::seconds(15)));
  EXPECT_TRUE(WIFEXITED(server_.exit_status()));
  EXPECT_EQ(WEXITSTATUS(server_.exit_status()), 0);
}

}  // namespace
}  // namespace rapidplan
