#include "scenes/scene_json.h"

#include <cmath>
#include <memory>
#include <vector>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "kernels/text.h"

namespace rapidplan {
namespace {

using nlohmann::json;

Status Invalid(const std::string& path, const std::string& what) {
  return Status::InvalidArgument(path + " " + what);
}

Status ReadNumber(const json& j, const std::string& path, double* out) {
  if (!j.is_number()) return Invalid(path, "must be a number");
  *out = j.get<double>();
  if (!std::isfinite(*out)) return Invalid(path, "must be finite");
  return Status::Ok();
}

Status ReadVec3(const json& j, const std::string& path, Vec3* out) {
  if (!j.is_array() || j.size() != 3) return Invalid(path, "must be an array of 3 numbers");
  for (int i = 0; i < 3; ++i) {
    Status s = ReadNumber(j[i], path + "[" + std::to_string(i) + "]", &(*out)[i]);
    if (!s.ok()) return s;
  }
  return Status::Ok();
}

const json* Field(const json& object, const char* name) {
  auto it = object.find(name);
  return it == object.end() ? nullptr : &*it;
}

Status ReadRequiredVec3(const json& object, const std::string& path, const char* name, Vec3* out) {
  const json* f = Field(object, name);
  if (!f) return Invalid(path + "." + name, "is missing");
  return ReadVec3(*f, path + "." + name, out);
}

Status ReadOrientation(const json& object, const std::string& path, Eigen::Matrix3d* R) {
  const json* f = Field(object, "orientation");
  *R = Eigen::Matrix3d::Identity();
  if (!f) return Status::Ok();
  const std::string p = path + ".orientation";
  if (!f->is_array() || f->size() != 4) return Invalid(p, "must be a quaternion [w, x, y, z]");
  double q[4];
  for (int i = 0; i < 4; ++i) {
    Status s = ReadNumber((*f)[i], p + "[" + std::to_string(i) + "]", &q[i]);
    if (!s.ok()) return s;
  }
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (!(norm > 1e-9)) return Invalid(p, "must be a non-zero quaternion");
  *R = Eigen::Quaterniond(q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm).toRotationMatrix();
  return Status::Ok();
}

Status ReadBox(const json& j, const std::string& path, OrientedBox* box) {
  if (!j.is_object()) return Invalid(path, "must be an object");
  Status s = ReadRequiredVec3(j, path, "center", &box->center);
  if (!s.ok()) return s;
  s = ReadRequiredVec3(j, path, "half_extents", &box->half_extents);
  if (!s.ok()) return s;
  for (int i = 0; i < 3; ++i) {
    if (!(box->half_extents[i] > 0)) {
      return Invalid(path + ".half_extents[" + std::to_string(i) + "]", "must be positive");
    }
  }
  return ReadOrientation(j, path, &box->R_WB);
}

Status ReadPositive(const json& object, const std::string& path, const char* name, double* out) {
  const json* f = Field(object, name);
  if (!f) return Invalid(path + "." + name, "is missing");
  Status s = ReadNumber(*f, path + "." + name, out);
  if (!s.ok()) return s;
  if (!(*out > 0)) return Invalid(path + "." + name, "must be positive");
  return Status::Ok();
}

Status ReadPolytope(const json& j, const std::string& path, ConvexObstacle* obstacle) {
  if (!j.is_object()) return Invalid(path, "must be an object");
  const json* planes = Field(j, "planes");
  const json* vertices = Field(j, "vertices");
  if (!planes || !planes->is_array()) return Invalid(path + ".planes", "must be an array");
  if (!vertices || !vertices->is_array()) return Invalid(path + ".vertices", "must be an array");
  if (planes->size() > 64 || vertices->size() > 64) {
    return Invalid(path, "has more than 64 planes or vertices (the limit)");
  }
  std::vector<Vec3> normals, points;
  std::vector<double> offsets;
  for (size_t i = 0; i < planes->size(); ++i) {
    const std::string p = path + ".planes[" + std::to_string(i) + "]";
    if (!(*planes)[i].is_object()) return Invalid(p, "must be an object");
    Vec3 normal;
    Status s = ReadRequiredVec3((*planes)[i], p, "normal", &normal);
    if (!s.ok()) return s;
    const json* offset = Field((*planes)[i], "offset");
    if (!offset) return Invalid(p + ".offset", "is missing");
    double value;
    s = ReadNumber(*offset, p + ".offset", &value);
    if (!s.ok()) return s;
    normals.push_back(normal);
    offsets.push_back(value);
  }
  for (size_t i = 0; i < vertices->size(); ++i) {
    Vec3 v;
    Status s = ReadVec3((*vertices)[i], path + ".vertices[" + std::to_string(i) + "]", &v);
    if (!s.ok()) return s;
    points.push_back(v);
  }
  auto polytope = std::make_shared<Polytope>();
  const Status s = Polytope::Create(normals, offsets, points, polytope.get());
  if (!s.ok()) return Status::InvalidArgument(path + "." + s.message());
  *obstacle = ConvexObstacle::MakePolytope(std::move(polytope));
  return Status::Ok();
}

Status ReadObstacle(const json& j, const std::string& path, ConvexObstacle* obstacle) {
  if (!j.is_object()) return Invalid(path, "must be an object");
  if (const json* sphere = Field(j, "sphere")) {
    const std::string p = path + ".sphere";
    if (!sphere->is_object()) return Invalid(p, "must be an object");
    Vec3 center;
    Status s = ReadRequiredVec3(*sphere, p, "center", &center);
    if (!s.ok()) return s;
    const json* r = Field(*sphere, "radius");
    if (!r) return Invalid(p + ".radius", "is missing");
    double radius;
    s = ReadNumber(*r, p + ".radius", &radius);
    if (!s.ok()) return s;
    if (!(radius > 0)) return Invalid(p + ".radius", "must be positive");
    *obstacle = ConvexObstacle::MakeSphere(center, radius);
  } else if (const json* box = Field(j, "box")) {
    OrientedBox b;
    Status s = ReadBox(*box, path + ".box", &b);
    if (!s.ok()) return s;
    *obstacle = ConvexObstacle::MakeBox(b.center, b.half_extents, b.R_WB);
  } else if (const json* cylinder = Field(j, "cylinder")) {
    const std::string p = path + ".cylinder";
    if (!cylinder->is_object()) return Invalid(p, "must be an object");
    Vec3 base, axis = Vec3::UnitZ();
    Status s = ReadRequiredVec3(*cylinder, p, "base_center", &base);
    if (!s.ok()) return s;
    if (const json* a = Field(*cylinder, "axis")) {
      s = ReadVec3(*a, p + ".axis", &axis);
      if (!s.ok()) return s;
      if (!(axis.norm() > 1e-12)) return Invalid(p + ".axis", "must be non-zero");
    }
    double radius = 0, height = 0;
    s = ReadPositive(*cylinder, p, "radius", &radius);
    if (!s.ok()) return s;
    s = ReadPositive(*cylinder, p, "height", &height);
    if (!s.ok()) return s;
    *obstacle = ConvexObstacle::MakeCylinder(base, axis, radius, height);
  } else if (const json* polytope = Field(j, "polytope")) {
    Status s = ReadPolytope(*polytope, path + ".polytope", obstacle);
    if (!s.ok()) return s;
  } else {
    if (Field(j, "mesh")) {
      return Status::Unimplemented(path + ".mesh: meshes come from OBJ files (ground truth only)");
    }
    return Invalid(path, "needs a shape: \"sphere\", \"box\", \"cylinder\" or \"polytope\"");
  }
  if (const json* motion = Field(j, "motion")) {
    const std::string p = path + ".motion";
    if (!motion->is_array() || motion->size() > 5) {
      return Invalid(p, "must be an array of at most 5 coefficient vectors");
    }
    obstacle->moving = !motion->empty();
    for (size_t k = 0; k < motion->size(); ++k) {
      Status s = ReadVec3((*motion)[k], p + "[" + std::to_string(k) + "]", &obstacle->motion[k]);
      if (!s.ok()) return s;
    }
  }
  return Status::Ok();
}

json ToJson(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }

json OrientationToJson(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);
  return json::array({q.w(), q.x(), q.y(), q.z()});
}

}  // namespace

Status ParseConvexSceneJson(const std::string& text, ConvexScene* scene) {
  json root = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (root.is_discarded()) return Status::InvalidArgument("scene: not valid JSON");
  if (!root.is_object()) return Status::InvalidArgument("scene: must be a JSON object");
  ConvexScene parsed;
  const json* obstacles = Field(root, "obstacles");
  if (!obstacles) return Status::InvalidArgument("obstacles is missing");
  if (!obstacles->is_array()) return Status::InvalidArgument("obstacles must be an array");
  for (size_t i = 0; i < obstacles->size(); ++i) {
    ConvexObstacle obstacle;
    Status s = ReadObstacle((*obstacles)[i], "obstacles[" + std::to_string(i) + "]", &obstacle);
    if (!s.ok()) return s;
    parsed.obstacles.push_back(obstacle);
  }
  if (const json* bounds = Field(root, "bounds")) {
    Status s = ReadBox(*bounds, "bounds", &parsed.bounds);
    if (!s.ok()) return s;
    parsed.has_bounds = true;
  }
  *scene = std::move(parsed);
  return Status::Ok();
}

Status LoadConvexSceneFile(const std::string& path, ConvexScene* scene) {
  std::string text;
  if (!ReadFile(path, &text).ok()) return Status::NotFound("cannot open scene file " + path);
  Status s = ParseConvexSceneJson(text, scene);
  if (!s.ok()) return Status(s.code(), path + ": " + s.message());
  return s;
}

std::string ConvexSceneToJson(const ConvexScene& scene) {
  json obstacles = json::array();
  for (const ConvexObstacle& o : scene.obstacles) {
    json entry;
    switch (o.kind) {
      case ConvexObstacle::Kind::kSphere:
        entry["sphere"] = {{"center", ToJson(o.center)}, {"radius", o.radius}};
        break;
      case ConvexObstacle::Kind::kBox:
        entry["box"] = {{"center", ToJson(o.center)},
                        {"half_extents", ToJson(o.half_extents)},
                        {"orientation", OrientationToJson(o.R_WB)}};
        break;
      case ConvexObstacle::Kind::kCylinder:
        entry["cylinder"] = {{"base_center", ToJson(o.center)},
                             {"axis", ToJson(o.R_WB.col(2))},
                             {"radius", o.radius},
                             {"height", o.height}};
        break;
      case ConvexObstacle::Kind::kPolytope: {
        json planes = json::array(), vertices = json::array();
        for (size_t i = 0; i < o.polytope->normals().size(); ++i) {
          planes.push_back({{"normal", ToJson(o.polytope->normals()[i])},
                            {"offset", o.polytope->offsets()[i]}});
        }
        for (const Vec3& v : o.polytope->vertices()) vertices.push_back(ToJson(v));
        entry["polytope"] = {{"planes", planes}, {"vertices", vertices}};
        break;
      }
    }
    if (o.moving) {
      json motion = json::array();
      int last = 4;
      while (last > 0 && o.motion[last].isZero()) --last;
      for (int k = 0; k <= last; ++k) motion.push_back(ToJson(o.motion[k]));
      entry["motion"] = motion;
    }
    obstacles.push_back(entry);
  }
  json root = {{"obstacles", obstacles}};
  if (scene.has_bounds) {
    root["bounds"] = {{"center", ToJson(scene.bounds.center)},
                      {"half_extents", ToJson(scene.bounds.half_extents)},
                      {"orientation", OrientationToJson(scene.bounds.R_WB)}};
  }
  return root.dump(2) + "\n";
}

}  // namespace rapidplan
