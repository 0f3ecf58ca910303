#include "kernels/ground_truth.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <queue>
#include <string>
#include <utility>

#include <Eigen/Geometry>
#include <embree3/rtcore.h>

namespace rapidplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Sections of [0, T] with their own speed bound (see the header): enough that the bound follows
// the speed profile of a minimum-jerk trajectory closely, few enough to cost nothing per Check.
constexpr int kSpeedSections = 32;

// Coordinates beyond this (m) are rejected: Embree holds vertices as floats, and the slack below
// is relative to the scene's size.
constexpr double kMaxCoordinate = 1e9;

// Embree selects candidate triangles with float arithmetic on float copies of the vertices and of
// the query point: each is within a relative 2^-24 of its double value. Keeping the query radius
// this much (relative to the scene's and the point's magnitude) above the best double distance
// found so far ensures the float traversal never culls the truly closest triangle.
constexpr double kRelativeSlack = 1e-6;

// Ray crossings closer than this along a ray (relative to the distance) are one crossing: Embree may
// report a ray through a shared edge as a hit on both triangles, or one primitive twice.
constexpr double kSameCrossing = 1e-6;

std::string Describe(const Vec3& v) {
  return "(" + std::to_string(v.x()) + ", " + std::to_string(v.y()) + ", " + std::to_string(v.z()) +
         ")";
}

bool InRange(const Vec3& v) {
  return v.allFinite() && v.cwiseAbs().maxCoeff() <= kMaxCoordinate;
}

double SquaredDistanceToSegment(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double length_squared = ab.squaredNorm();
  const double s = length_squared > 0 ? std::clamp((p - a).dot(ab) / length_squared, 0.0, 1.0) : 0.0;
  return (p - (a + s * ab)).squaredNorm();
}

// Exact squared distance from p to the closed triangle abc. The closest point of a planar convex
// set is p's orthogonal projection when that lies in the set, else a point of its boundary; a
// degenerate (zero-area) triangle is its boundary.
double SquaredDistanceToTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 n = (b - a).cross(c - a);
  const double n_squared = n.squaredNorm();
  if (n_squared > 0 && (b - a).cross(p - a).dot(n) >= 0 && (c - b).cross(p - b).dot(n) >= 0 &&
      (a - c).cross(p - c).dot(n) >= 0) {
    const double height = n.dot(p - a);
    return height * height / n_squared;
  }
  return std::min({SquaredDistanceToSegment(p, a, b), SquaredDistanceToSegment(p, b, c),
                   SquaredDistanceToSegment(p, c, a)});
}

// Whether p (in the obstacle's frame at t = 0) is inside a polyhedral obstacle: the inside test
// the triangle mesh cannot answer by itself.
bool PolyhedronContains(const ConvexObstacle& o, const Vec3& p) {
  switch (o.kind) {
    case ConvexObstacle::Kind::kBox:
      return ((o.R_WB.transpose() * (p - o.center)).cwiseAbs().array() <=
              o.half_extents.array())
          .all();
    case ConvexObstacle::Kind::kPolytope:
      return o.polytope->Contains(p);
    case ConvexObstacle::Kind::kSphere:
    case ConvexObstacle::Kind::kCylinder:
      break;
  }
  return false;
}

// Exact signed distance from p (in the obstacle's frame at t = 0) to a sphere or a finite cylinder.
// The cylinder is a disk times a segment in its frame (radial distance rho, height z in [0, h]):
// outside, the distance combines the radial and axial excesses; inside, it is the nearest of the
// mantle and the two caps.
double AnalyticSignedDistance(const ConvexObstacle& o, const Vec3& p) {
  if (o.kind == ConvexObstacle::Kind::kSphere) return (p - o.center).norm() - o.radius;
  const Vec3 p_B = o.R_WB.transpose() * (p - o.center);
  const double rho = std::hypot(p_B.x(), p_B.y());
  const double radial = rho - o.radius;
  const double axial = std::max(-p_B.z(), p_B.z() - o.height);
  if (radial <= 0 && axial <= 0) return std::max(radial, axial);
  return std::hypot(std::max(radial, 0.0), std::max(axial, 0.0));
}

// One Embree triangle geometry: the caller's double-precision copy, which the distances use.
struct MeshGeometry {
  std::vector<Vec3> vertices;
  std::vector<Eigen::Vector3i> triangles;
  bool solid_by_parity = false;  // a closed caller mesh: inside decided by ray crossings
  Vec3 lower = Vec3::Constant(kInf);
  Vec3 upper = Vec3::Constant(-kInf);
};

MeshGeometry BoxGeometry(const ConvexObstacle& box) {
  MeshGeometry g;
  for (int corner = 0; corner < 8; ++corner) {
    const Vec3 sign((corner & 1) ? 1 : -1, (corner & 2) ? 1 : -1, (corner & 4) ? 1 : -1);
    g.vertices.push_back(box.center + box.R_WB * sign.cwiseProduct(box.half_extents));
  }
  // Two triangles per face; faces are the corner sets with one sign bit fixed.
  const int faces[6][4] = {{0, 2, 6, 4}, {1, 5, 7, 3}, {0, 4, 5, 1},
                           {2, 3, 7, 6}, {0, 1, 3, 2}, {4, 6, 7, 5}};
  for (const auto& f : faces) {
    g.triangles.emplace_back(f[0], f[1], f[2]);
    g.triangles.emplace_back(f[0], f[2], f[3]);
  }
  return g;
}

// A polytope's faces, each the fan over its vertices ordered by angle about their centroid (a
// convex polygon, so the fan covers it exactly). A vertex is on a face when it satisfies the face's
// plane to within the tolerance Polytope::Create validated against.
MeshGeometry PolytopeGeometry(const Polytope& polytope) {
  MeshGeometry g;
  g.vertices = polytope.vertices();
  double scale = 0;
  for (const Vec3& v : g.vertices) scale = std::max(scale, v.cwiseAbs().maxCoeff());
  const double on_plane = 1e-9 * std::max(1.0, scale);
  for (size_t f = 0; f < polytope.normals().size(); ++f) {
    const Vec3& n = polytope.normals()[f];
    std::vector<int> face;
    Vec3 centroid = Vec3::Zero();
    for (size_t v = 0; v < g.vertices.size(); ++v) {
      if (std::abs(n.dot(g.vertices[v]) - polytope.offsets()[f]) <= on_plane) {
        face.push_back(static_cast<int>(v));
        centroid += g.vertices[v];
      }
    }
    if (face.size() < 3) continue;
    centroid /= static_cast<double>(face.size());
    const Vec3 u = n.unitOrthogonal();
    const Vec3 w = n.cross(u);
    auto angle = [&](int v) {
      const Vec3 d = g.vertices[v] - centroid;
      return std::atan2(d.dot(w), d.dot(u));
    };
    std::sort(face.begin(), face.end(), [&](int a, int b) { return angle(a) < angle(b); });
    for (size_t k = 1; k + 1 < face.size(); ++k) g.triangles.emplace_back(face[0], face[k], face[k + 1]);
  }
  return g;
}

// Closed: every edge of a non-degenerate triangle is shared by exactly two such triangles.
bool IsClosed(const TriangleMesh& mesh) {
  std::vector<std::pair<int, int>> edges;
  edges.reserve(3 * mesh.triangles.size());
  for (const Eigen::Vector3i& tri : mesh.triangles) {
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[2] == tri[0]) continue;
    for (int k = 0; k < 3; ++k) {
      const int a = tri[k], b = tri[(k + 1) % 3];
      edges.emplace_back(std::min(a, b), std::max(a, b));
    }
  }
  if (edges.empty()) return false;
  std::sort(edges.begin(), edges.end());
  for (size_t i = 0; i < edges.size();) {
    size_t j = i;
    while (j < edges.size() && edges[j] == edges[i]) ++j;
    if (j - i != 2) return false;
    i = j;
  }
  return true;
}

const char* EmbreeErrorName(RTCError code) {
  switch (code) {
    case RTC_ERROR_NONE: return "RTC_ERROR_NONE";
    case RTC_ERROR_UNKNOWN: return "RTC_ERROR_UNKNOWN";
    case RTC_ERROR_INVALID_ARGUMENT: return "RTC_ERROR_INVALID_ARGUMENT";
    case RTC_ERROR_INVALID_OPERATION: return "RTC_ERROR_INVALID_OPERATION";
    case RTC_ERROR_OUT_OF_MEMORY: return "RTC_ERROR_OUT_OF_MEMORY";
    case RTC_ERROR_UNSUPPORTED_CPU: return "RTC_ERROR_UNSUPPORTED_CPU";
    case RTC_ERROR_CANCELLED: return "RTC_ERROR_CANCELLED";
  }
  return "unknown RTCError";
}

// The messages Embree's error callback delivers while the ground truth is built.
struct EmbreeErrorLog {
  std::string first_message;
};

void RecordEmbreeError(void* user, RTCError code, const char* message) {
  auto* log = static_cast<EmbreeErrorLog*>(user);
  if (log->first_message.empty()) {
    log->first_message = std::string(EmbreeErrorName(code)) + ": " + (message ? message : "");
  }
}

// The one place Embree's error state becomes a Status.
Status EmbreeStatus(RTCDevice device, const EmbreeErrorLog& log, const std::string& step) {
  const RTCError code = rtcGetDeviceError(device);
  if (code == RTC_ERROR_NONE && log.first_message.empty()) return Status::Ok();
  return Status::Internal("embree: " + step + " failed: " +
                          (log.first_message.empty() ? EmbreeErrorName(code) : log.first_message));
}

struct ClosestTriangleSearch {
  const std::vector<MeshGeometry>* geometries;
  Vec3 p;
  double slack;
  double best_squared = kInf;
};

// Point-query callback: exact distance to the candidate triangle; shrinks the query radius to the
// best distance found (plus the float slack) so traversal culls everything farther.
bool ShrinkToClosestTriangle(RTCPointQueryFunctionArguments* args) {
  auto* search = static_cast<ClosestTriangleSearch*>(args->userPtr);
  const MeshGeometry& g = (*search->geometries)[args->geomID];
  const Eigen::Vector3i& tri = g.triangles[args->primID];
  const double d_squared =
      SquaredDistanceToTriangle(search->p, g.vertices[tri[0]], g.vertices[tri[1]], g.vertices[tri[2]]);
  if (!(d_squared < search->best_squared)) return false;
  search->best_squared = d_squared;
  const float radius = static_cast<float>(std::sqrt(d_squared) + search->slack);
  if (!(radius < args->query->radius)) return false;
  args->query->radius = radius;
  return true;
}

struct RayCrossing {
  unsigned geometry;
  float t;
};

// Embree hands the filter the context pointer given to rtcIntersect1: the Embree context is the
// first member, so the rest of the struct travels with it.
struct CrossingCollector {
  RTCIntersectContext context;
  const std::vector<MeshGeometry>* geometries;
  std::vector<RayCrossing>* crossings;
};

// Context filter: records every hit on a closed caller mesh and rejects all hits, so the ray goes
// on through the whole scene.
void RecordAndRejectHit(const RTCFilterFunctionNArguments* args) {
  const auto* collector = reinterpret_cast<const CrossingCollector*>(args->context);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] == 0) continue;
    const unsigned geometry = RTCHitN_geomID(args->hit, args->N, i);
    if ((*collector->geometries)[geometry].solid_by_parity) {
      collector->crossings->push_back({geometry, RTCRayN_tfar(args->ray, args->N, i)});
    }
    args->valid[i] = 0;
  }
}

// An Embree scene of triangle geometries (static, or one moving obstacle at t = 0).
class MeshScene {
 public:
  MeshScene() = default;
  MeshScene(const MeshScene&) = delete;
  MeshScene& operator=(const MeshScene&) = delete;
  ~MeshScene() {
    if (scene_ != nullptr) rtcReleaseScene(scene_);
  }

  Status Build(RTCDevice device, const EmbreeErrorLog& log, std::vector<MeshGeometry> geometries,
               const std::string& name) {
    geometries_ = std::move(geometries);
    for (MeshGeometry& g : geometries_) {
      for (const Vec3& v : g.vertices) {
        g.lower = g.lower.cwiseMin(v);
        g.upper = g.upper.cwiseMax(v);
        scale_ = std::max(scale_, v.norm());
      }
      any_solid_by_parity_ |= g.solid_by_parity;
    }
    scene_ = rtcNewScene(device);
    if (Status s = EmbreeStatus(device, log, "rtcNewScene (" + name + ")"); !s.ok()) return s;
    if (any_solid_by_parity_) {
      rtcSetSceneFlags(scene_, RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION);
    }
    for (size_t id = 0; id < geometries_.size(); ++id) {
      const MeshGeometry& g = geometries_[id];
      RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
      if (Status s = EmbreeStatus(device, log, "rtcNewGeometry (" + name + ")"); !s.ok()) return s;
      auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
          geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float),
          g.vertices.size()));
      auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
          geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned),
          g.triangles.size()));
      if (vertices != nullptr && indices != nullptr) {
        for (size_t i = 0; i < g.vertices.size(); ++i) {
          for (int k = 0; k < 3; ++k) vertices[3 * i + k] = static_cast<float>(g.vertices[i][k]);
        }
        for (size_t i = 0; i < g.triangles.size(); ++i) {
          for (int k = 0; k < 3; ++k) indices[3 * i + k] = static_cast<unsigned>(g.triangles[i][k]);
        }
        rtcCommitGeometry(geometry);
        rtcAttachGeometryByID(scene_, geometry, static_cast<unsigned>(id));
      }
      rtcReleaseGeometry(geometry);
      if (Status s = EmbreeStatus(device, log, "geometry set-up (" + name + ")"); !s.ok()) return s;
    }
    rtcCommitScene(scene_);
    return EmbreeStatus(device, log, "rtcCommitScene (" + name + ")");
  }

  // Unsigned distance from p to the nearest triangle.
  double SurfaceDistance(const Vec3& p) const {
    ClosestTriangleSearch search{&geometries_, p, kRelativeSlack * (scale_ + p.norm()) + 1e-12};
    RTCPointQuery query;
    query.x = static_cast<float>(p.x());
    query.y = static_cast<float>(p.y());
    query.z = static_cast<float>(p.z());
    query.time = 0.0f;
    query.radius = std::numeric_limits<float>::infinity();
    RTCPointQueryContext context;
    rtcInitPointQueryContext(&context);
    rtcPointQuery(scene_, &query, &context, ShrinkToClosestTriangle, &search);
    return std::sqrt(search.best_squared);
  }

  // Whether p is inside a closed caller mesh: per mesh, the parity of the crossings of three rays
  // in unrelated directions, by majority, so that one ray through an edge or a vertex (where
  // crossings can be counted twice or missed) does not decide.
  bool InsideSolidByParity(const Vec3& p) const {
    if (!any_solid_by_parity_) return false;
    bool any_candidate = false;
    for (const MeshGeometry& g : geometries_) {
      any_candidate |= g.solid_by_parity && (p.array() >= g.lower.array()).all() &&
                       (p.array() <= g.upper.array()).all();
    }
    if (!any_candidate) return false;

    static const float kDirections[3][3] = {{0.5377f, 0.7981f, 0.2714f},
                                            {-0.6123f, 0.2113f, 0.7619f},
                                            {0.3071f, -0.8402f, -0.4467f}};
    std::vector<int> odd_votes(geometries_.size(), 0);
    std::vector<RayCrossing> crossings;
    for (const auto& direction : kDirections) {
      crossings.clear();
      CrossingCollector collector;
      rtcInitIntersectContext(&collector.context);
      collector.context.filter = RecordAndRejectHit;
      collector.geometries = &geometries_;
      collector.crossings = &crossings;
      RTCRayHit ray_hit;
      ray_hit.ray.org_x = static_cast<float>(p.x());
      ray_hit.ray.org_y = static_cast<float>(p.y());
      ray_hit.ray.org_z = static_cast<float>(p.z());
      ray_hit.ray.dir_x = direction[0];
      ray_hit.ray.dir_y = direction[1];
      ray_hit.ray.dir_z = direction[2];
      ray_hit.ray.tnear = 0.0f;
      ray_hit.ray.tfar = std::numeric_limits<float>::infinity();
      ray_hit.ray.time = 0.0f;
      ray_hit.ray.mask = 0xFFFFFFFFu;
      ray_hit.ray.id = 0;
      ray_hit.ray.flags = 0;
      ray_hit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      ray_hit.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
      rtcIntersect1(scene_, &collector.context, &ray_hit);

      std::sort(crossings.begin(), crossings.end(), [](const RayCrossing& a, const RayCrossing& b) {
        return a.geometry != b.geometry ? a.geometry < b.geometry : a.t < b.t;
      });
      for (size_t i = 0; i < crossings.size();) {
        const unsigned geometry = crossings[i].geometry;
        int count = 0;
        float last_t = -1.0f;
        for (; i < crossings.size() && crossings[i].geometry == geometry; ++i) {
          if (count == 0 || crossings[i].t - last_t > kSameCrossing * std::max(1.0f, last_t)) {
            ++count;
          }
          last_t = crossings[i].t;
        }
        odd_votes[geometry] += count % 2;
      }
    }
    return std::any_of(odd_votes.begin(), odd_votes.end(), [](int votes) { return votes >= 2; });
  }

 private:
  RTCScene scene_ = nullptr;
  std::vector<MeshGeometry> geometries_;  // index = Embree geometry ID
  double scale_ = 0.0;                    // largest vertex norm
  bool any_solid_by_parity_ = false;
};

// Coefficients of a degree-4 vector polynomial, c[k] multiplying t^k.
struct Quartic {
  Vec3 c[5];
};

// Bound on |w(t)| for t in [lo, hi]: per axis the Taylor expansion about the midpoint, each term
// bounded by its absolute value (see the header), widened by a relative 1e-9 against rounding.
double SpeedBound(const Quartic& w, double lo, double hi) {
  const double mid = 0.5 * (lo + hi);
  const double half = 0.5 * (hi - lo) * (1 + 1e-9);
  Vec3 b[5];
  for (int k = 0; k < 5; ++k) b[k] = w.c[k];
  for (int i = 0; i < 4; ++i) {
    for (int j = 3; j >= i; --j) b[j] += mid * b[j + 1];
  }
  Vec3 bound = b[4].cwiseAbs();
  for (int k = 3; k >= 0; --k) bound = bound * half + b[k].cwiseAbs();
  return bound.norm() * (1 + 1e-9);
}

}  // namespace

// Obstacle groups, each queried on its own schedule: the static triangle geometry (one Embree
// scene), each sphere or cylinder (analytic), each moving box or polytope (its own Embree scene).
struct GroundTruth::Impl {
  enum class GroupKind { kStaticMeshes, kAnalytic, kMovingMesh };
  struct Group {
    GroupKind kind;
    int obstacle = -1;  // kAnalytic, kMovingMesh: index into obstacles
    int scene = -1;     // kMovingMesh: index into moving_scenes
  };

  // Declared first so it is destroyed last, after every scene built on it.
  struct DeviceHandle {
    RTCDevice device = nullptr;
    ~DeviceHandle() {
      if (device != nullptr) rtcReleaseDevice(device);
    }
  } embree;
  std::vector<ConvexObstacle> obstacles;
  std::vector<int> static_polyhedra;        // indices into obstacles: static boxes and polytopes
  std::unique_ptr<MeshScene> static_scene;  // null without static triangle geometry
  std::vector<std::unique_ptr<MeshScene>> moving_scenes;
  std::vector<Group> groups;
  std::vector<bool> mesh_closed;

  double GroupSignedDistance(const Group& group, const Vec3& p_W, double t) const {
    if (group.kind == GroupKind::kStaticMeshes) {
      const double d = static_scene->SurfaceDistance(p_W);
      const bool inside =
          std::any_of(static_polyhedra.begin(), static_polyhedra.end(),
                      [&](int i) { return PolyhedronContains(obstacles[i], p_W); }) ||
          static_scene->InsideSolidByParity(p_W);
      return inside ? -d : d;
    }
    const ConvexObstacle& o = obstacles[group.obstacle];
    const Vec3 p_rest = p_W - o.Displacement(t);
    if (group.kind == GroupKind::kAnalytic) return AnalyticSignedDistance(o, p_rest);
    const double d = moving_scenes[group.scene]->SurfaceDistance(p_rest);
    return PolyhedronContains(o, p_rest) ? -d : d;
  }

  // Relative velocity x'(t) - displacement'(t) of the trajectory seen from the group's obstacle.
  Quartic RelativeVelocity(const Trajectory& traj, const Group& group) const {
    Quartic w;
    w.c[0] = traj.initial.velocity;
    w.c[1] = traj.initial.acceleration;
    w.c[2] = traj.gamma / 2;
    w.c[3] = traj.beta / 6;
    w.c[4] = traj.alpha / 24;
    if (group.obstacle >= 0 && obstacles[group.obstacle].moving) {
      for (int k = 0; k < 5; ++k) w.c[k] -= (k + 1) * obstacles[group.obstacle].motion[k];
    }
    return w;
  }
};

namespace {

bool IsRotation(const Eigen::Matrix3d& R) {
  return R.allFinite() && (R.transpose() * R).isApprox(Eigen::Matrix3d::Identity(), 1e-9);
}

bool NonNegativeLength(double x) { return x >= 0 && x <= kMaxCoordinate; }

// The shape's own parameters, checked the way the geometry here needs them.
Status ValidateObstacle(const ConvexObstacle& o, const std::string& field) {
  if (!InRange(o.center)) {
    return Status::InvalidArgument(field + ".center: " + Describe(o.center) +
                                   " is not finite or beyond 1e9 m");
  }
  if (o.moving) {
    for (int k = 0; k < 5; ++k) {
      if (!o.motion[k].allFinite()) {
        return Status::InvalidArgument(field + ".motion[" + std::to_string(k) + "]: " +
                                       Describe(o.motion[k]) + " is not finite");
      }
    }
  }
  switch (o.kind) {
    case ConvexObstacle::Kind::kSphere:
      if (!NonNegativeLength(o.radius)) {
        return Status::InvalidArgument(field + ".radius: " + std::to_string(o.radius) +
                                       " is not a non-negative length");
      }
      return Status::Ok();
    case ConvexObstacle::Kind::kBox:
      if (!NonNegativeLength(o.half_extents.minCoeff()) || !InRange(o.half_extents)) {
        return Status::InvalidArgument(field + ".half_extents: " + Describe(o.half_extents) +
                                       " are not non-negative lengths");
      }
      if (!IsRotation(o.R_WB)) return Status::InvalidArgument(field + ".R_WB is not a rotation");
      return Status::Ok();
    case ConvexObstacle::Kind::kCylinder:
      if (!NonNegativeLength(o.radius)) {
        return Status::InvalidArgument(field + ".radius: " + std::to_string(o.radius) +
                                       " is not a non-negative length");
      }
      if (!NonNegativeLength(o.height)) {
        return Status::InvalidArgument(field + ".height: " + std::to_string(o.height) +
                                       " is not a non-negative length");
      }
      if (!IsRotation(o.R_WB)) return Status::InvalidArgument(field + ".R_WB is not a rotation");
      return Status::Ok();
    case ConvexObstacle::Kind::kPolytope:
      if (o.polytope == nullptr) return Status::InvalidArgument(field + ".polytope is missing");
      for (size_t v = 0; v < o.polytope->vertices().size(); ++v) {
        if (!InRange(o.polytope->vertices()[v])) {
          return Status::InvalidArgument(field + ".polytope.vertices[" + std::to_string(v) +
                                         "] is not finite or beyond 1e9 m");
        }
      }
      return Status::Ok();
  }
  return Status::Unimplemented(field + ": unknown obstacle kind");
}

Status ValidateMesh(const TriangleMesh& mesh, const std::string& field) {
  if (mesh.triangles.empty()) return Status::InvalidArgument(field + " has no triangles");
  for (size_t v = 0; v < mesh.vertices_W.size(); ++v) {
    if (!InRange(mesh.vertices_W[v])) {
      return Status::InvalidArgument(field + ".vertices_W[" + std::to_string(v) + "]: " +
                                     Describe(mesh.vertices_W[v]) +
                                     " is not finite or beyond 1e9 m");
    }
  }
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int index = mesh.triangles[f][k];
      if (index < 0 || static_cast<size_t>(index) >= mesh.vertices_W.size()) {
        return Status::InvalidArgument(field + ".triangles[" + std::to_string(f) +
                                       "]: vertex index " + std::to_string(index) +
                                       " is out of range (" +
                                       std::to_string(mesh.vertices_W.size()) + " vertices)");
      }
    }
  }
  return Status::Ok();
}

MeshGeometry PolyhedronGeometry(const ConvexObstacle& o) {
  return o.kind == ConvexObstacle::Kind::kBox ? BoxGeometry(o) : PolytopeGeometry(*o.polytope);
}

}  // namespace

GroundTruth::GroundTruth(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
GroundTruth::~GroundTruth() = default;

Status GroundTruth::Create(const ConvexScene& scene, const std::vector<TriangleMesh>& meshes,
                           std::unique_ptr<GroundTruth>* out) {
  auto impl = std::make_unique<Impl>();
  impl->obstacles = scene.obstacles;

  std::vector<MeshGeometry> static_geometries;
  for (size_t i = 0; i < scene.obstacles.size(); ++i) {
    const ConvexObstacle& o = scene.obstacles[i];
    if (Status s = ValidateObstacle(o, "obstacles[" + std::to_string(i) + "]"); !s.ok()) return s;
    const int index = static_cast<int>(i);
    if (o.kind == ConvexObstacle::Kind::kSphere || o.kind == ConvexObstacle::Kind::kCylinder) {
      impl->groups.push_back({Impl::GroupKind::kAnalytic, index, -1});
    } else if (o.moving) {
      impl->groups.push_back(
          {Impl::GroupKind::kMovingMesh, index, static_cast<int>(impl->moving_scenes.size())});
      impl->moving_scenes.push_back(std::make_unique<MeshScene>());
    } else {
      impl->static_polyhedra.push_back(index);
      static_geometries.push_back(PolyhedronGeometry(o));
    }
  }
  for (size_t m = 0; m < meshes.size(); ++m) {
    if (Status s = ValidateMesh(meshes[m], "meshes[" + std::to_string(m) + "]"); !s.ok()) return s;
    MeshGeometry g;
    g.vertices = meshes[m].vertices_W;
    g.triangles = meshes[m].triangles;
    g.solid_by_parity = IsClosed(meshes[m]);
    impl->mesh_closed.push_back(g.solid_by_parity);
    static_geometries.push_back(std::move(g));
  }

  EmbreeErrorLog log;
  impl->embree.device = rtcNewDevice(nullptr);
  if (impl->embree.device == nullptr) {
    return Status::Internal(std::string("embree: rtcNewDevice failed: ") +
                            EmbreeErrorName(rtcGetDeviceError(nullptr)));
  }
  RTCDevice device = impl->embree.device;
  rtcSetDeviceErrorFunction(device, RecordEmbreeError, &log);
  Status status;
  if (!static_geometries.empty()) {
    impl->static_scene = std::make_unique<MeshScene>();
    status = impl->static_scene->Build(device, log, std::move(static_geometries), "static scene");
    if (status.ok()) impl->groups.push_back({Impl::GroupKind::kStaticMeshes, -1, -1});
  }
  for (const Impl::Group& group : impl->groups) {
    if (!status.ok()) break;
    if (group.kind != Impl::GroupKind::kMovingMesh) continue;
    std::vector<MeshGeometry> geometry;
    geometry.push_back(PolyhedronGeometry(impl->obstacles[group.obstacle]));
    status = impl->moving_scenes[group.scene]->Build(
        device, log, std::move(geometry), "obstacles[" + std::to_string(group.obstacle) + "]");
  }
  // The log lives on this stack frame only: later errors (none are expected from queries on
  // committed scenes) stay in the device's error code.
  rtcSetDeviceErrorFunction(device, nullptr, nullptr);
  if (!status.ok()) return status;
  out->reset(new GroundTruth(std::move(impl)));
  return Status::Ok();
}

double GroundTruth::SignedDistance(const Vec3& p_W, double t) const {
  double distance = kInf;
  for (const Impl::Group& group : impl_->groups) {
    distance = std::min(distance, impl_->GroupSignedDistance(group, p_W, t));
  }
  return distance;
}

bool GroundTruth::MeshIsClosed(int mesh_index) const {
  return mesh_index >= 0 && static_cast<size_t>(mesh_index) < impl_->mesh_closed.size() &&
         impl_->mesh_closed[mesh_index];
}

GroundTruthResult GroundTruth::Check(const Trajectory& traj, double vehicle_radius,
                                     double tolerance, int64_t max_queries) const {
  GroundTruthResult result;
  const bool valid = traj.initial.position.allFinite() && traj.initial.velocity.allFinite() &&
                     traj.initial.acceleration.allFinite() && traj.alpha.allFinite() &&
                     traj.beta.allFinite() && traj.gamma.allFinite() &&
                     std::isfinite(traj.duration) && traj.duration >= 0 &&
                     std::isfinite(vehicle_radius) && vehicle_radius >= 0 &&
                     std::isfinite(tolerance) && tolerance > 0 && max_queries > 0;
  if (!valid) {
    result.invalid_input = true;
    return result;
  }
  const double duration = traj.duration;
  const double section = duration / kSpeedSections;
  const size_t group_count = impl_->groups.size();

  // speed_bound[g * kSpeedSections + k]: V_k of group g (see the header).
  std::vector<double> speed_bound(group_count * kSpeedSections);
  for (size_t g = 0; g < group_count; ++g) {
    const Quartic w = impl_->RelativeVelocity(traj, impl_->groups[g]);
    for (int k = 0; k < kSpeedSections; ++k) {
      const double hi = k + 1 == kSpeedSections ? duration : (k + 1) * section;
      speed_bound[g * kSpeedSections + k] = SpeedBound(w, k * section, hi);
    }
  }
  auto section_of = [&](double t) {
    return section > 0 ? std::min(kSpeedSections - 1, static_cast<int>(t / section)) : 0;
  };
  auto section_end = [&](int k) { return k + 1 == kSpeedSections ? duration : (k + 1) * section; };
  // The first time after t at which group g's clearance, c at t, could have fallen to 0.
  auto safe_until = [&](size_t g, double t, double c) {
    const double* bound = &speed_bound[g * kSpeedSections];
    for (int k = section_of(t); k < kSpeedSections; ++k) {
      const double end = section_end(k);
      const double budget = bound[k] * std::max(0.0, end - t);
      if (budget >= c) return t + c / bound[k];
      c -= budget;
      t = end;
    }
    return kInf;
  };
  // Upper bound on how far group g's clearance can change over [a, b].
  auto travel_bound = [&](size_t g, double a, double b) {
    const double* bound = &speed_bound[g * kSpeedSections];
    double travel = 0;
    for (int k = section_of(a); k < kSpeedSections && a < b; ++k) {
      const double end = std::min(b, section_end(k));
      travel += bound[k] * std::max(0.0, end - a);
      a = end;
    }
    return travel;
  };
  auto clearance_at = [&](size_t g, double t) {
    ++result.queries;
    return impl_->GroupSignedDistance(impl_->groups[g], traj.Position(t), t) - vehicle_radius;
  };

  // Intervals (a, b) between consecutive queries of one group, with the certified lower bound on
  // the clearance between them: c >= max(c_a - travel(a, t), c_b - travel(t, b)), whose minimum
  // over t is (c_a + c_b - travel(a, b)) / 2. Only intervals that could hold a value below the
  // minimum found so far are kept, for the refinement below.
  struct Interval {
    double lower_bound;
    size_t group;
    double a, c_a, b, c_b;
    bool operator>(const Interval& other) const { return lower_bound > other.lower_bound; }
  };
  auto make_interval = [&](size_t g, double a, double c_a, double b, double c_b) {
    return Interval{0.5 * (c_a + c_b - travel_bound(g, a, b)), g, a, c_a, b, c_b};
  };
  std::priority_queue<Interval, std::vector<Interval>, std::greater<Interval>> open;
  std::vector<double> last_t(group_count, 0.0), last_c(group_count, kInf);

  // Events (time, group), earliest first: every group is proven out of contact up to its event.
  using Event = std::pair<double, size_t>;
  std::priority_queue<Event, std::vector<Event>, std::greater<Event>> events;
  for (size_t g = 0; g < group_count; ++g) events.push({0.0, g});
  while (!events.empty()) {
    const auto [t, g] = events.top();
    events.pop();
    if (result.queries >= max_queries) {
      result.query_limit_reached = true;
      result.first_contact_time = t;
      return result;
    }
    const double c = clearance_at(g, t);
    result.clearance = std::min(result.clearance, c);
    if (!(c > tolerance)) {
      result.clearance = c;
      result.first_contact_time = t;
      return result;
    }
    if (last_c[g] < kInf) {
      const Interval interval = make_interval(g, last_t[g], last_c[g], t, c);
      if (interval.lower_bound < result.clearance) open.push(interval);
    }
    last_t[g] = t;
    last_c[g] = c;
    if (t < duration) events.push({std::min(duration, safe_until(g, t, c)), g});
  }
  result.label = CollisionLabel::kFree;
  result.clearance_lower_bound = kInf;

  // The label is settled; now certify the reported minimum. Advancement steps are as long as the
  // clearance allows, so a dip between two queries can hide a smaller minimum (down to half the
  // smaller of the two values). Branch and bound on the Lipschitz bound: split the interval with
  // the lowest lower bound where its two cones meet (Piyavskii's point) until every lower bound is
  // within kClearanceAccuracy of the minimum found (or the tolerance, if larger), or the budget is
  // spent; the bracket [clearance_lower_bound, clearance] is valid either way. The budget (as many
  // queries as the advancement took, plus 64) keeps the refinement from multiplying the cost where
  // the path runs parallel to a face at a small clearance: there every interval needs ~8 splits.
  constexpr double kClearanceAccuracy = 0.01;
  const int64_t refinement_end = std::min(max_queries, 2 * result.queries + 64);
  while (!open.empty()) {
    const Interval top = open.top();
    const double slack = std::max(kClearanceAccuracy * result.clearance, tolerance);
    if (top.lower_bound >= result.clearance - slack || result.queries >= refinement_end) break;
    open.pop();
    const double length = top.b - top.a;
    const double travel = travel_bound(top.group, top.a, top.b);
    double fraction = travel > 0 ? 0.5 + (top.c_a - top.c_b) / (2 * travel) : 0.5;
    fraction = std::clamp(fraction, 0.1, 0.9);
    const double t = top.a + fraction * length;
    if (!(t > top.a && t < top.b)) {
      result.clearance_lower_bound = std::min(result.clearance_lower_bound, top.lower_bound);
      continue;
    }
    const double c = clearance_at(top.group, t);
    result.clearance = std::min(result.clearance, c);
    open.push(make_interval(top.group, top.a, top.c_a, t, c));
    open.push(make_interval(top.group, t, c, top.b, top.c_b));
  }
  result.clearance_lower_bound = std::min({result.clearance_lower_bound, result.clearance,
                                           open.empty() ? kInf : open.top().lower_bound});
  return result;
}

}  // namespace rapidplan
