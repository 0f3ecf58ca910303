#include "kernels/depth_ground_truth.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <embree3/rtcore.h>

#include "kernels/conservative_advancement.h"
#include "kernels/embree_closest_point.h"
#include "kernels/embree_device.h"

namespace rapidplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The pinhole model of depth_image.h: the point at pixel coordinates (u, v) and depth z.
struct Pinhole {
  int width = 0, height = 0;
  double fx = 1, fy = 1, cx = 0, cy = 0;

  Vec3 At(double u, double v, double z) const {
    return Vec3((u - cx) / fx * z, (v - cy) / fy * z, z);
  }
};

// A planar convex quad of the boundary, stored by its pixel-space extents so that its corners are
// recomputed in double precision (40 bytes instead of 96 for four double vertices).
//   kFront:      u in [u0, u1], v in [v0, v1], at depth z0 (= z1);
//   kColumnWall: the frustum plane u = u0 (= u1), v in [v0, v1], z in [z0, z1];
//   kRowWall:    the frustum plane v = v0 (= v1), u in [u0, u1], z in [z0, z1].
// Pixel coordinates are half-integers, exact in float.
enum class QuadKind : uint8_t { kFront, kColumnWall, kRowWall };

// Which set's boundary a quad belongs to, so which distances may use it: front patches and shadow
// walls separate free from occupied space; a border wall up to its pixel's depth bounds the pixel
// part of F (beyond it, outside the field of view, may be free too: within l); a border wall beyond
// the pixel's depth bounds the pixel's occupied part (outside may be free or not).
enum class QuadSide : uint8_t { kBoth, kFreeOnly, kOccupiedOnly };

struct Quad {
  float u0, u1, v0, v1;
  double z0, z1;
  QuadKind kind;
  QuadSide side;

  void Corners(const Pinhole& camera, Vec3 c[4]) const {
    if (kind == QuadKind::kFront) {
      c[0] = camera.At(u0, v0, z0);
      c[1] = camera.At(u1, v0, z0);
      c[2] = camera.At(u1, v1, z0);
      c[3] = camera.At(u0, v1, z0);
    } else {  // a wall: kColumnWall has u0 = u1, kRowWall v0 = v1
      c[0] = camera.At(u0, v0, z0);
      c[1] = camera.At(u1, v1, z0);
      c[2] = camera.At(u1, v1, z1);
      c[3] = camera.At(u0, v0, z1);
    }
  }
};

// One lateral plane of the field-of-view pyramid: the planar sector between the unit rays e1 and e2
// from the focal point (at most a half-plane's angle apart), with unit normal n = e1 x e2 / |.|.
struct FovFace {
  Vec3 e1, e2, n;

  // p's projection onto the plane, its height above it, and whether the projection lies between
  // the rays.
  bool Project(const Vec3& p, Vec3* q, double* height) const {
    *height = n.dot(p);
    *q = p - *height * n;
    return e1.cross(*q).dot(n) >= 0 && q->cross(e2).dot(n) >= 0;
  }

  // Squared distance from p to the sector's points at distance >= l from the focal point (the part
  // of the plane bounding unknown space outside the field of view). In the plane this is an
  // unbounded annular sector: between the rays the nearest point is radial, else on a ray's part
  // beyond l.
  double SquaredDistanceBeyond(const Vec3& p, double l) const {
    if (!std::isfinite(l)) return kInf;
    Vec3 q;
    double height;
    if (Project(p, &q, &height)) {
      const double in_plane = std::max(0.0, l - q.norm());
      return height * height + in_plane * in_plane;
    }
    double best = kInf;
    for (const Vec3* e : {&e1, &e2}) {
      best = std::min(best, (q - std::max(q.dot(*e), l) * *e).squaredNorm());
    }
    return height * height + best;
  }

  // Squared distance from p to the sector's points within l of the focal point (a circular sector,
  // the part of the plane bounding free space outside the field of view).
  double SquaredDistanceWithin(const Vec3& p, double l) const {
    Vec3 q;
    double height;
    if (Project(p, &q, &height)) {
      const double in_plane = std::max(0.0, q.norm() - l);
      return height * height + in_plane * in_plane;
    }
    double best = kInf;
    for (const Vec3* e : {&e1, &e2}) {
      best = std::min(best, (q - std::clamp(q.dot(*e), 0.0, l) * *e).squaredNorm());
    }
    return height * height + best;
  }
};

// Calls emit(first, last, key) for each maximal run of indices in [0, n) with equal key(i).
template <typename Key, typename Emit>
void ForEachRun(int n, const Key& key, const Emit& emit) {
  for (int first = 0; first < n;) {
    const auto value = key(first);
    int last = first;
    while (last + 1 < n && key(last + 1) == value) ++last;
    emit(first, last, value);
    first = last + 1;
  }
}

// The boundary quads of the known free space (see the header), from the per-pixel depths D
// (row-major, each in [0, max_range]). Equal-depth neighbours merge: front patches into rectangles
// (row runs, extended downwards while the next row has the same run), walls along their plane.
std::vector<Quad> BoundaryQuads(const std::vector<double>& depth, int width, int height,
                                double max_range) {
  std::vector<Quad> quads;
  auto d = [&](int col, int row) { return depth[static_cast<size_t>(row) * width + col]; };
  auto half = [](int i) { return static_cast<float>(i) - 0.5f; };  // pixel i's lower edge

  // Front patches. `open` holds the rectangles reaching the previous row, sorted by first column.
  struct Rect {
    int col0, col1, row0;
    double z;
  };
  std::vector<Rect> open, next;
  auto close = [&](const Rect& r, int last_row) {
    quads.push_back({half(r.col0), half(r.col1 + 1), half(r.row0), half(last_row + 1), r.z, r.z,
                     QuadKind::kFront, QuadSide::kBoth});
  };
  for (int row = 0; row <= height; ++row) {
    next.clear();
    size_t i = 0;
    if (row < height) {
      ForEachRun(
          width, [&](int col) { return d(col, row); },
          [&](int col0, int col1, double z) {
            while (i < open.size() && open[i].col0 < col0) close(open[i++], row - 1);
            if (i < open.size() && open[i].col0 == col0 && open[i].col1 == col1 && open[i].z == z) {
              next.push_back(open[i++]);
            } else {
              next.push_back({col0, col1, row, z});
            }
          });
    }
    while (i < open.size()) close(open[i++], row - 1);
    std::swap(open, next);
  }

  // Occlusion-shadow walls between horizontal neighbours (plane u = col + 1/2), merged down the
  // column of walls, and between vertical neighbours (plane v = row + 1/2), merged along the row.
  using Span = std::pair<double, double>;
  auto span = [](double a, double b) { return Span(std::min(a, b), std::max(a, b)); };
  for (int col = 0; col + 1 < width; ++col) {
    ForEachRun(
        height, [&](int row) { return span(d(col, row), d(col + 1, row)); },
        [&](int row0, int row1, const Span& z) {
          if (z.first == z.second) return;
          quads.push_back({half(col + 1), half(col + 1), half(row0), half(row1 + 1), z.first,
                           z.second, QuadKind::kColumnWall, QuadSide::kBoth});
        });
  }
  for (int row = 0; row + 1 < height; ++row) {
    ForEachRun(
        width, [&](int col) { return span(d(col, row), d(col, row + 1)); },
        [&](int col0, int col1, const Span& z) {
          if (z.first == z.second) return;
          quads.push_back({half(col0), half(col1 + 1), half(row + 1), half(row + 1), z.first,
                           z.second, QuadKind::kRowWall, QuadSide::kBoth});
        });
  }

  // The field-of-view planes along the image border, split at each border pixel's depth.
  auto border = [&](QuadKind kind, float fixed, int n, const std::function<double(int)>& key) {
    ForEachRun(
        n, key,
        [&](int first, int last, double z) {
          const float lo = half(first), hi = half(last + 1);
          Quad q = kind == QuadKind::kColumnWall
                       ? Quad{fixed, fixed, lo, hi, 0.0, z, kind, QuadSide::kFreeOnly}
                       : Quad{lo, hi, fixed, fixed, 0.0, z, kind, QuadSide::kFreeOnly};
          if (z > 0) quads.push_back(q);
          if (z < max_range) {
            q.z0 = z;
            q.z1 = max_range;
            q.side = QuadSide::kOccupiedOnly;
            quads.push_back(q);
          }
        });
  };
  border(QuadKind::kColumnWall, half(0), height, [&](int row) { return d(0, row); });
  border(QuadKind::kColumnWall, half(width), height, [&](int row) { return d(width - 1, row); });
  border(QuadKind::kRowWall, half(0), width, [&](int col) { return d(col, 0); });
  border(QuadKind::kRowWall, half(height), width, [&](int col) { return d(col, height - 1); });
  return quads;
}

}  // namespace

struct DepthGroundTruth::Impl {
  EmbreeDevice embree;  // declared first so it is destroyed last, after the scene built on it
  EmbreeScene embree_scene;

  Pinhole camera;
  double max_range = 0;
  double fov_free_within = 0;  // l
  std::vector<double> depth;   // D per pixel, row-major
  std::vector<Quad> quads;     // index = Embree primitive ID
  FovFace faces[4];
  double scale = 0;  // largest vertex norm

  // Row-major index of the pixel whose frustum holds p, or -1 outside the field of view.
  int PixelOf(const Vec3& p) const {
    if (!(p.z() > 0)) return -1;
    const double u = camera.fx * p.x() / p.z() + camera.cx;
    const double v = camera.fy * p.y() / p.z() + camera.cy;
    if (!(u >= -0.5 && u < camera.width - 0.5 && v >= -0.5 && v < camera.height - 0.5)) return -1;
    const int col = std::min(camera.width - 1, static_cast<int>(std::floor(u + 0.5)));
    const int row = std::min(camera.height - 1, static_cast<int>(std::floor(v + 0.5)));
    return row * camera.width + col;
  }

  bool IsFree(const Vec3& p, int pixel) const {
    if (pixel >= 0) return p.z() < depth[pixel];
    return p.norm() < fov_free_within && p.z() < max_range;
  }

  // min(initial, distance to the quads not bounding only the `skip` side's set): each candidate
  // quad measured exactly as its two triangles.
  double QuadDistance(const Vec3& p, QuadSide skip, double initial_squared) const {
    auto quad_squared_distance = [&](unsigned /*geometry*/, unsigned primitive) {
      const Quad& quad = quads[primitive];
      if (quad.side == skip) return kInf;
      Vec3 c[4];
      quad.Corners(camera, c);
      return std::min(SquaredDistanceToTriangle(p, c[0], c[1], c[2]),
                      SquaredDistanceToTriangle(p, c[0], c[2], c[3]));
    };
    return ClosestPrimitiveDistance(embree_scene.get(), p, scale, initial_squared,
                                    quad_squared_distance);
  }

  // See the header: the analytic pieces first (their minimum bounds the Embree query radius), then
  // the quads of the side p is on.
  double SignedDistance(const Vec3& p) const {
    const int pixel = PixelOf(p);
    const double l = fov_free_within;
    if (IsFree(p, pixel)) {
      // Distance to O: z >= max_range; outside the field of view, the sphere |q| = l (from inside
      // the field of view the sphere's nearest point outside it is on a face, counted below); the
      // field-of-view planes beyond l.
      double d = max_range - p.z();
      if (pixel < 0) d = std::min(d, l - p.norm());
      double best_squared = d * d;
      for (const FovFace& face : faces) {
        best_squared = std::min(best_squared, face.SquaredDistanceBeyond(p, l));
      }
      return QuadDistance(p, QuadSide::kFreeOnly, best_squared);
    }
    // Distance to F: the ball of radius l outside the field of view (its sphere, where p looks
    // outside the field of view; its flat sides on the field-of-view planes within l) and the
    // pixel part bounded by the quads.
    double best_squared = kInf;
    if (pixel < 0) {
      const double d = std::max(0.0, p.norm() - l);
      best_squared = d * d;
    }
    for (const FovFace& face : faces) {
      best_squared = std::min(best_squared, face.SquaredDistanceWithin(p, l));
    }
    return -QuadDistance(p, QuadSide::kOccupiedOnly, best_squared);
  }
};

DepthGroundTruth::DepthGroundTruth(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
DepthGroundTruth::~DepthGroundTruth() = default;

Status DepthGroundTruth::Create(const DepthImage& image, std::unique_ptr<DepthGroundTruth>* out) {
  const CameraIntrinsics& in = image.intrinsics();
  const DepthOptions& options = image.options();
  if (in.width <= 0 || in.height <= 0) {
    return Status::InvalidArgument("image is empty (" + std::to_string(in.width) + " x " +
                                   std::to_string(in.height) + " pixels)");
  }
  if (!(std::isfinite(in.fx) && in.fx > 0 && std::isfinite(in.fy) && in.fy > 0 &&
        std::isfinite(in.cx) && std::isfinite(in.cy))) {
    return Status::InvalidArgument("intrinsics: fx, fy must be finite and positive, cx, cy finite");
  }
  if (!(std::isfinite(options.max_range) && options.max_range > 0)) {
    return Status::InvalidArgument("max_range: " + std::to_string(options.max_range) +
                                   " is not a finite positive length");
  }
  if (!(options.fov_free_within >= 0)) {
    return Status::InvalidArgument("fov_free_within: " + std::to_string(options.fov_free_within) +
                                   " is not a non-negative length");
  }

  auto impl = std::make_unique<Impl>();
  impl->camera = {in.width, in.height, in.fx, in.fy, in.cx, in.cy};
  impl->max_range = options.max_range;
  impl->fov_free_within = options.fov_free_within;

  // The image corners' rays, clockwise in the image, and the faces between consecutive ones.
  const double right = in.width - 0.5, bottom = in.height - 0.5;
  const Vec3 corner[4] = {impl->camera.At(-0.5, -0.5, 1), impl->camera.At(right, -0.5, 1),
                          impl->camera.At(right, bottom, 1), impl->camera.At(-0.5, bottom, 1)};
  for (int k = 0; k < 4; ++k) {
    const Vec3 far_corner = corner[k] * options.max_range;
    // DepthImage's validation refuses such intrinsics already (kMaxFieldOfViewExtent, the same
    // bound computed the same way); this stays as the geometry's own guard.
    static_assert(kMaxFieldOfViewExtent == kMaxGeometryCoordinate);
    if (!(far_corner.cwiseAbs().maxCoeff() <= kMaxGeometryCoordinate)) {
      return Status::InvalidArgument(
          "the field of view at max_range reaches beyond 1e9 m (intrinsics too wide for the image "
          "size)");
    }
    FovFace& face = impl->faces[k];
    face.e1 = corner[k].normalized();
    face.e2 = corner[(k + 1) % 4].normalized();
    face.n = face.e1.cross(face.e2).normalized();
    impl->scale = std::max(impl->scale, far_corner.norm());
  }

  const size_t pixels = static_cast<size_t>(in.width) * in.height;
  impl->depth.resize(pixels);
  for (int row = 0; row < in.height; ++row) {
    for (int col = 0; col < in.width; ++col) {
      const double z = image.OccupiedFrom(col, row);
      // No free space in a pixel whose depth is not a positive number (never produced by
      // DepthImage; kept conservative).
      impl->depth[static_cast<size_t>(row) * in.width + col] =
          z > 0 ? std::min(z, options.max_range) : 0.0;
    }
  }
  impl->quads = BoundaryQuads(impl->depth, in.width, in.height, options.max_range);
  if (impl->quads.size() >= std::numeric_limits<unsigned>::max() / 4) {
    return Status::InvalidArgument("image too large: " + std::to_string(impl->quads.size()) +
                                   " boundary quads");
  }

  if (Status s = CreateEmbreeDevice(&impl->embree); !s.ok()) return s;
  RTCDevice device = impl->embree.get();
  // Reports the first Embree error while the scene is built (see embree_device.h).
  const EmbreeErrorScope errors(device);
  const Status status = [&]() {
    impl->embree_scene.reset(rtcNewScene(device));
    if (Status s = errors.Check("rtcNewScene"); !s.ok()) return s;
    RTCScene scene = impl->embree_scene.get();
    rtcSetSceneFlags(scene, RTC_SCENE_FLAG_COMPACT);
    RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_QUAD);
    if (Status s = errors.Check("rtcNewGeometry"); !s.ok()) return s;
    const size_t count = impl->quads.size();
    auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
        geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), 4 * count));
    auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
        geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT4, 4 * sizeof(unsigned), count));
    if (vertices != nullptr && indices != nullptr) {
      Vec3 c[4];
      for (size_t i = 0; i < count; ++i) {
        impl->quads[i].Corners(impl->camera, c);
        for (int k = 0; k < 4; ++k) {
          for (int axis = 0; axis < 3; ++axis) {
            vertices[3 * (4 * i + k) + axis] = static_cast<float>(c[k][axis]);
          }
          indices[4 * i + k] = static_cast<unsigned>(4 * i + k);
        }
      }
      rtcCommitGeometry(geometry);
      rtcAttachGeometry(scene, geometry);
    }
    rtcReleaseGeometry(geometry);
    if (Status s = errors.Check("geometry set-up"); !s.ok()) return s;
    rtcCommitScene(scene);
    return errors.Check("rtcCommitScene");
  }();
  if (!status.ok()) return status;
  out->reset(new DepthGroundTruth(std::move(impl)));
  return Status::Ok();
}

double DepthGroundTruth::SignedDistance(const Vec3& p_C) const {
  return impl_->SignedDistance(p_C);
}

bool DepthGroundTruth::IsKnownFree(const Vec3& p_C) const {
  return impl_->IsFree(p_C, impl_->PixelOf(p_C));
}

int64_t DepthGroundTruth::quad_count() const { return static_cast<int64_t>(impl_->quads.size()); }

GroundTruthResult DepthGroundTruth::Check(const Trajectory& s_c, double vehicle_radius,
                                          double tolerance, int64_t max_queries,
                                          const std::function<bool()>* stop) const {
  // One obstacle group, the static image: the relative velocity is the trajectory's own.
  const Impl& impl = *impl_;
  return CheckByConservativeAdvancement(
      s_c, {VelocityQuartic::Of(s_c)},
      [&impl](size_t /*group*/, const Vec3& p_C, double /*t*/) { return impl.SignedDistance(p_C); },
      vehicle_radius, tolerance, max_queries, stop);
}

}  // namespace rapidplan
