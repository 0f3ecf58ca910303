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
//  - bit f of PositiveFaces(normal, c, lo, hi) is PositiveOn(q_f, lo, hi) (kernels/pyramid.cc).
//
// Example:
//   PyramidTable table;
//   for (const Pyramid& q : pyramids) table.Add(q.normal, q.depth, q.near);
//   for (int i = table.LastContaining(p_C, table.size() - 1); i >= 0;
//        i = table.LastContaining(p_C, i - 1)) { ... }  // newest first
#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Core>

namespace rapidplan {

class PyramidTable {
 public:
  // Planes: 4 lateral faces x 3 normal components; then the base depth and the near plane.
  static constexpr int kFields = 14;

  void Add(const Eigen::Vector3d normal[4], double depth, double near);
  int size() const { return size_; }
  void Clear();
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

// Bit f (f = 0..3) set when the quartic q_f(t) = sum_k PlaneDot(normal[f], c[k + 1]) t^k is
// shown positive on [lo, hi] by its Bernstein coefficients (PositiveOn in kernels/pyramid.cc).
// c: the position coefficients c[0..5] of s_C(t) (c[0] is not used).
int PositiveFaces(const Eigen::Vector3d normal[4], const Eigen::Vector3d c[6], double lo, double hi);

}  // namespace rapidplan
