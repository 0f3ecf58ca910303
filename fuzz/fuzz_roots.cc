// Fuzz target: RealRootsInInterval (kernels/polynomial_roots.h) on arbitrary coefficients and
// intervals, finite or not (the header promises that non-finite input gives zero roots).
//
// Checked against the header's contract:
//  - count in [0, degree], roots finite, strictly ascending, inside [lo, hi];
//  - non-finite coefficients or bounds, or lo > hi: zero roots;
//  - every root is a root: |p(r)| within a (generous) multiple of the rounding level of p at r,
//    or of the polynomial's scale on the interval, M = max_k |c_k| R^k with R the power of two
//    at or above max(|lo|, |hi|), or 1 for [0, 0] (the kernel normalises by M, so terms below
//    ~1e-16 M, e.g. subnormal coefficients next to a 1e39 one, are rounding to it and a value
//    that small counts as zero), plus what the root's own resolution allows: the nearest double
//    to a root can be half a spacing away from it, so |p'(r)| times two spacings of the doubles
//    at r (matters only where that spacing is absolute: subnormal roots, e.g. c = {2.5e-308,
//    -1e15} on [0, 1.1e-321], root 5 denorm_min where p moves by 1e15 denorm_min per spacing);
//  - no sign change is missed: where p, evaluated at grid points of [lo, hi], has strictly
//    opposite signs (clearly above both rounding levels) at two neighbours, a root lies between
//    them.
// Input: a mode byte (bit 0: values may be non-finite), the degree, 5 coefficients, lo, hi.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>

#include "fuzz/fuzz_bytes.h"
#include "kernels/polynomial_roots.h"

namespace {

using rapidplan::fuzz::FuzzBytes;

[[noreturn]] void Fail(const char* what, const double* c, int degree, double lo, double hi) {
  std::fprintf(stderr, "fuzz_roots: %s\n  degree %d, c = {%.17g, %.17g, %.17g, %.17g, %.17g}, "
               "[%.17g, %.17g]\n", what, degree, c[0], c[1], c[2], c[3], c[4], lo, hi);
  std::abort();
}

// p(t), sum |c_k| |t|^k (the scale of p's rounding error) and, if asked, p'(t), in long double
// to keep our own evaluation out of the way; false when any is not finite.
bool Evaluate(const double* c, int degree, double t, long double* p, long double* scale,
              long double* dp = nullptr) {
  long double f = c[degree], s = std::fabs(static_cast<long double>(c[degree])), df = 0;
  const long double x = t, ax = std::fabs(x);
  for (int k = degree - 1; k >= 0; --k) {
    df = df * x + f;
    f = f * x + c[k];
    s = s * ax + std::fabs(static_cast<long double>(c[k]));
  }
  *p = f;
  *scale = s;
  if (dp != nullptr) *dp = df;
  return std::isfinite(f) && std::isfinite(s) && std::isfinite(df);
}

// The spacing of the doubles at t (denorm_min in the subnormal range).
long double Spacing(double t) {
  const double a = std::fabs(t);
  return static_cast<long double>(std::nextafter(a, std::numeric_limits<double>::infinity())) - a;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  FuzzBytes in(data, size);
  const bool any = (in.Byte() & 1) != 0;
  const int degree = in.Int(0, 4);
  double c[5];
  for (double& ck : c) ck = any ? in.Any(300) : in.Scaled(30);
  double lo = any ? in.Any(300) : in.Scaled(12);
  double hi = any ? in.Any(300) : in.Scaled(12);
  if (!any && lo > hi) std::swap(lo, hi);

  const rapidplan::RealRoots r = rapidplan::RealRootsInInterval(c, degree, lo, hi);

  bool finite = std::isfinite(lo) && std::isfinite(hi);
  for (int k = 0; k <= degree; ++k) finite = finite && std::isfinite(c[k]);
  if ((!finite || !(lo <= hi)) && r.count != 0) Fail("roots for non-finite input", c, degree, lo, hi);
  if (r.count < 0 || r.count > degree) Fail("root count out of range", c, degree, lo, hi);
  // M, the scale the kernel normalises by (long double: it may exceed the double range).
  long double m = 0;
  if (finite) {
    // The kernel's u = t / 2^e with 2^e >= max(|lo|, |hi|) (e = 0 for the interval [0, 0]).
    const double bound = std::max(std::fabs(lo), std::fabs(hi));
    const long double reach = bound > 0 ? std::exp2(std::ceil(std::log2(bound))) : 1.0;
    long double power = 1;
    for (int k = 0; k <= degree; ++k, power *= reach) {
      m = std::max(m, std::fabs(static_cast<long double>(c[k])) * power);
    }
  }
  constexpr long double kUnit = 0x1p-53L;
  // Subnormal arithmetic rounds to multiples of denorm_min, not relatively: an absolute floor.
  constexpr long double kSubnormalFloor = 1e3L * std::numeric_limits<double>::denorm_min();
  for (int i = 0; i < r.count; ++i) {
    if (!std::isfinite(r.t[i])) Fail("a non-finite root", c, degree, lo, hi);
    if (r.t[i] < lo || r.t[i] > hi) Fail("a root outside [lo, hi]", c, degree, lo, hi);
    if (i > 0 && !(r.t[i] > r.t[i - 1])) Fail("roots not strictly ascending", c, degree, lo, hi);
    long double p, s, dp;
    if (Evaluate(c, degree, r.t[i], &p, &s, &dp) &&
        std::fabs(p) > 1e-6L * s + 64 * kUnit * m + kSubnormalFloor +
                           2 * std::fabs(dp) * Spacing(r.t[i])) {
      Fail("a reported root is not a root", c, degree, lo, hi);
    }
  }
  if (!finite || !(lo <= hi) || r.count == degree) return 0;

  // Sign changes between grid points, each clearly non-zero: 128 cells.
  constexpr int kCells = 128;
  constexpr long double kClear = 1e-9L;  // |p| above this times its rounding scale
  double prev_t = lo;
  long double prev_p = 0, prev_s = 0;
  const long double clear_floor = 1e6L * kUnit * m + kSubnormalFloor;
  bool prev_ok = Evaluate(c, degree, lo, &prev_p, &prev_s) &&
                 std::fabs(prev_p) > kClear * prev_s + clear_floor;
  for (int i = 1; i <= kCells; ++i) {
    const double t = i == kCells ? hi : lo + (hi - lo) * (static_cast<double>(i) / kCells);
    if (!std::isfinite(t)) return 0;  // (hi - lo) overflowed
    long double p, s;
    const bool ok = Evaluate(c, degree, t, &p, &s) && std::fabs(p) > kClear * s + clear_floor;
    if (ok && prev_ok && ((p > 0) != (prev_p > 0))) {
      const double slack = 1e-9 * (std::fabs(prev_t) + std::fabs(t));
      bool found = false;
      for (int k = 0; k < r.count; ++k) {
        found = found || (r.t[k] >= prev_t - slack && r.t[k] <= t + slack);
      }
      if (!found) Fail("a sign change without a root", c, degree, lo, hi);
    }
    prev_t = t;
    prev_p = p;
    prev_ok = ok;
  }
  return 0;
}
