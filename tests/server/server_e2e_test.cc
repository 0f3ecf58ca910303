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
#include "tests/support/server_process.h"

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
    Random rng(seed);
    PlanProblem problem;
    EXPECT_TRUE(DrawScenarioProblem("stopping-prisms", rng, &problem));
    v1::PlanRequest request;
    PlanProblemToProto(problem, &request);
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
    ASSERT_TRUE(status.ok()) << status.error_message();
    PlanProblem problem;
    ASSERT_TRUE(PlanProblemFromProto(request, WireLimits{}, &problem).ok());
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
  ASSERT_TRUE(Call(request, &response).ok());
  ASSERT_TRUE(response.found());
  EXPECT_EQ(response.frame_id(), 77u);
  ASSERT_EQ(response.samples_size(), 11);
  const Trajectory traj = TrajectoryFromProto(response.trajectory());
  const Vec3 last(response.samples(10).x(), response.samples(10).y(), response.samples(10).z());
  EXPECT_LT((last - traj.Position(traj.duration)).norm(), 1e-12);
}

struct BadRequestCase {
  const char* name;
  std::function<void(v1::PlanRequest*)> mutate;
  grpc::StatusCode code;
  const char* message;  // a substring the error must contain
};

TEST_F(ServerTest, MalformedRequestsAreRejectedWithTheFieldNamed) {
  const double nan = std::nan("");
  const std::vector<BadRequestCase> cases = {
      {"nan velocity", [&](auto* r) { r->mutable_state()->mutable_velocity()->set_x(nan); },
       grpc::StatusCode::INVALID_ARGUMENT, "state.velocity.x is NaN"},
      {"inf position", [](auto* r) { r->mutable_state()->mutable_position()->set_z(INFINITY); },
       grpc::StatusCode::INVALID_ARGUMENT, "state.position.z is infinite"},
      {"thrust order", [](auto* r) { r->mutable_limits()->set_thrust_max(4); },
       grpc::StatusCode::INVALID_ARGUMENT, "limits.thrust_max must exceed limits.thrust_min"},
      {"no limits", [](auto* r) { r->clear_limits(); }, grpc::StatusCode::INVALID_ARGUMENT,
       "limits is missing"},
      {"negative radius", [](auto* r) { r->mutable_limits()->set_radius(-0.1); },
       grpc::StatusCode::INVALID_ARGUMENT, "limits.radius must not be negative"},
      {"zero section time", [](auto* r) { r->mutable_limits()->set_min_section_time(0); },
       grpc::StatusCode::INVALID_ARGUMENT, "limits.min_section_time must be positive"},
      {"sphere radius",
       [](auto* r) {
         auto* s = r->mutable_convex()->add_obstacles()->mutable_sphere();
         s->set_radius(0);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "convex.obstacles[5].sphere.radius must be positive"},
      {"box extents",
       [](auto* r) { r->mutable_convex()->mutable_obstacles(3)->mutable_box()->mutable_half_extents()->set_y(-1); },
       grpc::StatusCode::INVALID_ARGUMENT, "convex.obstacles[3].box.half_extents.y must be positive"},
      {"an obstacle size beyond the ground truth's geometry bound",
       [](auto* r) { r->mutable_convex()->mutable_obstacles(3)->mutable_box()->mutable_half_extents()->set_z(6.4e9); },
       grpc::StatusCode::INVALID_ARGUMENT,
       "convex.obstacles[3].box.half_extents.z is 6.4e+09; obstacle coordinates and sizes beyond 1e+09 m are rejected"},
      {"zero quaternion",
       [](auto* r) {
         auto* q = r->mutable_convex()->mutable_obstacles(0)->mutable_box()->mutable_orientation();
         q->set_w(0), q->set_x(0), q->set_y(0), q->set_z(0);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "convex.obstacles[0].box.orientation must be a non-zero"},
      {"no shape", [](auto* r) { r->mutable_convex()->add_obstacles(); },
       grpc::StatusCode::INVALID_ARGUMENT, "convex.obstacles[5] has no shape"},
      {"no scene", [](auto* r) { r->clear_convex(); }, grpc::StatusCode::INVALID_ARGUMENT,
       "scene is missing"},
      {"empty depth scene", [](auto* r) { r->mutable_depth(); }, grpc::StatusCode::INVALID_ARGUMENT,
       "depth.image is missing"},
      {"cylinder axis",
       [](auto* r) {
         auto* c = r->mutable_convex()->add_obstacles()->mutable_cylinder();
         c->set_radius(1), c->set_height(1);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "convex.obstacles[5].cylinder.axis must be non-zero"},
      {"cylinder height",
       [](auto* r) {
         auto* c = r->mutable_convex()->add_obstacles()->mutable_cylinder();
         c->mutable_axis()->set_z(1), c->set_radius(1), c->set_height(-2);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "convex.obstacles[5].cylinder.height must be positive"},
      {"polytope too small", [](auto* r) { r->mutable_convex()->add_obstacles()->mutable_polytope(); },
       grpc::StatusCode::INVALID_ARGUMENT, "convex.obstacles[5].polytope.planes has 0 entries"},
      {"polytope vertex outside",
       [](auto* r) {
         auto* p = r->mutable_convex()->add_obstacles()->mutable_polytope();
         const double n[4][3] = {{0, 0, -1}, {0, -1, 0}, {-1, 0, 0}, {1, 1, 1}};
         const double offsets[4] = {0, 0, 0, 1};
         for (int i = 0; i < 4; ++i) {
           auto* plane = p->add_planes();
           plane->mutable_normal()->set_x(n[i][0]), plane->mutable_normal()->set_y(n[i][1]);
           plane->mutable_normal()->set_z(n[i][2]), plane->set_offset(offsets[i]);
         }
         const double v[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 2}};
         for (auto& c : v) {
           auto* vertex = p->add_vertices();
           vertex->set_x(c[0]), vertex->set_y(c[1]), vertex->set_z(c[2]);
         }
       },
       grpc::StatusCode::INVALID_ARGUMENT, "convex.obstacles[5].polytope.vertices[3] is outside planes[3]"},
      {"mesh in a plan", [](auto* r) { r->mutable_convex()->add_obstacles()->mutable_mesh(); },
       grpc::StatusCode::INVALID_ARGUMENT, "convex.obstacles[5].mesh: meshes are for the ground truth only"},
      {"too many motion terms",
       [](auto* r) {
         auto* m = r->mutable_convex()->mutable_obstacles(1)->mutable_motion();
         for (int k = 0; k < 6; ++k) m->add_coefficients();
       },
       grpc::StatusCode::INVALID_ARGUMENT, "convex.obstacles[1].motion.coefficients has 6"},
      {"duration order",
       [](auto* r) { r->mutable_sampler()->mutable_duration()->set_min(3); },
       grpc::StatusCode::INVALID_ARGUMENT, "sampler.duration.min exceeds sampler.duration.max"},
      {"endless duration", [](auto* r) { r->mutable_sampler()->mutable_duration()->set_max(1e9); },
       grpc::StatusCode::INVALID_ARGUMENT, "sampler.duration.max is 1e+09 s; the limit is 60 s"},
      {"zero duration", [](auto* r) { r->mutable_sampler()->mutable_duration()->set_min(0); },
       grpc::StatusCode::INVALID_ARGUMENT, "sampler.duration.min must be positive"},
      {"box order", [](auto* r) { r->mutable_sampler()->mutable_box()->mutable_min()->set_y(9); },
       grpc::StatusCode::INVALID_ARGUMENT, "sampler.box.min.y exceeds sampler.box.max.y"},
      {"no sampler box", [](auto* r) { r->mutable_sampler()->clear_box(); },
       grpc::StatusCode::INVALID_ARGUMENT, "sampler.box is missing"},
      {"unknown end condition",
       [](auto* r) { r->mutable_sampler()->set_end(static_cast<v1::EndCondition>(42)); },
       grpc::StatusCode::INVALID_ARGUMENT, "sampler.end: unknown value 42"},
      {"unknown frame", [](auto* r) { r->set_state_frame(static_cast<v1::Frame>(9)); },
       grpc::StatusCode::INVALID_ARGUMENT, "state_frame: unknown value 9"},
      {"camera frame", [](auto* r) { r->set_state_frame(v1::FRAME_CAMERA); },
       grpc::StatusCode::INVALID_ARGUMENT, "state_frame: FRAME_CAMERA"},
      {"no budget",
       [](auto* r) {
         r->mutable_budget()->set_time_ms(0);
         r->mutable_budget()->set_max_candidates(0);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "budget: set time_ms or max_candidates"},
      {"huge budget", [](auto* r) { r->mutable_budget()->set_time_ms(1e5); },
       grpc::StatusCode::INVALID_ARGUMENT, "budget.time_ms is 100000; the limit is 10000"},
      {"absurd magnitude", [](auto* r) { r->mutable_state()->mutable_position()->set_y(1e200); },
       grpc::StatusCode::INVALID_ARGUMENT, "state.position.y is 1e+200; magnitudes above 1e+12"},
      {"huge quaternion",
       [](auto* r) {
         auto* q = r->mutable_convex()->mutable_obstacles(0)->mutable_box()->mutable_orientation();
         q->set_w(1e200), q->set_x(1e200);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "convex.obstacles[0].box.orientation.w is 1e+200"},
      {"tiny section time", [](auto* r) { r->mutable_limits()->set_min_section_time(1e-9); },
       grpc::StatusCode::INVALID_ARGUMENT, "limits.min_section_time is 1e-09 s; at least 0.0001 s"},
      {"nan budget", [&](auto* r) { r->mutable_budget()->set_time_ms(nan); },
       grpc::StatusCode::INVALID_ARGUMENT, "budget.time_ms is NaN"},
      {"zero exploration direction",
       [](auto* r) { r->mutable_cost()->mutable_exploration(); },
       grpc::StatusCode::INVALID_ARGUMENT, "cost.exploration.direction must be non-zero"},
      {"too many samples", [](auto* r) { r->set_sample_points(1u << 30); },
       grpc::StatusCode::INVALID_ARGUMENT, "sample_points is"},
      {"empty request", [](auto* r) { r->Clear(); }, grpc::StatusCode::INVALID_ARGUMENT,
       "limits is missing"},
  };
  for (const BadRequestCase& c : cases) {
    v1::PlanRequest request = StoppingRequest(1);
    c.mutate(&request);
    v1::PlanResponse response;
    const grpc::Status status = Call(request, &response);
    EXPECT_EQ(status.error_code(), c.code) << c.name << ": " << status.error_message();
    EXPECT_NE(status.error_message().find(c.message), std::string::npos)
        << c.name << ": got \"" << status.error_message() << "\"";
  }
  // The server is still healthy after all of that.
  v1::PlanResponse response;
  EXPECT_TRUE(Call(StoppingRequest(2), &response).ok());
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
  ASSERT_TRUE(status.ok()) << status.error_message();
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
  const std::vector<std::pair<std::function<void(v1::CheckRequest*)>, const char*>> cases = {
      {[](auto* r) { r->clear_items(); }, "items is empty"},
      {[](auto* r) { r->set_skip_fast(true), r->set_ground_truth(false); }, "nothing to check"},
      {[](auto* r) { r->add_items(); }, "items[1] has no trajectory"},
      {[](auto* r) { r->mutable_items(0)->mutable_explicit_()->mutable_alpha()->set_y(std::nan("")); },
       "items[0].explicit.alpha.y is NaN"},
      {[](auto* r) { r->mutable_items(0)->mutable_explicit_()->set_duration(0); },
       "items[0].explicit.duration must be positive"},
      {[](auto* r) { r->mutable_items(0)->mutable_explicit_()->set_duration(1e6); },
       "items[0].explicit.duration is 1e+06 s; the limit is 60 s"},
      {[](auto* r) { r->mutable_items(0)->mutable_explicit_()->set_frame(v1::FRAME_CAMERA); },
       "items[0].explicit.frame"},
      {[](auto* r) { r->set_ground_truth_tolerance(-1); }, "ground_truth_tolerance must be positive"},
      {[](auto* r) { r->set_ground_truth_tolerance(5); }, "ground_truth_tolerance is 5 m; at most 1 m"},
      {[](auto* r) {
         auto* mesh = r->mutable_convex()->add_obstacles()->mutable_mesh();
         mesh->add_vertices(), mesh->add_indices(0), mesh->add_indices(0), mesh->add_indices(0);
       },
       "the scene has meshes, which only the ground truth checks; set skip_fast"},
      {[](auto* r) {
         r->set_skip_fast(true);
         auto* mesh = r->mutable_convex()->add_obstacles()->mutable_mesh();
         mesh->add_vertices(), mesh->add_indices(0), mesh->add_indices(4), mesh->add_indices(0);
       },
       "convex.obstacles[5].mesh.indices[1] is 4; the mesh has 1 vertices"},
      {[](auto* r) {
         r->set_skip_fast(true);
         r->mutable_convex()->add_obstacles()->mutable_mesh()->add_indices(0);
       },
       "convex.obstacles[5].mesh.indices has 1 entries"},
      {[](auto* r) { r->mutable_depth(); }, "depth.image is missing"},
      {[](auto* r) {
         for (int i = 0; i < 100001; ++i) r->add_items();
       },
       "items has 100002 entries; the limit is 100000"},
  };
  for (const auto& [mutate, expected] : cases) {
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
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_EQ(response.stats().candidates(), 100u);
    if (!response.found()) continue;
    ++found;
    EXPECT_EQ(response.trajectory().frame(), v1::FRAME_CAMERA);
    EXPECT_GT(response.stats().pyramids(), 0u);
    Trajectory s_C = TrajectoryFromProto(response.trajectory());
    EXPECT_LT((s_C.Velocity(0) - problem.initial.velocity).norm(), 1e-12);
    s_C = FocalPointPath(s_C);  // the focal point's path, as the planner checked it
    std::unique_ptr<DepthGroundTruth> truth;
    ASSERT_TRUE(DepthGroundTruth::Create(*problem.depth->image, &truth).ok());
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
    ASSERT_TRUE(Call(in_camera, &answer_C).ok());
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
  ASSERT_TRUE(status.ok()) << status.error_message();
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
  ASSERT_TRUE(status.ok()) << status.error_message();
  int free = 0;
  for (const v1::CheckResult& r : response.results()) {
    EXPECT_FALSE(r.fast() == v1::LABEL_FREE && r.ground_truth() == v1::LABEL_COLLIDES);
    free += r.fast() == v1::LABEL_FREE;
  }
  EXPECT_GT(free, 0);

  const std::vector<std::pair<std::function<void(v1::PlanRequest*)>, const char*>> bad = {
      {[](auto* r) { r->mutable_depth()->mutable_image()->mutable_intrinsics()->set_width(0); },
       "depth.image.intrinsics: 0 x 120 is not a positive size"},
      {[](auto* r) { r->mutable_depth()->mutable_image()->mutable_data()->resize(100); },
       "depth.image.data has 100 bytes; 160 x 120 float32 pixels need 76800"},
      {[](auto* r) { r->mutable_depth()->mutable_image()->mutable_intrinsics()->set_fx(std::nan("")); },
       "depth.image.intrinsics.fx is NaN"},
      {[](auto* r) { r->mutable_depth()->mutable_image()->mutable_intrinsics()->set_fy(1e-30); },
       "depth: fy: 1e-30 with cy 60 makes the field of view at max_range"},
      {[](auto* r) { r->mutable_depth()->mutable_image()->set_encoding(v1::DEPTH_ENCODING_UNSPECIFIED); },
       "depth.image.encoding is unspecified"},
      {[](auto* r) { r->mutable_depth()->mutable_image()->set_encoding(v1::DEPTH_ENCODING_PNG16); },
       "depth.image.data"},
      {[](auto* r) { r->mutable_depth()->mutable_image()->mutable_intrinsics()->set_width(100000); },
       "the limit is"},
      {[](auto* r) { r->mutable_depth()->set_no_return(static_cast<v1::NoReturn>(7)); },
       "depth.no_return: unknown value 7"},
      {[](auto* r) { r->mutable_sampler()->mutable_box(); }, "sampler.box: depth scenes draw end points from pixels"},
      {[](auto* r) { r->mutable_sampler()->mutable_pixel()->mutable_depth()->set_min(0); },
       "sampler.pixel.depth.min must be positive"},
      {[](auto* r) { r->set_state_frame(v1::FRAME_WORLD); },
       "depth.camera_in_world.orientation is missing"},
  };
  for (const auto& [mutate, expected] : bad) {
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
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_LT(response.stats().time_ms(), 1000);
}

TEST_F(ServerTest, HealthAndServerInfo) {
  grpc::ClientContext context;
  v1::ServerInfo info;
  ASSERT_TRUE(stub_->GetServerInfo(&context, v1::GetServerInfoRequest(), &info).ok());
  EXPECT_EQ(info.threads(), 2u);
  EXPECT_FALSE(info.version().empty());
  EXPECT_EQ(info.limits().max_obstacles(), 10000u);
  EXPECT_EQ(info.limits().max_image_pixels(), 1u << 22);

  grpc::ClientContext health_context;
  // grpc.health.v1.HealthCheckRequest{service: ""} is the empty message.
  grpc::Slice empty("");
  grpc::ByteBuffer request_bytes(&empty, 1), response_bytes;
  grpc::GenericStub generic(channel_);
  grpc::CompletionQueue cq;
  auto call = generic.PrepareUnaryCall(&health_context, "/grpc.health.v1.Health/Check",
                                       request_bytes, &cq);
  call->StartCall();
  grpc::Status status;
  call->Finish(&response_bytes, &status, reinterpret_cast<void*>(1));
  void* tag;
  bool ok;
  ASSERT_TRUE(cq.Next(&tag, &ok));
  EXPECT_TRUE(status.ok()) << status.error_message();
  std::vector<grpc::Slice> slices;
  ASSERT_TRUE(response_bytes.Dump(&slices).ok());
  std::string bytes;
  for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  EXPECT_EQ(bytes, std::string("\x08\x01", 2));  // status: SERVING
}

// The server listens on loopback unless told otherwise (it has no authentication yet).
TEST(ServerStart, NonLoopbackAddressNeedsAllowRemote) {
  const std::string command = std::string(RAPIDPLAN_SERVER_BINARY) + " --listen 0.0.0.0:0 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  char buffer[256];
  while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  const int status = pclose(pipe);
  EXPECT_EQ(WEXITSTATUS(status), 2);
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
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_GT(response.stats().candidates(), 0u);
  ASSERT_TRUE(server_.WaitForExit(std::chrono::seconds(15)));
  EXPECT_TRUE(WIFEXITED(server_.exit_status()));
  EXPECT_EQ(WEXITSTATUS(server_.exit_status()), 0);
}

}  // namespace
}  // namespace rapidplan
