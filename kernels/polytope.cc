#include "kernels/polytope.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include <Eigen/Geometry>
#include <Eigen/LU>

namespace rapidplan {

namespace {

using Vec3 = Eigen::Vector3d;

// Every vertex inside every half-space and a corner of at least three faces, every face touched
// by at least three vertices. Fills, per vertex, the faces it lies on.
Status CheckIncidence(const std::vector<Vec3>& normals, const std::vector<double>& offsets,
                      const std::vector<Vec3>& vertices, double tolerance,
                      std::vector<std::vector<int>>* vertex_faces) {
  std::vector<int> face_vertex_count(normals.size(), 0);
  vertex_faces->assign(vertices.size(), {});
  for (size_t v = 0; v < vertices.size(); ++v) {
    for (size_t f = 0; f < normals.size(); ++f) {
      const double excess = normals[f].dot(vertices[v]) - offsets[f];
      if (excess > tolerance) {
        return Status::InvalidArgument("vertices[" + std::to_string(v) + "] is outside planes[" +
                                       std::to_string(f) + "] by " + std::to_string(excess) + " m");
      }
      if (excess > -tolerance) {
        ++face_vertex_count[f];
        (*vertex_faces)[v].push_back(static_cast<int>(f));
      }
    }
    if ((*vertex_faces)[v].size() < 3) {
      return Status::InvalidArgument("vertices[" + std::to_string(v) + "] lies on " +
                                     std::to_string((*vertex_faces)[v].size()) +
                                     " planes; a corner lies on at least 3");
    }
  }
  for (size_t f = 0; f < normals.size(); ++f) {
    if (face_vertex_count[f] < 3) {
      return Status::InvalidArgument("planes[" + std::to_string(f) + "] touches " +
                                     std::to_string(face_vertex_count[f]) +
                                     " vertices; a face needs 3");
    }
  }
  return Status::Ok();
}

// The incidence counts do not prove the two descriptions agree (a cube's planes with two corners
// left out pass them). So the corners are rebuilt from the planes: every intersection of three
// planes that lies in all half-spaces is a corner of the solid the planes describe; that set must
// be exactly the given vertices. O(F^3 * F), hence the limit on planes.
Status CheckCornersFromPlanes(const std::vector<Vec3>& normals, const std::vector<double>& offsets,
                              const std::vector<Vec3>& vertices, double tolerance) {
  std::vector<bool> matched(vertices.size(), false);
  const size_t F = normals.size();
  for (size_t i = 0; i < F; ++i) {
    for (size_t j = i + 1; j < F; ++j) {
      for (size_t k = j + 1; k < F; ++k) {
        Eigen::Matrix3d A;
        A.row(0) = normals[i];
        A.row(1) = normals[j];
        A.row(2) = normals[k];
        if (std::abs(A.determinant()) < 1e-9) continue;  // no single meeting point
        const Vec3 corner = A.inverse() * Vec3(offsets[i], offsets[j], offsets[k]);
        bool in_solid = true;
        for (size_t f = 0; f < F && in_solid; ++f) {
          in_solid = normals[f].dot(corner) - offsets[f] <= 1e3 * tolerance;
        }
        if (!in_solid) continue;
        bool given = false;
        for (size_t v = 0; v < vertices.size(); ++v) {
          if ((vertices[v] - corner).norm() <= 1e3 * tolerance) {
            matched[v] = true;
            given = true;
          }
        }
        if (!given) {
          char where[96];
          std::snprintf(where, sizeof where, "(%.6g, %.6g, %.6g)", corner.x(), corner.y(), corner.z());
          return Status::InvalidArgument("planes[" + std::to_string(i) + "], planes[" +
                                         std::to_string(j) + "] and planes[" + std::to_string(k) +
                                         "] meet at a corner " + where +
                                         " that is not among the vertices");
        }
      }
    }
  }
  for (size_t v = 0; v < vertices.size(); ++v) {
    if (!matched[v]) {
      return Status::InvalidArgument("vertices[" + std::to_string(v) +
                                     "] is not a corner of the solid the planes describe");
    }
  }
  return Status::Ok();
}

// Each face's vertices in counter-clockwise order about its normal, by the angle about their
// mean in the face's plane: ClosestPoint's fan of triangles then covers the face's polygon.
std::vector<std::vector<int>> OrderedFaceVertices(
    const std::vector<Vec3>& normals, const std::vector<Vec3>& vertices,
    const std::vector<std::vector<int>>& vertex_faces) {
  std::vector<std::vector<int>> face_vertices(normals.size());
  for (size_t v = 0; v < vertices.size(); ++v) {
    for (int f : vertex_faces[v]) face_vertices[f].push_back(static_cast<int>(v));
  }
  for (size_t f = 0; f < normals.size(); ++f) {
    std::vector<int>& fv = face_vertices[f];
    const Vec3& n = normals[f];
    const Vec3 u = n.unitOrthogonal(), w = n.cross(u);
    Vec3 mean = Vec3::Zero();
    for (int v : fv) mean += vertices[v];
    mean /= static_cast<double>(fv.size());
    std::vector<std::pair<double, int>> by_angle;
    for (int v : fv) {
      const Vec3 r = vertices[v] - mean;
      by_angle.emplace_back(std::atan2(r.dot(w), r.dot(u)), v);
    }
    std::sort(by_angle.begin(), by_angle.end());
    for (size_t i = 0; i < fv.size(); ++i) fv[i] = by_angle[i].second;
  }
  return face_vertices;
}

// Pairs of vertices sharing at least two faces.
std::vector<std::pair<int, int>> Edges(const std::vector<std::vector<int>>& vertex_faces) {
  std::vector<std::pair<int, int>> edges;
  for (size_t a = 0; a < vertex_faces.size(); ++a) {
    for (size_t b = a + 1; b < vertex_faces.size(); ++b) {
      int shared = 0;
      for (int f : vertex_faces[a]) {
        shared += std::count(vertex_faces[b].begin(), vertex_faces[b].end(), f) > 0;
      }
      if (shared >= 2) edges.emplace_back(static_cast<int>(a), static_cast<int>(b));
    }
  }
  return edges;
}

}  // namespace

Status Polytope::Create(const std::vector<Vec3>& normals, const std::vector<double>& offsets,
                        const std::vector<Vec3>& vertices, Polytope* out) {
  if (normals.size() != offsets.size()) return Status::InvalidArgument("planes: normals and offsets differ in count");
  if (normals.size() < 4) {
    return Status::InvalidArgument("planes has " + std::to_string(normals.size()) +
                                   " entries; a bounded polytope needs at least 4");
  }
  if (vertices.size() < 4) {
    return Status::InvalidArgument("vertices has " + std::to_string(vertices.size()) +
                                   " entries; a solid polytope needs at least 4");
  }
  Polytope p;
  double scale = 0;
  for (const Vec3& v : vertices) scale = std::max(scale, v.cwiseAbs().maxCoeff());
  p.tolerance_ = 1e-9 * std::max(1.0, scale);
  for (size_t i = 0; i < normals.size(); ++i) {
    const double length = normals[i].norm();
    if (!(length > 1e-12)) {
      return Status::InvalidArgument("planes[" + std::to_string(i) + "].normal must be non-zero");
    }
    p.normals_.push_back(normals[i] / length);
    p.offsets_.push_back(offsets[i] / length);
  }
  p.vertices_ = vertices;
  std::vector<std::vector<int>> vertex_faces;
  if (Status s = CheckIncidence(p.normals_, p.offsets_, vertices, p.tolerance_, &vertex_faces);
      !s.ok()) {
    return s;
  }
  if (Status s = CheckCornersFromPlanes(p.normals_, p.offsets_, vertices, p.tolerance_); !s.ok()) {
    return s;
  }
  p.face_vertices_ = OrderedFaceVertices(p.normals_, vertices, vertex_faces);
  p.edges_ = Edges(vertex_faces);
  *out = std::move(p);
  return Status::Ok();
}

bool Polytope::Contains(const Vec3& x) const {
  for (size_t f = 0; f < normals_.size(); ++f) {
    if (normals_[f].dot(x) > offsets_[f]) return false;
  }
  return true;
}

bool Polytope::OnFace(size_t f, const Vec3& p) const {
  // p is on the polygon when it is in one triangle of the fan from the first vertex. Each triangle
  // is made of corners of the solid, so it lies in the solid; together they cover the polygon.
  // The test is in the face's plane, with tolerance_ as a distance in that plane (edges of the
  // fan inside the polygon need it: a point on one is in both triangles only up to rounding).
  const std::vector<int>& fv = face_vertices_[f];
  const Vec3& a = vertices_[fv[0]];
  for (size_t i = 1; i + 1 < fv.size(); ++i) {
    const Vec3& b = vertices_[fv[i]];
    const Vec3& c = vertices_[fv[i + 1]];
    const Vec3 n = (b - a).cross(c - a);
    if (!(n.dot(normals_[f]) > 0)) continue;  // degenerate (corners that nearly coincide)
    const double n_norm = n.norm();
    // ((v - u) x (p - u)) . n / (|v - u| |n|): the signed distance of p inside the side u -> v.
    auto inside_side = [&](const Vec3& u, const Vec3& v) {
      const Vec3 side = v - u;
      return side.cross(p - u).dot(n) >= -tolerance_ * side.norm() * n_norm;
    };
    if (inside_side(a, b) && inside_side(b, c) && inside_side(c, a)) return true;
  }
  return false;
}

Polytope::Vec3 Polytope::ClosestPoint(const Vec3& x) const {
  if (Contains(x)) return x;
  // A face whose plane x is in front of, and whose projection of x lies on the face, holds the
  // closest point. Otherwise the closest point is on an edge (or a corner, an edge's end).
  //
  // "On the face" is decided in the face's plane (OnFace), not by the other half-spaces with a
  // tolerance: a tolerance on the distance to plane g lets the projection run over the edge it
  // shares with g by tolerance / sin(angle between the planes), unbounded for a sliver whose two
  // large faces meet at a tiny angle (fuzz/regressions/fuzz_convex/sliver-tetrahedron-closest-point:
  // 9 mm past the edge, the distance 0.2 mm short). The half-space test stays as a cheap filter:
  // a point on the face is inside every other half-space up to rounding.
  for (size_t f = 0; f < normals_.size(); ++f) {
    const double excess = normals_[f].dot(x) - offsets_[f];
    if (excess <= 0) continue;
    const Vec3 projection = x - excess * normals_[f];
    bool inside = true;
    for (size_t g = 0; g < normals_.size() && inside; ++g) {
      inside = g == f || normals_[g].dot(projection) - offsets_[g] <= tolerance_;
    }
    if (inside && OnFace(f, projection)) return projection;
  }
  Vec3 best = vertices_[0];
  double best_sq = std::numeric_limits<double>::infinity();
  for (const auto& [a, b] : edges_) {
    const Vec3& p = vertices_[a];
    const Vec3 d = vertices_[b] - p;
    const double t = std::clamp((x - p).dot(d) / d.squaredNorm(), 0.0, 1.0);
    const Vec3 q = p + t * d;
    const double sq = (x - q).squaredNorm();
    if (sq < best_sq) {
      best_sq = sq;
      best = q;
    }
  }
  return best;
}

Polytope::Vec3 Polytope::Centroid() const {
  Vec3 sum = Vec3::Zero();
  for (const Vec3& v : vertices_) sum += v;
  return sum / static_cast<double>(vertices_.size());
}

}  // namespace rapidplan
