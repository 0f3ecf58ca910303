// Real roots of polynomials of degree <= 4 on [lo, hi]; see polynomial_roots.h for the contract.
//
// How the pieces fit (and why):
//  1. The problem is rescaled exactly (powers of two only) to u = t / 2^e with |u| <= 1 on the
//     interval (first clipped to a bound on all roots) and the largest term max_k |a_k| in
//     [1, 2). Every tolerance below is then a plain relative number, and nothing overflows.
//  2. Soundness does not rest on the closed form, because a missed sign change could make the
//     collision checker call a colliding trajectory free. The roots of p' on the interval
//     (computed the same way, one degree lower, down to a quadratic in closed form) cut [lo, hi]
//     into sections on which p is monotone. A section whose end values have strictly opposite
//     signs holds exactly one root, which is always returned (bracketed Newton); a section
//     without a sign change holds none. A critical point or interval end where |p| is below the
//     rounding level of Horner's rule is a (multiple) root that need not change sign: it is
//     reported as one root. Cheap certificates skip this machinery when they can: a Taylor bound
//     proving "no root" or "p monotone" on the interval, or the closed form finding all n roots
//     real with p's sign alternating across each.
//  2a. Before any of that (cubics and quartics), Bernstein isolation: Descartes' rule of signs on
//     p's Bernstein coefficients, with margins, settles most intervals the checkers ask about
//     (no root, or one simple root found by the same bracketed Newton), splitting them four times
//     at most; whatever it cannot settle goes the general way. See "Bernstein isolation" below.
//  3. The closed forms (cancellation-free quadratic, Cardano / trigonometric cubic with clamped
//     acos and cbrt arguments, Ferrari quartic through the resolvent cubic), applied in the
//     interval's own frame, only provide the starting points of the Newton polishing: a
//     rounding-damaged closed-form root costs a few more iterations, never a wrong answer.
// No heap, no exceptions; every helper is internal to this file.
#include "kernels/polynomial_roots.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

namespace rapidplan {
namespace {

constexpr double kUnitRoundoff = 0x1p-53;
// |p(x)| <= kZeroTolerance * S(x), S(x) = sum |a_k| |x|^k, means p(x) is zero to within rounding:
// Horner's rule for degree <= 4 errs by at most ~8 u S(x) (gamma_2n); the factor 4 on top covers
// critical points that are themselves slightly off.
constexpr double kZeroTolerance = 32 * kUnitRoundoff;
// Newton stops once |p(x)| is at Horner's worst-case rounding level: below it the sign of p(x)
// is not even known, so further steps only chase noise (and multiple roots would take many).
constexpr double kResidualStop = 8 * kUnitRoundoff;
// Leading coefficients this small relative to the other (scaled) coefficients are dropped for the
// closed form only: keeping them would put a root near 1/kDropTolerance and make the depressing
// shift destroy the accuracy of the small roots. Newton on the full polynomial repairs the
// resulting ~kDropTolerance error of the seeds in one or two steps.
constexpr double kDropTolerance = 0x1p-30;
// For the cubic and the quartic the depressing shift a_{n-1} / (n a_n) alone is the problem: once
// it exceeds ~1e4 (on |u| <= 1), Cardano / Ferrari lose more digits of the small roots (roots
// that differ by O(1) look clustered on the scale of the shift) than dropping a_n costs (a
// relative perturbation of ~|a_n / a_{n-1}| on |u| <= 1).
constexpr double kShiftDropTolerance = 0x1p-15;
// A closed-form discriminant this slightly negative (relative to its terms) is rounding, not a
// complex pair: the root is taken as double. For seeds only, so generous.
constexpr double kSeedDiscriminantTolerance = 1e-10;
// Same for the quadratic whose roots are section boundaries: there an extra boundary is harmless
// and a missing one is not, so any discriminant within its rounding error counts as real.
constexpr double kBoundaryDiscriminantTolerance = 8 * kUnitRoundoff;
// Newton on p' (critical points) may stop at this relative step: the error left after that step
// is ~ its square, far below what the monotone-section argument needs.
constexpr double kCriticalPointStep = 0x1p-36;
constexpr double kRootStep = 4 * kUnitRoundoff;
constexpr double kMergeTolerance = 1e-12;
// The bracketed Newton (RootInSection): Newton's step is taken while it shrinks the last step
// by more than half (kNewtonShrink: far from its roots, p ~ t^2 has Newton halve x at every step,
// which would otherwise never bisect), and only in the first kNewtonIterations; then the bracket
// is bisected, which reaches adjacent doubles within ~72 steps from any bracket (BisectionPoint),
// so the loop ends at a root or at the bracket's resolution, never at kMaxIterations with neither.
constexpr double kNewtonShrink = 0.4;
constexpr int kNewtonIterations = 48;
constexpr int kMaxIterations = 128;
constexpr int kBuffer = 8;
constexpr double kThird = 1.0 / 3.0;

// ---- exact power-of-two scaling ----

inline uint64_t Bits(double x) {
  uint64_t b;
  std::memcpy(&b, &x, sizeof b);
  return b;
}

// floor(log2 |x|) for finite nonzero x.
inline int FloorLog2(double x) {
  const int biased = static_cast<int>((Bits(x) >> 52) & 0x7ff);
  if (biased == 0) return std::ilogb(x);  // subnormal: rare, let libm do it
  return biased - 1023;
}

// 2^e for e in [-1022, 1023].
inline double Pow2(int e) {
  const uint64_t b = static_cast<uint64_t>(e + 1023) << 52;
  double x;
  std::memcpy(&x, &b, sizeof x);
  return x;
}

// x * 2^e, exact unless the result leaves the normal range.
inline double ScaleByPow2(double x, int e) {
  while (e > 1023) {
    x *= 0x1p1023;
    e -= 1023;
  }
  while (e < -1022) {
    x *= 0x1p-1022;
    e += 1022;
  }
  return x * Pow2(e);
}

// ---- evaluation ----

struct Value {
  double f;   // p(x)
  double df;  // p'(x)
  double s;   // sum |a_k| |x|^k, the scale of p(x)'s rounding error
};

template <int N>
inline Value Evaluate(const double* a, double x) {
  double f = a[N], df = 0.0, s = std::fabs(a[N]);
  const double ax = std::fabs(x);
  for (int k = N - 1; k >= 0; --k) {
    df = df * x + f;
    f = f * x + a[k];
    s = s * ax + std::fabs(a[k]);
  }
  return {f, df, s};
}

inline double Max(double x, double y) { return x > y ? x : y; }
inline double Min(double x, double y) { return x < y ? x : y; }

inline void SortAscending(double* r, int n) {
  for (int i = 1; i < n; ++i) {
    const double v = r[i];
    int j = i - 1;
    while (j >= 0 && r[j] > v) {
      r[j + 1] = r[j];
      --j;
    }
    r[j + 1] = v;
  }
}

// ---- closed forms (starting points only) ----

// a2 u^2 + a1 u + a0, a2 != 0. Cancellation-free: the root of larger magnitude from q, the other
// from the product of the roots.
inline int QuadraticRoots(double a2, double a1, double a0, double disc_tolerance, double* r) {
  const double disc = a1 * a1 - 4.0 * a2 * a0;
  if (disc < 0.0) {
    if (disc < -disc_tolerance * (a1 * a1 + 4.0 * std::fabs(a2 * a0))) return 0;
    r[0] = -a1 / (2.0 * a2);
    return 1;
  }
  const double q = -0.5 * (a1 + std::copysign(std::sqrt(disc), a1));
  if (q == 0.0) {  // a1 == 0 and a2 a0 == 0: double root at 0
    r[0] = 0.0;
    return 1;
  }
  r[0] = q / a2;
  r[1] = a0 / q;
  return 2;
}

// u^2 + a1 u + a0: as above with a2 = 1 (no division for the larger root).
inline int MonicQuadraticRoots(double a1, double a0, double* r) {
  const double disc = a1 * a1 - 4.0 * a0;
  if (disc < 0.0) {
    if (disc < -kSeedDiscriminantTolerance * (a1 * a1 + 4.0 * std::fabs(a0))) return 0;
    r[0] = -0.5 * a1;
    return 1;
  }
  const double q = -0.5 * (a1 + std::copysign(std::sqrt(disc), a1));
  if (q == 0.0) {
    r[0] = 0.0;
    return 1;
  }
  r[0] = q;
  r[1] = a0 / q;
  return 2;
}

// Depressed cubic y^3 + p y + q; writes its real roots. With |discriminant| tiny the trigonometric
// branch is used with its acos argument clamped, which yields the double root.
inline int DepressedCubicRoots(double p, double q, double* y) {
  const double h = 0.5 * q, p3 = p * kThird;
  const double p33 = p3 * p3 * p3;
  const double disc = h * h + p33;
  if (disc > kSeedDiscriminantTolerance * (h * h + std::fabs(p33))) {
    // One real root (Cardano); A carries the sign that avoids cancellation, B = -p / (3 A).
    const double a = -std::copysign(std::cbrt(std::fabs(h) + std::sqrt(disc)), h);
    y[0] = a - p3 / a;
    return 1;
  }
  if (p3 >= 0.0) {  // p ~ 0 and q ~ 0: triple root
    y[0] = -std::cbrt(q);
    return 1;
  }
  const double rho = std::sqrt(-p3);
  double arg = -h / (rho * rho * rho);
  if (!(arg > -1.0)) arg = -1.0;  // also maps NaN somewhere harmless
  if (!(arg < 1.0)) arg = 1.0;
  const double phi = std::acos(arg) * kThird;  // in [0, pi/3]
  const double cs = std::cos(phi);
  const double sn = std::sqrt(Max(0.0, 1.0 - cs * cs));
  constexpr double kSqrt3 = 1.7320508075688772;
  y[0] = 2.0 * rho * cs;                // cos(phi)
  y[1] = rho * (-cs - kSqrt3 * sn);     // 2 cos(phi + 2 pi / 3)
  y[2] = rho * (-cs + kSqrt3 * sn);     // 2 cos(phi - 2 pi / 3)
  return 3;
}

// a[3] != 0.
inline int CubicRoots(const double* a, double* r) {
  const double inv = 1.0 / a[3];
  const double b = a[2] * inv, c = a[1] * inv, d = a[0] * inv;
  const double b3 = b * kThird;
  const double p = c - b * b3;
  const double q = d - b3 * (c - 2.0 * b3 * b3);
  const int n = DepressedCubicRoots(p, q, r);
  for (int i = 0; i < n; ++i) r[i] -= b3;
  return n;
}

// Largest real root of m^3 + b m^2 + c m + d.
inline double LargestCubicRoot(double b, double c, double d) {
  const double b3 = b * kThird;
  const double p = c - b * b3;
  const double q = d - b3 * (c - 2.0 * b3 * b3);
  double y[3];
  const int n = DepressedCubicRoots(p, q, y);
  double m = y[0];
  for (int i = 1; i < n; ++i) m = Max(m, y[i]);
  return m - b3;
}

// a[4] != 0. Ferrari: depress to y^4 + P y^2 + Q y + R, then
// y^4 + P y^2 + Q y + R = (y^2 + m)^2 - (sigma y - h)^2 with m the largest root of the resolvent
// 8 m^3 - 4 P m^2 - 8 R m + 4 P R - Q^2 = 0, sigma^2 = 2m - P, h^2 = m^2 - R, 2 sigma h = Q.
inline int QuarticRoots(const double* a, double* r) {
  const double inv = 1.0 / a[4];
  const double b = a[3] * inv, c = a[2] * inv, d = a[1] * inv, e = a[0] * inv;
  const double s = 0.25 * b, ss = s * s;
  const double P = c - 6.0 * ss;
  const double Q = d + s * (8.0 * ss - 2.0 * c);
  const double R = e + s * (s * (c - 3.0 * ss) - d);
  const double m = LargestCubicRoot(-0.5 * P, -R, 0.5 * P * R - 0.125 * Q * Q);
  const double E = 2.0 * m - P;  // sigma^2
  const double F = m * m - R;    // h^2
  double sigma = 0.0, h;
  if (E <= 0.0) {
    h = std::copysign(std::sqrt(Max(F, 0.0)), Q);
  } else {
    sigma = std::sqrt(E);
    // h from Q / (2 sigma) or from sqrt(F), whichever has the smaller relative rounding error:
    // (|m| + |P|) / E against (m^2 + |R|) / F.
    if (F <= 0.0 || (std::fabs(m) + std::fabs(P)) * F <= (m * m + std::fabs(R)) * E) {
      h = Q / (2.0 * sigma);
    } else {
      h = std::copysign(std::sqrt(F), Q);
    }
  }
  int n = MonicQuadraticRoots(sigma, m - h, r);
  n += MonicQuadraticRoots(-sigma, m + h, r + n);
  for (int i = 0; i < n; ++i) r[i] -= s;
  return n;
}

// All real roots of the closed form of a[0..n], after dropping negligible leading coefficients
// (a relative test: the polynomial is scaled so that |u| <= 1 on the interval). Sorted, finite.
int ClosedFormRoots(const double* a, int n, double* r) {
  while (n > 0) {
    double rest = 0.0;
    for (int k = 0; k < n; ++k) rest = Max(rest, std::fabs(a[k]));
    if (std::fabs(a[n]) > kDropTolerance * rest &&
        (n < 3 || std::fabs(a[n]) > kShiftDropTolerance * std::fabs(a[n - 1]))) {
      break;
    }
    --n;
  }
  int count = 0;
  switch (n) {
    case 1:
      r[0] = -a[0] / a[1];
      count = 1;
      break;
    case 2:
      count = QuadraticRoots(a[2], a[1], a[0], kSeedDiscriminantTolerance, r);
      break;
    case 3:
      count = CubicRoots(a, r);
      break;
    case 4:
      count = QuarticRoots(a, r);
      break;
    default:
      break;
  }
  int kept = 0;
  for (int i = 0; i < count; ++i) {
    if (std::isfinite(r[i])) r[kept++] = r[i];
  }
  SortAscending(r, kept);
  return kept;
}

// ---- sections ----

// The point that halves the bracket [left, right] (left < right, in the scaled frame: |x| <= 1):
// 0 when the bracket straddles it; the midpoint when the ends are of one sign and within a factor
// 2^10 (then as before); else the midpoint of the two ends' bit patterns (for ends of one sign
// these order as the values do: this halves the doubles in between, near the geometric mean
// unless an end is 0). Bisection alone then reaches adjacent doubles within 1 + 8 + 63 steps
// from any bracket (8 to bring the ends within 2^10, 63 to halve down to one ulp), where halving
// the length took ~150 to pin down a root 1e-30 of the bracket's width from an end or from 0 (a
// cubic's roots of size 1 on an interval of size 1e30).
inline double BisectionPoint(double left, double right) {
  if (left < 0.0 && right > 0.0) return 0.0;
  const double a = std::fabs(left), b = std::fabs(right);
  if (Min(a, b) >= 0x1p-10 * Max(a, b)) return 0.5 * (left + right);
  const uint64_t bits_a = Bits(a), bits_b = Bits(b);
  const uint64_t mid = (bits_a >> 1) + (bits_b >> 1) + (bits_a & bits_b & 1);
  double x;
  std::memcpy(&x, &mid, sizeof x);
  return right <= 0.0 ? -x : x;
}

// The root of p in [xa, xb], where p is monotone and fa, fb have strictly opposite signs.
// Newton from `x` (a closed-form root, or NaN for none), kept inside the shrinking bracket and
// replaced by bisection when it leaves it or stalls (kNewtonShrink, kNewtonIterations); returns
// the first point zero to rounding, else the evaluated point of smallest |p| (a Newton step is
// kept only if it improved |p|). With trust_step the last (tiny) Newton step is
// taken without evaluating it: used for critical points, where accuracy beyond the step is moot.
template <int N>
double RootInSection(const double* a, double xa, double fa, double sa, bool crit_a, double xb,
                     double fb, double sb, bool crit_b, double x, double step_tolerance,
                     bool trust_step) {
  double best_x = xa, best_f = std::fabs(fa), best_s = sa;
  if (std::fabs(fb) < best_f) {
    best_x = xb;
    best_f = std::fabs(fb);
    best_s = sb;
  }
  if (!(x > xa && x < xb)) {
    // No usable closed-form root: interpolate from the end with the smaller |p|. Next to a
    // critical point p grows quadratically, so interpolate in sqrt there.
    const bool from_a = std::fabs(fa) <= std::fabs(fb);
    const double xc = from_a ? xa : xb, fc = from_a ? fa : fb;
    const double xo = from_a ? xb : xa, fo = from_a ? fb : fa;
    double t = fc / (fc - fo);  // in (0, 1)
    if (from_a ? crit_a : crit_b) t = std::sqrt(t);
    x = xc + (xo - xc) * t;
    if (!(x > xa && x < xb)) x = 0.5 * (xa + xb);
  }
  double xneg = fa < 0.0 ? xa : xb;  // p(xneg) < 0 < p(xpos) throughout
  double xpos = fa < 0.0 ? xb : xa;
  double last_step = xb - xa;
  for (int it = 0; it < kMaxIterations; ++it) {
    const Value v = Evaluate<N>(a, x);
    const double af = std::fabs(v.f);
    if (af < best_f) {
      best_f = af;
      best_x = x;
      best_s = v.s;
    }
    // Zero to rounding: this is the root (an end of the bracket may have a smaller |p| only
    // because its own scale is smaller).
    if (af <= kResidualStop * v.s) return x;
    if (v.f < 0.0) {
      xneg = x;
    } else {
      xpos = x;
    }
    const double left = Min(xneg, xpos), right = Max(xneg, xpos);
    double next = x - v.f / v.df;
    double step = std::fabs(next - x);
    const bool newton = it < kNewtonIterations && next > left && next < right &&
                        step <= kNewtonShrink * last_step;  // NaN: false
    if (newton) {
      if (step <= step_tolerance * std::fabs(x)) {
        if (trust_step) return next;
        break;
      }
    } else {
      // Newton points out of the bracket. If the best point is already zero to rounding, the
      // crossing is lost in p's noise there (typically a root at a section end whose value came
      // out 1e-17 with the "wrong" sign): bisecting on further would only chase noise.
      if (best_f <= kZeroTolerance * best_s) break;
      next = BisectionPoint(left, right);
      if (!(next > left && next < right)) break;  // bracket down to adjacent doubles
      step = right - left;
    }
    last_step = step;
    x = next;
  }
  return best_x;
}

// p(mid + r v) = sum e[k] v^k: p in the interval's own frame, |v| <= 1 exactly on [lo, hi].
// The closed forms are applied here rather than to the global coefficients: the degree drop then
// judges the leading terms on the section's own scale (a short enough section is a quadratic or
// cubic to within kDropTolerance, much cheaper than Ferrari), and the depressing shifts are
// relative to the section's centre, so they cancel less.
template <int N>
struct LocalFrame {
  double mid = 0.0, r = 0.0;
  double e[N + 1] = {};
  double scale = 0.0;  // S(|mid| + r): bounds sum_k |e_k| and the rounding scale on the interval
};

// Closed-form roots (in u) of the local polynomial, sorted.
template <int N>
int LocalSeeds(const LocalFrame<N>& frame, double* t) {
  const int n = ClosedFormRoots(frame.e, N, t);
  for (int i = 0; i < n; ++i) t[i] = frame.mid + frame.r * t[i];
  return n;
}

// Roots of p = a[0..N] on [lo, hi] given sorted points `crit` between which p has at most one
// root, and changes sign across it (the sign changes of p', or separating points): one root per
// section with a strict sign change, plus every section end where p is zero to rounding unless an
// adjacent section already has its root. Sorted ascending; at most (number of section ends).
// Closed-form seeds come from `seeds_in`, or are computed from `frame` when first needed.
template <int N>
int SolveOnSections(const double* a, double lo, double hi, const double* crit, int ncrit,
                    bool crit_are_critical, const LocalFrame<N>& frame, const double* seeds_in,
                    int nseeds_in, double step_tolerance, bool trust_step, double* out) {
  double x[kBuffer], f[kBuffer], scale[kBuffer];
  bool zero[kBuffer], is_crit[kBuffer], change[kBuffer];
  int m = 0;
  x[0] = lo;
  is_crit[0] = false;
  for (int i = 0; i < ncrit && m < kBuffer - 2; ++i) {
    if (crit[i] > x[m] && crit[i] < hi) {
      x[++m] = crit[i];
      is_crit[m] = crit_are_critical;
    }
  }
  if (hi > lo) {
    x[++m] = hi;
    is_crit[m] = false;
  }
  for (int i = 0; i <= m; ++i) {
    const Value v = Evaluate<N>(a, x[i]);
    f[i] = v.f;
    scale[i] = v.s;
    zero[i] = std::fabs(v.f) <= kZeroTolerance * v.s;
  }
  int sections[kBuffer];
  int nsections = 0;
  change[m] = false;
  for (int i = 0; i < m; ++i) {
    change[i] = (f[i] < 0.0 && f[i + 1] > 0.0) || (f[i] > 0.0 && f[i + 1] < 0.0);
    if (change[i]) sections[nsections++] = i;
  }

  double root[kBuffer];
  if (nsections > 0) {
    double seeds[4];
    int nseeds = nseeds_in;
    if (seeds_in == nullptr) {
      nseeds = LocalSeeds<N>(frame, seeds);
    } else {
      for (int k = 0; k < nseeds; ++k) seeds[k] = seeds_in[k];
    }
    // One closed-form root per section, if one lies inside it.
    double x0[kBuffer], x1[kBuffer];
    bool has_seed[kBuffer], pending[kBuffer], second[kBuffer];
    for (int s = 0, j = 0; s < nsections; ++s) {
      const int i = sections[s];
      while (j < nseeds && !(seeds[j] > x[i])) ++j;
      has_seed[s] = j < nseeds && seeds[j] < x[i + 1];
      x0[s] = has_seed[s] ? seeds[j++] : 0.5 * (x[i] + x[i + 1]);
      x1[s] = x0[s];
      pending[s] = true;
      second[s] = false;
    }
    // The polishing Newton steps of all sections in lockstep: they are independent, so the
    // evaluations overlap instead of queueing behind each other's divisions. Whatever is not
    // settled after two steps (or had no seed) goes to the safeguarded loop.
    Value v0[kBuffer], v1[kBuffer];
    for (int s = 0; s < nsections; ++s) {
      v0[s] = has_seed[s] ? Evaluate<N>(a, x0[s]) : Value{0.0, 0.0, 0.0};
      v1[s] = v0[s];
    }
    for (int s = 0; s < nsections; ++s) {
      if (!has_seed[s]) continue;
      const int i = sections[s];
      if (std::fabs(v0[s].f) <= kResidualStop * v0[s].s) {
        root[s] = x0[s];
        pending[s] = false;
        continue;
      }
      x1[s] = x0[s] - v0[s].f / v0[s].df;
      // Still inside the part of the section that brackets the root?
      const bool towards_hi = (v0[s].f < 0.0) == (f[i] < 0.0);
      const double left = towards_hi ? x0[s] : x[i], right = towards_hi ? x[i + 1] : x0[s];
      if (!(x1[s] > left && x1[s] < right)) continue;
      if (trust_step && std::fabs(x1[s] - x0[s]) <= step_tolerance * std::fabs(x0[s])) {
        root[s] = x1[s];  // converged: the error left is ~ the square of that step
        pending[s] = false;
        continue;
      }
      second[s] = true;
    }
    for (int s = 0; s < nsections; ++s) {
      if (second[s]) v1[s] = Evaluate<N>(a, x1[s]);
    }
    for (int s = 0; s < nsections; ++s) {
      if (!pending[s]) continue;
      const int i = sections[s];
      double start = x0[s];
      if (second[s]) {
        const bool better = std::fabs(v1[s].f) < std::fabs(v0[s].f);  // keep only an improvement
        if (better) start = x1[s];
        if (std::fabs(v1[s].f) <= kResidualStop * v1[s].s) {
          root[s] = start;
          continue;
        }
        if (trust_step && better) {
          const double x2 = x1[s] - v1[s].f / v1[s].df;
          if (std::fabs(x2 - x1[s]) <= step_tolerance * std::fabs(x1[s]) && x2 > x[i] &&
              x2 < x[i + 1]) {
            root[s] = x2;
            continue;
          }
        }
      }
      root[s] = RootInSection<N>(a, x[i], f[i], scale[i], is_crit[i], x[i + 1], f[i + 1],
                                 scale[i + 1], is_crit[i + 1],
                                 has_seed[s] ? start : std::numeric_limits<double>::quiet_NaN(),
                                 step_tolerance, trust_step);
    }
  }

  int count = 0;
  for (int i = 0, s = 0; i <= m; ++i) {
    const bool left = i > 0 && change[i - 1];
    const bool right = i < m && change[i];
    if (zero[i] && !left && !right) out[count++] = x[i];
    if (right) out[count++] = root[s++];
  }
  return count;
}

// Real roots of A u^2 + B u + C (A != 0), counting a discriminant within rounding of 0 as a
// double root: boundaries for the sections of a cubic, where an extra one is harmless.
inline int BoundaryQuadraticRoots(double A, double B, double C, double* r) {
  const int n = QuadraticRoots(A, B, C, kBoundaryDiscriminantTolerance, r);
  SortAscending(r, n);
  return n;
}

// Certificates from the local frame (the Taylor expansion at the midpoint, |v| <= 1 covering
// [lo, hi]): if |e_0| > sum_{k>=1} |e_k|, p has no root there; if |e_1| > sum_{k>=2} k |e_k|, p'
// has none, so p is monotone; likewise 2 |e_2| against the rest for p''. Each test keeps a margin
// of kCertificateMargin * r^j S^(j)(|mid| + r) (S as in Value, j = derivative order), several
// times the rounding error of the e_k and of the sums, so a certificate is never wrong; and the
// margin is above kZeroTolerance, so "no root" never hides a point the sections would report.
// On the short sections of a collision checker these usually settle the question before any
// derivative or closed form is computed.
constexpr double kCertificateMargin = 128 * kUnitRoundoff;

struct Certificates {
  bool no_root;
  bool monotone;             // p' != 0 on [lo, hi]
  bool monotone_derivative;  // p'' != 0 on [lo, hi]
};

template <int N>
Certificates MakeLocalFrame(const double* a, double lo, double hi, LocalFrame<N>* frame) {
  const double mid = 0.5 * (lo + hi);
  const double r = Max(hi - mid, mid - lo) * (1.0 + 4.0 * kUnitRoundoff);
  double d[N + 1];
  for (int k = 0; k <= N; ++k) d[k] = a[k];
  for (int i = 0; i < N; ++i) {  // Taylor shift by repeated synthetic division
    for (int k = N - 1; k >= i; --k) d[k] += mid * d[k + 1];
  }
  frame->mid = mid;
  frame->r = r;
  double rk = 1.0;
  for (int k = 0; k <= N; ++k) {
    frame->e[k] = d[k] * rk;
    rk *= r;
  }
  // S(R), S'(R), S''(R) for R = |mid| + r: bounds of the rounding scales on the interval.
  const double far = std::fabs(mid) + r;
  double s0 = std::fabs(a[N]), s1 = 0.0, s2 = 0.0;
  for (int k = N - 1; k >= 0; --k) {
    s2 = s2 * far + 2.0 * s1;
    s1 = s1 * far + s0;
    s0 = s0 * far + std::fabs(a[k]);
  }
  double b0 = 0.0, b1 = 0.0, b2 = 0.0;
  for (int k = 1; k <= N; ++k) {
    const double ek = std::fabs(frame->e[k]);
    b0 += ek;
    if (k >= 2) b1 += k * ek;
    if (k >= 3) b2 += k * (k - 1) * ek;
  }
  frame->scale = s0;
  Certificates c;
  c.no_root = std::fabs(frame->e[0]) - b0 > kCertificateMargin * s0;
  c.monotone = N == 1 || std::fabs(frame->e[1]) - b1 > kCertificateMargin * s1 * r;
  c.monotone_derivative =
      N <= 2 || 2.0 * std::fabs(frame->e[2]) - b2 > kCertificateMargin * s2 * r * r;
  return c;
}

// ---- Bernstein isolation (the common case, before any derivative or closed form) ----
//
// p on the local frame's interval [mid - r, mid + r] in the Bernstein basis of degree N,
// p = sum_i b_i C(N, i) w^i (1 - w)^(N - i), w = (v + 1) / 2. Descartes' rule of signs holds in
// that basis: the number of roots in the open interval, counted with multiplicity, is at most the
// number V of sign changes of b_0..b_N and has V's parity. With every |b_i| above a margin M
// (several times their rounding error), V = 0 means no root and V = 1 exactly one simple root,
// which bracketed Newton (RootInSection, the general way's polishing) finds; V >= 2 halves the
// interval (de Casteljau) and asks again, up to kIsolationDepth times. Anything less clear
// returns -1 and the caller solves the interval the general way (the derivative's roots as
// section ends, closed-form seeds): a coefficient within M inside the sequence, an end value not
// clearly signed, V >= 2 at the depth limit.
//
// Why the answers are the general way's. The margin means p - c has p's sign pattern for every
// |c| < M, so there is no point where 0 < |p| < M without a crossing (p - p(t*) would have a
// double root there, beyond V's count): no near-double root the general way would report, and
// M = kCertificateMargin * S(|mid| + r) is above its zero tolerance, so no end point either. The
// V = 1 root is polished by the same Newton code to the same residual test: the two differ only
// inside the root's pseudo-zero region (on the checkers' recorded calls, by < 3e-10 relative).
//
// End clusters. A trajectory that comes to rest at T makes its z-velocity (and the distance
// rates of Algorithm 1) vanish to second order there: the last one or two b_i are rounding noise
// about 0. Such a run of j coefficients within M is allowed at lo or hi when p is zero to rounding
// there, and the cluster is reported as one root, at that end. With the other coefficients of one
// sign and at least beta in magnitude, p = (their part, of that sign and >= beta 2^-N w^j near
// the end) + (the run's part, below M), so p can take the other sign only (a) within
// (2^N M / beta)^(1/j) of the end, in the piece's w, which must be within kClusterWidth of
// [lo, hi]'s width, and (b) by less than M. Those are the dips the header's contract allows to go
// unreported; the general way resolves them down to its zero tolerance (32 u s), and it reports a
// double root there once or, when p dips across zero inside the cluster, twice ~1e-8 apart (54 of
// 37,649 recorded depth-check calls). If the other coefficients change sign, the piece is split
// until the cluster's piece has none: once (usually) at the point halfway between the control
// polygon's crossing and the cluster's end, when they change sign once. On the recorded calls,
// the clusters' reach (a) was 1e-12 to 1e-3 of the width, 1e-6 to 1e-5 for most.
constexpr int kIsolationDepth = 4;
// How far from its end (relative to [lo, hi]) an end cluster may reach; see "End clusters".
constexpr double kClusterWidth = 1e-4;

// Bernstein coefficients of v^k on [-1, 1] in degree N: the blossom of v^k at N - i copies of -1
// and i copies of +1, that is e_k(-1, ..., -1, 1, ..., 1) / C(N, k), each at most 1 in magnitude.
template <int N>
struct PowerToBernstein {
  double w[N + 1][N + 1] = {};  // w[i][k]
  constexpr PowerToBernstein() {
    double binom[N + 1][N + 1] = {};
    for (int n = 0; n <= N; ++n) {
      binom[n][0] = 1.0;
      for (int k = 1; k <= n; ++k) binom[n][k] = binom[n - 1][k - 1] + (k < n ? binom[n - 1][k] : 0.0);
    }
    for (int i = 0; i <= N; ++i) {
      for (int k = 0; k <= N; ++k) {
        double sum = 0.0;  // e_k over j picks of +1 among the i, k - j of -1 among the N - i
        for (int j = 0; j <= k && j <= i; ++j) {
          if (k - j > N - i) continue;
          const double term = binom[i][j] * binom[N - i][k - j];
          sum += (k - j) % 2 == 0 ? term : -term;
        }
        w[i][k] = sum / binom[N][k];
      }
    }
  }
};

// The roots of p on [lo, hi] in `out` (sorted), or -1 when the isolation is inconclusive.
template <int N>
int BernsteinIsolate(const double* a, double lo, double hi, const LocalFrame<N>& frame,
                     double* out) {
  static constexpr PowerToBernstein<N> kToBernstein{};
  const double margin = kCertificateMargin * frame.scale;
  struct Piece {
    double b[N + 1];
    double v0, v1;  // the piece's span in the frame's v
    int depth;
  };
  Piece stack[kIsolationDepth + 2];  // depth-first: one pending right half per level
  int top = 0;
  Piece& whole = stack[top++];
  for (int i = 0; i <= N; ++i) {
    double sum = 0.0;
    for (int k = 0; k <= N; ++k) sum += kToBernstein.w[i][k] * frame.e[k];
    whole.b[i] = sum;
  }
  whole.v0 = -1.0;
  whole.v1 = 1.0;
  whole.depth = 0;
  int count = 0;
  // The one root of a piece whose coefficients change sign once, between b_i and b_i+1; false if
  // its end values are not clearly signed and opposite.
  auto one_root = [&](const Piece& piece, int i) {
    // The piece's ends in t; the outer ones are lo and hi themselves (the frame's r is rounded
    // up), where p must be clearly signed and opposite.
    const double xa = piece.v0 == -1.0 ? lo : frame.mid + frame.r * piece.v0;
    const double xb = piece.v1 == 1.0 ? hi : frame.mid + frame.r * piece.v1;
    const Value va = Evaluate<N>(a, xa), vb = Evaluate<N>(a, xb);
    const bool opposite = (va.f < 0.0 && vb.f > 0.0) || (va.f > 0.0 && vb.f < 0.0);
    if (!opposite || !(std::fabs(va.f) > kZeroTolerance * va.s) ||
        !(std::fabs(vb.f) > kZeroTolerance * vb.s) || count >= 4) {
      return false;
    }
    // Newton starts where the control polygon crosses zero.
    const double w = (i + piece.b[i] / (piece.b[i] - piece.b[i + 1])) / N;
    const double seed = frame.mid + frame.r * (piece.v0 + (piece.v1 - piece.v0) * w);
    out[count++] = RootInSection<N>(a, xa, va.f, va.s, false, xb, vb.f, vb.s, false, seed,
                                    kRootStep, false);
    return true;
  };
  while (top > 0) {
    const Piece piece = stack[--top];
    const bool at_lo = piece.v0 == -1.0, at_hi = piece.v1 == 1.0;
    // The coefficients as bit masks (no data-dependent loops): those clear of the margin (NaN is
    // not), the negative ones. The clear ones must be b_first..b_last without a gap; the others,
    // if any, are runs at lo or hi (end clusters).
    unsigned clear_bits = 0, negative_bits = 0;
    for (int i = 0; i <= N; ++i) {
      clear_bits |= static_cast<unsigned>(std::fabs(piece.b[i]) > margin) << i;
      negative_bits |= static_cast<unsigned>(piece.b[i] < 0.0) << i;
    }
    if (clear_bits == 0) return -1;
    const int first = __builtin_ctz(clear_bits), last = 31 - __builtin_clz(clear_bits);
    if (clear_bits != (2u << last) - (1u << first) || (first > 0 && !at_lo) ||
        (last < N && !at_hi)) {
      return -1;
    }
    // Bit i: b_i and b_i+1 differ in sign, for first <= i < last.
    const unsigned change_bits =
        (negative_bits ^ (negative_bits >> 1)) & ((1u << last) - (1u << first));
    const bool cluster_lo = first > 0, cluster_hi = last < N;
    if (change_bits == 0) {  // no root, but the end clusters
      double smallest = std::fabs(piece.b[first]);  // the least clear coefficient
      for (int i = first + 1; i <= last; ++i) smallest = Min(smallest, std::fabs(piece.b[i]));
      for (int end = 0; end < 2; ++end) {
        if (!(end == 0 ? cluster_lo : cluster_hi)) continue;
        // p can vanish only within (2^N M / smallest)^(1 / run) of this end, in the piece's w;
        // that, times the piece's share of [lo, hi], must be within kClusterWidth: 2^N M /
        // smallest <= (kClusterWidth / share)^run.
        const int run = end == 0 ? first : N - last;
        const double ratio = kClusterWidth / (0.5 * (piece.v1 - piece.v0));
        double limit = ratio;
        for (int k = 1; k < run; ++k) limit *= ratio;
        if (!((1 << N) * margin <= limit * smallest)) return -1;
        const double x = end == 0 ? lo : hi;
        const Value v = Evaluate<N>(a, x);
        if (!(std::fabs(v.f) <= kZeroTolerance * v.s) || count >= 4) return -1;
        out[count++] = x;
      }
      continue;
    }
    if ((change_bits & (change_bits - 1)) == 0 && !cluster_lo && !cluster_hi) {
      if (!one_root(piece, __builtin_ctz(change_bits))) return -1;
      continue;
    }
    if (piece.depth >= kIsolationDepth) return -1;
    // de Casteljau at w = 1/2, or, for one sign change next to an end cluster (the common case
    // of a trajectory coming to rest: a simple root and the double root at its end), halfway
    // between the control polygon's crossing and the cluster's end, so that one split usually
    // gives a piece with the root alone and one with the cluster alone (any split point is
    // sound: every piece is judged on its own). The right piece is pushed first, so the left one
    // is taken first and the roots come out sorted.
    double split = 0.5;
    if ((change_bits & (change_bits - 1)) == 0 && cluster_lo != cluster_hi) {
      const int i = __builtin_ctz(change_bits);
      const double w = (i + piece.b[i] / (piece.b[i] - piece.b[i + 1])) / N;
      split = cluster_hi ? 0.5 * (1.0 + w) : 0.5 * w;
    }
    Piece left, right;
    double c[N + 1];
    for (int i = 0; i <= N; ++i) c[i] = piece.b[i];
    left.b[0] = c[0];
    right.b[N] = c[N];
    const double keep = 1.0 - split;
    for (int level = 1; level <= N; ++level) {
      for (int i = 0; i <= N - level; ++i) c[i] = keep * c[i] + split * c[i + 1];
      left.b[level] = c[0];
      right.b[N - level] = c[N - level];
    }
    const double vm = piece.v0 + (piece.v1 - piece.v0) * split;
    left.v0 = piece.v0;
    left.v1 = right.v0 = vm;
    right.v1 = piece.v1;
    left.depth = right.depth = piece.depth + 1;
    stack[top++] = right;
    stack[top++] = left;
  }
  return count;
}

template <int N>
int Solve(const double* a, double lo, double hi, double* out) {
  LocalFrame<N> frame;
  if (!(hi > lo)) {  // a single point: only its zero test
    return SolveOnSections<N>(a, lo, hi, nullptr, 0, false, frame, nullptr, 0, kRootStep, false,
                              out);
  }
  const Certificates cert = MakeLocalFrame<N>(a, lo, hi, &frame);
  if (cert.no_root) return 0;
  if (N >= 3) {  // the quadratic's closed form is as cheap
    const int isolated = BernsteinIsolate<N>(a, lo, hi, frame, out);
    if (isolated >= 0) return isolated;
  }
  if (cert.monotone) {
    return SolveOnSections<N>(a, lo, hi, nullptr, 0, false, frame, nullptr, 0, kRootStep, false,
                              out);
  }
  // N distinct real roots across each of which p's sign visibly alternates are all of p's roots,
  // one per bracket between the separating points z; the brackets then serve as sections and the
  // derivative is not needed. Worth trying when the closed form is needed anyway (p(lo) and
  // p(hi) differ in sign, so there is a root) or when all roots may be inside (a quartic then
  // has both inflection points inside); otherwise the closed form waits until a section shows a
  // sign change, since most sections without one have no root at all.
  double seeds[4];
  int nseeds = 0;
  bool have_seeds = false;
  double at_lo = 0.0, at_hi = 0.0;  // p(mid - r), p(mid + r)
  for (int k = N; k >= 0; --k) {
    at_lo = frame.e[k] - at_lo;
    at_hi = frame.e[k] + at_hi;
  }
  double dcrit[2];  // roots of p'' (quartic only): the boundaries for the sections of p'
  int nd = 0;
  if (N == 4 && !cert.monotone_derivative) {
    nd = BoundaryQuadraticRoots(12.0 * a[4], 6.0 * a[3], 2.0 * a[2], dcrit);
  }
  const bool inflections_inside = nd == 2 && dcrit[0] > lo && dcrit[1] < hi;
  if ((at_lo < 0.0 && at_hi > 0.0) || (at_lo > 0.0 && at_hi < 0.0) || inflections_inside) {
    nseeds = LocalSeeds<N>(frame, seeds);
    have_seeds = true;
  }
  if (nseeds == N) {
    double z[N + 1];
    z[0] = seeds[0] - Max(frame.r, std::fabs(seeds[0]));
    z[N] = seeds[N - 1] + Max(frame.r, std::fabs(seeds[N - 1]));
    for (int k = 1; k < N; ++k) z[k] = 0.5 * (seeds[k - 1] + seeds[k]);
    bool complete = true;
    double previous = 0.0;
    for (int k = 0; k <= N; ++k) {
      const Value v = Evaluate<N>(a, z[k]);
      // Signs beyond rounding only, strictly alternating.
      complete = complete && std::fabs(v.f) > kZeroTolerance * v.s && !(v.f * previous > 0.0);
      previous = v.f;
    }
    if (complete) {
      return SolveOnSections<N>(a, lo, hi, z + 1, N - 1, false, frame, seeds, nseeds, kRootStep,
                                false, out);
    }
  }
  double crit[kBuffer];
  int ncrit = 0;
  if (N == 2) {
    crit[0] = -a[1] / (2.0 * a[2]);
    ncrit = 1;
  } else if (N == 3) {
    ncrit = BoundaryQuadraticRoots(3.0 * a[3], 2.0 * a[2], a[1], crit);
  } else if (N == 4) {
    // Critical points: the sign changes of the cubic p', found the same way, with the roots of
    // the quadratic p'' (none if p'' has none on the interval) as its section boundaries.
    const double d[4] = {a[1], 2.0 * a[2], 3.0 * a[3], 4.0 * a[4]};
    LocalFrame<3> dframe;
    dframe.mid = frame.mid;
    dframe.r = frame.r;
    for (int k = 0; k < 4; ++k) dframe.e[k] = (k + 1) * frame.e[k + 1];  // p'(mid + r v) * r
    ncrit = SolveOnSections<3>(d, lo, hi, dcrit, nd, true, dframe, nullptr, 0, kCriticalPointStep,
                               true, crit);
  }
  return SolveOnSections<N>(a, lo, hi, crit, ncrit, true, frame, have_seeds ? seeds : nullptr,
                            nseeds, kRootStep, false, out);
}

}  // namespace

RealRoots RealRootsInInterval(const double* c, int degree, double lo, double hi) {
  RealRoots result;
  if (c == nullptr || degree < 0 || degree > 4) return result;
  if (!std::isfinite(lo) || !std::isfinite(hi) || !(lo <= hi)) return result;
  for (int k = 0; k <= degree; ++k) {
    if (!std::isfinite(c[k])) return result;
  }
  int n = degree;
  while (n > 0 && c[n] == 0.0) --n;
  if (n == 0) return result;  // a constant: no isolated roots (the zero polynomial included)

  int expo[5] = {0, 0, 0, 0, 0};  // floor(log2 |c_k|) of the nonzero coefficients
  for (int k = 0; k <= n; ++k) {
    if (c[k] != 0.0) expo[k] = FloorLog2(c[k]);
  }

  // Every complex root has |z| < B = 2^eb (Fujiwara's bound 2 max_k |c_{n-k} / c_n|^(1/k), with
  // a factor 2 to spare, in exponent arithmetic so that it cannot overflow). Clipping the interval
  // to [-B, B] loses no root and keeps a huge interval (a caller asking for "all" roots) from
  // scaling the small roots and the low-order terms into underflow. Only huge intervals need it.
  if (Max(std::fabs(lo), std::fabs(hi)) > 0x1p64) {
    int eb = -1000;  // stays so for p = c_n t^n, whose only root is 0
    for (int k = 1; k <= n; ++k) {
      if (c[n - k] == 0.0) continue;
      const int num = expo[n - k] + 1 - expo[n] + 4096;  // > log2 |c_{n-k} / c_n|, made positive
      int q = 0;                                          // ceil(num / k) - 4096 / k
      switch (k) {
        case 1: q = num - 4096; break;
        case 2: q = (num + 1) / 2 - 2048; break;
        case 3: q = (num + 2) / 3 - 1365; break;  // 4096 / 3 rounded down: q is still an upper bound
        default: q = (num + 3) / 4 - 1024; break;
      }
      if (q > eb) eb = q;
    }
    eb += 2;
    if (eb < 1000) {
      const double bound = Pow2(eb < -1000 ? -1000 : eb);
      lo = Max(lo, -bound);
      hi = Min(hi, bound);
      if (lo > hi) return result;
    }
  }

  // u = t / 2^e with 2^e >= max(|lo|, |hi|), and p scaled by a power of two so that its largest
  // term on |u| <= 1 is in [1, 2). Both scalings are exact.
  const double scale = Max(std::fabs(lo), std::fabs(hi));
  int e = 0;
  if (scale > 0.0) {
    e = FloorLog2(scale);
    if ((Bits(scale) & ((uint64_t{1} << 52) - 1)) != 0) ++e;
  }
  int top = std::numeric_limits<int>::min();
  for (int k = 0; k <= n; ++k) {
    if (c[k] != 0.0 && expo[k] + k * e > top) top = expo[k] + k * e;
  }
  double a[5] = {0, 0, 0, 0, 0};
  for (int k = 0; k <= n; ++k) a[k] = c[k] == 0.0 ? 0.0 : ScaleByPow2(c[k], k * e - top);
  const double ulo = ScaleByPow2(lo, -e), uhi = ScaleByPow2(hi, -e);

  double u[kBuffer];
  int count = 0;
  switch (n) {
    case 1:
      count = Solve<1>(a, ulo, uhi, u);
      break;
    case 2:
      count = Solve<2>(a, ulo, uhi, u);
      break;
    case 3:
      count = Solve<3>(a, ulo, uhi, u);
      break;
    default:
      count = Solve<4>(a, ulo, uhi, u);
      break;
  }

  // Back to t, clamped (only subnormal bounds can need it), merged.
  double t[kBuffer];
  int kept = 0;
  for (int i = 0; i < count; ++i) {
    double ti = ScaleByPow2(u[i], e);
    ti = Min(Max(ti, lo), hi);
    if (kept > 0 && ti - t[kept - 1] <= kMergeTolerance * Max(std::fabs(ti), std::fabs(t[kept - 1]))) {
      continue;
    }
    t[kept++] = ti;
  }
  // More than 4 only happens when p is zero to rounding all over the interval; drop the interior
  // point closest to its predecessor until 4 remain (the ends stay: callers need them).
  while (kept > 4) {
    int drop = 1;
    for (int i = 2; i < kept - 1; ++i) {
      if (t[i] - t[i - 1] < t[drop] - t[drop - 1]) drop = i;
    }
    for (int i = drop; i + 1 < kept; ++i) t[i] = t[i + 1];
    --kept;
  }
  result.count = kept;
  for (int i = 0; i < kept; ++i) result.t[i] = t[i];
  return result;
}

}  // namespace rapidplan
