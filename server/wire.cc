#include "server/wire.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "kernels/batch/batch_kernels.h"
#include "kernels/field_checker.h"
#include "kernels/limits.h"
#include "kernels/validate.h"
#include "scenes/depth_io.h"
#include "scenes/trajectory_rows.h"
#include "server/png_guard.h"

namespace rapidplan {
namespace {

// kernels/field_checker.h with the wire's vector and quaternion types: the same rules and the
// same words as the kernels' own validators (kernels/validate.h).
class Checker : public FieldChecker {
 public:
  using FieldChecker::GeometryPositiveVector;
  using FieldChecker::GeometryVector;
  using FieldChecker::Vector;

  static Vec3 Of(const v1::Vec3& v) { return Vec3(v.x(), v.y(), v.z()); }
  Vec3 Vector(const v1::Vec3& v, const std::string& path) { return Vector(Of(v), path); }
  Vec3 GeometryVector(const v1::Vec3& v, const std::string& path) {
    return GeometryVector(Of(v), path);
  }
  Vec3 GeometryPositiveVector(const v1::Vec3& v, const std::string& path) {
    return GeometryPositiveVector(Of(v), path);
  }
  Eigen::Matrix3d Rotation(bool present, const v1::Quaternion& q, const std::string& path) {
    if (!present) return Eigen::Matrix3d::Identity();
    const double w = Finite(q.w(), path + ".w"), x = Finite(q.x(), path + ".x"),
                 y = Finite(q.y(), path + ".y"), z = Finite(q.z(), path + ".z");
    const double norm = std::sqrt(w * w + x * x + y * y + z * z);
    if (ok() && !(norm > 1e-9)) Fail(path + " must be a non-zero quaternion");
    if (!ok()) return Eigen::Matrix3d::Identity();
    return Eigen::Quaterniond(w / norm, x / norm, y / norm, z / norm).toRotationMatrix();
  }
};

OrientedBox BoxFromProto(const v1::Box& box, const std::string& path, Checker& check) {
  OrientedBox b;
  b.center = check.GeometryVector(box.center(), path + ".center");
  b.half_extents = check.GeometryPositiveVector(box.half_extents(), path + ".half_extents");
  b.R_WB = check.Rotation(box.has_orientation(), box.orientation(), path + ".orientation");
  return b;
}

void ObstacleFromProto(const v1::Obstacle& o, const std::string& path, Checker& check,
                       ConvexObstacle* out) {
  switch (o.shape_case()) {
    case v1::Obstacle::kSphere:
      *out = ConvexObstacle::MakeSphere(
          check.GeometryVector(o.sphere().center(), path + ".sphere.center"),
          check.GeometryPositive(o.sphere().radius(), path + ".sphere.radius"));
      break;
    case v1::Obstacle::kBox: {
      const OrientedBox b = BoxFromProto(o.box(), path + ".box", check);
      *out = ConvexObstacle::MakeBox(b.center, b.half_extents, b.R_WB);
      break;
    }
    case v1::Obstacle::kCylinder: {
      const v1::Cylinder& c = o.cylinder();
      const std::string p = path + ".cylinder";
      const Vec3 base = check.GeometryVector(c.base_center(), p + ".base_center");
      const Vec3 axis = check.Vector(c.axis(), p + ".axis");
      if (check.ok() && !(axis.norm() > 1e-12)) check.Fail(p + ".axis must be non-zero");
      const double radius = check.GeometryPositive(c.radius(), p + ".radius");
      const double height = check.GeometryPositive(c.height(), p + ".height");
      if (check.ok()) *out = ConvexObstacle::MakeCylinder(base, axis, radius, height);
      break;
    }
    case v1::Obstacle::kPolytope: {
      const v1::ConvexPolytope& poly = o.polytope();
      const std::string p = path + ".polytope";
      if (poly.planes_size() > kMaxPolytopeElements || poly.vertices_size() > kMaxPolytopeElements) {
        check.Fail(p + " has " + std::to_string(poly.planes_size()) + " planes and " +
                   std::to_string(poly.vertices_size()) + " vertices; the limit is " +
                   std::to_string(kMaxPolytopeElements) + " of each");
        return;
      }
      std::vector<Vec3> normals, vertices;
      std::vector<double> offsets;
      for (int i = 0; i < poly.planes_size() && check.ok(); ++i) {
        const std::string plane = p + ".planes[" + std::to_string(i) + "]";
        normals.push_back(check.Vector(poly.planes(i).normal(), plane + ".normal"));
        offsets.push_back(check.Finite(poly.planes(i).offset(), plane + ".offset"));
      }
      for (int i = 0; i < poly.vertices_size() && check.ok(); ++i) {
        vertices.push_back(
            check.GeometryVector(poly.vertices(i), p + ".vertices[" + std::to_string(i) + "]"));
      }
      if (!check.ok()) return;
      auto polytope = std::make_shared<Polytope>();
      const Status s = Polytope::Create(normals, offsets, vertices, polytope.get());
      if (!s.ok()) {
        check.Fail(p + "." + s.message());
        return;
      }
      *out = ConvexObstacle::MakePolytope(std::move(polytope));
      break;
    }
    case v1::Obstacle::kMesh:
      check.Fail(path + ".mesh: meshes are for the ground truth only; planning needs convex "
                 "shapes (sphere, box, cylinder, polytope)");
      return;
    case v1::Obstacle::SHAPE_NOT_SET:
      check.Fail(path + " has no shape: set sphere, box, cylinder or polytope");
      return;
  }
  if (o.has_motion()) {
    const auto& coefficients = o.motion().coefficients();
    if (coefficients.size() > 5) {
      check.Fail(path + ".motion.coefficients has " + std::to_string(coefficients.size()) +
                 " entries; at most 5 (degree <= 5)");
      return;
    }
    out->moving = !coefficients.empty();
    for (int k = 0; k < coefficients.size(); ++k) {
      out->motion[k] =
          check.Vector(coefficients[k], path + ".motion.coefficients[" + std::to_string(k) + "]");
    }
  }
}

// `depth`: the request's depth scene, whose sampler draws pixels (null for convex scenes).
void SamplerFromProto(const v1::CandidateSampler& s, const WireLimits& limits, Checker& check,
                      CandidateSampler* out, DepthPlanScene* depth) {
  switch (s.end_position_case()) {
    case v1::CandidateSampler::kBox:
      if (depth) {
        check.Fail("sampler.box: depth scenes draw end points from pixels: set sampler.pixel");
        return;
      }
      out->end_position_min = check.Vector(s.box().min(), "sampler.box.min");
      out->end_position_max = check.Vector(s.box().max(), "sampler.box.max");
      check.Range(out->end_position_min, out->end_position_max, "sampler.box");
      break;
    case v1::CandidateSampler::kPixel:
      if (!depth) {
        check.Fail("sampler.pixel: pixel samplers need a depth scene; convex scenes use sampler.box");
        return;
      }
      depth->target_depth_min = check.Positive(s.pixel().depth().min(), "sampler.pixel.depth.min");
      depth->target_depth_max = check.Positive(s.pixel().depth().max(), "sampler.pixel.depth.max");
      if (check.ok() && depth->target_depth_min > depth->target_depth_max) {
        check.Fail("sampler.pixel.depth.min exceeds sampler.pixel.depth.max");
      }
      break;
    case v1::CandidateSampler::END_POSITION_NOT_SET:
      check.Fail(depth ? "sampler.pixel is missing: set the depths end points are drawn at"
                       : "sampler.box is missing: set the box end positions are drawn from");
      return;
  }
  if (!s.has_duration()) {
    check.Fail("sampler.duration is missing: set the range durations are drawn from (s)");
    return;
  }
  out->duration_min = check.Positive(s.duration().min(), "sampler.duration.min");
  out->duration_max = check.Positive(s.duration().max(), "sampler.duration.max");
  if (check.ok() && out->duration_min > out->duration_max) {
    check.Fail("sampler.duration.min exceeds sampler.duration.max");
  }
  if (check.ok() && out->duration_max > limits.max_duration_s) {
    check.Fail("sampler.duration.max is " + Checker::Format(out->duration_max) + " s; the limit is " +
               Checker::Format(limits.max_duration_s) + " s");
  }
  switch (s.end()) {
    case v1::END_CONDITION_UNSPECIFIED:
    case v1::END_CONDITION_AT_REST: out->end = EndCondition::kAtRest; break;
    case v1::END_CONDITION_FREE_ACCELERATION: out->end = EndCondition::kFreeAcceleration; break;
    case v1::END_CONDITION_FREE_VELOCITY_AND_ACCELERATION:
      out->end = EndCondition::kFreeVelocityAndAcceleration;
      break;
    default: check.Fail("sampler.end: unknown value " + std::to_string(s.end())); return;
  }
  if (s.has_end_velocity()) {
    out->sample_end_velocity = true;
    out->end_velocity_min = check.Vector(s.end_velocity().min(), "sampler.end_velocity.min");
    out->end_velocity_max = check.Vector(s.end_velocity().max(), "sampler.end_velocity.max");
    check.Range(out->end_velocity_min, out->end_velocity_max, "sampler.end_velocity");
  }
  if (s.has_end_acceleration()) {
    out->sample_end_acceleration = true;
    out->end_acceleration_min =
        check.Vector(s.end_acceleration().min(), "sampler.end_acceleration.min");
    out->end_acceleration_max =
        check.Vector(s.end_acceleration().max(), "sampler.end_acceleration.max");
    check.Range(out->end_acceleration_min, out->end_acceleration_max, "sampler.end_acceleration");
  }
}

void CostFromProto(const v1::PlanRequest& request, Checker& check, CostFunction* out) {
  if (!request.has_cost()) return;  // min-jerk
  const v1::Cost& cost = request.cost();
  switch (cost.kind_case()) {
    case v1::Cost::kMinJerk:
    case v1::Cost::KIND_NOT_SET: out->kind = CostFunction::Kind::kMinJerk; break;
    case v1::Cost::kExploration:
      out->kind = CostFunction::Kind::kExploration;
      out->direction = check.Vector(cost.exploration().direction(), "cost.exploration.direction");
      if (check.ok() && out->direction.norm() == 0) {
        check.Fail("cost.exploration.direction must be non-zero");
      }
      break;
    case v1::Cost::kGoal:
      out->kind = CostFunction::Kind::kGoalDistance;
      out->goal = check.Vector(cost.goal().goal(), "cost.goal.goal");
      out->jerk_weight = check.NonNegative(cost.goal().jerk_weight(), "cost.goal.jerk_weight");
      break;
  }
}

Vec3 FromProto(const v1::Vec3& v) { return Vec3(v.x(), v.y(), v.z()); }

v1::Quaternion QuaternionToProto(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);
  v1::Quaternion out;
  out.set_w(q.w());
  out.set_x(q.x());
  out.set_y(q.y());
  out.set_z(q.z());
  return out;
}

void BoxToProto(const OrientedBox& box, v1::Box* out) {
  *out->mutable_center() = ToProto(box.center);
  *out->mutable_half_extents() = ToProto(box.half_extents);
  *out->mutable_orientation() = QuaternionToProto(box.R_WB);
}


TriangleMesh MeshFromProto(const v1::Mesh& mesh, const std::string& path, Checker& check) {
  TriangleMesh out;
  if (mesh.indices_size() == 0 || mesh.indices_size() % 3 != 0) {
    check.Fail(path + ".indices has " + std::to_string(mesh.indices_size()) +
               " entries; three per triangle, at least one triangle");
    return out;
  }
  out.vertices_W.reserve(mesh.vertices_size());
  for (int i = 0; i < mesh.vertices_size() && check.ok(); ++i) {
    out.vertices_W.push_back(
        check.GeometryVector(mesh.vertices(i), path + ".vertices[" + std::to_string(i) + "]"));
  }
  for (int i = 0; i < mesh.indices_size() && check.ok(); ++i) {
    if (mesh.indices(i) >= static_cast<uint32_t>(mesh.vertices_size())) {
      check.Fail(path + ".indices[" + std::to_string(i) + "] is " + std::to_string(mesh.indices(i)) +
                 "; the mesh has " + std::to_string(mesh.vertices_size()) + " vertices");
    }
  }
  if (!check.ok()) return out;
  for (int i = 0; i < mesh.indices_size(); i += 3) {
    out.triangles.emplace_back(mesh.indices(i), mesh.indices(i + 1), mesh.indices(i + 2));
  }
  return out;
}

VehicleState StateFromProto(const v1::VehicleState& state, const std::string& path, Checker& check) {
  VehicleState out;
  out.position = Checker::Of(state.position());
  out.velocity = Checker::Of(state.velocity());
  out.acceleration = Checker::Of(state.acceleration());
  CheckVehicleState(out, path, check);
  return out;
}

double DurationFromProto(double duration, const WireLimits& limits, const std::string& path,
                         Checker& check) {
  return check.Duration(duration, path, limits.max_duration_s);
}

Trajectory CheckItemFromProto(const v1::CheckItem& item, const WireLimits& limits, v1::Frame frame,
                              const std::string& path, Checker& check) {
  Trajectory traj;
  switch (item.trajectory_case()) {
    case v1::CheckItem::kExplicit: {
      const v1::Trajectory& t = item.explicit_();
      const std::string p = path + ".explicit";
      if (t.frame() != v1::FRAME_UNSPECIFIED && t.frame() != frame) {
        check.Fail(p + ".frame: " + v1::Frame_Name(t.frame()) + ", but the request's trajectories are in " +
                   v1::Frame_Name(frame) + " (see state_frame)");
      }
      traj.initial = StateFromProto(t.initial(), p + ".initial", check);
      traj.alpha = check.Vector(t.alpha(), p + ".alpha");
      traj.beta = check.Vector(t.beta(), p + ".beta");
      traj.gamma = check.Vector(t.gamma(), p + ".gamma");
      traj.duration = DurationFromProto(t.duration(), limits, p + ".duration", check);
      break;
    }
    case v1::CheckItem::kGenerated: {
      const v1::GeneratedTrajectory& g = item.generated();
      const std::string p = path + ".generated";
      const VehicleState initial = StateFromProto(g.initial(), p + ".initial", check);
      const v1::TrajectorySpec& spec = g.spec();
      EndState end;
      end.position = check.Vector(spec.end_position(), p + ".spec.end_position");
      end.velocity = check.Vector(spec.end_velocity(), p + ".spec.end_velocity");
      end.acceleration = check.Vector(spec.end_acceleration(), p + ".spec.end_acceleration");
      end.free_position << spec.free_position().x(), spec.free_position().y(), spec.free_position().z();
      end.free_velocity << spec.free_velocity().x(), spec.free_velocity().y(), spec.free_velocity().z();
      end.free_acceleration << spec.free_acceleration().x(), spec.free_acceleration().y(),
          spec.free_acceleration().z();
      const double duration = DurationFromProto(spec.duration(), limits, p + ".spec.duration", check);
      if (check.ok()) traj = MinJerkTrajectory(initial, end, duration);
      break;
    }
    case v1::CheckItem::TRAJECTORY_NOT_SET:
      check.Fail(path + " has no trajectory: set explicit or generated");
      break;
  }
  return traj;
}

// Row-major little-endian pixels of type T (the host's byte order), exactly `pixels` of them.
template <typename T>
bool RawPixels(const std::string& data, uint64_t pixels, const v1::CameraIntrinsics& in,
               const char* type, Checker& check, std::vector<T>* values) {
  if (data.size() != sizeof(T) * pixels) {
    check.Fail("depth.image.data has " + std::to_string(data.size()) + " bytes; " +
               std::to_string(in.width()) + " x " + std::to_string(in.height()) + " " + type +
               " pixels need " + std::to_string(sizeof(T) * pixels));
    return false;
  }
  values->resize(pixels);
  std::memcpy(values->data(), data.data(), data.size());
  return true;
}

// A depth scene: the image decoded and validated, its options, and the camera's pose in W when
// the state is given there.
// The caller applies the vehicle's own space (DepthImage::ApplyOwnSpace) once it knows the
// offset of the vehicle's centre from the focal point.
std::shared_ptr<DepthImage> DepthImageFromProto(const v1::DepthScene& scene,
                                                const WireLimits& limits, Checker& check) {
  const v1::DepthImage& image = scene.image();
  const v1::CameraIntrinsics& in = image.intrinsics();
  if (!scene.has_image()) {
    check.Fail("depth.image is missing");
    return nullptr;
  }
  if (in.width() == 0 || in.height() == 0) {
    check.Fail("depth.image.intrinsics: " + std::to_string(in.width()) + " x " +
               std::to_string(in.height()) + " is not a positive size");
    return nullptr;
  }
  const uint64_t pixels = uint64_t{in.width()} * in.height();
  if (pixels > limits.max_image_pixels || in.width() > 16384 || in.height() > 16384) {
    check.Fail("depth.image.intrinsics: " + std::to_string(in.width()) + " x " +
               std::to_string(in.height()) + " pixels; the limit is " +
               std::to_string(limits.max_image_pixels) + " pixels and 16384 a side");
    return nullptr;
  }
  CameraIntrinsics intrinsics;
  intrinsics.width = static_cast<int>(in.width());
  intrinsics.height = static_cast<int>(in.height());
  intrinsics.fx = check.Positive(in.fx(), "depth.image.intrinsics.fx");
  intrinsics.fy = check.Positive(in.fy(), "depth.image.intrinsics.fy");
  intrinsics.cx = check.Finite(in.cx(), "depth.image.intrinsics.cx");
  intrinsics.cy = check.Finite(in.cy(), "depth.image.intrinsics.cy");

  // Zero means "the default" for each of these (proto3 cannot tell unset from 0).
  DepthOptions options;
  if (image.depth_scale() != 0) options.depth_scale = check.Positive(image.depth_scale(), "depth.image.depth_scale");
  if (scene.min_range() != 0) options.min_range = check.Positive(scene.min_range(), "depth.min_range");
  if (scene.max_range() != 0) options.max_range = check.Positive(scene.max_range(), "depth.max_range");
  if (scene.fov_free_within() != 0) {
    options.fov_free_within = check.Positive(scene.fov_free_within(), "depth.fov_free_within");
  }
  switch (scene.no_return()) {
    case v1::NO_RETURN_UNSPECIFIED:
    case v1::NO_RETURN_UNKNOWN_BEYOND_NEAR_FIELD:
      options.no_return = DepthOptions::NoReturn::kUnknownBeyondNearField;
      break;
    case v1::NO_RETURN_UNKNOWN: options.no_return = DepthOptions::NoReturn::kUnknown; break;
    case v1::NO_RETURN_FREE_TO_MAX_RANGE: options.no_return = DepthOptions::NoReturn::kFreeToMaxRange; break;
    default: check.Fail("depth.no_return: unknown value " + std::to_string(scene.no_return()));
  }
  switch (scene.hole_fill()) {
    case v1::HOLE_FILL_UNSPECIFIED:
    case v1::HOLE_FILL_NEAREST_RIM: options.hole_fill = DepthOptions::HoleFill::kNearestRim; break;
    case v1::HOLE_FILL_NONE: options.hole_fill = DepthOptions::HoleFill::kNone; break;
    default: check.Fail("depth.hole_fill: unknown value " + std::to_string(scene.hole_fill()));
  }
  if (scene.max_hole_width() != 0) {
    if (scene.max_hole_width() > 4096) {
      check.Fail("depth.max_hole_width is " + std::to_string(scene.max_hole_width()) +
                 " pixels; at most 4096 (0 = the default, 32)");
    }
    options.max_hole_width = static_cast<int>(std::min<uint32_t>(scene.max_hole_width(), 4096));
  }
  if (!check.ok()) return nullptr;

  auto out = std::make_shared<DepthImage>();
  const std::string& data = image.data();
  Status status;
  switch (image.encoding()) {
    case v1::DEPTH_ENCODING_UINT16: {
      std::vector<uint16_t> values;
      if (!RawPixels(data, pixels, in, "uint16", check, &values)) return nullptr;
      status = DepthImage::FromUint16(intrinsics, values.data(), values.size(), options, out.get());
      break;
    }
    case v1::DEPTH_ENCODING_FLOAT32: {
      std::vector<float> values;
      if (!RawPixels(data, pixels, in, "float32", check, &values)) return nullptr;
      status = DepthImage::FromFloat32(intrinsics, values.data(), values.size(), options, out.get());
      break;
    }
    case v1::DEPTH_ENCODING_PNG16: {
      DepthPixels16 png;
      status = CheckPngDecodeCost(data, "depth.image.data");
      if (status.ok()) {
        status = DecodeDepthPng(data, "depth.image.data", intrinsics.width, intrinsics.height, &png);
      }
      if (status.ok()) {
        status = DepthImage::FromUint16(intrinsics, png.values.data(), png.values.size(), options, out.get());
      }
      break;
    }
    case v1::DEPTH_ENCODING_UNSPECIFIED:
      check.Fail("depth.image.encoding is unspecified: set UINT16, FLOAT32 or PNG16");
      return nullptr;
    default:
      check.Fail("depth.image.encoding: unknown value " + std::to_string(image.encoding()));
      return nullptr;
  }
  if (!status.ok()) {
    check.Fail("depth: " + status.message());
    return nullptr;
  }
  return out;
}

// The frame a depth request's state is in, and the camera's pose when that is W.
ReplyFrame DepthFrameFromProto(v1::Frame frame, const v1::DepthScene& scene, const Vec3& p_com_W,
                               Checker& check) {
  ReplyFrame reply;
  reply.frame = frame == v1::FRAME_WORLD ? v1::FRAME_WORLD : v1::FRAME_CAMERA;
  if (frame != v1::FRAME_WORLD) return reply;
  if (!scene.has_camera_in_world() || !scene.camera_in_world().has_orientation()) {
    check.Fail("depth.camera_in_world.orientation is missing: a FRAME_WORLD state needs the camera's pose");
    return reply;
  }
  reply.to_world = true;
  reply.camera.R_WC = check.Rotation(true, scene.camera_in_world().orientation(),
                                     "depth.camera_in_world.orientation");
  // The focal point: the centre of mass plus camera_offset when given, else the pose's position.
  reply.camera.p_WC = scene.has_camera_offset()
                          ? Vec3(p_com_W + check.Vector(scene.camera_offset(), "depth.camera_offset"))
                          : check.Vector(scene.camera_in_world().position(), "depth.camera_in_world.position");
  return reply;
}

// The parts every request shares: frame, gravity, limits, the convex scene.
void FrameFromProto(v1::Frame frame, bool depth_scene, Checker& check) {
  switch (frame) {
    case v1::FRAME_UNSPECIFIED:
    case v1::FRAME_WORLD: break;
    case v1::FRAME_CAMERA:
      if (!depth_scene) {
        check.Fail("state_frame: FRAME_CAMERA applies to depth scenes; a convex scene is in W");
      }
      break;
    default: check.Fail("state_frame: unknown value " + std::to_string(frame));
  }
}

VehicleLimits LimitsFromProto(bool present, const v1::VehicleLimits& l, Checker& check) {
  if (!present) {
    check.Fail("limits is missing: set thrust_min, thrust_max, body_rate_max, radius, "
               "min_section_time");
  }
  VehicleLimits out;
  out.thrust_min = l.thrust_min();
  out.thrust_max = l.thrust_max();
  out.body_rate_max = l.body_rate_max();
  out.radius = l.radius();
  out.min_section_time = l.min_section_time();
  CheckVehicleLimits(out, check);
  return out;
}

// Meshes go to `meshes` when given (ground truth only), and are an error otherwise.
void ConvexSceneFromProto(const v1::ConvexScene& scene, const WireLimits& limits, Checker& check,
                          ConvexScene* out, std::vector<TriangleMesh>* meshes) {
  if (static_cast<uint64_t>(scene.obstacles_size()) > limits.max_obstacles) {
    check.Fail("convex.obstacles has " + std::to_string(scene.obstacles_size()) +
               " entries; the limit is " + std::to_string(limits.max_obstacles));
    return;
  }
  // Counts first, before anything is built: the meshes' vertices and triangles in all.
  uint64_t mesh_vertices = 0, mesh_triangles = 0;
  for (int i = 0; i < scene.obstacles_size() && meshes; ++i) {
    const v1::Obstacle& o = scene.obstacles(i);
    if (o.shape_case() != v1::Obstacle::kMesh) continue;
    mesh_vertices += static_cast<uint64_t>(o.mesh().vertices_size());
    mesh_triangles += static_cast<uint64_t>(o.mesh().indices_size()) / 3;
    const std::string path = "convex.obstacles[" + std::to_string(i) + "].mesh";
    if (mesh_triangles > limits.max_mesh_triangles) {
      check.Fail(path + ": the scene's meshes exceed the limit of " +
                 std::to_string(limits.max_mesh_triangles) + " triangles");
      return;
    }
    if (mesh_vertices > limits.max_mesh_vertices) {
      check.Fail(path + ".vertices: the scene's meshes have " + std::to_string(mesh_vertices) +
                 " vertices so far; the limit is " + std::to_string(limits.max_mesh_vertices));
      return;
    }
  }
  out->obstacles.reserve(scene.obstacles_size());
  for (int i = 0; i < scene.obstacles_size() && check.ok(); ++i) {
    const v1::Obstacle& o = scene.obstacles(i);
    const std::string path = "convex.obstacles[" + std::to_string(i) + "]";
    check.Poll(path);
    if (!check.ok()) return;
    if (o.shape_case() == v1::Obstacle::kMesh && meshes) {
      if (o.has_motion()) {
        check.Fail(path + ".motion: meshes are static");
        return;
      }
      meshes->push_back(MeshFromProto(o.mesh(), path + ".mesh", check));
      continue;
    }
    ConvexObstacle obstacle;
    ObstacleFromProto(o, path, check, &obstacle);
    out->obstacles.push_back(std::move(obstacle));
  }
  if (scene.has_bounds()) {
    out->has_bounds = true;
    out->bounds = BoxFromProto(scene.bounds(), "convex.bounds", check);
  }
}

}  // namespace

v1::Vec3 ToProto(const Vec3& v) {
  v1::Vec3 out;
  out.set_x(v.x());
  out.set_y(v.y());
  out.set_z(v.z());
  return out;
}

Status PlanProblemFromProto(const v1::PlanRequest& request, const WireLimits& limits,
                            PlanProblem* problem, ReplyFrame* reply_frame,
                            const std::function<bool()>* stop) {
  Checker check;
  check.SetStop(stop);
  PlanProblem p;
  ReplyFrame frame;
  const bool depth_scene = request.scene_case() == v1::PlanRequest::kDepth;
  FrameFromProto(request.state_frame(), depth_scene, check);
  p.initial = StateFromProto(request.state(), "state", check);
  if (request.has_gravity()) p.gravity = check.Vector(request.gravity(), "gravity");
  p.limits = LimitsFromProto(request.has_limits(), request.limits(), check);
  switch (request.scene_case()) {
    case v1::PlanRequest::kConvex:
      ConvexSceneFromProto(request.convex(), limits, check, &p.scene, /*meshes=*/nullptr);
      break;
    case v1::PlanRequest::kDepth: {
      p.depth.emplace();
      std::shared_ptr<DepthImage> image = DepthImageFromProto(request.depth(), limits, check);
      if (check.ok()) frame = DepthFrameFromProto(request.state_frame(), request.depth(), p.initial.position, check);
      if (check.ok()) {
        // The vehicle's own space: the ball about the focal point inside its sphere (the
        // centre's offset from the focal point; rotations keep lengths).
        const double offset = frame.to_world ? (p.initial.position - frame.camera.p_WC).norm()
                                             : p.initial.position.norm();
        image->ApplyOwnSpace(p.limits.radius - offset);
      }
      p.depth->image = std::move(image);
      break;
    }
    case v1::PlanRequest::SCENE_NOT_SET:
      check.Fail("scene is missing: set convex or depth");
      break;
  }

  if (!request.has_sampler()) check.Fail("sampler is missing");
  SamplerFromProto(request.sampler(), limits, check, &p.sampler, p.depth ? &*p.depth : nullptr);
  CostFromProto(request, check, &p.cost);
  if (check.ok() && frame.to_world) {
    // The planner works in C: the state, gravity and the cost's vectors go there.
    p.initial = ToCamera(p.initial, frame.camera);
    const Eigen::Matrix3d R_CW = frame.camera.R_WC.transpose();
    p.gravity = R_CW * p.gravity;
    p.cost.direction = R_CW * p.cost.direction;
    p.cost.goal = R_CW * (p.cost.goal - frame.camera.p_WC);
  }
  if (check.ok() && p.depth) {
    p.depth->max_pyramids = request.budget().max_pyramids();
    p.depth->max_pyramid_time_ms =
        check.NonNegative(request.budget().max_pyramid_time_ms(), "budget.max_pyramid_time_ms");
  }

  const v1::Budget& b = request.budget();
  p.budget.time_ms = check.NonNegative(b.time_ms(), "budget.time_ms");
  p.budget.max_candidates = b.max_candidates();
  p.budget.seed = b.seed();
  p.threads = static_cast<int>(std::min(b.threads(), limits.max_threads));  // checked below
  if (check.ok() && b.threads() > limits.max_threads) {
    check.Fail("budget.threads is " + std::to_string(b.threads()) + "; the limit is " +
               std::to_string(limits.max_threads) + " (0 = the server's default)");
  }
  if (check.ok() && p.budget.time_ms > limits.max_budget_ms) {
    check.Fail("budget.time_ms is " + Checker::Format(p.budget.time_ms) + "; the limit is " +
               Checker::Format(limits.max_budget_ms));
  }
  if (check.ok() && p.budget.max_candidates > limits.max_candidates) {
    check.Fail("budget.max_candidates is " + std::to_string(p.budget.max_candidates) +
               "; the limit is " + std::to_string(limits.max_candidates));
  }
  if (check.ok() && p.budget.time_ms == 0 && p.budget.max_candidates == 0) {
    check.Fail("budget: set time_ms or max_candidates (both are 0, which would never stop)");
  }
  if (check.ok() && request.sample_points() > limits.max_sample_points) {
    check.Fail("sample_points is " + std::to_string(request.sample_points()) +
               "; the limit is " + std::to_string(limits.max_sample_points));
  }
  // The kernels' own rules on the problem as converted, where the conversion changed numbers: a
  // depth scene's state, gravity and cost vectors moved into the camera frame can leave limits
  // the request's own numbers keep. (Otherwise the rules above are the kernels', word for word:
  // tests/server/validation_parity_test.cc.)
  if (check.ok() && frame.to_world) {
    if (Status kernel = ValidatePlanProblem(p); !kernel.ok()) {
      check.Fail(kernel.message() + " (in the camera frame)");
    }
  }
  if (!check.ok()) return check.status();
  *problem = std::move(p);
  if (reply_frame) *reply_frame = frame;
  return Status::Ok();
}

v1::Trajectory TrajectoryToProto(const Trajectory& t) {
  v1::Trajectory out;
  *out.mutable_initial()->mutable_position() = ToProto(t.initial.position);
  *out.mutable_initial()->mutable_velocity() = ToProto(t.initial.velocity);
  *out.mutable_initial()->mutable_acceleration() = ToProto(t.initial.acceleration);
  *out.mutable_alpha() = ToProto(t.alpha);
  *out.mutable_beta() = ToProto(t.beta);
  *out.mutable_gamma() = ToProto(t.gamma);
  out.set_duration(t.duration);
  out.set_frame(v1::FRAME_WORLD);
  return out;
}

namespace {

// The fields CheckRequest and LabelSetup share: frame, gravity, limits, scene, options, threads.
// A depth scene's image is also returned in *depth_image, its own space not yet applied (that
// needs the trajectories' offsets).
template <typename Request>
void CheckSetupFromProto(const Request& request, const WireLimits& limits, Checker& check,
                         CheckProblem* problem, std::shared_ptr<DepthImage>* depth_image) {
  CheckProblem& p = *problem;
  std::shared_ptr<DepthImage>& check_image = *depth_image;
  FrameFromProto(request.state_frame(), request.scene_case() == Request::kDepth, check);
  if (request.has_gravity()) p.gravity = check.Vector(request.gravity(), "gravity");
  p.limits = LimitsFromProto(request.has_limits(), request.limits(), check);
  switch (request.scene_case()) {
    case Request::kConvex:
      ConvexSceneFromProto(request.convex(), limits, check, &p.scene, &p.meshes);
      break;
    case Request::kDepth:
      p.depth.emplace();
      check_image = DepthImageFromProto(request.depth(), limits, check);
      p.depth->image = check_image;
      break;
    case Request::SCENE_NOT_SET:
      check.Fail("scene is missing: set convex or depth");
      break;
  }
  p.options.fast = !request.skip_fast();
  p.options.ground_truth = request.ground_truth();
  if (check.ok() && !p.options.fast && !p.options.ground_truth) {
    check.Fail("skip_fast is set and ground_truth is not: nothing to check");
  }
  if (check.ok() && p.options.fast && !p.meshes.empty()) {
    check.Fail("convex: the scene has meshes, which only the ground truth checks; set skip_fast");
  }
  if (request.ground_truth_tolerance() != 0) {
    p.options.tolerance = check.Positive(request.ground_truth_tolerance(), "ground_truth_tolerance");
    if (check.ok() && p.options.tolerance > 1.0) {
      check.Fail("ground_truth_tolerance is " + Checker::Format(p.options.tolerance) +
                 " m; at most 1 m");
    }
  }
  p.threads = static_cast<int>(std::min(request.threads(), limits.max_threads));  // checked below
  if (check.ok() && request.threads() > limits.max_threads) {
    check.Fail("threads is " + std::to_string(request.threads()) + "; the limit is " +
               std::to_string(limits.max_threads) + " (0 = the server's default)");
  }
}

}  // namespace

Status CheckProblemFromProto(const v1::CheckRequest& request, const WireLimits& limits,
                             CheckProblem* problem, ReplyFrame* reply_frame,
                             const std::function<bool()>* stop) {
  Checker check;
  check.SetStop(stop);
  CheckProblem p;
  std::shared_ptr<DepthImage> check_image;  // the depth scene's, until its own space is applied
  CheckSetupFromProto(request, limits, check, &p, &check_image);
  if (check.ok() && request.items_size() == 0) check.Fail("items is empty: nothing to check");
  if (check.ok() && static_cast<uint64_t>(request.items_size()) > limits.max_check_items) {
    check.Fail("items has " + std::to_string(request.items_size()) + " entries; the limit is " +
               std::to_string(limits.max_check_items));
  }
  const v1::Frame item_frame = p.depth ? (request.state_frame() == v1::FRAME_WORLD ? v1::FRAME_WORLD
                                                                                 : v1::FRAME_CAMERA)
                                       : v1::FRAME_WORLD;
  if (check.ok()) p.trajectories.reserve(request.items_size());
  for (int i = 0; i < request.items_size() && check.ok(); ++i) {
    if (i % 256 == 0) check.Poll("items[" + std::to_string(i) + "]");
    p.trajectories.push_back(CheckItemFromProto(request.items(i), limits, item_frame,
                                                "items[" + std::to_string(i) + "]", check));
  }
  ReplyFrame frame;
  if (check.ok() && p.depth) {
    const Vec3 p_com_W = p.trajectories.empty() ? Vec3::Zero() : p.trajectories[0].initial.position;
    frame = DepthFrameFromProto(request.state_frame(), request.depth(), p_com_W, check);
    if (check.ok() && frame.to_world) {
      for (Trajectory& t : p.trajectories) t = ToCamera(t, frame.camera);
      p.gravity = frame.camera.R_WC.transpose() * p.gravity;
    }
  }
  // Every trajectory the conversion made or moved, as the kernels will check it: a generated
  // one's coefficients, and a depth scene's in the camera frame, can leave the limits that the
  // request's own numbers keep (explicit items were checked as they were read).
  for (size_t i = 0; i < p.trajectories.size() && check.ok(); ++i) {
    const bool converted =
        frame.to_world || request.items(static_cast<int>(i)).has_generated();
    if (converted && !TrajectoryIsValid(p.trajectories[i])) {
      const Status why = ValidateTrajectory(p.trajectories[i], "items[" + std::to_string(i) + "]");
      check.Fail(why.message() + (frame.to_world ? " (the trajectory as checked, in the camera frame)"
                                                 : " (the trajectory as checked)"));
    }
  }
  if (check.ok() && check_image) {
    check_image->ApplyOwnSpace(2 * p.limits.radius - DepthCheckRadius(p));  // r - largest offset
  }
  if (!check.ok()) return check.status();
  *problem = std::move(p);
  if (reply_frame) *reply_frame = frame;
  return Status::Ok();
}

namespace {

v1::Label LabelToProto(CollisionLabel label) {
  switch (label) {
    case CollisionLabel::kFree: return v1::LABEL_FREE;
    case CollisionLabel::kCollides: return v1::LABEL_COLLIDES;
    case CollisionLabel::kUndecided: return v1::LABEL_UNDECIDED;
  }
  return v1::LABEL_UNSPECIFIED;
}

v1::Feasibility FeasibilityToProto(Feasibility f) {
  switch (f) {
    case Feasibility::kFeasible: return v1::FEASIBILITY_FEASIBLE;
    case Feasibility::kInfeasible: return v1::FEASIBILITY_INFEASIBLE;
    case Feasibility::kUndecided: return v1::FEASIBILITY_UNDECIDED;
  }
  return v1::FEASIBILITY_UNSPECIFIED;
}

}  // namespace

namespace {

v1::DiagnosticCode DiagnosticCodeToProto(DiagnosticCode code) {
  switch (code) {
    case DiagnosticCode::kStartNotFree: return v1::DIAGNOSTIC_START_NOT_FREE;
    case DiagnosticCode::kMostlyBeyondMaxRange: return v1::DIAGNOSTIC_MOSTLY_BEYOND_MAX_RANGE;
    case DiagnosticCode::kMostlyBelowMinRange: return v1::DIAGNOSTIC_MOSTLY_BELOW_MIN_RANGE;
    case DiagnosticCode::kMostlyNoReturn: return v1::DIAGNOSTIC_MOSTLY_NO_RETURN;
    case DiagnosticCode::kAllInfeasible: return v1::DIAGNOSTIC_ALL_INFEASIBLE;
    case DiagnosticCode::kAllOutOfBounds: return v1::DIAGNOSTIC_ALL_OUT_OF_BOUNDS;
    case DiagnosticCode::kAllLeftFieldOfView: return v1::DIAGNOSTIC_ALL_LEFT_FIELD_OF_VIEW;
    case DiagnosticCode::kAllCollided: return v1::DIAGNOSTIC_ALL_COLLIDED;
  }
  return v1::DIAGNOSTIC_UNSPECIFIED;
}

void DiagnosticsToProto(const std::vector<Diagnostic>& diagnostics,
                        google::protobuf::RepeatedPtrField<v1::Diagnostic>* out) {
  for (const Diagnostic& d : diagnostics) {
    v1::Diagnostic* o = out->Add();
    o->set_code(DiagnosticCodeToProto(d.code));
    o->set_message(d.message);
  }
}

void DepthSummaryToProto(const DepthSceneSummary& s, v1::DepthFrameSummary* out) {
  out->set_pixels(s.counts.pixels);
  out->set_readings(s.counts.readings);
  out->set_readings_beyond_max_range(s.counts.readings_beyond_max_range);
  out->set_readings_below_min_range(s.counts.readings_below_min_range);
  out->set_no_detection(s.counts.no_detection);
  out->set_too_close(s.counts.too_close);
  out->set_no_return(s.counts.no_return);
  out->set_holes_filled(s.counts.holes_filled);
  out->set_known_free_radius(s.known_free_radius);
  out->set_start_clearance(s.start_clearance);
}

}  // namespace

double DepthCheckerRadius(const CheckProblem& problem) {
  return DepthCheckRadius(problem) + PyramidChecker::kClearanceMargin;
}

void DepthSceneReportToProto(const DepthImage& image, double checker_radius,
                             google::protobuf::RepeatedPtrField<v1::Diagnostic>* diagnostics,
                             v1::DepthFrameSummary* summary) {
  DiagnosticsToProto(DepthSceneWarnings(image, checker_radius), diagnostics);
  DepthSummaryToProto(SummarizeDepthScene(image, checker_radius), summary);
}

void CheckResultsToProto(const v1::CheckRequest& request, const CheckProblem& problem,
                         const ReplyFrame& frame, const std::vector<TrajectoryCheck>& results,
                         v1::CheckResponse* response) {
  if (problem.depth && problem.depth->image) {
    DepthSceneReportToProto(*problem.depth->image, DepthCheckerRadius(problem),
                            response->mutable_diagnostics(), response->mutable_depth_frame());
  }
  for (size_t i = 0; i < results.size(); ++i) {
    const TrajectoryCheck& r = results[i];
    v1::CheckResult* out = response->add_results();
    out->set_feasibility(FeasibilityToProto(r.feasibility));
    out->set_fast(r.fast_checked ? LabelToProto(r.fast) : v1::LABEL_NOT_CHECKED);
    out->set_fast_us(r.fast_us);
    out->set_ground_truth(r.ground_truth_checked ? LabelToProto(r.ground_truth.label)
                                                 : v1::LABEL_NOT_CHECKED);
    if (r.ground_truth_checked) {
      out->set_clearance(r.ground_truth.clearance);
      if (r.ground_truth.label == CollisionLabel::kCollides) {
        out->set_first_contact_time(r.ground_truth.first_contact_time);
      }
      out->set_ground_truth_us(r.ground_truth_us);
      out->set_ground_truth_query_limit_reached(r.ground_truth.query_limit_reached);
    }
    out->set_bounds(!r.bounds_checked ? v1::LABEL_NOT_CHECKED
                    : r.in_bounds     ? v1::LABEL_FREE
                                      : v1::LABEL_COLLIDES);
    if (request.items(static_cast<int>(i)).has_generated()) {
      *out->mutable_trajectory() = TrajectoryToProto(frame.Apply(problem.trajectories[i]));
      out->mutable_trajectory()->set_frame(frame.frame);
    }
  }
}

Status LabelSetupFromProto(const v1::LabelSetup& setup, const WireLimits& limits,
                           CheckProblem* problem, std::shared_ptr<const DepthImage>* base_image) {
  Checker check;
  CheckProblem p;
  std::shared_ptr<DepthImage> image;
  CheckSetupFromProto(setup, limits, check, &p, &image);
  if (!check.ok()) return check.status();
  *problem = std::move(p);
  *base_image = std::move(image);
  return Status::Ok();
}

namespace {

constexpr size_t kRowBytes = sizeof(double) * kTrajectoryRowColumns;

// Whether every value of a row is one the wire takes (Checker::Finite; the duration positive and
// within the limit): the fast test on every row; the slow one names the failing column. The same
// for both row kinds: every value of a generated item's initial state and spec is Finite too.
bool RowIsValid(const double* row, double max_duration_s) {
  bool ok = true;
  for (int c = 0; c < kTrajectoryRowColumns - 1; ++c) {
    ok &= std::abs(row[c]) <= kMaxMagnitude;  // false for NaN
  }
  const double duration = row[kTrajectoryRowColumns - 1];
  return ok && duration > 0 && duration <= max_duration_s;
}

Status RowError(const double* row, const WireLimits& limits, bool end_states,
                const std::string& path) {
  static const char* kTrajectoryNames[6] = {"initial.position", "initial.velocity",
                                            "initial.acceleration", "alpha", "beta", "gamma"};
  static const char* kEndStateNames[6] = {"initial.position", "initial.velocity",
                                          "initial.acceleration", "end_position", "end_velocity",
                                          "end_acceleration"};
  static const char* kAxis[3] = {"x", "y", "z"};
  const char** names = end_states ? kEndStateNames : kTrajectoryNames;
  Checker check;
  for (int c = 0; c < kTrajectoryRowColumns - 1 && check.ok(); ++c) {
    check.Finite(row[c], path + "." + names[c / 3] + "." + kAxis[c % 3] + " (column " +
                             std::to_string(c) + ")");
  }
  DurationFromProto(row[kTrajectoryRowColumns - 1], limits, path + ".duration (column 18)", check);
  return check.ok() ? Status::InvalidArgument(path + " is invalid") : check.status();
}

// The rows' bytes and what they are: the one of `trajectories` and `end_states` that is set.
struct RowsField {
  const std::string* data = nullptr;
  const v1::EndStateRows* end_states = nullptr;  // null: explicit trajectories
  const char* name = "trajectories";
};

template <typename Message>
Status RowsFieldOf(const Message& m, RowsField* field) {
  const bool trajectories = m.has_trajectories(), end_states = m.has_end_states();
  if (trajectories && end_states) {
    return Status::InvalidArgument(
        "trajectories and end_states are both set: send explicit trajectories or end states to "
        "generate from, not both");
  }
  if (end_states) {
    field->data = &m.end_states().data();
    field->end_states = &m.end_states();
    field->name = "end_states";
  } else {
    field->data = &m.trajectories().data();  // the default instance's empty bytes when unset
  }
  return Status::Ok();
}

Status CountRows(const RowsField& field, const WireLimits& limits, size_t* rows) {
  const size_t bytes = field.data->size();
  if (bytes % kRowBytes != 0) {
    return Status::InvalidArgument(
        std::string(field.name) + ".data has " + std::to_string(bytes) +
        " bytes, not a whole number of rows of " + std::to_string(kTrajectoryRowColumns) +
        " float64 columns (" + std::to_string(kRowBytes) + " bytes a row)");
  }
  const size_t n = bytes / kRowBytes;
  if (n == 0) {
    return Status::InvalidArgument(std::string(field.name) +
                                   ".data is empty: nothing to check (set trajectories or "
                                   "end_states)");
  }
  if (n > limits.max_check_items) {
    return Status::InvalidArgument(std::string(field.name) + " has " + std::to_string(n) +
                                   " rows; the limit is " + std::to_string(limits.max_check_items) +
                                   " a call or chunk (--max-check-items)");
  }
  *rows = n;
  return Status::Ok();
}

void AxesFromProto(const v1::Axes& axes, Eigen::Array<bool, 3, 1>* out) {
  *out << axes.x(), axes.y(), axes.z();
}

Status RowsFromProto(const RowsField& field, const v1::LabelSetup& setup,
                     const WireLimits& limits, const std::shared_ptr<const DepthImage>& base_image,
                     CheckProblem* problem, ReplyFrame* reply_frame) {
  size_t n = 0;
  if (Status s = CountRows(field, limits, &n); !s.ok()) return s;
  const char* data = field.data->data();
  const bool generate = field.end_states != nullptr;
  // Check's generated item: GeneratedTrajectory{initial, spec} with these free axes.
  EndState end;
  if (generate) {
    AxesFromProto(field.end_states->free_position(), &end.free_position);
    AxesFromProto(field.end_states->free_velocity(), &end.free_velocity);
    AxesFromProto(field.end_states->free_acceleration(), &end.free_acceleration);
  }
  const std::string row_path = generate ? "end_states row " : "row ";
  std::vector<Trajectory>& out = problem->trajectories;
  out.clear();  // a stream's chunks reuse the vector's room
  out.reserve(n);
  double row[kTrajectoryRowColumns];
  for (size_t i = 0; i < n; ++i) {
    std::memcpy(row, data + i * kRowBytes, kRowBytes);  // little-endian hosts only
    if (!RowIsValid(row, limits.max_duration_s)) {
      out.clear();
      return RowError(row, limits, generate, row_path + std::to_string(i));
    }
    if (!generate) {
      out.push_back(TrajectoryFromRow(row));
      continue;
    }
    VehicleState initial;
    initial.position = Vec3(row[0], row[1], row[2]);
    initial.velocity = Vec3(row[3], row[4], row[5]);
    initial.acceleration = Vec3(row[6], row[7], row[8]);
    end.position = Vec3(row[9], row[10], row[11]);
    end.velocity = Vec3(row[12], row[13], row[14]);
    end.acceleration = Vec3(row[15], row[16], row[17]);
    out.push_back(MinJerkTrajectory(initial, end, row[18]));
  }
  ReplyFrame frame;
  if (problem->depth) {
    // As CheckProblemFromProto: the frame from the first trajectory, gravity from the setup's.
    Checker check;
    frame = DepthFrameFromProto(setup.state_frame(), setup.depth(), out[0].initial.position, check);
    if (!check.ok()) {
      out.clear();
      return check.status();
    }
    problem->gravity = setup.has_gravity() ? FromProto(setup.gravity()) : Vec3(0, 0, -9.81);
    if (frame.to_world) {
      for (Trajectory& t : out) t = ToCamera(t, frame.camera);
      problem->gravity = frame.camera.R_WC.transpose() * problem->gravity;
    }
  }
  // As CheckProblemFromProto: every trajectory the conversion made or moved, as the kernels will
  // check it (a generated one's coefficients, and one moved into the camera frame, can leave the
  // limits the row's own numbers keep).
  if (generate || frame.to_world) {
    for (size_t i = 0; i < n; ++i) {
      if (TrajectoryIsValid(out[i])) continue;
      const Status why = ValidateTrajectory(out[i], row_path + std::to_string(i));
      out.clear();
      return Status::InvalidArgument(why.message() +
                                     (frame.to_world
                                          ? " (the trajectory as checked, in the camera frame)"
                                          : " (the trajectory as checked)"));
    }
  }
  if (problem->depth) {
    // As CheckProblemFromProto: the vehicle's own space from these trajectories' largest offset,
    // on a copy (the setup's image serves every call or chunk; own space only grows).
    const double own_space = 2 * problem->limits.radius - DepthCheckRadius(*problem);
    if (std::isfinite(own_space) && own_space > base_image->options().own_space_radius) {
      auto image = std::make_shared<DepthImage>(*base_image);
      image->ApplyOwnSpace(own_space);
      problem->depth->image = std::move(image);
    } else {
      problem->depth->image = base_image;
    }
  }
  if (reply_frame) *reply_frame = frame;
  return Status::Ok();
}

template <typename Message>
Status MessageRowCount(const Message& m, const WireLimits& limits, size_t* rows) {
  RowsField field;
  if (Status s = RowsFieldOf(m, &field); !s.ok()) return s;
  return CountRows(field, limits, rows);
}

template <typename Message>
Status MessageRowsFromProto(const Message& m, const v1::LabelSetup& setup,
                            const WireLimits& limits,
                            const std::shared_ptr<const DepthImage>& base_image,
                            CheckProblem* problem, ReplyFrame* reply_frame) {
  RowsField field;
  if (Status s = RowsFieldOf(m, &field); !s.ok()) return s;
  return RowsFromProto(field, setup, limits, base_image, problem, reply_frame);
}

}  // namespace

Status LabelRowCount(const v1::LabelRequest& request, const WireLimits& limits, size_t* rows) {
  return MessageRowCount(request, limits, rows);
}

Status LabelRowCount(const v1::LabelChunk& chunk, const WireLimits& limits, size_t* rows) {
  return MessageRowCount(chunk, limits, rows);
}

Status LabelRowsFromProto(const v1::TrajectoryRows& rows, const v1::LabelSetup& setup,
                          const WireLimits& limits,
                          const std::shared_ptr<const DepthImage>& base_image,
                          CheckProblem* problem, ReplyFrame* reply_frame) {
  RowsField field;
  field.data = &rows.data();
  return RowsFromProto(field, setup, limits, base_image, problem, reply_frame);
}

Status LabelRowsFromProto(const v1::LabelRequest& request, const WireLimits& limits,
                          const std::shared_ptr<const DepthImage>& base_image,
                          CheckProblem* problem, ReplyFrame* reply_frame) {
  return MessageRowsFromProto(request, request.setup(), limits, base_image, problem, reply_frame);
}

Status LabelRowsFromProto(const v1::LabelChunk& chunk, const v1::LabelSetup& setup,
                          const WireLimits& limits,
                          const std::shared_ptr<const DepthImage>& base_image,
                          CheckProblem* problem, ReplyFrame* reply_frame) {
  return MessageRowsFromProto(chunk, setup, limits, base_image, problem, reply_frame);
}

namespace {

template <typename Value, typename Get>
void FillColumn(const std::vector<TrajectoryCheck>& results, Get get, std::string* out) {
  out->resize(results.size() * sizeof(Value));
  char* bytes = out->data();
  for (size_t i = 0; i < results.size(); ++i) {
    const Value v = get(results[i]);
    std::memcpy(bytes + i * sizeof(Value), &v, sizeof(Value));
  }
}

}  // namespace

void LabelResultsToProto(const CheckProblem& problem, const std::vector<TrajectoryCheck>& results,
                         bool item_timings, v1::LabelColumns* out) {
  out->set_count(static_cast<uint32_t>(results.size()));
  using R = TrajectoryCheck;
  FillColumn<uint8_t>(results, [](const R& r) { return uint8_t(FeasibilityToProto(r.feasibility)); },
                      out->mutable_feasibility());
  FillColumn<uint8_t>(results, [](const R& r) {
    return uint8_t(r.fast_checked ? LabelToProto(r.fast) : v1::LABEL_NOT_CHECKED);
  }, out->mutable_fast());
  FillColumn<uint8_t>(results, [](const R& r) {
    return uint8_t(!r.bounds_checked ? v1::LABEL_NOT_CHECKED
                   : r.in_bounds     ? v1::LABEL_FREE
                                     : v1::LABEL_COLLIDES);
  }, out->mutable_bounds());
  if (problem.options.ground_truth) {
    FillColumn<uint8_t>(results, [](const R& r) {
      return uint8_t(r.ground_truth_checked ? LabelToProto(r.ground_truth.label)
                                            : v1::LABEL_NOT_CHECKED);
    }, out->mutable_ground_truth());
    FillColumn<double>(results, [](const R& r) { return r.ground_truth.clearance; },
                       out->mutable_clearance());
    FillColumn<double>(results, [](const R& r) {
      return r.ground_truth.label == CollisionLabel::kCollides
                 ? r.ground_truth.first_contact_time
                 : std::numeric_limits<double>::quiet_NaN();
    }, out->mutable_first_contact_time());
    FillColumn<uint8_t>(results, [](const R& r) { return uint8_t(r.ground_truth.query_limit_reached); },
                        out->mutable_ground_truth_query_limit_reached());
  }
  if (item_timings) {
    FillColumn<double>(results, [](const R& r) { return r.fast_us; }, out->mutable_fast_us());
    if (problem.options.ground_truth) {
      FillColumn<double>(results, [](const R& r) { return r.ground_truth_us; },
                         out->mutable_ground_truth_us());
    }
  }
}

std::string ServedSimdTarget(bool scalar_path) {
  return scalar_path ? kForcedScalarSimdTarget : SimdTargetName();
}

void PlanResultToProto(const PlanResult& result, uint32_t sample_points, const ReplyFrame& frame,
                       v1::PlanResponse* response) {
  response->set_found(result.found);
  if (result.found) {
    const Trajectory t = frame.Apply(result.best);
    *response->mutable_trajectory() = TrajectoryToProto(t);
    response->mutable_trajectory()->set_frame(frame.frame);
    response->set_cost(result.cost);
    for (uint32_t i = 0; i < sample_points; ++i) {
      const double time = sample_points == 1 ? 0.0 : t.duration * i / (sample_points - 1);
      *response->add_samples() = ToProto(t.Position(time));
    }
  }
  const PlanStats& s = result.stats;
  v1::PlanStats* stats = response->mutable_stats();
  stats->set_candidates(s.candidates);
  stats->set_rejected_by_cost(s.rejected_by_cost);
  stats->set_infeasible(s.infeasible);
  stats->set_feasibility_undecided(s.feasibility_undecided);
  stats->set_colliding(s.colliding);
  stats->set_collision_undecided(s.collision_undecided);
  stats->set_collision_free(s.collision_free);
  stats->set_out_of_bounds(s.out_of_bounds);
  stats->set_time_ms(s.time_ms);
  stats->set_generate_ms(s.generate_ms);
  stats->set_feasibility_ms(s.feasibility_ms);
  stats->set_collision_ms(s.collision_ms);
  stats->set_pyramids(s.pyramids);
  stats->set_pyramid_ms(s.pyramid_ms);
  // PlanStats names the forced scalar path "scalar"; the wire says "forced" so that it cannot be
  // read as Highway's own scalar target (EMU128).
  stats->set_simd_target(s.simd_target == "scalar" ? kForcedScalarSimdTarget : s.simd_target);
  stats->set_threads(std::max<uint32_t>(1, s.threads));  // 0: no search ran (no time left)
  stats->set_colliding_occupied(s.colliding_occupied);
  stats->set_colliding_left_field_of_view(s.colliding_left_field_of_view);
  stats->set_colliding_no_pyramid(s.colliding_no_pyramid);
  stats->set_colliding_refused(s.colliding_refused);
  DiagnosticsToProto(result.diagnostics, response->mutable_diagnostics());
  if (result.depth_summary) DepthSummaryToProto(*result.depth_summary, response->mutable_depth_frame());
}

void ConvexSceneToProto(const ConvexScene& scene, v1::ConvexScene* out) {
  out->Clear();
  for (const ConvexObstacle& o : scene.obstacles) {
    v1::Obstacle* entry = out->add_obstacles();
    switch (o.kind) {
      case ConvexObstacle::Kind::kSphere:
        *entry->mutable_sphere()->mutable_center() = ToProto(o.center);
        entry->mutable_sphere()->set_radius(o.radius);
        break;
      case ConvexObstacle::Kind::kBox:
        BoxToProto(OrientedBox{o.center, o.half_extents, o.R_WB}, entry->mutable_box());
        break;
      case ConvexObstacle::Kind::kCylinder: {
        v1::Cylinder* c = entry->mutable_cylinder();
        *c->mutable_base_center() = ToProto(o.center);
        *c->mutable_axis() = ToProto(o.R_WB.col(2));
        c->set_radius(o.radius);
        c->set_height(o.height);
        break;
      }
      case ConvexObstacle::Kind::kPolytope: {
        v1::ConvexPolytope* p = entry->mutable_polytope();
        for (size_t i = 0; i < o.polytope->normals().size(); ++i) {
          v1::Plane* plane = p->add_planes();
          *plane->mutable_normal() = ToProto(o.polytope->normals()[i]);
          plane->set_offset(o.polytope->offsets()[i]);
        }
        for (const Vec3& v : o.polytope->vertices()) *p->add_vertices() = ToProto(v);
        break;
      }
    }
    if (o.moving) {
      int last = 4;
      while (last > 0 && o.motion[last].isZero()) --last;
      for (int k = 0; k <= last; ++k) *entry->mutable_motion()->add_coefficients() = ToProto(o.motion[k]);
    }
  }
  if (scene.has_bounds) BoxToProto(scene.bounds, out->mutable_bounds());
}

void DepthSceneToProto(const DepthImage& image, v1::DepthScene* depth) {
  // FLOAT32 depths of where each pixel's occupied space starts: with the same ranges this
  // describes exactly the same known free space as the original (a no-return pixel becomes a
  // surface at min_range, which is what unknown from min_range means).
  depth->Clear();
  v1::DepthImage* out = depth->mutable_image();
  v1::CameraIntrinsics* in = out->mutable_intrinsics();
  in->set_width(image.width());
  in->set_height(image.height());
  in->set_fx(image.intrinsics().fx);
  in->set_fy(image.intrinsics().fy);
  in->set_cx(image.intrinsics().cx);
  in->set_cy(image.intrinsics().cy);
  out->set_encoding(v1::DEPTH_ENCODING_FLOAT32);
  std::string data(4 * size_t(image.width()) * image.height(), '\0');
  for (int row = 0, k = 0; row < image.height(); ++row) {
    for (int col = 0; col < image.width(); ++col, k += 4) {
      // A start at the lens (0, which would read as no return) as the least positive reading.
      const float value = std::max(image.OccupiedFrom(col, row), std::numeric_limits<float>::min());
      std::memcpy(&data[k], &value, 4);
    }
  }
  out->set_data(std::move(data));
  depth->set_min_range(image.options().min_range);
  depth->set_max_range(image.options().max_range);
  depth->set_fov_free_within(image.options().fov_free_within);
  depth->set_no_return(v1::NO_RETURN_UNKNOWN);
  depth->set_hole_fill(v1::HOLE_FILL_NONE);
}

void PlanProblemToProto(const PlanProblem& problem, v1::PlanRequest* request) {
  request->Clear();
  *request->mutable_state()->mutable_position() = ToProto(problem.initial.position);
  *request->mutable_state()->mutable_velocity() = ToProto(problem.initial.velocity);
  *request->mutable_state()->mutable_acceleration() = ToProto(problem.initial.acceleration);
  request->set_state_frame(v1::FRAME_WORLD);
  *request->mutable_gravity() = ToProto(problem.gravity);
  v1::VehicleLimits* limits = request->mutable_limits();
  limits->set_thrust_min(problem.limits.thrust_min);
  limits->set_thrust_max(problem.limits.thrust_max);
  limits->set_body_rate_max(problem.limits.body_rate_max);
  limits->set_radius(problem.limits.radius);
  limits->set_min_section_time(problem.limits.min_section_time);
  const CandidateSampler& s = problem.sampler;
  v1::CandidateSampler* sampler = request->mutable_sampler();
  if (problem.depth) {
    request->set_state_frame(v1::FRAME_CAMERA);
    DepthSceneToProto(*problem.depth->image, request->mutable_depth());
    sampler->mutable_pixel()->mutable_depth()->set_min(problem.depth->target_depth_min);
    sampler->mutable_pixel()->mutable_depth()->set_max(problem.depth->target_depth_max);
    request->mutable_budget()->set_max_pyramids(static_cast<uint32_t>(problem.depth->max_pyramids));
    request->mutable_budget()->set_max_pyramid_time_ms(problem.depth->max_pyramid_time_ms);
  } else {
    ConvexSceneToProto(problem.scene, request->mutable_convex());
    *sampler->mutable_box()->mutable_min() = ToProto(s.end_position_min);
    *sampler->mutable_box()->mutable_max() = ToProto(s.end_position_max);
  }
  sampler->mutable_duration()->set_min(s.duration_min);
  sampler->mutable_duration()->set_max(s.duration_max);
  switch (s.end) {
    case EndCondition::kAtRest: sampler->set_end(v1::END_CONDITION_AT_REST); break;
    case EndCondition::kFreeAcceleration: sampler->set_end(v1::END_CONDITION_FREE_ACCELERATION); break;
    case EndCondition::kFreeVelocityAndAcceleration:
      sampler->set_end(v1::END_CONDITION_FREE_VELOCITY_AND_ACCELERATION);
      break;
  }
  if (s.sample_end_velocity) {
    *sampler->mutable_end_velocity()->mutable_min() = ToProto(s.end_velocity_min);
    *sampler->mutable_end_velocity()->mutable_max() = ToProto(s.end_velocity_max);
  }
  if (s.sample_end_acceleration) {
    *sampler->mutable_end_acceleration()->mutable_min() = ToProto(s.end_acceleration_min);
    *sampler->mutable_end_acceleration()->mutable_max() = ToProto(s.end_acceleration_max);
  }
  v1::Cost* cost = request->mutable_cost();
  switch (problem.cost.kind) {
    case CostFunction::Kind::kMinJerk: cost->mutable_min_jerk(); break;
    case CostFunction::Kind::kExploration:
      *cost->mutable_exploration()->mutable_direction() = ToProto(problem.cost.direction);
      break;
    case CostFunction::Kind::kGoalDistance:
      *cost->mutable_goal()->mutable_goal() = ToProto(problem.cost.goal);
      cost->mutable_goal()->set_jerk_weight(problem.cost.jerk_weight);
      break;
  }
  v1::Budget* budget = request->mutable_budget();
  budget->set_time_ms(problem.budget.time_ms);
  budget->set_max_candidates(problem.budget.max_candidates);
  budget->set_seed(problem.budget.seed);
}

Trajectory TrajectoryFromProto(const v1::Trajectory& traj) {
  Trajectory t;
  t.initial.position = FromProto(traj.initial().position());
  t.initial.velocity = FromProto(traj.initial().velocity());
  t.initial.acceleration = FromProto(traj.initial().acceleration());
  t.alpha = FromProto(traj.alpha());
  t.beta = FromProto(traj.beta());
  t.gamma = FromProto(traj.gamma());
  t.duration = traj.duration();
  return t;
}

}  // namespace rapidplan
