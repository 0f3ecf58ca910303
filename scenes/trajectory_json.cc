#include "scenes/trajectory_json.h"

#include <cmath>

#include <nlohmann/json.hpp>

#include "kernels/text.h"

namespace rapidplan {
namespace {

using nlohmann::json;

Status Invalid(const std::string& path, const std::string& what) {
  return Status::InvalidArgument(path + " " + what);
}

// Reads an optional 3-vector (zero when absent).
Status ReadVec3(const json& object, const std::string& path, const char* name, Vec3* out) {
  *out = Vec3::Zero();
  auto it = object.find(name);
  if (it == object.end()) return Status::Ok();
  const std::string p = path + "." + name;
  if (!it->is_array() || it->size() != 3) return Invalid(p, "must be an array of 3 numbers");
  for (int i = 0; i < 3; ++i) {
    if (!(*it)[i].is_number()) return Invalid(p + "[" + std::to_string(i) + "]", "must be a number");
    (*out)[i] = (*it)[i].get<double>();
    if (!std::isfinite((*out)[i])) return Invalid(p + "[" + std::to_string(i) + "]", "must be finite");
  }
  return Status::Ok();
}

Status ReadFlags(const json& object, const std::string& path, const char* name,
                 Eigen::Array<bool, 3, 1>* out) {
  out->setConstant(false);
  auto it = object.find(name);
  if (it == object.end()) return Status::Ok();
  const std::string p = path + "." + name;
  if (!it->is_array() || it->size() != 3) return Invalid(p, "must be an array of 3 booleans");
  for (int i = 0; i < 3; ++i) {
    if (!(*it)[i].is_boolean()) return Invalid(p + "[" + std::to_string(i) + "]", "must be a boolean");
    (*out)[i] = (*it)[i].get<bool>();
  }
  return Status::Ok();
}

Status ReadEntry(const json& j, const std::string& path, TrajectoryEntry* entry) {
  if (!j.is_object()) return Invalid(path, "must be an object");
  auto initial = j.find("initial");
  if (initial == j.end() || !initial->is_object()) return Invalid(path + ".initial", "must be an object");
  const std::string ip = path + ".initial";
  for (auto [name, field] : {std::pair{"position", &entry->initial.position},
                             std::pair{"velocity", &entry->initial.velocity},
                             std::pair{"acceleration", &entry->initial.acceleration}}) {
    Status s = ReadVec3(*initial, ip, name, field);
    if (!s.ok()) return s;
  }
  auto duration = j.find("duration");
  if (duration == j.end() || !duration->is_number()) return Invalid(path + ".duration", "must be a number");
  entry->duration = duration->get<double>();
  if (!std::isfinite(entry->duration) || !(entry->duration > 0)) {
    return Invalid(path + ".duration", "must be positive");
  }
  auto end = j.find("end");
  entry->generated = end != j.end();
  if (entry->generated) {
    if (!end->is_object()) return Invalid(path + ".end", "must be an object");
    const std::string ep = path + ".end";
    Status s = ReadVec3(*end, ep, "position", &entry->end.position);
    if (s.ok()) s = ReadVec3(*end, ep, "velocity", &entry->end.velocity);
    if (s.ok()) s = ReadVec3(*end, ep, "acceleration", &entry->end.acceleration);
    if (s.ok()) s = ReadFlags(*end, ep, "free_position", &entry->end.free_position);
    if (s.ok()) s = ReadFlags(*end, ep, "free_velocity", &entry->end.free_velocity);
    if (s.ok()) s = ReadFlags(*end, ep, "free_acceleration", &entry->end.free_acceleration);
    return s;
  }
  Trajectory& t = entry->explicit_trajectory;
  t.initial = entry->initial;
  t.duration = entry->duration;
  Status s = ReadVec3(j, path, "alpha", &t.alpha);
  if (s.ok()) s = ReadVec3(j, path, "beta", &t.beta);
  if (s.ok()) s = ReadVec3(j, path, "gamma", &t.gamma);
  return s;
}

}  // namespace

Trajectory TrajectoryEntry::Resolve() const {
  return generated ? MinJerkTrajectory(initial, end, duration) : explicit_trajectory;
}

Status ParseTrajectoriesJson(const std::string& text, std::vector<TrajectoryEntry>* entries) {
  const json root = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (root.is_discarded()) return Status::InvalidArgument("trajectories: not valid JSON");
  auto list = root.is_object() ? root.find("trajectories") : root.end();
  if (!root.is_object() || list == root.end() || !list->is_array()) {
    return Status::InvalidArgument("trajectories must be an array (in a JSON object)");
  }
  std::vector<TrajectoryEntry> parsed(list->size());
  for (size_t i = 0; i < list->size(); ++i) {
    Status s = ReadEntry((*list)[i], "trajectories[" + std::to_string(i) + "]", &parsed[i]);
    if (!s.ok()) return s;
  }
  *entries = std::move(parsed);
  return Status::Ok();
}

Status LoadTrajectoriesFile(const std::string& path, std::vector<TrajectoryEntry>* entries) {
  std::string text;
  if (!ReadFile(path, &text).ok()) return Status::NotFound("cannot open trajectory file " + path);
  Status s = ParseTrajectoriesJson(text, entries);
  if (!s.ok()) return Status(s.code(), path + ": " + s.message());
  return s;
}

}  // namespace rapidplan
