// Algorithm 2's pyramid tests in SIMD lanes (Highway dynamic dispatch, like batch_kernels.h):
//  - PyramidTable: the cached pyramids' containment tests in structure-of-arrays form, for
//    FINDCONTAININGPYRAMID: the newest pyramid containing a point, a vector of pyramids at a time
//    instead of one Pyramid::Contains call per pyramid. With a few hundred near-cut pyramids
//    cached (Table 6.1's setting builds ~230 at 160x120), a check makes ~770 containment tests.
//  - PositiveFaces: the Bernstein test of FINDDEEPESTCOLLISIONTIME (a lateral face's quartic
//    q = n . (c1 + c2 t + ... + c5 t^4) positive on the section, so the section cannot leave
//    through that face) for the four faces of a pyramid at once. Most sections pass it on every
//    face, and it was a third of a check's time done one face at a time.
//
// Contract: the answers are the scalar code's, bit for bit: the lanes compute every plane test,
// face quartic and Bernstein coefficient with the same operations in the same order
// (PlaneDot: n.x p.x + n.y p.y, then + n.z p.z; no fused multiply-add: the file is built with
// -ffp-contract=off); tests/kernels/pyramid_test.cc holds every target to it.
//  - LastContaining(p, from) is the largest i <= from for which Pyramid::Contains(p) of the i-th
//    added pyramid is true, or -1;
//  - bit f of PositiveFaces(normal, c, lo, hi) is QuarticPositiveOn(q_f, lo, hi), q_f's
//    coefficients PlaneDot(normal[f], c[k + 1]).
//
// Example:
//   PyramidTable table;
//   for (const Pyramid& q : pyramids) table.Add(q.normal, q.depth, q.near);
//   for (int i = table.LastContaining(p_C, table.size() - 1); i >= 0;
//        i = table.LastContaining(p_C, i - 1)) { ... }  // newest first
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "kernels/bernstein.h"

namespace rapidplan {

class PyramidTable {
 public:
  // Planes: 4 lateral faces x 3 normal components; then the base depth and the near plane.
  static constexpr int kFields = 14;

  void Add(const Eigen::Vector3d normal[4], double depth, double near);
  int size() const { return size_; }
  // Pre-condition: from < size() (from < 0 gives -1).
  int LastContaining(const Eigen::Vector3d& p_C, int from) const;

 private:
  // Blocks of 8 pyramids, each block kFields runs of 8 doubles (field k of the block's pyramid j
  // at k * 8 + j); the last block padded with entries that contain nothing (NaN depth).
  std::vector<double> data_;
  int size_ = 0;
};

// n . p as every pyramid test computes it: (n.x p.x + n.y p.y) + n.z p.z.
inline double PlaneDot(const Eigen::Vector3d& n, const Eigen::Vector3d& p) {
  return n.x() * p.x() + n.y() * p.y() + n.z() * p.z();
}

// The Bernstein coefficients beta[0..4] of q (degree 4) on [lo, hi] (q's values there lie in
// their convex hull), and magnitude = sum_k |e_k|, the scale of their rounding, where
// q(lo + (hi - lo) w) = sum_k e_k w^k.
inline void QuarticBernstein(const double q[5], double lo, double hi, double beta[5],
                             double* magnitude) {
  // e(w) = q(lo + (hi - lo) w), w in [0, 1]: shift the origin to lo, then scale.
  double e[5];
  for (int k = 0; k < 5; ++k) e[k] = q[k];
  for (int i = 0; i < 4; ++i) {
    for (int j = 3; j >= i; --j) e[j] += lo * e[j + 1];
  }
  const double h = hi - lo;
  double scale = 1;
  *magnitude = 0;
  for (int k = 0; k < 5; ++k) {
    e[k] *= scale;
    *magnitude += std::abs(e[k]);
    scale *= h;
  }
  // beta_i = sum_{k <= i} C(i, k) / C(4, k) e_k.
  for (int i = 0; i < 5; ++i) {
    beta[i] = 0;
    for (int k = 0; k <= i; ++k) beta[i] += kBernsteinWeight4[i][k] * e[k];
  }
}

// True when q (degree 4) is positive on all of [lo, hi], shown by its Bernstein coefficients on
// the interval (the curve lies in their convex hull). About 30 flops: most faces of most sections
// are settled here without roots (FINDDEEPESTCOLLISIONTIME in kernels/pyramid.cc). The scalar
// reference of PositiveFaces' lanes.
inline bool QuarticPositiveOn(const double q[5], double lo, double hi) {
  double beta[5], magnitude;
  QuarticBernstein(q, lo, hi, beta, &magnitude);
  const double margin = 1e-12 * magnitude;
  for (int i = 0; i < 5; ++i) {
    if (!(beta[i] > margin)) return false;
  }
  return true;
}

// Bit f (f = 0..3) set when the quartic q_f(t) = sum_k PlaneDot(normal[f], c[k + 1]) t^k is
// shown positive on [lo, hi] by its Bernstein coefficients (QuarticPositiveOn above).
// c: the position coefficients c[0..5] of s_C(t) (c[0] is not used).
int PositiveFaces(const Eigen::Vector3d normal[4], const Eigen::Vector3d c[6], double lo, double hi);

// DepthMinima's builds (kernels/pyramid.cc), in lanes. Exact whatever the order, as min does not
// round, for inputs that are never NaN (OccupiedFrom values are finite).
// The minimum of v[0..n), +inf for n = 0.
float MinOfFloats(const float* v, size_t n);
// The minimum of v[r stride + j] over r < rows, j < n (a rectangle of a row-major image), +inf
// when empty.
float MinOfRows(const float* v, size_t stride, size_t rows, size_t n);
// out[i] = min(a[i], b[i]) for i < n (out may be a or b).
void LaneMin(const float* a, const float* b, float* out, size_t n);
// out[b] = the minimum of v[b block .. min(n, (b + 1) block)) for every b < ceil(n / block).
void BlockMinima(const float* v, size_t n, size_t block, float* out);

}  // namespace rapidplan
