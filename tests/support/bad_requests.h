// Requests the wire validation must refuse, each with a substring of its INVALID_ARGUMENT
// message (the field path): one table, run end to end against the server (server_e2e_test) and
// directly against the conversion functions of server/wire.h (wire_test).
//   for (const auto& bad : testing::BadPlanRequests()) { v1::PlanRequest r = base; bad.mutate(&r); ... }
#pragma once

#include <cmath>
#include <functional>
#include <vector>

#include "rapidplan/v1/planner.pb.h"

namespace rapidplan::testing {

template <typename Request>
struct BadRequest {
  std::function<void(Request*)> mutate;
  const char* message;  // a substring the error must contain
};

// Mutations of a stopping-prisms Plan request (DrawScenarioRequest("stopping-prisms", 1, ...):
// obstacles 0 to 4, a box at 0 and 3).
inline std::vector<BadRequest<v1::PlanRequest>> BadPlanRequests() {
  const double nan = std::nan("");
  return {
      {[nan](auto* r) { r->mutable_state()->mutable_velocity()->set_x(nan); },
       "state.velocity.x is NaN"},
      {[](auto* r) { r->mutable_state()->mutable_position()->set_z(INFINITY); },
       "state.position.z is infinite"},
      {[](auto* r) { r->mutable_limits()->set_thrust_max(4); },
       "limits.thrust_max must exceed limits.thrust_min"},
      {[](auto* r) { r->clear_limits(); }, "limits is missing"},
      {[](auto* r) { r->mutable_limits()->set_radius(-0.1); },
       "limits.radius must not be negative"},
      {[](auto* r) { r->mutable_limits()->set_min_section_time(0); },
       "limits.min_section_time must be positive"},
      {[](auto* r) {
         auto* s = r->mutable_convex()->add_obstacles()->mutable_sphere();
         s->set_radius(0);
       },
       "convex.obstacles[5].sphere.radius must be positive"},
      {[](auto* r) { r->mutable_convex()->mutable_obstacles(3)->mutable_box()->mutable_half_extents()->set_y(-1); },
       "convex.obstacles[3].box.half_extents.y must be positive"},
      {[](auto* r) { r->mutable_convex()->mutable_obstacles(3)->mutable_box()->mutable_half_extents()->set_z(6.4e9); },
       "convex.obstacles[3].box.half_extents.z is 6.4e+09; obstacle coordinates and sizes beyond 1e+09 m are rejected"},
      {[](auto* r) {
         auto* q = r->mutable_convex()->mutable_obstacles(0)->mutable_box()->mutable_orientation();
         q->set_w(0), q->set_x(0), q->set_y(0), q->set_z(0);
       },
       "convex.obstacles[0].box.orientation must be a non-zero"},
      {[](auto* r) { r->mutable_convex()->add_obstacles(); },
       "convex.obstacles[5] has no shape"},
      {[](auto* r) { r->clear_convex(); },
       "scene is missing"},
      {[](auto* r) { r->mutable_depth(); },
       "depth.image is missing"},
      {[](auto* r) {
         auto* c = r->mutable_convex()->add_obstacles()->mutable_cylinder();
         c->set_radius(1), c->set_height(1);
       },
       "convex.obstacles[5].cylinder.axis must be non-zero"},
      {[](auto* r) {
         auto* c = r->mutable_convex()->add_obstacles()->mutable_cylinder();
         c->mutable_axis()->set_z(1), c->set_radius(1), c->set_height(-2);
       },
       "convex.obstacles[5].cylinder.height must be positive"},
      {[](auto* r) { r->mutable_convex()->add_obstacles()->mutable_polytope(); },
       "convex.obstacles[5].polytope.planes has 0 entries"},
      {[](auto* r) {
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
       "convex.obstacles[5].polytope.vertices[3] is outside planes[3]"},
      {[](auto* r) { r->mutable_convex()->add_obstacles()->mutable_mesh(); },
       "convex.obstacles[5].mesh: meshes are for the ground truth only"},
      {[](auto* r) {
         auto* m = r->mutable_convex()->mutable_obstacles(1)->mutable_motion();
         for (int k = 0; k < 6; ++k) m->add_coefficients();
       },
       "convex.obstacles[1].motion.coefficients has 6"},
      {[](auto* r) { r->mutable_sampler()->mutable_duration()->set_min(3); },
       "sampler.duration.min exceeds sampler.duration.max"},
      {[](auto* r) { r->mutable_sampler()->mutable_duration()->set_max(1e9); },
       "sampler.duration.max is 1e+09 s; the limit is 60 s"},
      {[](auto* r) { r->mutable_sampler()->mutable_duration()->set_min(0); },
       "sampler.duration.min must be positive"},
      {[](auto* r) { r->mutable_sampler()->mutable_box()->mutable_min()->set_y(9); },
       "sampler.box.min.y exceeds sampler.box.max.y"},
      {[](auto* r) { r->mutable_sampler()->clear_box(); },
       "sampler.box is missing"},
      {[](auto* r) { r->mutable_sampler()->set_end(static_cast<v1::EndCondition>(42)); },
       "sampler.end: unknown value 42"},
      {[](auto* r) { r->set_state_frame(static_cast<v1::Frame>(9)); },
       "state_frame: unknown value 9"},
      {[](auto* r) { r->set_state_frame(v1::FRAME_CAMERA); },
       "state_frame: FRAME_CAMERA"},
      {[](auto* r) {
         r->mutable_budget()->set_time_ms(0);
         r->mutable_budget()->set_max_candidates(0);
       },
       "budget: set time_ms or max_candidates"},
      {[](auto* r) { r->mutable_budget()->set_time_ms(1e5); },
       "budget.time_ms is 100000; the limit is 10000"},
      {[](auto* r) { r->mutable_state()->mutable_position()->set_y(1e200); },
       "state.position.y is 1e+200; magnitudes above 1e+12"},
      {[](auto* r) {
         auto* q = r->mutable_convex()->mutable_obstacles(0)->mutable_box()->mutable_orientation();
         q->set_w(1e200), q->set_x(1e200);
       },
       "convex.obstacles[0].box.orientation.w is 1e+200"},
      {[](auto* r) { r->mutable_limits()->set_min_section_time(1e-9); },
       "limits.min_section_time is 1e-09 s; at least 0.0001 s"},
      {[nan](auto* r) { r->mutable_budget()->set_time_ms(nan); },
       "budget.time_ms is NaN"},
      {[](auto* r) { r->mutable_cost()->mutable_exploration(); },
       "cost.exploration.direction must be non-zero"},
      {[](auto* r) { r->set_sample_points(1u << 30); },
       "sample_points is"},
      {[](auto* r) { r->Clear(); },
       "limits is missing"},
  };
}

// Mutations of a Check request of the stopping-prisms scene (ground truth on) with one explicit
// item drawn from its sampler.
inline std::vector<BadRequest<v1::CheckRequest>> BadCheckRequests() {
  return {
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
}

// Mutations of a rappids-160x120 depth Plan request in the camera frame (float32 image).
inline std::vector<BadRequest<v1::PlanRequest>> BadDepthPlanRequests() {
  return {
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
}

}  // namespace rapidplan::testing
