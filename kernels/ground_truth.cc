#include "kernels/ground_truth.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include <Eigen/Geometry>
#include <embree3/rtcore.h>

#include "kernels/conservative_advancement.h"
#include "kernels/embree_closest_point.h"
#include "kernels/embree_device.h"
#include "kernels/obstacle_mesh.h"

namespace rapidplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Ray crossings closer than this along a ray (relative to the distance) are one crossing: Embree may
// report a ray through a shared edge as a hit on both triangles, or one primitive twice.
constexpr double kSameCrossing = 1e-6;

std::string Describe(const Vec3& v) {
  return "(" + std::to_string(v.x()) + ", " + std::to_string(v.y()) + ", " + std::to_string(v.z()) +
         ")";
}

bool InRange(const Vec3& v) {
  return v.allFinite() && v.cwiseAbs().maxCoeff() <= kMaxGeometryCoordinate;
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

MeshGeometry FromObstacleMesh(ObstacleMesh mesh) {
  MeshGeometry g;
  g.vertices = std::move(mesh.vertices_W);
  g.triangles = std::move(mesh.triangles);
  return g;
}
MeshGeometry BoxGeometry(const ConvexObstacle& box) { return FromObstacleMesh(BoxMesh(box)); }
MeshGeometry PolytopeGeometry(const Polytope& polytope) {
  return FromObstacleMesh(PolytopeMesh(polytope));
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
  Status Build(const EmbreeErrorScope& errors, std::vector<MeshGeometry> geometries,
               const std::string& name) {
    RTCDevice device = errors.device();
    geometries_ = std::move(geometries);
    for (MeshGeometry& g : geometries_) {
      for (const Vec3& v : g.vertices) {
        g.lower = g.lower.cwiseMin(v);
        g.upper = g.upper.cwiseMax(v);
        scale_ = std::max(scale_, v.norm());
      }
      any_solid_by_parity_ |= g.solid_by_parity;
    }
    scene_.reset(rtcNewScene(device));
    if (Status s = errors.Check("rtcNewScene (" + name + ")"); !s.ok()) return s;
    if (any_solid_by_parity_) {
      rtcSetSceneFlags(scene_.get(),
                       RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION);
    }
    for (size_t id = 0; id < geometries_.size(); ++id) {
      const MeshGeometry& g = geometries_[id];
      RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
      if (Status s = errors.Check("rtcNewGeometry (" + name + ")"); !s.ok()) return s;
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
        rtcAttachGeometryByID(scene_.get(), geometry, static_cast<unsigned>(id));
      }
      rtcReleaseGeometry(geometry);
      if (Status s = errors.Check("geometry set-up (" + name + ")"); !s.ok()) return s;
    }
    rtcCommitScene(scene_.get());
    return errors.Check("rtcCommitScene (" + name + ")");
  }

  // Unsigned distance from p to the nearest triangle.
  double SurfaceDistance(const Vec3& p) const {
    auto triangle_squared_distance = [&](unsigned geometry, unsigned primitive) {
      const MeshGeometry& g = geometries_[geometry];
      const Eigen::Vector3i& tri = g.triangles[primitive];
      return SquaredDistanceToTriangle(p, g.vertices[tri[0]], g.vertices[tri[1]],
                                       g.vertices[tri[2]]);
    };
    return ClosestPrimitiveDistance(scene_.get(), p, scale_, kInf, triangle_squared_distance);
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
      rtcIntersect1(scene_.get(), &collector.context, &ray_hit);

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
  EmbreeScene scene_;
  std::vector<MeshGeometry> geometries_;  // index = Embree geometry ID
  double scale_ = 0.0;                    // largest vertex norm
  bool any_solid_by_parity_ = false;
};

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

  EmbreeDevice embree;  // declared first so it is destroyed last, after every scene built on it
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
  VelocityQuartic RelativeVelocity(const Trajectory& traj, const Group& group) const {
    VelocityQuartic w = VelocityQuartic::Of(traj);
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

bool NonNegativeLength(double x) { return x >= 0 && x <= kMaxGeometryCoordinate; }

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

  if (Status s = CreateEmbreeDevice(&impl->embree); !s.ok()) return s;
  // Reports the first Embree error while the scenes are built (see embree_device.h).
  const EmbreeErrorScope errors(impl->embree.get());
  Status status;
  if (!static_geometries.empty()) {
    impl->static_scene = std::make_unique<MeshScene>();
    status = impl->static_scene->Build(errors, std::move(static_geometries), "static scene");
    if (status.ok()) impl->groups.push_back({Impl::GroupKind::kStaticMeshes, -1, -1});
  }
  for (const Impl::Group& group : impl->groups) {
    if (!status.ok()) break;
    if (group.kind != Impl::GroupKind::kMovingMesh) continue;
    std::vector<MeshGeometry> geometry;
    geometry.push_back(PolyhedronGeometry(impl->obstacles[group.obstacle]));
    status = impl->moving_scenes[group.scene]->Build(
        errors, std::move(geometry), "obstacles[" + std::to_string(group.obstacle) + "]");
  }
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
                                     double tolerance, int64_t max_queries,
                                     const std::function<bool()>* stop) const {
  std::vector<VelocityQuartic> velocities;
  velocities.reserve(impl_->groups.size());
  for (const Impl::Group& group : impl_->groups) {
    velocities.push_back(impl_->RelativeVelocity(traj, group));
  }
  const Impl& impl = *impl_;
  return CheckByConservativeAdvancement(
      traj, velocities,
      [&impl](size_t g, const Vec3& p_W, double t) {
        return impl.GroupSignedDistance(impl.groups[g], p_W, t);
      },
      vehicle_radius, tolerance, max_queries, stop);
}

}  // namespace rapidplan
