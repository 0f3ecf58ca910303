// The cached pyramids' containment tests in structure-of-arrays form, for Algorithm 2's
// FINDCONTAININGPYRAMID: the newest pyramid containing a point, found a SIMD vector of pyramids at
// a time (Highway dynamic dispatch, like batch_kernels.h) instead of one Pyramid::Contains call
// per pyramid. With a few hundred near-cut pyramids cached (Table 6.1's setting builds ~230 at
// 160x120), a check makes ~770 containment tests; they were half its time.
//
// Contract: LastContaining(p, from) is the largest i <= from for which Pyramid::Contains(p) of
// the i-th added pyramid is true, or -1: the lanes compute each plane test with the same
// operations in the same order as Contains (n.x p.x + n.y p.y, then + n.z p.z; no fused
// multiply-add: the file is built with -ffp-contract=off), so the answer is the scalar scan's,
// bit for bit (tests/kernels/pyramid_test.cc, on every target).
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

}  // namespace rapidplan
