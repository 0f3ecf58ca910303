#include "client/scenario_file.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

#include <nlohmann/json.hpp>

#include "client/plan_command.h"
#include "kernels/text.h"
#include "scenes/scene_json.h"

namespace rapidplan {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

struct SpecError {
  std::string message;
};

[[noreturn]] void Fail(const std::string& message) { throw SpecError{message}; }

void OnlyKeys(const json& j, const std::string& where, const std::set<std::string>& keys) {
  if (!j.is_object()) Fail(where + " must be an object");
  for (const auto& [key, value] : j.items()) {
    if (!keys.count(key)) {
      std::string known;
      for (const std::string& k : keys) known += (known.empty() ? "" : ", ") + k;
      Fail((where.empty() ? "" : where + ".") + key + ": unknown key (known: " + known + ")");
    }
  }
}

double Number(const json& j, const std::string& where) {
  if (!j.is_number()) Fail(where + " must be a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) Fail(where + " must be finite");
  return v;
}

Vec3 Vector(const json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3) Fail(where + " must be an array of 3 numbers");
  return Vec3(Number(j[0], where + "[0]"), Number(j[1], where + "[1]"), Number(j[2], where + "[2]"));
}

StateRange Range(const json& j, const std::string& where) {
  StateRange r;
  if (j.is_array()) {
    r.min = r.max = Vector(j, where);
    return r;
  }
  OnlyKeys(j, where, {"min", "max"});
  if (!j.contains("min") || !j.contains("max")) Fail(where + " needs min and max (or one [x, y, z])");
  r.min = Vector(j["min"], where + ".min");
  r.max = Vector(j["max"], where + ".max");
  for (int i = 0; i < 3; ++i) {
    if (r.min[i] > r.max[i]) Fail(where + ".min exceeds " + where + ".max");
  }
  return r;
}

Vec3 Draw(const StateRange& r, Random& rng) {
  return Vec3(rng.Uniform(r.min.x(), r.max.x()), rng.Uniform(r.min.y(), r.max.y()),
              rng.Uniform(r.min.z(), r.max.z()));
}

void Pair(const json& j, const std::string& where, double* lo, double* hi) {
  if (!j.is_array() || j.size() != 2) Fail(where + " must be [min, max]");
  *lo = Number(j[0], where + "[0]");
  *hi = Number(j[1], where + "[1]");
  if (!(*lo > 0) || *lo > *hi) Fail(where + " must satisfy 0 < min <= max");
}

void ParseDepth(const json& d, const fs::path& dir, ScenarioSpec* spec) {
  OnlyKeys(d, "depth", {"images", "intrinsics", "depth_scale", "min_range", "max_range",
                        "fov_free_within", "no_return", "no_return_free", "hole_fill",
                        "max_hole_width", "target_depth"});
  DepthImageOptions options;
  if (!d.contains("intrinsics")) Fail("depth.intrinsics is missing: [W, H, fx, fy, cx, cy]");
  const json& k = d["intrinsics"];
  if (!k.is_array() || k.size() != 6) Fail("depth.intrinsics must be [W, H, fx, fy, cx, cy]");
  for (std::size_t i = 0; i < 6; ++i) {
    options.intrinsics.push_back(Number(k[i], "depth.intrinsics[" + std::to_string(i) + "]"));
  }
  if (d.contains("depth_scale")) options.options.depth_scale = Number(d["depth_scale"], "depth.depth_scale");
  if (d.contains("min_range")) options.options.min_range = Number(d["min_range"], "depth.min_range");
  if (d.contains("max_range")) options.options.max_range = Number(d["max_range"], "depth.max_range");
  if (d.contains("fov_free_within")) {
    options.options.fov_free_within = Number(d["fov_free_within"], "depth.fov_free_within");
  }
  if (d.contains("no_return_free")) {
    if (!d["no_return_free"].is_boolean()) Fail("depth.no_return_free must be true or false");
    if (d["no_return_free"].get<bool>()) {
      options.options.no_return = DepthOptions::NoReturn::kFreeToMaxRange;
    }
  }
  if (d.contains("no_return")) {
    const std::string rule = d["no_return"].is_string() ? d["no_return"].get<std::string>() : "";
    if (rule == "unknown-beyond-near-field") {
      options.options.no_return = DepthOptions::NoReturn::kUnknownBeyondNearField;
    } else if (rule == "unknown") {
      options.options.no_return = DepthOptions::NoReturn::kUnknown;
    } else if (rule == "free-to-max-range") {
      options.options.no_return = DepthOptions::NoReturn::kFreeToMaxRange;
    } else {
      Fail("depth.no_return must be \"unknown-beyond-near-field\", \"unknown\" or "
           "\"free-to-max-range\"");
    }
  }
  if (d.contains("hole_fill")) {
    const std::string rule = d["hole_fill"].is_string() ? d["hole_fill"].get<std::string>() : "";
    if (rule == "nearest-rim") {
      options.options.hole_fill = DepthOptions::HoleFill::kNearestRim;
    } else if (rule == "none") {
      options.options.hole_fill = DepthOptions::HoleFill::kNone;
    } else {
      Fail("depth.hole_fill must be \"nearest-rim\" or \"none\"");
    }
  }
  if (d.contains("max_hole_width")) {
    const double width = Number(d["max_hole_width"], "depth.max_hole_width");
    if (!(width >= 1 && width <= 4096 && width == std::floor(width))) {
      Fail("depth.max_hole_width must be a whole number of pixels in [1, 4096]");
    }
    options.options.max_hole_width = static_cast<int>(width);
  }
  if (d.contains("target_depth")) {
    Pair(d["target_depth"], "depth.target_depth", &spec->target_depth_min, &spec->target_depth_max);
  }
  if (!d.contains("images")) Fail("depth.images is missing: a folder or a list of files");
  std::vector<fs::path> files;
  const json& images = d["images"];
  if (images.is_string()) {
    const fs::path folder = dir / images.get<std::string>();
    std::error_code ec;
    if (!fs::is_directory(folder, ec)) Fail("depth.images: " + folder.string() + " is not a folder");
    for (const auto& entry : fs::directory_iterator(folder, ec)) {
      const std::string ext = entry.path().extension().string();
      if (entry.is_regular_file() && (ext == ".png" || ext == ".rpdepth")) files.push_back(entry.path());
    }
    std::sort(files.begin(), files.end());
    if (files.empty()) Fail("depth.images: no .png or .rpdepth file in " + folder.string());
  } else if (images.is_array() && !images.empty()) {
    for (std::size_t i = 0; i < images.size(); ++i) {
      if (!images[i].is_string()) Fail("depth.images[" + std::to_string(i) + "] must be a file name");
      files.push_back(dir / images[i].get<std::string>());
    }
  } else {
    Fail("depth.images must be a folder name or a non-empty list of files");
  }
  for (const fs::path& file : files) {
    options.path = file.string();
    DepthPlanScene scene;
    const std::string error = LoadDepthScene(options, &scene);
    if (!error.empty()) Fail("depth.images: " + error);
    spec->images.push_back(scene.image);
    spec->image_paths.push_back(file.string());
  }
}

void Parse(const json& j, const fs::path& dir, ScenarioSpec* spec) {
  OnlyKeys(j, "", {"name", "scene", "depth", "state", "gravity", "limits", "sampler", "budget"});
  if (j.contains("name")) {
    if (!j["name"].is_string()) Fail("name must be a string");
    spec->name = j["name"].get<std::string>();
  }
  if (j.contains("scene") == j.contains("depth")) Fail("give exactly one of scene or depth");
  if (j.contains("scene")) {
    if (!j["scene"].is_string()) Fail("scene must be a file name");
    const std::string path = (dir / j["scene"].get<std::string>()).string();
    const Status s = LoadConvexSceneFile(path, &spec->scene);
    if (!s.ok()) Fail("scene: " + s.message());
  } else {
    ParseDepth(j["depth"], dir, spec);
  }
  if (j.contains("state")) {
    const json& s = j["state"];
    OnlyKeys(s, "state", {"position", "velocity", "acceleration"});
    if (s.contains("position")) spec->position = Range(s["position"], "state.position");
    if (s.contains("velocity")) spec->velocity = Range(s["velocity"], "state.velocity");
    if (s.contains("acceleration")) spec->acceleration = Range(s["acceleration"], "state.acceleration");
  }
  if (!spec->images.empty()) spec->gravity = Vec3(0, 9.81, 0);  // y_C down, level camera
  if (j.contains("gravity")) spec->gravity = Vector(j["gravity"], "gravity");
  VehicleLimits& l = spec->limits;
  if (j.contains("limits")) {
    const json& v = j["limits"];
    OnlyKeys(v, "limits", {"thrust_min", "thrust_max", "body_rate_max", "radius", "min_section_time"});
    if (v.contains("thrust_min")) l.thrust_min = Number(v["thrust_min"], "limits.thrust_min");
    if (v.contains("thrust_max")) l.thrust_max = Number(v["thrust_max"], "limits.thrust_max");
    if (v.contains("body_rate_max")) l.body_rate_max = Number(v["body_rate_max"], "limits.body_rate_max");
    if (v.contains("radius")) l.radius = Number(v["radius"], "limits.radius");
    if (v.contains("min_section_time")) {
      l.min_section_time = Number(v["min_section_time"], "limits.min_section_time");
    }
  }
  if (l.thrust_min < 0) Fail("limits.thrust_min must not be negative");
  if (!(l.thrust_max > l.thrust_min)) Fail("limits.thrust_max must exceed limits.thrust_min");
  if (!(l.body_rate_max > 0)) Fail("limits.body_rate_max must be positive");
  if (l.radius < 0) Fail("limits.radius must not be negative");
  if (!(l.min_section_time >= 1e-4)) Fail("limits.min_section_time must be at least 1e-4 s");

  CandidateSampler& s = spec->sampler;
  s = CandidateSampler{};
  s.duration_min = 0.5;
  s.duration_max = 2.0;
  s.end_position_min = Vec3::Constant(-2.5);
  s.end_position_max = Vec3::Constant(2.5);
  if (spec->scene.has_bounds) {
    // The bounds' axis-aligned hull, as `plan` does.
    Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
    const OrientedBox& b = spec->scene.bounds;
    for (int corner = 0; corner < 8; ++corner) {
      const Vec3 sign((corner & 1) ? 1 : -1, (corner & 2) ? 1 : -1, (corner & 4) ? 1 : -1);
      const Vec3 p = b.center + b.R_WB * sign.cwiseProduct(b.half_extents);
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    s.end_position_min = lo;
    s.end_position_max = hi;
  }
  if (!spec->images.empty()) s.duration_min = 2.0, s.duration_max = 3.0;
  if (j.contains("sampler")) {
    const json& v = j["sampler"];
    OnlyKeys(v, "sampler", {"end_min", "end_max", "duration", "end"});
    if (v.contains("end_min")) s.end_position_min = Vector(v["end_min"], "sampler.end_min");
    if (v.contains("end_max")) s.end_position_max = Vector(v["end_max"], "sampler.end_max");
    if (v.contains("duration")) Pair(v["duration"], "sampler.duration", &s.duration_min, &s.duration_max);
    if (v.contains("end")) {
      const std::string end = v["end"].is_string() ? v["end"].get<std::string>() : "";
      if (end == "at-rest") s.end = EndCondition::kAtRest;
      else if (end == "free-acceleration") s.end = EndCondition::kFreeAcceleration;
      else if (end == "free-velocity-and-acceleration") s.end = EndCondition::kFreeVelocityAndAcceleration;
      else Fail("sampler.end must be at-rest, free-acceleration or free-velocity-and-acceleration");
    }
  }
  for (int i = 0; i < 3; ++i) {
    if (s.end_position_min[i] > s.end_position_max[i]) Fail("sampler.end_min exceeds sampler.end_max");
  }
  if (s.duration_max > 60) Fail("sampler.duration: at most 60 s");
  if (j.contains("budget")) {
    const json& v = j["budget"];
    OnlyKeys(v, "budget", {"time_ms", "max_candidates"});
    spec->budget.time_ms = v.contains("time_ms") ? Number(v["time_ms"], "budget.time_ms") : 0.0;
    if (v.contains("max_candidates")) {
      if (!v["max_candidates"].is_number_unsigned()) {
        Fail("budget.max_candidates must be a non-negative integer");
      }
      spec->budget.max_candidates = v["max_candidates"].get<uint64_t>();
    } else {
      spec->budget.max_candidates = 0;
    }
    if (spec->budget.time_ms < 0) Fail("budget.time_ms must not be negative");
    if (spec->budget.time_ms == 0 && spec->budget.max_candidates == 0) {
      Fail("budget: set time_ms or max_candidates above 0");
    }
  }
}

}  // namespace

std::string LoadScenarioSpec(const std::string& path, ScenarioSpec* spec) {
  *spec = ScenarioSpec{};
  spec->path = path;
  std::string text;
  if (!ReadFile(path, &text).ok()) return path + ": cannot be read";
  const json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return path + ": not valid JSON";
  try {
    Parse(j, fs::path(path).parent_path(), spec);
  } catch (const SpecError& e) {
    return path + ": " + e.message;
  } catch (const json::exception& e) {
    return path + ": " + e.what();
  }
  if (spec->name.empty()) spec->name = fs::path(path).stem().string();
  return "";
}

void DrawSpecProblem(const ScenarioSpec& spec, uint64_t index, Random& rng, PlanProblem* problem) {
  *problem = PlanProblem{};
  problem->gravity = spec.gravity;
  problem->limits = spec.limits;
  problem->sampler = spec.sampler;
  problem->budget = spec.budget;
  if (spec.images.empty()) {
    problem->scene = spec.scene;
  } else {
    DepthPlanScene depth;
    depth.image = spec.images[index % spec.images.size()];
    depth.target_depth_min = spec.target_depth_min;
    depth.target_depth_max = spec.target_depth_max;
    problem->depth = depth;
  }
  problem->initial.position = Draw(spec.position, rng);
  problem->initial.velocity = Draw(spec.velocity, rng);
  problem->initial.acceleration = Draw(spec.acceleration, rng);
  problem->budget.seed = rng.Next();
}

}  // namespace rapidplan
