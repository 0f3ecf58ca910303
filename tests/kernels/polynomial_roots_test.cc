// Tests for RealRootsInInterval (kernels/polynomial_roots.h).
//
// References: every real eigenvalue of the (balanced) companion matrix, refined by Newton in long
// double, and, for polynomials built from their roots, the roots they were built from. A
// reference root is "required" when the given polynomial vanishes there to rounding; a returned
// root "matches" it when it is within a few ulps of it or joined to it by points where p is still
// zero to 1e-12 relative (so a multiple root, whose position is only defined to eps^(1/m), is
// matched by anything in its pseudo-zero region and a simple root only by something very close).
#include "kernels/polynomial_roots.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

namespace rapidplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kU = 0x1p-53;  // unit roundoff

struct Poly {
  std::array<double, 5> c{};  // increasing degree
  int degree = 0;
};

long double EvalLong(const Poly& p, long double t) {
  long double v = p.c[p.degree];
  for (int i = p.degree - 1; i >= 0; --i) v = v * t + p.c[i];
  return v;
}

long double DerivLong(const Poly& p, long double t) {
  long double v = 0;
  for (int i = p.degree; i >= 1; --i) v = v * t + static_cast<long double>(i) * p.c[i];
  return v;
}

// sum |c_k| |t|^k: the natural scale of p(t).
long double AbsSumLong(const Poly& p, long double t) {
  long double v = std::fabs(static_cast<long double>(p.c[p.degree]));
  const long double at = std::fabs(t);
  for (int i = p.degree - 1; i >= 0; --i) v = v * at + std::fabs(static_cast<long double>(p.c[i]));
  return v;
}

double RelativeResidual(const Poly& p, double t) {
  const long double s = AbsSumLong(p, t);
  if (s == 0) return 0;
  return static_cast<double>(std::fabs(EvalLong(p, t)) / s);
}

// Coefficients of lead * prod (t - r_i) * prod ((t - re)^2 + im^2), in double.
Poly FromRoots(double lead, const std::vector<double>& real_roots,
               const std::vector<std::pair<double, double>>& complex_pairs = {}) {
  std::vector<double> c = {lead};
  auto multiply = [&c](const std::vector<double>& factor) {
    std::vector<double> out(c.size() + factor.size() - 1, 0.0);
    for (size_t i = 0; i < c.size(); ++i) {
      for (size_t j = 0; j < factor.size(); ++j) out[i + j] += c[i] * factor[j];
    }
    c = out;
  };
  for (double r : real_roots) multiply({-r, 1.0});
  for (auto [re, im] : complex_pairs) multiply({re * re + im * im, -2.0 * re, 1.0});
  Poly p;
  p.degree = static_cast<int>(c.size()) - 1;
  for (size_t i = 0; i < c.size(); ++i) p.c[i] = c[i];
  return p;
}

// Diagonal similarity by powers of two so that rows and columns have comparable norms
// (Parlett-Reinsch); without it the eigenvalues of companion matrices with coefficients of mixed
// magnitude are far less accurate than the roots we are checking.
void Balance(Eigen::MatrixXd& a) {
  const int n = static_cast<int>(a.rows());
  for (int sweep = 0; sweep < 100; ++sweep) {
    bool changed = false;
    for (int i = 0; i < n; ++i) {
      double col = 0, row = 0;
      for (int j = 0; j < n; ++j) {
        if (j == i) continue;
        col += std::fabs(a(j, i));
        row += std::fabs(a(i, j));
      }
      if (col == 0 || row == 0) continue;
      const double f = std::exp2(std::round(0.5 * std::log2(row / col)));
      if (col * f + row / f < 0.95 * (col + row)) {
        a.row(i) /= f;
        a.col(i) *= f;
        changed = true;
      }
    }
    if (!changed) break;
  }
}

// Real parts of the companion eigenvalues that are real or nearly so, refined by Newton on p in
// long double (keeping the iterate of smallest |p|).
std::vector<double> ReferenceRealRoots(const Poly& p) {
  int d = p.degree;
  while (d > 0 && p.c[d] == 0) --d;
  std::vector<double> roots;
  if (d == 0) return roots;
  Eigen::MatrixXd companion = Eigen::MatrixXd::Zero(d, d);
  for (int i = 1; i < d; ++i) companion(i, i - 1) = 1.0;
  for (int i = 0; i < d; ++i) companion(i, d - 1) = -p.c[i] / p.c[d];
  Balance(companion);
  Eigen::EigenSolver<Eigen::MatrixXd> solver(companion, false);
  if (solver.info() != Eigen::Success) return roots;
  for (int i = 0; i < d; ++i) {
    const std::complex<double> z = solver.eigenvalues()[i];
    if (!std::isfinite(z.real()) || std::fabs(z.imag()) > 1e-6 * std::max(1.0, std::fabs(z.real()))) {
      continue;
    }
    long double x = z.real(), best = x, best_f = std::fabs(EvalLong(p, x));
    for (int it = 0; it < 20 && best_f > 0; ++it) {
      const long double df = DerivLong(p, x);
      if (df == 0) break;
      x -= EvalLong(p, x) / df;
      const long double fx = std::fabs(EvalLong(p, x));
      if (!(fx < best_f)) break;
      best = x;
      best_f = fx;
    }
    roots.push_back(static_cast<double>(best));
  }
  return roots;
}

// A point where p vanishes to rounding: some root must be returned there.
bool Required(const Poly& p, double x) { return RelativeResidual(p, x) <= 4 * kU; }

// Is `reference` matched by root r (see the file comment)?
bool Matches(const Poly& p, double reference, double r) {
  if (std::fabs(r - reference) <= 4 * kU * std::max(std::fabs(reference), 1e-300)) return true;
  for (int j = 0; j <= 64; ++j) {
    const double x = reference + (r - reference) * (j / 64.0);
    if (RelativeResidual(p, x) > 1e-12) return false;
  }
  return true;
}

// Does some root of r match `reference`?
bool MatchedBy(const Poly& p, double reference, const RealRoots& r) {
  for (int i = 0; i < r.count; ++i) {
    if (Matches(p, reference, r.t[i])) return true;
  }
  return false;
}

// x moved onto a root of p by five Newton steps in long double: the reference for a root known
// of a nearby polynomial (p without its negligible leading term, say).
double RefinedOnto(const Poly& p, double x) {
  for (int it = 0; it < 5; ++it) {
    const long double df = DerivLong(p, x);
    if (df != 0) x = static_cast<double>(x - EvalLong(p, x) / df);
  }
  return x;
}

struct Stats {
  long solves = 0;
  long required = 0;        // reference roots that had to be matched
  long skipped = 0;         // reference roots in the interval that p does not vanish at
  long roots_returned = 0;
  double max_residual = 0;  // max |p(t)| / sum |c_k| |t|^k over returned roots
  double max_error = 0;     // max |r - reference| / max(1, |reference|) over matches
  void Print(const char* name) const {
    std::printf("[%s] solves %ld, reference roots required %ld (not required %ld), returned %ld, "
                "max relative residual %.3g, max root error %.3g\n",
                name, solves, required, skipped, roots_returned, max_residual, max_error);
  }
};

// The contract's invariants, for any input.
void ExpectWellFormed(const RealRoots& r, double lo, double hi) {
  ASSERT_GE(r.count, 0);
  ASSERT_LE(r.count, 4);
  for (int i = 0; i < r.count; ++i) {
    ASSERT_TRUE(std::isfinite(r.t[i]));
    ASSERT_GE(r.t[i], lo);
    ASSERT_LE(r.t[i], hi);
    if (i > 0) {
      ASSERT_GT(r.t[i] - r.t[i - 1], 1e-12 * std::max(std::fabs(r.t[i]), std::fabs(r.t[i - 1])))
          << "roots not sorted or not merged";
    }
  }
}

// Solves p on [lo, hi] and checks it against its eigenvalues and the `known` roots.
void CheckAgainstReferences(const Poly& p, double lo, double hi, const std::vector<double>& known,
                            Stats* stats, const Poly* reference_poly = nullptr) {
  const RealRoots r = RealRootsInInterval(p.c.data(), p.degree, lo, hi);
  ++stats->solves;
  stats->roots_returned += r.count;
  ExpectWellFormed(r, lo, hi);
  for (int i = 0; i < r.count; ++i) {
    const double res = RelativeResidual(p, r.t[i]);
    stats->max_residual = std::max(stats->max_residual, res);
    EXPECT_LE(res, 1e-13) << "t = " << r.t[i];
  }
  std::vector<double> refs = ReferenceRealRoots(reference_poly ? *reference_poly : p);
  refs.insert(refs.end(), known.begin(), known.end());
  const double margin = 1e-7 * std::max({1.0, std::fabs(lo), std::fabs(hi)});
  for (double x : refs) {
    if (!(x >= lo + margin && x <= hi - margin)) continue;
    if (!Required(p, x)) {
      ++stats->skipped;
      continue;
    }
    ++stats->required;
    bool matched = false;
    double error = kInf;  // to the nearest matching root
    for (int i = 0; i < r.count; ++i) {
      if (Matches(p, x, r.t[i])) {
        matched = true;
        error = std::min(error, std::fabs(r.t[i] - x) / std::max(1.0, std::fabs(x)));
      }
    }
    if (matched) stats->max_error = std::max(stats->max_error, error);
    EXPECT_TRUE(matched) << "missed root " << x << " of degree " << p.degree << " polynomial {"
                         << p.c[0] << ", " << p.c[1] << ", " << p.c[2] << ", " << p.c[3] << ", "
                         << p.c[4] << "} on [" << lo << ", " << hi << "], " << r.count
                         << " returned";
    if (!matched) return;  // one report per polynomial is enough
  }
}

class Rng {
 public:
  explicit Rng(uint64_t seed) : gen_(seed) {}
  double Uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(gen_); }
  double LogUniform(double a, double b) { return std::exp(Uniform(std::log(a), std::log(b))); }
  double Sign() { return Int(0, 1) ? 1.0 : -1.0; }
  int Int(int a, int b) { return std::uniform_int_distribution<int>(a, b)(gen_); }
  // A multiple of 1/64 in [-2, 2]: few bits, so products of such roots are exact in double.
  double Dyadic() { return Int(-128, 128) / 64.0; }

 private:
  std::mt19937_64 gen_;
};

// ---- 1. random polynomials against companion-matrix eigenvalues ----

TEST(PolynomialRootsTest, RandomCoefficientsOfMixedMagnitude) {
  Rng rng(1);
  Stats stats;
  for (int n = 0; n < 40000; ++n) {
    Poly p;
    p.degree = 1 + n % 4;
    for (int k = 0; k <= p.degree; ++k) p.c[k] = rng.Sign() * rng.LogUniform(1e-6, 1e6);
    double lo = rng.Uniform(-10, 10);
    double hi = lo + rng.LogUniform(1e-3, 20);
    // Half of the intervals are put around a real root, wherever it is.
    const std::vector<double> real = ReferenceRealRoots(p);
    if (n % 2 && !real.empty()) {
      const double x = real[rng.Int(0, static_cast<int>(real.size()) - 1)];
      const double w = rng.LogUniform(1e-3, 1) * std::max(1.0, std::fabs(x));
      lo = x - rng.Uniform(0, 1) * w;
      hi = lo + w;
    }
    CheckAgainstReferences(p, lo, hi, {}, &stats);
  }
  stats.Print("mixed magnitude");
  EXPECT_GT(stats.required, 15000);
}

TEST(PolynomialRootsTest, PolynomialsBuiltFromRealAndComplexRoots) {
  Rng rng(2);
  Stats stats;
  for (int n = 0; n < 30000; ++n) {
    const int degree = 1 + n % 4;
    const int pairs = rng.Int(0, degree / 2);
    std::vector<double> roots;
    std::vector<std::pair<double, double>> complex_pairs;
    for (int i = 0; i < degree - 2 * pairs; ++i) roots.push_back(rng.Uniform(-3, 3));
    for (int i = 0; i < pairs; ++i) {
      complex_pairs.push_back({rng.Uniform(-3, 3), rng.LogUniform(1e-3, 3)});
    }
    const Poly p = FromRoots(rng.Sign() * rng.LogUniform(1e-3, 1e3), roots, complex_pairs);
    double lo = -3.5, hi = 3.5;
    if (n % 2) {
      lo = rng.Uniform(-3.5, 3.5);
      hi = lo + rng.LogUniform(1e-2, 7);
    }
    CheckAgainstReferences(p, lo, hi, roots, &stats);
  }
  stats.Print("from roots");
  EXPECT_GT(stats.required, 30000);
}

TEST(PolynomialRootsTest, RepeatedAndNearlyRepeatedRoots) {
  Rng rng(3);
  Stats stats;
  for (int n = 0; n < 24000; ++n) {
    const double a = rng.Dyadic(), b = rng.Dyadic(), c = rng.Dyadic();
    const double lead = rng.Sign() * std::ldexp(1.0, rng.Int(-10, 10));
    const int pattern = n % 8;
    // (The patterns are built, not assigned: GCC 12 warns falsely on vector = {...} at -O3.)
    const std::vector<double> roots = [&]() -> std::vector<double> {
      switch (pattern) {
        case 0: return {a, a, b, c};                // double + two simple
        case 1: return {a, a, b, b};                // two doubles
        case 2: return {a, a, a, b};                // triple + simple
        case 3: return {a, a, a, a};                // quadruple
        case 4: return {a, a};                      // double + the complex pair below
        case 5: return {a, a, a};                   // cubic, triple root
        case 6: return {a, a + 1e-7, b, c};         // two roots 1e-7 apart
        default: return {a, a + 1e-7, a + 2e-7, b};  // three roots 1e-7 apart
      }
    }();
    std::vector<std::pair<double, double>> pairs;
    if (pattern == 4) pairs.push_back({b, 0.5});
    const Poly p = FromRoots(lead, roots, pairs);
    const double lo = n % 3 ? -2.5 : rng.Uniform(-2.5, 0);
    const double hi = n % 3 ? 2.5 : rng.Uniform(0, 2.5);
    CheckAgainstReferences(p, lo, hi, roots, &stats);
  }
  stats.Print("repeated roots");
  EXPECT_GT(stats.required, 40000);
}

TEST(PolynomialRootsTest, TinyLeadingCoefficients) {
  Rng rng(4);
  Stats stats;
  for (int n = 0; n < 10000; ++n) {
    const int degree = 2 + n % 3;
    std::vector<double> roots;
    for (int i = 0; i < degree - 1; ++i) roots.push_back(rng.Uniform(-3, 3));
    const Poly lower = FromRoots(rng.Sign() * rng.LogUniform(1e-3, 1e3), roots);
    Poly p = lower;
    p.degree = degree;
    double biggest = 0;
    for (int k = 0; k < degree; ++k) biggest = std::max(biggest, std::fabs(lower.c[k]));
    p.c[degree] = rng.Sign() * rng.LogUniform(1e-300, 1e-15) * biggest;
    // The full companion matrix is useless here (entries ~1/c[degree]); the lower-degree one's
    // eigenvalues, refined on the full polynomial, are the reference.
    std::vector<double> refs = ReferenceRealRoots(lower);
    for (double& x : refs) x = RefinedOnto(p, x);
    Poly constant;  // no eigenvalues: all references are in `refs`
    constant.degree = 0;
    constant.c[0] = 1;
    CheckAgainstReferences(p, -3.5, 3.5, refs, &stats, &constant);
  }
  stats.Print("tiny leading coefficient");
  EXPECT_GT(stats.required, 15000);
}

TEST(PolynomialRootsTest, RootsFarBelowTheIntervalsScaleAreFound) {
  // Roots of size ~1 on intervals up to 1e32 wide (kept by a negligible leading coefficient,
  // which makes the root bound too loose to clip them): in the interval's frame the roots sit
  // 1e-32 of its width from one end, or from 0. The case a review found (a cubic's roots -3.42,
  // 0 and 5.83 on [-1e30, 370]; -3.42 was reported as the critical point -1.90, where p = 5.36)
  // needed the bracketed Newton to bisect ~150 times; it now bisects in the doubles between the
  // ends. The second (one real root, 0.319, on [-2.9e28, 1.6e29]) came back as -6.0e9, where
  // p = 1.7e30: a bracket straddling 0 halved in length never got near the root; it now splits
  // at 0 first.
  const Poly found{{0, -0x1.32aceb0d92e9ap+2, -0x1.28fa782e6bf55p-1, 0x1.ebf6e8862c142p-3,
                    -0x1.18c406af76dc2p-901},
                   4};
  RealRoots r = RealRootsInInterval(found.c.data(), 4, -1e30, 370);
  ASSERT_EQ(r.count, 3);
  EXPECT_NEAR(r.t[0], -3.4192832448002473, 1e-14);
  EXPECT_EQ(r.t[1], 0);
  EXPECT_NEAR(r.t[2], 5.8339160490187583, 1e-14);
  const Poly straddling{{0x1.d9c4a84bcb784p+1, -0x1.0efb45b069da6p+4, 0x1.3337bbfa8e9f2p+4,
                         -0x1.f0622e073e828p+2, 0x1.8fa2c96c772e2p-111},
                        4};
  r = RealRootsInInterval(straddling.c.data(), 4, -0x1.2a57bd7a48117p+94, 0x1.4556c1958b8cfp+96);
  ASSERT_EQ(r.count, 1);
  EXPECT_NEAR(r.t[0], 0.31910923807249147, 1e-14);

  Rng rng(11);
  int required = 0;
  for (int n = 0; n < 20000; ++n) {
    const int degree = 3 + n % 2;
    // degree - 1 real roots, or one fewer pair and a complex pair (fewer critical points to cut
    // the interval at: one bracket from end to end, straddling 0).
    const bool pair = (n / 2) % 2 == 1;
    std::vector<double> roots;
    for (int i = 0; i < degree - 1 - (pair ? 2 : 0); ++i) roots.push_back(rng.Uniform(-6, 6));
    std::vector<std::pair<double, double>> pairs;
    if (pair) pairs.push_back({rng.Uniform(-6, 6), rng.LogUniform(0.1, 6)});
    const Poly lower = FromRoots(rng.Sign() * rng.LogUniform(1e-3, 1e3), roots, pairs);
    Poly p = lower;
    p.degree = degree;
    double biggest = 0;
    for (int k = 0; k < degree; ++k) biggest = std::max(biggest, std::fabs(lower.c[k]));
    p.c[degree] = rng.Sign() * rng.LogUniform(1e-300, 1e-30) * biggest;
    const double far = std::pow(10.0, rng.Uniform(3, 32));
    // Around 0 with ends of comparable size (not symmetric: the midpoint is not 0), or one end
    // near the roots.
    double lo = -far * rng.Uniform(0.1, 1), hi = far * rng.Uniform(0.1, 1);
    if (n % 3 == 1) hi = rng.Uniform(6.5, 1000);
    if (n % 3 == 2) lo = -rng.Uniform(6.5, 1000);
    const RealRoots got = RealRootsInInterval(p.c.data(), p.degree, lo, hi);
    ExpectWellFormed(got, lo, hi);
    for (double root : roots) {
      const double x = RefinedOnto(p, root);  // onto the full polynomial's root
      if (!Required(p, x)) continue;
      ++required;
      ASSERT_TRUE(MatchedBy(p, x, got)) << "missed root " << x << " of {" << p.c[0] << ", " << p.c[1] << ", "
                           << p.c[2] << ", " << p.c[3] << ", " << p.c[4] << "} on [" << lo << ", "
                           << hi << "], " << got.count << " returned";
    }
    for (int i = 0; i < got.count; ++i) EXPECT_LE(RelativeResidual(p, got.t[i]), 1e-13);
  }
  EXPECT_GT(required, 25000);
}

TEST(PolynomialRootsTest, NewtonStepsThatOnlyHalveStillReachTheRoot) {
  // Far from its roots, p ~ t^2 makes Newton halve the iterate at every step: each step half
  // the last, so a rule accepting steps that halve never bisected, and from 1e35 the 100 steps
  // ran out on the way down (the review's cases: t^2 - 2 + 1e-60 t^3 on [0, 1.6e35] returned
  // 0, where p = -2). And a converged root was then traded for a bracket end whose |p| was
  // smaller only because its scale was (the cubic below returned 0, where p = 3e-66 = p's
  // whole value there, for its root 3.04e18).
  const Poly halving{{-0x1p+1, 0, 0x1p+0, 0x1.9b604aaaca626p-200, 0}, 3};
  for (double hi : {0x1.3426172c74d82p+116, 0x1.8a6e32246c99cp+109, 0x1.431e0fae6d721p+96}) {
    const RealRoots r = RealRootsInInterval(halving.c.data(), 3, 0, hi);
    ASSERT_EQ(r.count, 1) << hi;
    EXPECT_NEAR(r.t[0], std::sqrt(2.0), 1e-15) << hi;
  }
  const Poly end_scale{{0x1.5b611ca910965p+191, 0x1.538d39a691462p+181, -0x1.01e8a454642c4p+120,
                        0x1.a094dd984af0ep-20, 0},
                       3};
  const RealRoots r = RealRootsInInterval(end_scale.c.data(), 3, -0x1.be3eb373673f2p+292,
                                          0x1.ee282be4a733bp+277);
  ASSERT_EQ(r.count, 3);
  EXPECT_NEAR(r.t[1] / 3.0357744781384146e18, 1, 1e-12);
  for (int i = 0; i < r.count; ++i) EXPECT_LE(RelativeResidual(end_scale, r.t[i]), 1e-13);

  // A quadratic's roots with negligible cubic and quartic terms, on intervals from near them to
  // up to 1e60 away.
  Rng rng(12);
  int required = 0;
  for (int n = 0; n < 20000; ++n) {
    std::vector<double> roots;
    std::vector<std::pair<double, double>> pairs;
    if (n % 4 != 0) {
      roots = {rng.Uniform(-6, 6), rng.Uniform(-6, 6)};
    } else {
      pairs.push_back({rng.Uniform(-6, 6), rng.LogUniform(0.01, 6)});
    }
    const Poly low = FromRoots(rng.Sign() * rng.LogUniform(1e-3, 1e3), roots, pairs);
    Poly p = low;
    p.degree = 3 + n % 2;
    const double big = std::max({std::fabs(low.c[0]), std::fabs(low.c[1]), std::fabs(low.c[2])});
    const double far = std::pow(10.0, rng.Uniform(3, 60));
    for (int k = 3; k <= p.degree; ++k) {
      p.c[k] = rng.Sign() * big * std::pow(far, -(k - 2.0)) * rng.LogUniform(1e-300, 1e-3);
    }
    double lo = 0, hi = far;
    if (n % 3 == 1) {
      lo = -far;
      hi = 0;
    }
    if (n % 3 == 2) lo = rng.Uniform(-1000, -6.5);
    if (lo > hi) std::swap(lo, hi);
    const RealRoots got = RealRootsInInterval(p.c.data(), p.degree, lo, hi);
    ExpectWellFormed(got, lo, hi);
    for (int i = 0; i < got.count; ++i) EXPECT_LE(RelativeResidual(p, got.t[i]), 1e-13);
    for (double root : roots) {
      const double x = RefinedOnto(p, root);  // onto the full polynomial's root
      if (!(x > lo && x < hi) || !Required(p, x)) continue;
      ++required;
      ASSERT_TRUE(MatchedBy(p, x, got)) << "missed root " << x << " on [" << lo << ", " << hi << "]";
    }
  }
  EXPECT_GT(required, 5000);
}

TEST(PolynomialRootsTest, WilkinsonLikeClusters) {
  Rng rng(5);
  Stats stats;
  for (int n = 0; n < 10000; ++n) {
    const double h = rng.LogUniform(1e-4, 1e-1);
    const double a = rng.Uniform(-2, 2);
    // Four equally spaced, like Wilkinson's, or a cluster of three and one other root.
    const double fourth = n % 2 ? a + 3 * h : rng.Uniform(-3, 3);
    const std::vector<double> roots = {a, a + h, a + 2 * h, fourth};
    const Poly p = FromRoots(rng.Sign() * rng.LogUniform(1e-2, 1e2), roots);
    CheckAgainstReferences(p, -3.5, 3.5, roots, &stats);
  }
  stats.Print("clusters");
  EXPECT_GT(stats.required, 30000);
}

// ---- 2. explicit edge cases ----

RealRoots Solve(std::array<double, 5> c, int degree, double lo, double hi) {
  const RealRoots r = RealRootsInInterval(c.data(), degree, lo, hi);
  if (std::isfinite(lo) && std::isfinite(hi) && lo <= hi) ExpectWellFormed(r, lo, hi);
  return r;
}

TEST(PolynomialRootsTest, ZeroAndConstantPolynomialsHaveNoRoots) {
  EXPECT_EQ(Solve({0, 0, 0, 0, 0}, 4, -1, 1).count, 0);
  EXPECT_EQ(Solve({0, 0, 0, 0, 0}, 0, -1, 1).count, 0);
  EXPECT_EQ(Solve({3, 0, 0, 0, 0}, 0, -1, 1).count, 0);
  EXPECT_EQ(Solve({-3, 0, 0, 0, 0}, 4, -1, 1).count, 0);
  EXPECT_EQ(Solve({1e-300, 0, 0, 0, 0}, 2, -1, 1).count, 0);
}

TEST(PolynomialRootsTest, Linear) {
  RealRoots r = Solve({-1, 2, 0, 0, 0}, 1, 0, 1);
  ASSERT_EQ(r.count, 1);
  EXPECT_EQ(r.t[0], 0.5);
  r = Solve({0.3, -3, 0, 0, 0}, 1, -10, 10);
  ASSERT_EQ(r.count, 1);
  EXPECT_NEAR(r.t[0], 0.1, 1e-16);
  EXPECT_EQ(Solve({-1, 2, 0, 0, 0}, 1, 0.6, 1).count, 0);
}

TEST(PolynomialRootsTest, ExactlyZeroLeadingCoefficientIsTheLowerDegree) {
  // (t - 1)(t - 2)(t - 3) declared as a quartic with c4 = 0.
  RealRoots r = Solve({-6, 11, -6, 1, 0}, 4, 0, 4);
  ASSERT_EQ(r.count, 3);
  EXPECT_NEAR(r.t[0], 1, 1e-15);
  EXPECT_NEAR(r.t[1], 2, 1e-15);
  EXPECT_NEAR(r.t[2], 3, 1e-15);
  // (t - 0.5)(t + 2) with c3 = c4 = 0.
  r = Solve({-1, 1.5, 1, 0, 0}, 4, -3, 3);
  ASSERT_EQ(r.count, 2);
  EXPECT_NEAR(r.t[0], -2, 1e-15);
  EXPECT_NEAR(r.t[1], 0.5, 1e-15);
}

TEST(PolynomialRootsTest, NegligibleLeadingCoefficientIsTheLowerDegree) {
  // (t - 1)(t - 2)(t - 3) + 1e-300 t^4: the cubic's roots; the quartic's fourth root is ~-1e300.
  RealRoots r = Solve({-6, 11, -6, 1, 1e-300}, 4, 0, 4);
  ASSERT_EQ(r.count, 3);
  EXPECT_NEAR(r.t[0], 1, 1e-15);
  EXPECT_NEAR(r.t[1], 2, 1e-15);
  EXPECT_NEAR(r.t[2], 3, 1e-15);
  r = Solve({-6, 11, -6, 1, -1e-17}, 4, 0, 4);
  ASSERT_EQ(r.count, 3);
  EXPECT_NEAR(r.t[2], 3, 1e-14);
}

TEST(PolynomialRootsTest, NonFiniteInputGivesNoRoots) {
  const double bad[] = {kNaN, kInf, -kInf};
  for (double x : bad) {
    for (int k = 0; k <= 4; ++k) {
      std::array<double, 5> c = {-1, 0, 1, 0, 0};  // roots -1, 1
      c[k] = x;
      EXPECT_EQ(Solve(c, 4, -2, 2).count, 0) << "c[" << k << "] = " << x;
    }
    EXPECT_EQ(Solve({-1, 0, 1, 0, 0}, 2, x, 2).count, 0);
    EXPECT_EQ(Solve({-1, 0, 1, 0, 0}, 2, -2, x).count, 0);
  }
  // A NaN in a coefficient beyond the declared degree is not read.
  EXPECT_EQ(Solve({-1, 0, 1, kNaN, kNaN}, 2, -2, 2).count, 2);
  EXPECT_EQ(Solve({-1, 0, 1, 0, 0}, 2, 2, -2).count, 0);  // lo > hi
}

TEST(PolynomialRootsTest, DegenerateInterval) {
  RealRoots r = Solve({-1, 0, 1, 0, 0}, 2, 1, 1);  // root exactly at lo == hi
  ASSERT_EQ(r.count, 1);
  EXPECT_EQ(r.t[0], 1);
  EXPECT_EQ(Solve({-1, 0, 1, 0, 0}, 2, 0.5, 0.5).count, 0);
}

TEST(PolynomialRootsTest, RootsAtTheEndsAreReturned) {
  // (t - 0.25)(t - 0.75)(t + 3)(t - 7) on [0.25, 0.75]: both ends are roots.
  Poly p = FromRoots(1, {0.25, 0.75, -3, 7});
  RealRoots r = Solve(p.c, 4, 0.25, 0.75);
  ASSERT_EQ(r.count, 2);
  EXPECT_EQ(r.t[0], 0.25);
  EXPECT_EQ(r.t[1], 0.75);
  // Ends that are roots only to rounding (coefficients not exact).
  p = FromRoots(1, {0.1, 0.7, -3, 7.3});
  r = Solve(p.c, 4, 0.1, 0.7);
  ASSERT_EQ(r.count, 2);
  EXPECT_NEAR(r.t[0], 0.1, 1e-14);
  EXPECT_NEAR(r.t[1], 0.7, 1e-14);
  // A double root at an end (no sign change) and a cubic with a root at 0 = lo.
  p = FromRoots(2, {0.5, 0.5, 3, -1});
  r = Solve(p.c, 4, 0.5, 2);
  ASSERT_EQ(r.count, 1);
  EXPECT_EQ(r.t[0], 0.5);
  r = Solve({0, -1, 0, 1, 0}, 3, 0, 0.5);
  ASSERT_EQ(r.count, 1);
  EXPECT_EQ(r.t[0], 0);
}

TEST(PolynomialRootsTest, RootsJustOutsideAreNotReturned) {
  const Poly p = FromRoots(1, {0.25 - 1e-6, 0.75 + 1e-6, -3, 7});
  EXPECT_EQ(Solve(p.c, 4, 0.25, 0.75).count, 0);
  const Poly q = FromRoots(-3, {-1e-9, 1 + 1e-9});
  EXPECT_EQ(Solve(q.c, 2, 0, 1).count, 0);
}

TEST(PolynomialRootsTest, MultipleRootsAreReportedOnce) {
  struct Case {
    std::vector<double> roots;
    double expect;
    double tolerance;
  };
  const Case cases[] = {
      {{0.3, 0.3}, 0.3, 1e-8},             // double (coefficients rounded)
      {{0.5, 0.5, 2, 3}, 0.5, 1e-12},      // exact double
      {{0.3, 0.3, 0.3}, 0.3, 1e-4},        // triple
      {{0.5, 0.5, 0.5, 0.5}, 0.5, 1e-12},  // exact quadruple
      {{0.3, 0.3, 0.3, 0.3}, 0.3, 1e-3},   // quadruple, coefficients rounded
  };
  for (const Case& c : cases) {
    const Poly p = FromRoots(1, c.roots);
    const RealRoots r = Solve(p.c, p.degree, 0, 1);
    ASSERT_EQ(r.count, 1) << "roots " << c.roots[0] << " x" << c.roots.size();
    EXPECT_NEAR(r.t[0], c.expect, c.tolerance);
  }
  // Two double roots.
  const Poly p = FromRoots(-1, {0.25, 0.25, 0.75, 0.75});
  const RealRoots r = Solve(p.c, 4, 0, 1);
  ASSERT_EQ(r.count, 2);
  EXPECT_EQ(r.t[0], 0.25);
  EXPECT_EQ(r.t[1], 0.75);
}

// Newton in long double from x: the root of the given (rounded) coefficients near x.
double LongDoubleRoot(const Poly& p, long double x) {
  for (int it = 0; it < 60; ++it) x -= EvalLong(p, x) / DerivLong(p, x);
  return static_cast<double>(x);
}

TEST(PolynomialRootsTest, MultipleRootsAtZero) {
  // t^2 (2 t^2 - 4.75 t + 2.8203125): double roots at 0 and 1.1875, and t^3 (t - 1). At 0 every
  // point but 0 itself has relative residual ~1 (S(t) ~ |p(t)| there), so 0 must come out
  // exactly, whether it is an interior point or an end of the interval.
  for (double lo : {-2.5, 0.0}) {
    RealRoots r = Solve({0, 0, 2.8203125, -4.75, 2}, 4, lo, 2.5);
    ASSERT_EQ(r.count, 2) << "lo = " << lo;
    EXPECT_EQ(r.t[0], 0);
    EXPECT_NEAR(r.t[1], 1.1875, 1e-7);
    r = Solve({0, 0, 0, -1, 1}, 4, lo, 2);
    ASSERT_EQ(r.count, 2) << "lo = " << lo;
    EXPECT_EQ(r.t[0], 0);
    EXPECT_NEAR(r.t[1], 1, 1e-15);
  }
}

// A trajectory that comes to rest at T makes the checkers' quartics (its z-velocity, the rates
// of its distances to planes) vanish to second order at T, with a crossing inside: the
// Bernstein isolation's end clusters. Whichever way a case is solved: the crossing is found
// once, as a zero of the rounded coefficients; the end has a root; every other root is in the
// double root's pseudo-zero region next to the end. Most cases must come out as exactly the two
// roots (the isolation's answer; the general way reports some clusters twice, ~1e-8 apart).
TEST(PolynomialRootsTest, ADoubleRootAtAnIntervalEndIsOneRoot) {
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> unit(0, 1);
  constexpr int kCases = 2000;
  int exactly_two = 0;
  for (int i = 0; i < kCases; ++i) {
    const double T = 0.5 + 3 * unit(rng), inside = T * (0.05 + 0.9 * unit(rng));
    const double outside = i % 2 ? -0.5 - 5 * unit(rng) : T + 0.5 + 5 * unit(rng);
    const bool at_lo = i % 4 >= 2;  // the cluster at lo instead: t -> T - t
    const double end = at_lo ? 0.0 : T;
    const double root = at_lo ? T - inside : inside, far = at_lo ? T - outside : outside;
    const Poly p = FromRoots(unit(rng) < 0.5 ? -0.3 : 2.0, {end, end, root, far});
    const RealRoots r = Solve(p.c, 4, 0, T);
    const double crossing = LongDoubleRoot(p, root);
    int near_crossing = 0, near_end = 0;
    for (int k = 0; k < r.count; ++k) {
      if (std::fabs(r.t[k] - crossing) <= 1e-9) {
        ++near_crossing;
        EXPECT_LE(RelativeResidual(p, r.t[k]), 64 * 0x1p-53) << "case " << i;  // zero to rounding
      } else {
        ++near_end;
        EXPECT_NEAR(r.t[k], end, 1e-6 * T) << "case " << i;
        EXPECT_LE(RelativeResidual(p, r.t[k]), 1e-12) << "case " << i;
      }
    }
    EXPECT_EQ(near_crossing, 1) << "case " << i << " T " << T << " root " << root;
    EXPECT_GE(near_end, 1) << "case " << i;
    exactly_two += r.count == 2;
  }
  std::printf("[ clusters ] %d of %d cases as exactly two roots\n", exactly_two, kCases);
  EXPECT_GE(exactly_two, kCases * 9 / 10);
}

TEST(PolynomialRootsTest, SmallRootsNextToAHugeOne) {
  // Roots ~-2.6e-4, ~2.6e-4 and ~6.9e-3 on the interval, and one near -3.3e6 that makes the
  // quartic's depressing shift huge: the closed form of the full quartic is useless here, the
  // sections must still find all three.
  const Poly p{{3.4701586037025259e-06, 0.00010002027008955229, -48.195398721636934,
                6976.6338693909738, 0.0021276734330959676},
               4};
  const RealRoots r = Solve(p.c, 4, -0.0064203034224057046, 0.091319089357764588);
  ASSERT_EQ(r.count, 3);
  const double expected[3] = {-2.62e-4, 2.75e-4, 6.90e-3};
  for (int i = 0; i < 3; ++i) {
    EXPECT_LE(RelativeResidual(p, r.t[i]), 1e-15);
    EXPECT_NEAR(r.t[i], LongDoubleRoot(p, expected[i]), 1e-17);
  }
}

TEST(PolynomialRootsTest, CloseRootsAreBothFound) {
  // Roots 0.5 and 0.5 + 1e-7. Rounding the coefficients moves them by ~5e-10 (condition number
  // ~S / |p'| ~ 2e7), so the reference is the pair of roots of the coefficients as given, and a
  // root is as good as double precision allows once its residual is below one rounding, which
  // here is anything within ~2e-9.
  const Poly p = FromRoots(1, {0.5, 0.5 + 1e-7, -1, 2});
  const double r0 = LongDoubleRoot(p, 0.5L), r1 = LongDoubleRoot(p, 0.5L + 1e-7L);
  ASSERT_GT(r1 - r0, 9e-8);
  const RealRoots r = Solve(p.c, 4, 0, 1);
  ASSERT_EQ(r.count, 2);
  EXPECT_NEAR(r.t[0], r0, 1e-9);
  EXPECT_NEAR(r.t[1], r1, 1e-9);
  EXPECT_LE(RelativeResidual(p, r.t[0]), kU);
  EXPECT_LE(RelativeResidual(p, r.t[1]), kU);
}

TEST(PolynomialRootsTest, ExtremeMagnitudesStayFinite) {
  // Huge and tiny coefficients and a huge interval: no overflow, roots still right.
  RealRoots r = Solve({-1e300, 0, 1e-300, 0, 0}, 2, -1e301, 1e301);  // t = +-1e300
  ASSERT_EQ(r.count, 2);
  EXPECT_NEAR(r.t[0] / 1e300, -1, 1e-14);
  EXPECT_NEAR(r.t[1] / 1e300, 1, 1e-14);
  // 1e300 t^4 - 1e-300 t + 1e-310 > 0 everywhere; its terms span ~1e600 at its critical point.
  r = Solve({1e-310, -1e-300, 0, 0, 1e300}, 4, -1e308, 1e308);
  EXPECT_EQ(r.count, 0);
  // 1e-300 t^4 + t - 1: roots near 1 and near -1e100.
  r = Solve({-1, 1, 0, 0, 1e-300}, 4, -1e308, 1e308);
  ASSERT_EQ(r.count, 2);
  EXPECT_NEAR(r.t[0] / -1e100, 1, 1e-14);
  EXPECT_NEAR(r.t[1], 1, 1e-15);
  // An "everything" interval does not push the roots of t^4 - 1 into underflow.
  r = Solve({-1, 0, 0, 0, 1}, 4, -std::numeric_limits<double>::max(),
            std::numeric_limits<double>::max());
  ASSERT_EQ(r.count, 2);
  EXPECT_EQ(r.t[0], -1);
  EXPECT_EQ(r.t[1], 1);
}

// ---- 3. sign changes are never missed ----

TEST(PolynomialRootsTest, EverySignChangeBetweenSamplesHasARoot) {
  Rng rng(6);
  long changes = 0;
  constexpr int kSamples = 2001;
  std::vector<double> value(kSamples), t(kSamples);
  for (int n = 0; n < 20000; ++n) {
    Poly p;
    if (n % 3 == 0) {
      p.degree = 4;
      for (int k = 0; k <= 4; ++k) p.c[k] = rng.Sign() * rng.LogUniform(1e-3, 1e3);
    } else if (n % 3 == 1) {
      std::vector<double> roots;
      for (int i = 0; i < 4; ++i) roots.push_back(rng.Uniform(-2, 2));
      p = FromRoots(rng.Sign() * rng.LogUniform(1e-2, 1e2), roots);
    } else {  // a cluster of three, like the worst cases for Ferrari
      const double a = rng.Uniform(-2, 2), h = rng.LogUniform(1e-5, 1e-2);
      p = FromRoots(rng.Sign(), {a, a + h, a + 2.5 * h, rng.Uniform(-2, 2)});
    }
    const double lo = rng.Uniform(-2.5, 1), hi = lo + rng.Uniform(0.01, 4);
    const RealRoots r = RealRootsInInterval(p.c.data(), 4, lo, hi);
    ExpectWellFormed(r, lo, hi);
    for (int i = 0; i < kSamples; ++i) {
      t[i] = lo + (hi - lo) * i / (kSamples - 1);
      value[i] = EvaluatePolynomial(p.c.data(), 4, t[i]);
    }
    // Only signs that rounding cannot have flipped count.
    auto reliable = [&](int i) { return RelativeResidual(p, t[i]) > 1e-13; };
    for (int i = 0; i + 1 < kSamples; ++i) {
      if (!((value[i] < 0 && value[i + 1] > 0) || (value[i] > 0 && value[i + 1] < 0))) continue;
      if (!reliable(i) || !reliable(i + 1)) continue;
      ++changes;
      const double slack = 1e-13 * std::max({1.0, std::fabs(lo), std::fabs(hi)});
      bool found = false;
      for (int k = 0; k < r.count; ++k) {
        found = found || (r.t[k] >= t[i] - slack && r.t[k] <= t[i + 1] + slack);
      }
      ASSERT_TRUE(found) << "sign change in [" << t[i] << ", " << t[i + 1] << "] missed, case " << n;
    }
  }
  std::printf("[sign changes] %ld sign changes between samples checked\n", changes);
  EXPECT_GT(changes, 20000);
}

}  // namespace
}  // namespace rapidplan
