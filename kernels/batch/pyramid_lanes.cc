// Highway dynamic dispatch: this file is compiled once per target by foreach_target.h, with
// -ffp-contract=off (kernels/CMakeLists.txt) so that the plane tests round like Pyramid::Contains.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "kernels/batch/pyramid_lanes.cc"
#include "hwy/foreach_target.h"  // must come before highway.h
#include "hwy/highway.h"

#include <cmath>
#include <cstdint>
#include <limits>

#include "kernels/batch/pyramid_lanes.h"
#include "kernels/bernstein.h"

HWY_BEFORE_NAMESPACE();
namespace rapidplan {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// Pyramid i's field k is data[(i / 8) * 8 * kFields + k * 8 + i % 8] (PyramidTable's layout: blocks
// of 8 pyramids, field by field); `from` < the padded size.
int LastContainingImpl(const double* data, double px, double py, double pz, int from) {
  const hn::ScalableTag<double> d;
  const int N = static_cast<int>(hn::Lanes(d));
  constexpr int kBlock = 8, kFields = PyramidTable::kFields;
  const auto x = hn::Set(d, px), y = hn::Set(d, py), z = hn::Set(d, pz), zero = hn::Zero(d);
  for (int b = (from / N) * N; b >= 0; b -= N) {
    const double* block = data + static_cast<size_t>(b / kBlock) * kBlock * kFields + b % kBlock;
    auto field = [&](int k) { return hn::LoadU(d, block + k * kBlock); };
    // The depth range first: most pyramids fail it, and then the planes need no loads.
    auto inside = hn::And(hn::Le(z, field(12)), hn::Ge(z, field(13)));
    if (b + N > from + 1) inside = hn::And(inside, hn::FirstN(d, static_cast<size_t>(from + 1 - b)));
    if (hn::AllFalse(d, inside)) continue;
    for (int face = 0; face < 4; ++face) {
      const auto dot = hn::Add(hn::Add(hn::Mul(field(3 * face), x), hn::Mul(field(3 * face + 1), y)),
                               hn::Mul(field(3 * face + 2), z));
      inside = hn::And(inside, hn::Ge(dot, zero));
    }
    if (!hn::AllFalse(d, inside)) {
      uint8_t bits[8] = {0, 0, 0, 0, 0, 0, 0, 0};
      hn::StoreMaskBits(d, inside, bits);
      uint64_t mask = 0;
      for (int i = 0; i < 8; ++i) mask |= static_cast<uint64_t>(bits[i]) << (8 * i);
      return b + 63 - __builtin_clzll(mask);
    }
  }
  return -1;
}


// QuarticPositiveOn (pyramid_lanes.h) for the faces in lanes, operation for operation.
int PositiveFacesImpl(const double* normals, const double* coefficients, double lo, double hi) {
  const hn::CappedTag<double, 4> d;
  const int N = static_cast<int>(hn::Lanes(d));
  constexpr const auto& kWeight = kBernsteinWeight4;
  const auto vlo = hn::Set(d, lo), h = hn::Set(d, hi - lo);
  int positive = 0;
  for (int f0 = 0; f0 < 4; f0 += N) {
    // normals: 4 faces x (x, y, z), face-major; gather the lanes' components.
    HWY_ALIGN double nx[4], ny[4], nz[4];
    for (int j = 0; j < N; ++j) {
      nx[j] = normals[3 * (f0 + j)];
      ny[j] = normals[3 * (f0 + j) + 1];
      nz[j] = normals[3 * (f0 + j) + 2];
    }
    const auto vx = hn::Load(d, nx), vy = hn::Load(d, ny), vz = hn::Load(d, nz);
    hn::Vec<decltype(d)> e[5];
    for (int k = 0; k < 5; ++k) {
      const double* ck = coefficients + 3 * (k + 1);
      e[k] = hn::Add(hn::Add(hn::Mul(vx, hn::Set(d, ck[0])), hn::Mul(vy, hn::Set(d, ck[1]))),
                     hn::Mul(vz, hn::Set(d, ck[2])));
    }
    for (int i = 0; i < 4; ++i) {
      for (int j = 3; j >= i; --j) e[j] = hn::Add(e[j], hn::Mul(vlo, e[j + 1]));
    }
    auto scale = hn::Set(d, 1.0), magnitude = hn::Zero(d);
    for (int k = 0; k < 5; ++k) {
      e[k] = hn::Mul(e[k], scale);
      magnitude = hn::Add(magnitude, hn::Abs(e[k]));
      scale = hn::Mul(scale, h);
    }
    const auto margin = hn::Mul(hn::Set(d, 1e-12), magnitude);
    auto pass = hn::FirstN(d, static_cast<size_t>(4 - f0));
    for (int i = 0; i < 5; ++i) {
      auto beta = hn::Zero(d);
      for (int k = 0; k <= i; ++k) beta = hn::Add(beta, hn::Mul(hn::Set(d, kWeight[i][k]), e[k]));
      pass = hn::And(pass, hn::Gt(beta, margin));
    }
    uint8_t bits[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    hn::StoreMaskBits(d, pass, bits);
    positive |= (bits[0] & 0xf) << f0;
  }
  return positive & 0xf;
}

// ---- float minima for DepthMinima (exact: min does not round; the inputs are never NaN) ----

float MinOfRowsImpl(const float* v, size_t stride, size_t rows, size_t n) {
  const hn::ScalableTag<float> d;
  const size_t N = hn::Lanes(d);
  auto a = hn::Set(d, std::numeric_limits<float>::infinity()), b = a;
  float m = std::numeric_limits<float>::infinity();
  for (size_t row = 0; row < rows; ++row, v += stride) {
    if (n < N) {
      for (size_t i = 0; i < n; ++i) m = v[i] < m ? v[i] : m;
      continue;
    }
    size_t i = 0;
    for (; i + 2 * N <= n; i += 2 * N) {
      a = hn::Min(a, hn::LoadU(d, v + i));
      b = hn::Min(b, hn::LoadU(d, v + i + N));
    }
    if (i + N <= n) {
      a = hn::Min(a, hn::LoadU(d, v + i));
      i += N;
    }
    if (i < n) b = hn::Min(b, hn::LoadU(d, v + n - N));  // the row's last N values, again
  }
  const float lanes = hn::GetLane(hn::MinOfLanes(d, hn::Min(a, b)));
  return lanes < m ? lanes : m;
}

void LaneMinImpl(const float* a, const float* b, float* out, size_t n) {
  const hn::ScalableTag<float> d;
  const size_t N = hn::Lanes(d);
  size_t i = 0;
  for (; i + N <= n; i += N) hn::StoreU(hn::Min(hn::LoadU(d, a + i), hn::LoadU(d, b + i)), d, out + i);
  for (; i < n; ++i) out[i] = b[i] < a[i] ? b[i] : a[i];
}

void BlockMinimaImpl(const float* v, size_t n, size_t block, float* out) {
  const hn::ScalableTag<float> d;
  const size_t N = hn::Lanes(d);
  for (size_t begin = 0; begin < n; begin += block) {
    const size_t end = begin + block < n ? begin + block : n;
    auto m = hn::Set(d, std::numeric_limits<float>::infinity());
    size_t i = begin;
    for (; i + N <= end; i += N) m = hn::Min(m, hn::LoadU(d, v + i));
    float r = hn::GetLane(hn::MinOfLanes(d, m));
    for (; i < end; ++i) r = v[i] < r ? v[i] : r;
    *out++ = r;
  }
}

}  // namespace HWY_NAMESPACE
}  // namespace rapidplan
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace rapidplan {

HWY_EXPORT(LastContainingImpl);
HWY_EXPORT(PositiveFacesImpl);
HWY_EXPORT(MinOfRowsImpl);
HWY_EXPORT(LaneMinImpl);
HWY_EXPORT(BlockMinimaImpl);

namespace {
// Pyramids per block of the layout: a multiple of every target's lane count (8 doubles for
// AVX-512), so a vector never straddles two blocks or reads past the data.
constexpr int kBlock = 8;
}  // namespace

void PyramidTable::Add(const Eigen::Vector3d normal[4], double depth, double near) {
  if (size_ % kBlock == 0) {  // a new block, padded with entries that contain nothing
    data_.resize(data_.size() + static_cast<size_t>(kBlock) * kFields,
                 std::numeric_limits<double>::quiet_NaN());
  }
  double* at = data_.data() + static_cast<size_t>(size_ / kBlock) * kBlock * kFields + size_ % kBlock;
  for (int face = 0; face < 4; ++face) {
    for (int axis = 0; axis < 3; ++axis) at[(3 * face + axis) * kBlock] = normal[face][axis];
  }
  at[12 * kBlock] = depth;
  at[13 * kBlock] = near;
  ++size_;
}

int PyramidTable::LastContaining(const Eigen::Vector3d& p_C, int from) const {
  if (from < 0 || size_ == 0) return -1;
  return HWY_DYNAMIC_DISPATCH(LastContainingImpl)(data_.data(), p_C.x(), p_C.y(), p_C.z(), from);
}

// An array of Vector3d is its doubles back to back (x, y, z per element), the layout the lanes
// read: no copy on the check's hot path.
static_assert(sizeof(Eigen::Vector3d) == 3 * sizeof(double), "Vector3d arrays must be packed");

int PositiveFaces(const Eigen::Vector3d normal[4], const Eigen::Vector3d c[6], double lo, double hi) {
  return HWY_DYNAMIC_DISPATCH(PositiveFacesImpl)(normal[0].data(), c[0].data(), lo, hi);
}

float MinOfFloats(const float* v, size_t n) {
  return HWY_DYNAMIC_DISPATCH(MinOfRowsImpl)(v, n, 1, n);  // one row
}

float MinOfRows(const float* v, size_t stride, size_t rows, size_t n) {
  return HWY_DYNAMIC_DISPATCH(MinOfRowsImpl)(v, stride, rows, n);
}

void LaneMin(const float* a, const float* b, float* out, size_t n) {
  HWY_DYNAMIC_DISPATCH(LaneMinImpl)(a, b, out, n);
}

void BlockMinima(const float* v, size_t n, size_t block, float* out) {
  HWY_DYNAMIC_DISPATCH(BlockMinimaImpl)(v, n, block, out);
}

}  // namespace rapidplan
#endif  // HWY_ONCE
