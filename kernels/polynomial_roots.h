// Real roots of polynomials of degree <= 4 on a closed interval: Bernstein isolation first, then
// monotone sections seeded by the closed forms (polynomial_roots.cc).
//
// Convention (used by every function in this file): coefficients are in increasing degree order,
// p(t) = c[0] + c[1] t + c[2] t^2 + c[3] t^3 + c[4] t^4. Roots are returned sorted ascending, each
// root once (a double root is reported once), restricted to [lo, hi].
//
// Robustness contract:
//  - leading coefficients that vanish relative to the others drop the degree (a "quartic" with
//    c[4] = 1e-300 is solved as the cubic it is);
//  - repeated and near-repeated real roots are found (a double root whose discriminant rounds to a
//    small negative value is still reported);
//  - no NaN or inf ever escapes: acos / cbrt / sqrt arguments are clamped to their domains, and
//    non-finite input gives zero roots;
//  - every returned root is polished by Newton steps on p and lies in [lo, hi];
//  - no sign change of p is missed, except one kind of dip: at an end of [lo, hi] where p is zero
//    to rounding (a multiple root there, as at the end of a trajectory coming to rest), p may
//    take the other sign within 1e-4 of the interval's width from that end by less than
//    128 u S (u = 2^-53, S = sum |c_k| R^k over the interval, R its farthest point from 0)
//    without a root of its own: the cluster is reported as the one root at that end.
// The problem is solved in a frame scaled exactly so that the interval is within [-1, 1] and
// the largest term is in [1, 2); terms that fall below the double range there (2^-1074: e.g. a
// coefficient 1e-300 of the others times a root 1e-30 of the interval) are lost, so roots that
// only they separate (two roots 1e-194 apart at 0, a root at such a distance from 0 or from the
// interval's end) may come back as one point of their cluster.
// The identically-zero polynomial has no isolated roots; it returns 0 roots.
//
// Example: the critical points of d(t) = n . x(t) on [ts, tf] are the roots of the quartic
// d'(t) = n . v(t):
//   double c[5] = {c0, c1, c2, c3, c4};
//   RealRoots r = RealRootsInInterval(c, 4, ts, tf);
//   for (int i = 0; i < r.count; ++i) use(r.t[i]);
#pragma once

namespace rapidplan {

struct RealRoots {
  int count = 0;
  double t[4] = {0, 0, 0, 0};
};

// Real roots of c[0] + ... + c[degree] t^degree (degree in 0..4) lying in [lo, hi], lo <= hi.
RealRoots RealRootsInInterval(const double* c, int degree, double lo, double hi);

// Evaluates c[0] + ... + c[degree] t^degree by Horner's rule.
inline double EvaluatePolynomial(const double* c, int degree, double t) {
  double value = c[degree];
  for (int i = degree - 1; i >= 0; --i) value = value * t + c[i];
  return value;
}

}  // namespace rapidplan
