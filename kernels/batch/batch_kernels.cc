// Highway dynamic dispatch: this file is compiled once per target by foreach_target.h. Compiled
// with -ffp-contract=off (kernels/CMakeLists.txt), so that the compiler fuses no multiply-add on
// its own: the coefficients, costs and section split times must be bitwise the scalar kernels'.
// Where a lane value only feeds a decision taken with the kSafety margins, an explicit
// hn::MulAdd is used (see ThrustAt).
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "kernels/batch/batch_kernels.cc"
#include "hwy/foreach_target.h"  // must come before highway.h
#include "hwy/highway.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include "kernels/batch/batch_kernels.h"
#include "kernels/bernstein.h"
#include "kernels/convex_obstacle.h"
#include "kernels/feasibility.h"

HWY_BEFORE_NAMESPACE();
namespace rapidplan {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using D = hn::ScalableTag<double>;
using V = hn::Vec<D>;
using M = hn::Mask<D>;

// Lane outcome codes, stored as doubles next to the lanes: kOpen is still to decide, kFallback
// goes to the scalar kernel. kNeither (a feasibility section's bound only): clearly neither
// passes nor breaks the limits, where kOpen is not clear either way.
constexpr double kOpen = 0, kGood = 1, kBad = 2, kUndecidedCode = 3, kFallback = 4, kNeither = 5;

// Relative safety margin of every lane decision: the lanes compute what the scalar kernel computes
// (in the same order, or with fused multiply-adds), and any rounding difference left is a few
// 1e-16 of the magnitudes of the terms, so a decision clear by 1e-12 of them (error bounds
// propagated below) is the decision the scalar kernel takes.
constexpr double kSafety = 1e-12;

HWY_INLINE V Sum3(V x, V y, V z) { return hn::Add(hn::Add(x, y), z); }

// ---------------------------------------------------------------- generation and cost

void GenerateBlockImpl(const VehicleState& initial, const EndBlock& ends, TrajectoryBlock* out) {
  const D d;
  const size_t N = hn::Lanes(d);
  out->count = ends.count;
  for (size_t i = 0; i < static_cast<size_t>(kBatchBlock); i += N) {
    const V T = hn::Load(d, ends.duration + i);
    hn::Store(T, d, out->duration + i);
    const V T2 = hn::Mul(T, T);
    const V T3 = hn::Mul(T2, T);
    const V T4 = hn::Mul(T3, T);
    const V T5 = hn::Mul(T4, T);
    for (int k = 0; k < 3; ++k) {
      const V p0 = hn::Set(d, initial.position[k]);
      const V v0 = hn::Set(d, initial.velocity[k]);
      const V a0 = hn::Set(d, initial.acceleration[k]);
      hn::Store(p0, d, out->p0[k] + i);
      hn::Store(v0, d, out->v0[k] + i);
      hn::Store(a0, d, out->a0[k] + i);
      // As MinJerkTrajectory / SolveAxis (kernels/min_jerk.cc), operation for operation.
      const V dp = hn::Sub(hn::Sub(hn::Sub(hn::Load(d, ends.position[k] + i), p0), hn::Mul(v0, T)),
                           hn::Div(hn::Mul(hn::Mul(a0, T), T), hn::Set(d, 2.0)));
      const V dv = hn::Sub(hn::Sub(hn::Load(d, ends.velocity[k] + i), v0), hn::Mul(a0, T));
      const V da = hn::Sub(hn::Load(d, ends.acceleration[k] + i), a0);
      const int which = (ends.free_position[k] ? 4 : 0) | (ends.free_velocity[k] ? 2 : 0) |
                        (ends.free_acceleration[k] ? 1 : 0);
      auto c = [&](double x) { return hn::Set(d, x); };
      const V zero = hn::Zero(d);
      V alpha = zero, beta = zero, gamma = zero;
      switch (which) {
        case 0: {
          const V T2da = hn::Mul(T2, da);
          alpha = hn::Div(hn::Mul(c(60), hn::Add(hn::Sub(T2da, hn::Mul(hn::Mul(c(6), T), dv)),
                                                  hn::Mul(c(12), dp))), T5);
          beta = hn::Div(hn::Mul(c(-24), hn::Add(hn::Sub(T2da, hn::Mul(hn::Mul(c(7), T), dv)),
                                                  hn::Mul(c(15), dp))), T4);
          gamma = hn::Div(hn::Mul(c(3), hn::Add(hn::Sub(T2da, hn::Mul(hn::Mul(c(8), T), dv)),
                                                 hn::Mul(c(20), dp))), T3);
          break;
        }
        case 1:
          alpha = hn::Div(hn::Mul(c(-40), hn::Sub(hn::Mul(hn::Mul(c(3), T), dv), hn::Mul(c(8), dp))), T5);
          beta = hn::Div(hn::Mul(c(8), hn::Sub(hn::Mul(hn::Mul(c(9), T), dv), hn::Mul(c(25), dp))), T4);
          gamma = hn::Div(hn::Mul(c(-4), hn::Sub(hn::Mul(hn::Mul(c(3), T), dv), hn::Mul(c(10), dp))), T3);
          break;
        case 2: {
          const V T2da = hn::Mul(T2, da);
          alpha = hn::Div(hn::Mul(c(-7.5), hn::Sub(T2da, hn::Mul(c(6), dp))), T5);
          beta = hn::Div(hn::Mul(c(7.5), hn::Sub(T2da, hn::Mul(c(6), dp))), T4);
          gamma = hn::Div(hn::Mul(c(-1.5), hn::Sub(T2da, hn::Mul(c(10), dp))), T3);
          break;
        }
        case 3:
          alpha = hn::Div(hn::Mul(c(20), dp), T5);
          beta = hn::Div(hn::Mul(c(-20), dp), T4);
          gamma = hn::Div(hn::Mul(c(10), dp), T3);
          break;
        case 4:
          beta = hn::Div(hn::Mul(c(6), hn::Sub(hn::Mul(T, da), hn::Mul(c(2), dv))), T3);
          gamma = hn::Div(hn::Mul(c(-2), hn::Sub(hn::Mul(T, da), hn::Mul(c(3), dv))), T2);
          break;
        case 5:
          beta = hn::Div(hn::Mul(c(-3), dv), T3);
          gamma = hn::Div(hn::Mul(c(3), dv), T2);
          break;
        case 6:
          gamma = hn::Div(da, T);
          break;
        default:
          break;
      }
      hn::Store(alpha, d, out->alpha[k] + i);
      hn::Store(beta, d, out->beta[k] + i);
      hn::Store(gamma, d, out->gamma[k] + i);
    }
  }
}

void MinJerkCostBlockImpl(const TrajectoryBlock& block, double* cost) {
  const D d;
  const size_t N = hn::Lanes(d);
  for (size_t i = 0; i < static_cast<size_t>(kBatchBlock); i += N) {
    V a[3], b[3], c[3];
    for (int k = 0; k < 3; ++k) {
      a[k] = hn::Load(d, block.alpha[k] + i);
      b[k] = hn::Load(d, block.beta[k] + i);
      c[k] = hn::Load(d, block.gamma[k] + i);
    }
    auto dot = [&](const V* x, const V* y) {
      return Sum3(hn::Mul(x[0], y[0]), hn::Mul(x[1], y[1]), hn::Mul(x[2], y[2]));
    };
    const V T = hn::Load(d, block.duration + i);
    // As Trajectory::Cost (kernels/min_jerk.cc), left to right.
    V sum = hn::Add(dot(c, c), hn::Mul(dot(b, c), T));
    sum = hn::Add(sum, hn::Div(hn::Mul(hn::Mul(dot(b, b), T), T), hn::Set(d, 3.0)));
    sum = hn::Add(sum, hn::Div(hn::Mul(hn::Mul(dot(a, c), T), T), hn::Set(d, 3.0)));
    sum = hn::Add(sum, hn::Div(hn::Mul(hn::Mul(hn::Mul(dot(a, b), T), T), T), hn::Set(d, 4.0)));
    sum = hn::Add(sum, hn::Div(hn::Mul(hn::Mul(hn::Mul(hn::Mul(dot(a, a), T), T), T), T),
                               hn::Set(d, 20.0)));
    hn::StoreU(sum, d, cost + i);
  }
}

// ---------------------------------------------------------------- input feasibility

// Per lane: the polynomial pieces, and the section-independent parts of the scalar section bound
// (the jerk's roots, where the acceleration has its extrema, and its vertex), computed once.
struct FeasibilityLanes {
  V thrust0[3], gamma[3], beta[3], b2[3], a6[3], a2[3];  // thrust = a0 - g + t (gamma + t (b2 + t a6))
  // Roots and vertex that do not exist are NaN, so every interval test on them is false.
  V root[3][2], root_thrust[3][2];
  V vertex[3], vertex_jerk[3];
  V f_min, f_max, f_min_sq, f_max_sq, rate;
  // Bounds on how far a thrust or jerk component computed here can be from the scalar kernel's
  // (kSafety times the magnitude of its terms), and the margins they give on the squared
  // thrust's comparisons with the limits.
  V delta_f, delta_j, j_scale;
  V margin_min, margin_max, margin_positive;
};

// Thrust and jerk at one instant.
struct LanePoint {
  V thrust[3], jerk[3];
};

// Fused multiply-adds where the target has them: the results differ from the scalar kernel's
// (which rounds every product) by a few ulps of the terms, far inside the kSafety margins every
// decision below keeps.
HWY_INLINE V ThrustAt(const FeasibilityLanes& L, int k, V t) {
  return hn::MulAdd(t, hn::MulAdd(t, hn::MulAdd(t, L.a6[k], L.b2[k]), L.gamma[k]), L.thrust0[k]);
}
HWY_INLINE V JerkAt(const FeasibilityLanes& L, int k, V t) {
  return hn::MulAdd(t, hn::MulAdd(t, L.a2[k], L.beta[k]), L.gamma[k]);
}

HWY_INLINE LanePoint PointAt(const FeasibilityLanes& L, V t) {
  LanePoint p;
  for (int k = 0; k < 3; ++k) {
    p.thrust[k] = ThrustAt(L, k, t);
    p.jerk[k] = JerkAt(L, k, t);
  }
  return p;
}

// Point test (the scalar PointFeasible): kGood when clearly feasible, kBad when clearly
// infeasible, else kOpen.
HWY_INLINE V PointStatus(const D d, const FeasibilityLanes& L, const LanePoint& p) {
  const V* f = p.thrust;
  const V* j = p.jerk;
  const V f_sq = Sum3(hn::Mul(f[0], f[0]), hn::Mul(f[1], f[1]), hn::Mul(f[2], f[2]));
  const V cx = hn::Sub(hn::Mul(j[1], f[2]), hn::Mul(j[2], f[1]));
  const V cy = hn::Sub(hn::Mul(j[2], f[0]), hn::Mul(j[0], f[2]));
  const V cz = hn::Sub(hn::Mul(j[0], f[1]), hn::Mul(j[1], f[0]));
  const V cross = hn::Sqrt(Sum3(hn::Mul(cx, cx), hn::Mul(cy, cy), hn::Mul(cz, cz)));
  const M thrust_out = hn::Or(hn::Lt(f_sq, hn::Sub(L.f_min_sq, L.margin_min)),
                              hn::Gt(f_sq, hn::Add(L.f_max_sq, L.margin_max)));
  const M thrust_in = hn::And(hn::Ge(f_sq, hn::Add(L.f_min_sq, L.margin_min)),
                              hn::And(hn::Le(f_sq, hn::Sub(L.f_max_sq, L.margin_max)),
                                      hn::Gt(f_sq, L.margin_positive)));
  // |omega| = |j x f| / f^2 against the limit: |j x f| against rate f^2, each side's error
  // bounded through the components' (|j| <= j_scale, |f| <= |f| + delta).
  const V four = hn::Set(d, 4.0);
  const V f_norm = hn::Sqrt(f_sq);
  const V error_cross = hn::Mul(four, hn::Add(hn::Mul(hn::Add(f_norm, L.delta_f), L.delta_j),
                                              hn::Mul(L.j_scale, L.delta_f)));
  const V error_rhs = hn::Mul(L.rate, hn::Mul(four, hn::Mul(L.delta_f, hn::Add(f_norm, L.delta_f))));
  const V rate_rhs = hn::Mul(L.rate, f_sq);
  const V rate_margin = hn::Mul(hn::Set(d, 2.0), hn::Add(error_cross, error_rhs));
  const M rate_ok = hn::Le(cross, hn::Sub(rate_rhs, rate_margin));
  const M rate_bad = hn::Gt(cross, hn::Add(rate_rhs, rate_margin));
  const M good = hn::And(thrust_in, rate_ok);
  const M bad = hn::Or(thrust_out, hn::And(thrust_in, rate_bad));
  return hn::IfThenElse(good, hn::Set(d, kGood), hn::IfThenElseZero(bad, hn::Set(d, kBad)));
}

// The scalar CheckSection's bound on [t1, t2] from the end points' values: kGood when it clearly
// shows the section feasible, kBad when it clearly shows it infeasible, kNeither when it clearly
// does neither (each test clear the other way by the same margins), else kOpen.
HWY_INLINE V SectionStatus(const D d, const FeasibilityLanes& L, V t1, V t2, const LanePoint& p1,
                           const LanePoint& p2) {
  const V zero = hn::Zero(d);
  V f_hi_sq = zero, f_lo_sq = zero, j_hi_sq = zero;
  for (int k = 0; k < 3; ++k) {
    V lo = hn::Min(p1.thrust[k], p2.thrust[k]), hi = hn::Max(p1.thrust[k], p2.thrust[k]);
    V j_abs = hn::Max(hn::Abs(p1.jerk[k]), hn::Abs(p2.jerk[k]));
    for (int r = 0; r < 2; ++r) {
      const M inside = hn::And(hn::Gt(L.root[k][r], t1), hn::Lt(L.root[k][r], t2));
      lo = hn::IfThenElse(inside, hn::Min(lo, L.root_thrust[k][r]), lo);
      hi = hn::IfThenElse(inside, hn::Max(hi, L.root_thrust[k][r]), hi);
    }
    const M vertex_inside = hn::And(hn::Gt(L.vertex[k], t1), hn::Lt(L.vertex[k], t2));
    j_abs = hn::IfThenElse(vertex_inside, hn::Max(j_abs, L.vertex_jerk[k]), j_abs);
    f_hi_sq = hn::Add(f_hi_sq, hn::Max(hn::Mul(lo, lo), hn::Mul(hi, hi)));
    const V lo_sq = hn::IfThenElse(hn::Gt(lo, zero), hn::Mul(lo, lo),
                                   hn::IfThenElseZero(hn::Lt(hi, zero), hn::Mul(hi, hi)));
    f_lo_sq = hn::Add(f_lo_sq, lo_sq);
    j_hi_sq = hn::Add(j_hi_sq, hn::Mul(j_abs, j_abs));
  }
  const M bad = hn::Or(hn::Gt(f_lo_sq, hn::Add(L.f_max_sq, L.margin_max)),
                       hn::Lt(f_hi_sq, hn::Sub(L.f_min_sq, L.margin_min)));
  // omega <= J_hi / F_lo, as sqrt(J_hi^2) <= rate sqrt(F_lo^2), each within 2 delta.
  const V j_hi = hn::Sqrt(j_hi_sq), rate_f_lo = hn::Mul(L.rate, hn::Sqrt(f_lo_sq));
  const V rate_margin = hn::Mul(hn::Set(d, 2.0), hn::Add(L.delta_j, hn::Mul(L.rate, L.delta_f)));
  const M rate_ok = hn::Le(hn::Add(j_hi, rate_margin), rate_f_lo);
  const M good = hn::And(
      hn::And(hn::Le(f_hi_sq, hn::Sub(L.f_max_sq, L.margin_max)),
              hn::Ge(f_lo_sq, hn::Add(L.f_min_sq, L.margin_min))),
      hn::And(hn::Gt(f_lo_sq, L.margin_positive), rate_ok));
  // Clearly not good: one of the scalar good tests clearly fails (the scalar test f_lo_sq > 0 needs
  // no mirror: with thrust_min > 0, f_lo_sq ~ 0 fails the thrust_min test clearly; with
  // thrust_min = 0 and f_lo_sq = 0, rate_bad holds for any jerk above its margin, and the scalar
  // good test fails as well). Clearly not bad: both bad tests clearly fail.
  const M rate_bad = hn::Gt(hn::Sub(j_hi, rate_margin), rate_f_lo);
  const M not_good = hn::Or(hn::Or(hn::Gt(f_hi_sq, hn::Add(L.f_max_sq, L.margin_max)),
                                   hn::Lt(f_lo_sq, hn::Sub(L.f_min_sq, L.margin_min))),
                            rate_bad);
  const M not_bad = hn::And(hn::Lt(f_lo_sq, hn::Sub(L.f_max_sq, L.margin_max)),
                            hn::Gt(f_hi_sq, hn::Add(L.f_min_sq, L.margin_min)));
  return hn::IfThenElse(good, hn::Set(d, kGood),
                        hn::IfThenElse(bad, hn::Set(d, kBad),
                                       hn::IfThenElseZero(hn::And(not_good, not_bad), hn::Set(d, kNeither))));
}

// Sets the open lanes of `status` to `code` where `mask` holds.
HWY_INLINE V Settle(const D d, V status, M mask, double code) {
  return hn::IfThenElse(hn::And(mask, hn::Eq(status, hn::Zero(d))), hn::Set(d, code), status);
}

// The per-candidate data of the feasibility test for block lanes [i, i + N).
HWY_INLINE void LoadFeasibilityLanes(const D d, const TrajectoryBlock& block, size_t i,
                                     const Vec3& gravity, const VehicleLimits& limits,
                                     FeasibilityLanes& L) {
  const V zero = hn::Zero(d);
  const V T = hn::Load(d, block.duration + i);
  V f_scale = hn::Zero(d), j_scale = hn::Zero(d);
  for (int k = 0; k < 3; ++k) {
    const V a0 = hn::Load(d, block.a0[k] + i);
    const V alpha = hn::Load(d, block.alpha[k] + i);
    const V beta = hn::Load(d, block.beta[k] + i);
    const V gamma = hn::Load(d, block.gamma[k] + i);
    const V g = hn::Set(d, gravity[k]);
    L.thrust0[k] = hn::Sub(a0, g);
    L.gamma[k] = gamma;
    L.beta[k] = beta;
    L.b2[k] = hn::Mul(beta, hn::Set(d, 0.5));
    L.a6[k] = hn::Div(alpha, hn::Set(d, 6.0));
    L.a2[k] = hn::Mul(alpha, hn::Set(d, 0.5));
    // Magnitudes of the terms of the thrust and the jerk: the scale of their rounding.
    const V ga = hn::Abs(gamma), be = hn::Mul(hn::Abs(beta), T), al = hn::Mul(hn::Mul(hn::Abs(alpha), T), T);
    j_scale = hn::Add(j_scale, hn::Add(ga, hn::Add(be, al)));
    f_scale = hn::Add(f_scale, hn::Add(hn::Add(hn::Abs(a0), hn::Abs(g)), hn::Mul(hn::Add(ga, hn::Add(be, al)), T)));
    // Roots of the jerk q2 t^2 + q1 t + q0 (as the scalar JerkRoots), before the interval filter.
    const V q2 = L.a2[k], q1 = beta, q0 = gamma;
    const M linear = hn::Eq(q2, zero);
    const V disc = hn::Sub(hn::Mul(q1, q1), hn::Mul(hn::Mul(hn::Set(d, 4.0), q2), q0));
    const M real = hn::And(hn::Not(linear), hn::Ge(disc, zero));
    const V q = hn::Mul(hn::Set(d, -0.5), hn::Add(q1, hn::CopySign(hn::Sqrt(hn::Max(disc, zero)), q1)));
    const V nan = hn::Set(d, std::numeric_limits<double>::quiet_NaN());
    const V root0 = hn::IfThenElse(linear, hn::Div(hn::Neg(q0), q1), hn::Div(q, q2));
    L.root[k][0] = hn::IfThenElse(hn::Or(hn::And(linear, hn::Ne(q1, zero)), real), root0, nan);
    L.root[k][1] = hn::IfThenElse(hn::And(real, hn::Ne(q, zero)), hn::Div(q0, q), nan);
    L.vertex[k] = hn::IfThenElse(hn::Ne(alpha, zero), hn::Div(hn::Neg(beta), alpha), nan);
  }
  for (int k = 0; k < 3; ++k) {
    for (int r = 0; r < 2; ++r) L.root_thrust[k][r] = ThrustAt(L, k, L.root[k][r]);
    L.vertex_jerk[k] = hn::Abs(JerkAt(L, k, L.vertex[k]));
  }
  L.f_min = hn::Set(d, limits.thrust_min);
  L.f_max = hn::Set(d, limits.thrust_max);
  L.f_min_sq = hn::Set(d, limits.thrust_min * limits.thrust_min);
  L.f_max_sq = hn::Set(d, limits.thrust_max * limits.thrust_max);
  L.rate = hn::Set(d, limits.body_rate_max);
  // A component off by at most delta (per axis) moves a norm by at most 2 delta, its square near
  // X^2 by at most 4 X delta + 4 delta^2; twice that is the margin.
  L.delta_f = hn::Mul(hn::Set(d, kSafety), f_scale);
  L.delta_j = hn::Mul(hn::Set(d, kSafety), j_scale);
  L.j_scale = j_scale;
  const V four = hn::Set(d, 4.0), eight = hn::Set(d, 8.0);
  const V delta_sq = hn::Mul(L.delta_f, L.delta_f);
  L.margin_min = hn::Add(hn::Mul(eight, hn::Mul(L.f_min, L.delta_f)), hn::Mul(eight, delta_sq));
  L.margin_max = hn::Add(hn::Mul(eight, hn::Mul(L.f_max, L.delta_f)), hn::Mul(eight, delta_sq));
  L.margin_positive = hn::Mul(four, hn::Mul(four, delta_sq));
}

// The candidates' FeasibilityLanes stored per field, so a vector of sections from different
// candidates can gather what it needs.
enum FeasibilityField {
  kThrust0, kGamma, kBeta, kA6, kA2, kRoot0, kRoot1, kRootThrust0, kRootThrust1, kVertex,
  kVertexJerk, kAxisFields,
  kDeltaF = 3 * kAxisFields, kDeltaJ, kJScale, kMarginMin, kMarginMax, kMarginPositive, kFieldCount
};
struct alignas(64) FeasibilityTable {
  alignas(64) double f[kFieldCount][kBatchBlock];
};

HWY_INLINE void StoreFeasibilityLanes(const D d, const FeasibilityLanes& L, size_t i,
                                      FeasibilityTable* t) {
  for (int k = 0; k < 3; ++k) {
    double(*f)[kBatchBlock] = t->f + k * kAxisFields;
    hn::Store(L.thrust0[k], d, f[kThrust0] + i);
    hn::Store(L.gamma[k], d, f[kGamma] + i);
    hn::Store(L.beta[k], d, f[kBeta] + i);
    hn::Store(L.a6[k], d, f[kA6] + i);
    hn::Store(L.a2[k], d, f[kA2] + i);
    hn::Store(L.root[k][0], d, f[kRoot0] + i);
    hn::Store(L.root[k][1], d, f[kRoot1] + i);
    hn::Store(L.root_thrust[k][0], d, f[kRootThrust0] + i);
    hn::Store(L.root_thrust[k][1], d, f[kRootThrust1] + i);
    hn::Store(L.vertex[k], d, f[kVertex] + i);
    hn::Store(L.vertex_jerk[k], d, f[kVertexJerk] + i);
  }
  hn::Store(L.delta_f, d, t->f[kDeltaF] + i);
  hn::Store(L.delta_j, d, t->f[kDeltaJ] + i);
  hn::Store(L.j_scale, d, t->f[kJScale] + i);
  hn::Store(L.margin_min, d, t->f[kMarginMin] + i);
  hn::Store(L.margin_max, d, t->f[kMarginMax] + i);
  hn::Store(L.margin_positive, d, t->f[kMarginPositive] + i);
}

using DI = hn::RebindToSigned<D>;
using VI = hn::Vec<DI>;

// Vectors one table field of a block takes (2 with AVX-512, 4 with AVX2, ...).
constexpr size_t kTableVectors = static_cast<size_t>(kBatchBlock) / hn::MaxLanes(D());

// Where the sections' candidates are in the table: with few table vectors, a field is picked by
// in-register permutes (one per table vector, then blends), far cheaper than a memory gather
// (which took most of the feasibility test's time with AVX-512); with many, by a gather.
constexpr bool kPermuteTable = kTableVectors <= 4;
struct TableIndex {
  VI candidate;
  decltype(hn::IndicesFromVec(D(), hn::Zero(DI()))) lane;  // candidate mod N
  M in_vector[kTableVectors];                               // candidate in table vector j
};

HWY_INLINE TableIndex MakeTableIndex(const D d, VI candidate) {
  const DI di;
  TableIndex index;
  index.candidate = candidate;
  if constexpr (kPermuteTable) {
    const size_t N = hn::MaxLanes(d);
    index.lane = hn::IndicesFromVec(d, hn::And(candidate, hn::Set(di, static_cast<int64_t>(N - 1))));
    const VI first = hn::AndNot(hn::Set(di, static_cast<int64_t>(N - 1)), candidate);
    for (size_t j = 0; j < kTableVectors; ++j) {
      index.in_vector[j] = hn::RebindMask(d, hn::Eq(first, hn::Set(di, static_cast<int64_t>(j * N))));
    }
  }
  return index;
}

// The field's values of the sections' candidates; bitwise what a gather would load.
HWY_INLINE V PickField(const D d, const double* field, const TableIndex& index) {
  if constexpr (kPermuteTable) {
    const size_t N = hn::MaxLanes(d);
    V out = hn::TableLookupLanes(hn::Load(d, field), index.lane);
    for (size_t j = 1; j < kTableVectors; ++j) {
      out = hn::IfThenElse(index.in_vector[j], hn::TableLookupLanes(hn::Load(d, field + j * N), index.lane), out);
    }
    return out;
  } else {
    return hn::GatherIndex(d, field, index.candidate);
  }
}

HWY_INLINE void GatherFeasibilityLanes(const D d, const FeasibilityTable& t, VI candidate,
                                       const VehicleLimits& limits, FeasibilityLanes& L) {
  const TableIndex index = MakeTableIndex(d, candidate);
  auto g = [&](int field) { return PickField(d, t.f[field], index); };
  for (int k = 0; k < 3; ++k) {
    const int o = k * kAxisFields;
    L.thrust0[k] = g(o + kThrust0);
    L.gamma[k] = g(o + kGamma);
    L.beta[k] = g(o + kBeta);
    L.b2[k] = hn::Mul(L.beta[k], hn::Set(d, 0.5));
    L.a6[k] = g(o + kA6);
    L.a2[k] = g(o + kA2);
    L.root[k][0] = g(o + kRoot0);
    L.root[k][1] = g(o + kRoot1);
    L.root_thrust[k][0] = g(o + kRootThrust0);
    L.root_thrust[k][1] = g(o + kRootThrust1);
    L.vertex[k] = g(o + kVertex);
    L.vertex_jerk[k] = g(o + kVertexJerk);
  }
  L.delta_f = g(kDeltaF);
  L.delta_j = g(kDeltaJ);
  L.j_scale = g(kJScale);
  L.margin_min = g(kMarginMin);
  L.margin_max = g(kMarginMax);
  L.margin_positive = g(kMarginPositive);
  L.f_min = hn::Set(d, limits.thrust_min);
  L.f_max = hn::Set(d, limits.thrust_max);
  L.f_min_sq = hn::Set(d, limits.thrust_min * limits.thrust_min);
  L.f_max_sq = hn::Set(d, limits.thrust_max * limits.thrust_max);
  L.rate = hn::Set(d, limits.body_rate_max);
}

// Deepest recursion level the lanes follow (T / 2^14 is below any min_section_time the server
// accepts for durations up to 1.6 s), and the open sections a block may have at once.
constexpr int kMaxFeasibilityDepth = 14;
constexpr int kSectionQueue = 4096;

// Lane outcomes of the feasibility test (kGood, kBad, kUndecidedCode, kFallback) for a whole block.
//
// The end points are tested in lanes per candidate. Then the scalar recursion's tree is followed,
// with the sections of every candidate of the block packed into vectors (gathering each section's
// candidate data), so a candidate that needs deep recursion does not hold up the others. The
// order of the sections does not matter: the scalar code reaches every child of a section it
// cannot decide (stopping only once INFEASIBLE), so its label is INFEASIBLE when any reached
// section is, FEASIBLE when all leaves pass:
//  - a section whose bound clearly passes is resolved (the scalar code stops there);
//  - a reached section whose bound or midpoint clearly breaks a limit makes its candidate
//    INFEASIBLE (the scalar code answers INFEASIBLE whenever it reaches such a node);
//  - otherwise it is split, unless shorter than min_section_time or too deep: a short one is an
//    UNDECIDED leaf when that is clear (see the loop), else the scalar kernel decides;
//  - a candidate with no section left open is FEASIBLE, or UNDECIDED if it had such a leaf.
// One function on purpose (longer than the ~120 lines the rest of the code keeps to): its SIMD
// lane state stays in registers from one step to the next; split into functions, the vectors would
// go through memory or depend on forced inlining of every piece.
void FeasibilityCodesImpl(const TrajectoryBlock& block, const Vec3& gravity,
                          const VehicleLimits& limits, const uint8_t* live, double* codes) {
  const D d;
  const DI di;
  const size_t N = hn::Lanes(d);
  FeasibilityTable table;
  for (size_t i = 0; i < static_cast<size_t>(kBatchBlock); i += N) {
    // A vector of candidates none of which is asked for (rejected by cost, say) is skipped; its
    // table entries are never picked.
    if (std::none_of(live + i, live + i + N, [](uint8_t x) { return x != 0; })) {
      std::fill(codes + i, codes + i + N, kGood);
      continue;
    }
    FeasibilityLanes L;
    LoadFeasibilityLanes(d, block, i, gravity, limits, L);
    StoreFeasibilityLanes(d, L, i, &table);
    const V zero = hn::Zero(d), bad = hn::Set(d, kBad);
    const V T = hn::Load(d, block.duration + i);
    const V s0 = PointStatus(d, L, PointAt(L, zero)), sT = PointStatus(d, L, PointAt(L, T));
    V status = Settle(d, zero, hn::Or(hn::Eq(s0, bad), hn::Eq(sT, bad)), kBad);
    status = Settle(d, status, hn::Or(hn::Eq(s0, zero), hn::Eq(sT, zero)), kFallback);
    hn::Store(status, d, codes + i);
  }

  // The open sections of the block's candidates, as (candidate, t1, t2, depth), in a first-in
  // first-out ring taken a whole vector at a time: sections of different candidates and depths
  // share vectors, so only the last vector of the block runs part empty. The order does not change
  // a label (see above); first-in first-out keeps it close to level by level, so that a shallow
  // section showing a candidate INFEASIBLE comes before a deep one too short to split, which would
  // send the candidate to the scalar kernel.
  static_assert((kSectionQueue & (kSectionQueue - 1)) == 0, "the ring's size is a power of 2");
  struct Sections {
    alignas(64) int64_t candidate[kSectionQueue];
    alignas(64) double t1[kSectionQueue];
    alignas(64) double t2[kSectionQueue];
    int depth[kSectionQueue];
    int head = 0, size = 0;
    int Slot(int k) const { return (head + k) & (kSectionQueue - 1); }
    void Push(int64_t c, double from, double to, int level) {
      const int slot = Slot(size++);
      candidate[slot] = c;
      t1[slot] = from;
      t2[slot] = to;
      depth[slot] = level;
    }
  };
  static thread_local Sections open;
  open.head = 0;
  open.size = 0;
  int open_sections[kBatchBlock] = {};
  // Per candidate: a leaf the scalar code answers UNDECIDED at was reached (see below), and a
  // section was reached whose bound or (needed) midpoint test was not clear.
  bool undecided_leaf[kBatchBlock] = {}, unclear[kBatchBlock] = {};
  for (int c = 0; c < kBatchBlock; ++c) {
    if (codes[c] != kOpen || !live[c]) continue;
    open.Push(c, 0.0, block.duration[c], 0);
    open_sections[c] = 1;
  }
  // One vector of sections (N <= kBatchBlock lanes).
  alignas(64) int64_t candidate[kBatchBlock];
  alignas(64) double t1s[kBatchBlock], t2s[kBatchBlock];
  int depths[kBatchBlock];
  alignas(64) double section_status[kBatchBlock], mid_status[kBatchBlock], mids[kBatchBlock];
  while (open.size > 0) {
    const int take = std::min(open.size, static_cast<int>(N));
    for (int k = 0; k < static_cast<int>(N); ++k) {
      // Padding lanes repeat the last section taken (their results are not read).
      const int from = open.Slot(std::min(k, take - 1));
      candidate[k] = open.candidate[from];
      t1s[k] = open.t1[from];
      t2s[k] = open.t2[from];
      depths[k] = open.depth[from];
    }
    open.head = open.Slot(take);
    open.size -= take;
    {
      const VI index = hn::Load(di, candidate);
      FeasibilityLanes L;
      GatherFeasibilityLanes(d, table, index, limits, L);
      const V t1 = hn::Load(d, t1s), t2 = hn::Load(d, t2s);
      hn::Store(SectionStatus(d, L, t1, t2, PointAt(L, t1), PointAt(L, t2)), d, section_status);
      const V mid = hn::Mul(hn::Set(d, 0.5), hn::Add(t1, t2));
      hn::Store(mid, d, mids);
      hn::Store(PointStatus(d, L, PointAt(L, mid)), d, mid_status);
    }
    for (int k = 0; k < take; ++k) {
      const int c = static_cast<int>(candidate[k]);
      --open_sections[c];
      if (codes[c] != kOpen) continue;
      if (section_status[k] != kGood) {
        if (section_status[k] == kBad || mid_status[k] == kBad) {
          codes[c] = kBad;
          continue;
        }
        unclear[c] = unclear[c] || section_status[k] != kNeither || mid_status[k] != kGood;
        if (t2s[k] - t1s[k] < limits.min_section_time) {
          // Too short to split. The scalar code answers UNDECIDED here when the bound clearly
          // neither passes nor fails and the midpoint clearly passes; and it reaches this
          // section (unless it stops earlier at an INFEASIBLE one, which the lanes find too)
          // when every section on the way down was such a section, since it then splits each.
          // Both hold when none of the candidate's sections so far was unclear (ancestors come
          // first). The candidate's label is then UNDECIDED unless a section shows it
          // INFEASIBLE; otherwise the scalar kernel decides, as before. An unclear section
          // processed later that the scalar code finds INFEASIBLE cannot hide behind clearly
          // good descendants (the same lemma the FEASIBLE rule rests on: a child's bounds are
          // within its parent's, and a bad midpoint is an end point of both children), so one
          // of its descendants is clearly bad or, unclear[c] being set, goes to the scalar kernel.
          if (unclear[c]) {
            codes[c] = kFallback;
            continue;
          }
          undecided_leaf[c] = true;
        } else if (depths[k] + 1 >= kMaxFeasibilityDepth || open.size + 2 > kSectionQueue) {
          codes[c] = kFallback;
          continue;
        } else {
          open.Push(c, t1s[k], mids[k], depths[k] + 1);
          open.Push(c, mids[k], t2s[k], depths[k] + 1);
          open_sections[c] += 2;
        }
      }
      if (open_sections[c] == 0) codes[c] = undecided_leaf[c] ? kUndecidedCode : kGood;
    }
  }
}

// ---------------------------------------------------------------- spheres and boxes

struct ObstacleLanes {
  bool box;  // false: every lane's obstacle is a sphere (its core is its centre)
  V center[3];
  V half[3];
  V R[3][3];  // R_WB
};

// The closest point of the un-inflated core to x, as ConvexObstacle::CoreClosestPoint.
HWY_INLINE void CoreClosest(const D d, const ObstacleLanes& o, const V x[3], V q[3]) {
  if (!o.box) {
    for (int k = 0; k < 3; ++k) q[k] = o.center[k];
    return;
  }
  V rel[3], qb[3];
  for (int k = 0; k < 3; ++k) rel[k] = hn::Sub(x[k], o.center[k]);
  for (int j = 0; j < 3; ++j) {
    const V xb = Sum3(hn::Mul(o.R[0][j], rel[0]), hn::Mul(o.R[1][j], rel[1]), hn::Mul(o.R[2][j], rel[2]));
    qb[j] = hn::Min(hn::Max(xb, hn::Neg(o.half[j])), o.half[j]);
  }
  for (int k = 0; k < 3; ++k) {
    q[k] = hn::Add(o.center[k], Sum3(hn::Mul(o.R[k][0], qb[0]), hn::Mul(o.R[k][1], qb[1]),
                                     hn::Mul(o.R[k][2], qb[2])));
  }
}

HWY_INLINE V DistanceSq(const D d, const ObstacleLanes& o, const V x[3], V diff[3]) {
  V q[3];
  CoreClosest(d, o, x, q);
  for (int k = 0; k < 3; ++k) diff[k] = hn::Sub(x[k], q[k]);
  return Sum3(hn::Mul(diff[0], diff[0]), hn::Mul(diff[1], diff[1]), hn::Mul(diff[2], diff[2]));
}

// Lanes where the degree-5 polynomial with Bernstein coefficients p on a piece is shown above
// `threshold` on the whole piece, splitting the piece in halves (de Casteljau) up to `depth` times.
// The halves' coefficients are averages of the piece's, so the margin in `threshold` still holds.
constexpr int kSubdivisionDepth = 4;
M PositivePieces(const D d, const V p[6], V threshold, int depth) {
  M positive = hn::Gt(p[0], threshold);
  for (int r = 1; r < 6; ++r) positive = hn::And(positive, hn::Gt(p[r], threshold));
  // A piece whose end values are not clearly positive cannot be shown positive by splitting.
  const M hopeful = hn::And(hn::Not(positive),
                            hn::And(hn::Gt(p[0], threshold), hn::Gt(p[5], threshold)));
  if (depth == 0 || hn::AllFalse(d, hopeful)) return positive;
  V w[6], left[6], right[6];
  for (int r = 0; r < 6; ++r) w[r] = p[r];
  left[0] = w[0];
  right[5] = w[5];
  const V half = hn::Set(d, 0.5);
  for (int r = 1; r < 6; ++r) {
    for (int k = 0; k + r < 6; ++k) w[k] = hn::Mul(hn::Add(w[k], w[k + 1]), half);
    left[r] = w[0];
    right[5 - r] = w[5 - r];
  }
  const M left_positive = PositivePieces(d, left, threshold, depth - 1);
  if (hn::AllFalse(d, hn::And(hopeful, left_positive))) return positive;
  return hn::Or(positive, hn::And(hopeful, hn::And(left_positive,
                                                   PositivePieces(d, right, threshold, depth - 1))));
}

// A block's candidates and a group of up to kBatchBlock spheres and boxes as tables (one array per
// field, indexed by candidate or by the obstacle's slot in the group), so a vector of
// (candidate, obstacle) pairs or of their sections can pick what it needs (PickField).
constexpr int kPathField = 0;  // + 3 m + k: coefficient m of axis k of the trajectory
constexpr int kPathScaleField = 18, kDurationField = 19, kCandidateFieldCount = 20;
struct alignas(64) CandidateTable {
  alignas(64) double f[kCandidateFieldCount][kBatchBlock];
};
constexpr int kCenterField = 0, kHalfField = 3, kRField = 6 /* + 3 row + column */,
              kInflationField = 15, kObstacleScaleField = 16, kMotionField = 17 /* + 3 m + k */,
              kMotionSumField = 32 /* + m */, kObstacleFieldCount = 37;
struct alignas(64) ObstacleTable {
  alignas(64) double f[kObstacleFieldCount][kBatchBlock];
  bool any_box = false, any_moving = false, single = false;
};

// Block lanes [i, i + N)'s position coefficients, x(t) = sum_m c[m] t^m, exactly as
// Trajectory::PositionCoefficients computes them.
HWY_INLINE void LoadPathCoefficients(const D d, const TrajectoryBlock& block, size_t i, V c[6][3]) {
  for (int k = 0; k < 3; ++k) {
    c[0][k] = hn::Load(d, block.p0[k] + i);
    c[1][k] = hn::Load(d, block.v0[k] + i);
    c[2][k] = hn::Div(hn::Load(d, block.a0[k] + i), hn::Set(d, 2.0));
    c[3][k] = hn::Div(hn::Load(d, block.gamma[k] + i), hn::Set(d, 6.0));
    c[4][k] = hn::Div(hn::Load(d, block.beta[k] + i), hn::Set(d, 24.0));
    c[5][k] = hn::Div(hn::Load(d, block.alpha[k] + i), hn::Set(d, 120.0));
  }
}

// The candidates' path coefficients (as Trajectory::PositionCoefficients) and scale.
void FillCandidateTable(const D d, const TrajectoryBlock& block, CandidateTable* table) {
  const size_t N = hn::Lanes(d);
  for (size_t i = 0; i < static_cast<size_t>(kBatchBlock); i += N) {
    const V T = hn::Load(d, block.duration + i);
    V c[6][3];
    LoadPathCoefficients(d, block, i, c);
    V scale = hn::Zero(d), power = hn::Set(d, 1.0);
    for (int m = 0; m < 6; ++m) {
      scale = hn::Add(scale, hn::Mul(power, Sum3(hn::Abs(c[m][0]), hn::Abs(c[m][1]), hn::Abs(c[m][2]))));
      power = hn::Mul(power, T);
    }
    for (int m = 0; m < 6; ++m)
      for (int k = 0; k < 3; ++k) hn::Store(c[m][k], d, table->f[kPathField + 3 * m + k] + i);
    hn::Store(scale, d, table->f[kPathScaleField] + i);
    hn::Store(T, d, table->f[kDurationField] + i);
  }
}

// Pre-condition: every obstacle a sphere or a box, 1 to kBatchBlock of them. A sphere is a box
// with zero half extents and R = I (whose closest point comes out as its centre, exactly). Only
// the first `count` slots are filled (the lanes pick no other), and the box and motion fields only
// when the group has a box or a moving obstacle.
void FillObstacleTable(const ConvexObstacle* const* obstacles, int count, double vehicle_radius,
                       ObstacleTable* table) {
  table->any_box = table->any_moving = false;
  table->single = count == 1;
  for (int j = 0; j < count; ++j) {
    table->any_box |= obstacles[j]->kind == ConvexObstacle::Kind::kBox;
    table->any_moving |= obstacles[j]->moving;
  }
  for (int j = 0; j < count; ++j) {
    const ConvexObstacle& o = *obstacles[j];
    const bool box = o.kind == ConvexObstacle::Kind::kBox;
    for (int k = 0; k < 3; ++k) table->f[kCenterField + k][j] = o.center[k];
    if (table->any_box) {
      for (int k = 0; k < 3; ++k) {
        table->f[kHalfField + k][j] = box ? o.half_extents[k] : 0.0;
        for (int c = 0; c < 3; ++c) table->f[kRField + 3 * k + c][j] = box ? o.R_WB(k, c) : (k == c);
      }
    }
    const double inflation = o.CoreInflation() + vehicle_radius + kContactMargin;
    table->f[kInflationField][j] = inflation;
    table->f[kObstacleScaleField][j] =
        inflation + o.center.cwiseAbs().sum() + (box ? o.half_extents.cwiseAbs().sum() : 0.0);
    if (table->any_moving) {
      for (int m = 0; m < 5; ++m) {
        for (int k = 0; k < 3; ++k) table->f[kMotionField + 3 * m + k][j] = o.moving ? o.motion[m][k] : 0.0;
        table->f[kMotionSumField + m][j] = o.moving ? o.motion[m].cwiseAbs().sum() : 0.0;
      }
    }
  }
}

// One vector of (candidate, obstacle) pairs: the pair's path (the trajectory minus the obstacle's
// motion, as the scalar CollisionSections builds it), the obstacle, and the pair's position error
// bound delta_x.
struct PairLanes {
  V c[6][3];
  ObstacleLanes o;
  V inflation, delta_x;
};

HWY_INLINE void GatherPairs(const D d, const CandidateTable& ct, const ObstacleTable& ot,
                            const int64_t* candidate, const int64_t* slot, PairLanes* p) {
  const DI di;
  const TableIndex ci = MakeTableIndex(d, hn::Load(di, candidate));
  // One obstacle: its fields are the same in every lane.
  const TableIndex oi = MakeTableIndex(d, ot.single ? hn::Zero(di) : hn::Load(di, slot));
  auto pick = [&](int field) {
    return ot.single ? hn::Set(d, ot.f[field][0]) : PickField(d, ot.f[field], oi);
  };
  for (int m = 0; m < 6; ++m)
    for (int k = 0; k < 3; ++k) p->c[m][k] = PickField(d, ct.f[kPathField + 3 * m + k], ci);
  p->o.box = ot.any_box;
  for (int k = 0; k < 3; ++k) {
    p->o.center[k] = pick(kCenterField + k);
    if (ot.any_box) {
      p->o.half[k] = pick(kHalfField + k);
      for (int c = 0; c < 3; ++c) p->o.R[k][c] = pick(kRField + 3 * k + c);
    }
  }
  p->inflation = pick(kInflationField);
  V scale = hn::Add(PickField(d, ct.f[kPathScaleField], ci), pick(kObstacleScaleField));
  if (ot.any_moving) {
    const V T = PickField(d, ct.f[kDurationField], ci);
    V power = T;
    for (int m = 0; m < 5; ++m) {
      for (int k = 0; k < 3; ++k) {
        p->c[m + 1][k] = hn::Sub(p->c[m + 1][k], pick(kMotionField + 3 * m + k));
      }
      scale = hn::Add(scale, hn::Mul(power, pick(kMotionSumField + m)));
      power = hn::Mul(power, T);
    }
  }
  // Positions the lanes compute anywhere on [0, T] are within delta_x of the scalar kernel's.
  p->delta_x = hn::Mul(hn::Set(d, kSafety), scale);
}

// Algorithm 1's end point tests (lines 4-5) for a vector of pairs: kBad = COLLIDES, kFallback
// where the scalar kernel's answer is not certain, else kOpen.
HWY_INLINE V EndpointCodes(const D d, const PairLanes& p, V T) {
  const V zero = hn::Zero(d);
  const V four_delta = hn::Mul(hn::Set(d, 4.0), p.delta_x);
  const V in_gap = hn::Max(hn::Sub(p.inflation, four_delta), zero);
  const V in_lo = hn::IfThenElseZero(hn::Gt(in_gap, zero), hn::Mul(in_gap, in_gap));
  const V in_hi = hn::Mul(hn::Add(p.inflation, four_delta), hn::Add(p.inflation, four_delta));
  V x[3], diff[3];
  for (int k = 0; k < 3; ++k) x[k] = p.c[0][k];
  const V d0_sq = DistanceSq(d, p.o, x, diff);
  for (int k = 0; k < 3; ++k) {
    V v = p.c[5][k];
    for (int m = 4; m >= 0; --m) v = hn::Add(hn::Mul(v, T), p.c[m][k]);
    x[k] = v;
  }
  const V dT_sq = DistanceSq(d, p.o, x, diff);
  const V status = Settle(d, zero, hn::Or(hn::Lt(d0_sq, in_lo), hn::Lt(dT_sq, in_lo)), kBad);
  return Settle(d, status, hn::Not(hn::And(hn::Gt(d0_sq, in_hi), hn::Gt(dT_sq, in_hi))), kFallback);
}

// Section outcome beyond the leaves: kSplit + forward + 2 backward, where forward (backward) = 1
// when the scalar CHECKSECTION recurses into [t_split, tf] ([ts, t_split]) with exactly those
// bounds, 0 when it does not recurse there.
constexpr double kSplit = 5;

constexpr const auto& kWeight5 = kBernsteinWeight5;
constexpr const auto& kWeight4 = kBernsteinWeight4;

// One CHECKSECTION(ts, tf) of Algorithm 1 (kernels/convex_obstacle.cc) per lane, each lane its own
// candidate's path c and section: the midpoint test (COLLIDES), the length test (UNDECIDED), the
// separating plane's Taylor and Bernstein bounds (FREE), then, where those are inconclusive, the
// scans over the critical points in each half without their roots:
//  - d > 0 on the whole half (Bernstein, with de Casteljau subdivision): no scan point there is on
//    the obstacle's side, no recursion into that half;
//  - d strictly decreasing away from the midpoint on [0, s*] (Bernstein of d', with a margin far
//    above the root finder's zero tolerance, so it reports no critical point there) and d(s*)
//    clearly negative, for s* = h, h/2 or h/4: the first scan point, the first critical point
//    beyond s* or the section's end, is on the obstacle's side while the previous one is the
//    midpoint itself, so the scalar code recurses into exactly the half, [t_split, tf] forward or
//    [ts, t_split] backward: a bisection the lanes can follow.
// Any other half (its first crossing after a critical point on the free side, where the scalar
// section would start at a root) is kFallback, as is every decision not clear by its margin.
// One function on purpose (longer than the ~120 lines the rest of the code keeps to): its SIMD
// lane state stays in registers from one step to the next; split into functions, the vectors would
// go through memory or depend on forced inlining of every piece.
HWY_INLINE V SectionCodes(const D d, const ObstacleLanes& o, const V c[6][3], V delta_x, V ts,
                          V tf, V inflation, V min_section_time) {
  const V zero = hn::Zero(d);
  const V eps = hn::Set(d, kSafety);
  const V four_delta = hn::Mul(hn::Set(d, 4.0), delta_x);
  const V in_gap = hn::Max(hn::Sub(inflation, four_delta), zero);
  const V in_lo = hn::IfThenElseZero(hn::Gt(in_gap, zero), hn::Mul(in_gap, in_gap));
  const V in_hi = hn::Mul(hn::Add(inflation, four_delta), hn::Add(inflation, four_delta));

  // The path about the midpoint, x(t_split + s) = sum_k b[k] s^k, as the scalar Taylor shift.
  const V t_split = hn::Mul(hn::Set(d, 0.5), hn::Add(ts, tf));
  const V h = hn::Mul(hn::Set(d, 0.5), hn::Sub(tf, ts));
  V b[6][3];
  for (int m = 0; m < 6; ++m)
    for (int k = 0; k < 3; ++k) b[m][k] = c[m][k];
  for (int a = 0; a < 5; ++a) {
    for (int j = 4; j >= a; --j) {
      for (int k = 0; k < 3; ++k) b[j][k] = hn::MulAdd(t_split, b[j + 1][k], b[j][k]);  // see ThrustAt
    }
  }
  V diff[3];
  const V dm_sq = DistanceSq(d, o, b[0], diff);
  V status = Settle(d, zero, hn::Lt(dm_sq, in_lo), kBad);
  status = Settle(d, status, hn::Not(hn::Gt(dm_sq, in_hi)), kFallback);
  status = Settle(d, status, hn::Lt(hn::Sub(tf, ts), min_section_time), kUndecidedCode);
  if (hn::AllFalse(d, hn::Eq(status, zero))) return status;

  // Separating plane through q0 + inflation n: d(s) = n . (x(t_split + s) - q).
  // (The lanes multiply by 1 / dist where the scalar code divides: within the margin below.)
  const V dist = hn::Sqrt(hn::Max(dm_sq, hn::Set(d, 1e-300)));
  const V inv_dist = hn::Div(hn::Set(d, 1.0), dist);
  V n[3];
  for (int k = 0; k < 3; ++k) n[k] = hn::Mul(diff[k], inv_dist);
  V dd[6];
  dd[0] = hn::Sub(dist, inflation);
  for (int m = 1; m < 6; ++m) dd[m] = Sum3(hn::Mul(n[0], b[m][0]), hn::Mul(n[1], b[m][1]), hn::Mul(n[2], b[m][2]));
  // Margin: the plane's normal is within 8 delta_x / dist of the scalar kernel's, so each d_k
  // within that times |b_k| (plus rounding), d_0 within 4 delta_x; a change of the d_k by e_k
  // moves the excursion bound and the Bernstein coefficients by at most sum_k e_k (3h)^k.
  V margin;
  {
    const V h3 = hn::Mul(hn::Set(d, 3.0), h);
    V power = hn::Set(d, 1.0), sum = zero;
    for (int m = 1; m < 6; ++m) {
      power = hn::Mul(power, h3);
      sum = hn::Add(sum, hn::Mul(power, Sum3(hn::Abs(b[m][0]), hn::Abs(b[m][1]), hn::Abs(b[m][2]))));
    }
    const V normal_error = hn::Add(hn::Mul(hn::Mul(hn::Set(d, 8.0), delta_x), inv_dist), eps);
    margin = hn::Mul(hn::Set(d, 2.0), hn::Add(four_delta, hn::Mul(normal_error, sum)));
  }
  // Taylor excursion bound.
  V h_power[6];
  h_power[0] = hn::Set(d, 1.0);
  V excursion = zero;
  for (int m = 1; m < 6; ++m) {
    h_power[m] = hn::Mul(h_power[m - 1], h);
    excursion = hn::Add(excursion, hn::Mul(hn::Abs(dd[m]), h_power[m]));
  }
  const M free_taylor = hn::Gt(dd[0], hn::Add(hn::Mul(excursion, hn::Set(d, 1 + 1e-12)), margin));
  // Bernstein bound on [-h, h], as PositiveOnSection in kernels/convex_obstacle.cc.
  V e[6];
  for (int m = 0; m < 6; ++m) e[m] = dd[m];
  for (int a = 0; a < 5; ++a) {
    for (int j = 4; j >= a; --j) e[j] = hn::Sub(e[j], hn::Mul(h, e[j + 1]));
  }
  V sc = hn::Set(d, 1.0), magnitude = zero;
  const V two_h = hn::Mul(hn::Set(d, 2.0), h);
  for (int m = 0; m < 6; ++m) {
    e[m] = hn::Mul(e[m], sc);
    magnitude = hn::Add(magnitude, hn::Abs(e[m]));
    sc = hn::Mul(sc, two_h);
  }
  const V threshold = hn::Add(hn::Mul(hn::Set(d, 1e-12 * (1 + 1e-6)), magnitude), margin);
  M free_bernstein = hn::Eq(zero, zero);
  for (int r = 0; r < 6; ++r) {
    V beta = zero;
    for (int m = 0; m <= r; ++m) beta = hn::Add(beta, hn::Mul(hn::Set(d, kWeight5[r][m]), e[m]));
    free_bernstein = hn::And(free_bernstein, hn::Gt(beta, threshold));
  }
  status = Settle(d, status, hn::Or(free_taylor, free_bernstein), kGood);
  if (hn::AllFalse(d, hn::Eq(status, zero))) return status;

  // The halves. q_k = d_k (+-h)^k: p(u) = q(u) = d(+-h u) on u in [0, 1], forward (+) and
  // backward (-); in both, "decreasing away from the midpoint" is p' < 0.
  V size0 = zero, size1 = zero;  // sum |d_k| h^k and sum k |d_k| h^k
  for (int m = 0; m < 6; ++m) {
    const V t = hn::Mul(hn::Abs(dd[m]), h_power[m]);
    size0 = hn::Add(size0, t);
    size1 = hn::Add(size1, hn::Mul(hn::Set(d, static_cast<double>(m)), t));
  }
  // Value decisions: rounding of Horner's rule (~1e-16 size0) and the lanes' d against the
  // scalar's (margin). Slope decisions in u: the coefficients of p' err by at most k e_k h^k
  // (<= 5 margin in all), and 1e-11 size1 is far above the root finder's zero tolerance
  // (32 u sum k |d_k| |s|^(k-1), times h in u).
  const V value_threshold = hn::Add(hn::Mul(hn::Set(d, 1e-12), size0), margin);
  const V slope_threshold =
      hn::Add(hn::Mul(hn::Set(d, 1e-11), size1), hn::Mul(hn::Set(d, 5.0), margin));
  V child[2];
  M any_unknown = hn::Eq(zero, hn::Set(d, 1.0));
  for (int dir = 0; dir < 2; ++dir) {
    V q[6];
    for (int m = 0; m < 6; ++m) {
      q[m] = hn::Mul(dd[m], h_power[m]);
      if (dir == 1 && (m & 1)) q[m] = hn::Neg(q[m]);
    }
    V bern[6];
    for (int r = 0; r < 6; ++r) {
      bern[r] = zero;
      for (int m = 0; m <= r; ++m) bern[r] = hn::Add(bern[r], hn::Mul(hn::Set(d, kWeight5[r][m]), q[m]));
    }
    const M none = PositivePieces(d, bern, value_threshold, kSubdivisionDepth);
    M cross = hn::Eq(zero, hn::Set(d, 1.0));
    double f = 1.0;
    for (int step = 0; step < 3; ++step, f *= 0.5) {
      if (hn::AllTrue(d, hn::Or(none, cross))) break;
      // p_f(u) = p(f u): coefficients q_k f^k; -p_f'(u) = sum_j a_j u^j, a_j = -(j + 1) q_{j+1} f^(j+1).
      V a[5];
      double fp = f;
      V end_value = q[0];
      for (int j = 0; j < 5; ++j) {
        const V qf = hn::Mul(q[j + 1], hn::Set(d, fp));
        a[j] = hn::Mul(qf, hn::Set(d, -static_cast<double>(j + 1)));
        end_value = hn::Add(end_value, qf);
        fp *= f;
      }
      M decreasing = hn::Lt(end_value, hn::Neg(value_threshold));
      for (int r = 0; r < 5; ++r) {
        V beta = zero;
        for (int j = 0; j <= r; ++j) beta = hn::Add(beta, hn::Mul(hn::Set(d, kWeight4[r][j]), a[j]));
        decreasing = hn::And(decreasing, hn::Gt(beta, slope_threshold));
      }
      cross = hn::Or(cross, decreasing);
    }
    child[dir] = hn::IfThenElseZero(hn::AndNot(none, cross), hn::Set(d, 1.0));
    any_unknown = hn::Or(any_unknown, hn::Not(hn::Or(none, cross)));
  }
  status = Settle(d, status, any_unknown, kFallback);
  const V split = hn::Add(hn::Set(d, kSplit), hn::Add(child[0], hn::Add(child[1], child[1])));
  // Neither half recursed into: d > 0 on the whole section, FREE.
  status = Settle(d, status, hn::Eq(split, hn::Set(d, kSplit)), kGood);
  return hn::IfThenElse(hn::Eq(status, zero), split, status);
}

HWY_INLINE double LabelCode(CollisionLabel label) {
  return label == CollisionLabel::kCollides ? kBad
         : label == CollisionLabel::kUndecided ? kUndecidedCode
                                               : kGood;
}

// Deepest section the lanes follow (keys below have one bit per level), and the ring's size.
constexpr int kMaxCollisionDepth = 50;
constexpr int kCollisionQueue = 4096;

// Algorithm 1 for the live (candidate, obstacle) pairs of a block and a group of spheres and boxes
// (pair p = slot * kBatchBlock + candidate): codes[p] gets kGood = FREE, kBad = COLLIDES or
// kUndecidedCode, except that once one of a candidate's pairs is known to be COLLIDES,
// collided[candidate] is set and its other pairs may be left unfinished (the scene's label is
// COLLIDES whatever they are).
//
// The end points are tested in lanes, a vector of pairs at a time; then the scalar recursion's tree
// of every pair is followed with all their sections in one first-in first-out ring, a vector of
// sections at a time (as the feasibility test does), so pairs of different obstacles share
// vectors. Unlike the feasibility test, the order matters: the scalar CHECKSECTION returns the
// first section result that is not FREE in depth-first order (forward half before backward half),
// so a section carries its place in that order as a key (one bit per level, 1 = backward, the
// first level in the highest bit: keys of different leaves compare as their depth-first order).
// Per pair, the lanes keep the leaf with the lowest key that is not FREE and drop sections beyond
// it: the label is that leaf's, FREE when there is none. A section the lanes cannot follow gets
// the scalar kernel's own step (CollisionSections::Expand) and its children go back to the ring.
// One function on purpose (longer than the ~120 lines the rest of the code keeps to): its SIMD
// lane state stays in registers from one step to the next; split into functions, the vectors would
// go through memory or depend on forced inlining of every piece.
void ConvexPairsImpl(const TrajectoryBlock& block, const ConvexObstacle* const* obstacles,
                     int obstacle_count, double vehicle_radius, double min_section_time,
                     const uint8_t* live, double* codes, uint8_t* collided, uint8_t* used_scalar,
                     BatchCounters* counters) {
  const D d;
  const size_t N = hn::Lanes(d);
  CandidateTable ct;
  ObstacleTable ot;
  FillCandidateTable(d, block, &ct);
  FillObstacleTable(obstacles, obstacle_count, vehicle_radius, &ot);

  // The scalar kernel's steps for the sections the lanes cannot follow, per pair.
  static thread_local std::vector<std::optional<CollisionSections>> scalar_pool(kBatchPairs);
  std::vector<std::optional<CollisionSections>>& scalar = scalar_pool;
  auto scalar_of = [&](int p) -> const CollisionSections& {
    if (!scalar[p]) {
      scalar[p].emplace(block.Get(p % kBatchBlock), *obstacles[p / kBatchBlock], vehicle_radius,
                        min_section_time);
      used_scalar[p] = 1;
    }
    return *scalar[p];
  };

  // The pairs, and per pair its tree's state.
  alignas(64) int64_t candidate[kBatchBlock] = {}, slot[kBatchBlock] = {};
  alignas(64) double tss[kBatchBlock] = {}, tfs[kBatchBlock] = {}, out[kBatchBlock],
      root[kBatchBlock];
  int pair[kBatchBlock] = {};
  uint64_t keys[kBatchBlock] = {};
  int depths[kBatchBlock] = {};
  std::fill(collided, collided + kBatchBlock, 0);
  int pairs[kBatchPairs];
  int pair_count = 0;
  constexpr uint64_t kNoLeaf = ~uint64_t{0};
  uint64_t first_key[kBatchPairs];  // lowest key of a leaf not FREE so far
  double first_code[kBatchPairs];
  int in_ring[kBatchPairs];  // sections of the pair pushed and not yet done
  for (int p = 0; p < obstacle_count * kBatchBlock; ++p) {  // branch-free: live[] is random
    used_scalar[p] = 0;
    codes[p] = kGood;
    pairs[pair_count] = p;
    pair_count += live[p] != 0;
    first_key[p] = kNoLeaf;
    first_code[p] = kGood;
    in_ring[p] = 0;
  }
  auto fill = [&](int k, int p) {
    pair[k] = p;
    candidate[k] = p % kBatchBlock;
    slot[k] = p / kBatchBlock;
  };

  static_assert((kCollisionQueue & (kCollisionQueue - 1)) == 0, "the ring's size is a power of 2");
  struct Sections {
    int pair[kCollisionQueue];
    double ts[kCollisionQueue];
    double tf[kCollisionQueue];
    uint64_t key[kCollisionQueue];
    int depth[kCollisionQueue];
    int head = 0, size = 0;
    int Slot(int k) const { return (head + k) & (kCollisionQueue - 1); }
    void Push(int p, double from, double to, uint64_t place, int level) {
      const int s = Slot(size++);
      pair[s] = p;
      ts[s] = from;
      tf[s] = to;
      key[s] = place;
      depth[s] = level;
    }
  };
  static thread_local Sections open;
  open.head = 0;
  open.size = 0;
  auto leaf = [&](int p, uint64_t key, double code) {
    if (key < first_key[p]) {
      first_key[p] = key;
      first_code[p] = code;
    }
  };
  uint64_t lane_sections = 0, scalar_sections = 0;
  // One section's outcome (SectionCodes' code): a leaf, or its children into the ring. The
  // section was counted in in_ring[p].
  auto settle = [&](int p, double code, double ts, double tf, uint64_t key, int depth) {
    if (code != kGood) {
      // The children, [t_split, tf] then [ts, t_split] from the lanes, or the scalar kernel's.
      CollisionSections::Step step;
      bool expand = true;
      if (code == kFallback) {
        ++scalar_sections;
        step = scalar_of(p).Expand(ts, tf);
        if (step.count == 0) {
          if (step.label != CollisionLabel::kFree) leaf(p, key, LabelCode(step.label));
          expand = false;
        }
      } else if (code < kSplit) {
        leaf(p, key, code);
        expand = false;
      } else {
        const int split = static_cast<int>(code - kSplit);
        const double t_split = 0.5 * (ts + tf);  // bitwise the scalar kernel's
        if (split & 1) {
          step.ts[step.count] = t_split;
          step.tf[step.count++] = tf;
        }
        if (split & 2) {
          step.ts[step.count] = ts;
          step.tf[step.count++] = t_split;
        }
      }
      if (expand) {
        if (depth + 1 > kMaxCollisionDepth || open.size + 2 > kCollisionQueue) {
          // Too deep or too many for the ring: the scalar recursion takes the whole subtree.
          ++scalar_sections;
          const CollisionLabel label = scalar_of(p).Check(ts, tf);
          if (label != CollisionLabel::kFree) leaf(p, key, LabelCode(label));
        } else {
          for (int j = 0; j < step.count; ++j) {
            const uint64_t child_key = key | (j ? uint64_t{1} << (62 - depth) : 0);
            if (child_key < first_key[p]) {
              open.Push(p, step.ts[j], step.tf[j], child_key, depth + 1);
              ++in_ring[p];
            }
          }
        }
      }
    }
    // Finished: no section of the pair left in the ring or in this vector (sections beyond the
    // first leaf only leave lazily, so this may come later than it could).
    if (--in_ring[p] == 0 && first_code[p] == kBad) collided[p % kBatchBlock] = 1;
  };

  // End points and the root section [0, T], a vector of live pairs at a time (most pairs end
  // there); the root's children go to the ring.
  const V zero = hn::Zero(d);
  const V min_time = hn::Set(d, min_section_time);
  for (int first = 0; first < pair_count; first += static_cast<int>(N)) {
    const int take = std::min(static_cast<int>(N), pair_count - first);
    for (int k = 0; k < static_cast<int>(N); ++k) fill(k, pairs[first + std::min(k, take - 1)]);
    PairLanes lanes;
    GatherPairs(d, ct, ot, candidate, slot, &lanes);
    const DI di;
    const V T = PickField(d, ct.f[kDurationField], MakeTableIndex(d, hn::Load(di, candidate)));
    hn::Store(EndpointCodes(d, lanes, T), d, out);
    hn::Store(T, d, tfs);
    hn::Store(SectionCodes(d, lanes.o, lanes.c, lanes.delta_x, zero, T, lanes.inflation, min_time),
              d, root);
    lane_sections += static_cast<uint64_t>(take);
    for (int k = 0; k < take; ++k) {
      const int p = pair[k];
      if (out[k] == kFallback) {
        out[k] = scalar_of(p).EndPoints() == CollisionLabel::kCollides ? kBad : kOpen;
      }
      codes[p] = out[k];
      if (out[k] == kBad) {
        collided[p % kBatchBlock] = 1;
        continue;
      }
      in_ring[p] = 1;
      settle(p, root[k], 0.0, tfs[k], 0, 0);
    }
  }

  while (open.size > 0) {
    // A vector of live sections: before their pair's first leaf so far, of candidates not known
    // to collide.
    int take = 0;
    while (open.size > 0 && take < static_cast<int>(N)) {
      const int from = open.head;
      open.head = open.Slot(1);
      --open.size;
      const int p = open.pair[from];
      if (open.key[from] > first_key[p] || collided[p % kBatchBlock]) {
        --in_ring[p];
        continue;
      }
      fill(take, p);
      tss[take] = open.ts[from];
      tfs[take] = open.tf[from];
      keys[take] = open.key[from];
      depths[take] = open.depth[from];
      ++take;
    }
    if (take == 0) break;
    for (int k = take; k < static_cast<int>(N); ++k) {  // padding: a copy of the first
      fill(k, pair[0]);
      tss[k] = tss[0];
      tfs[k] = tfs[0];
    }
    {
      PairLanes lanes;
      GatherPairs(d, ct, ot, candidate, slot, &lanes);
      hn::Store(SectionCodes(d, lanes.o, lanes.c, lanes.delta_x, hn::Load(d, tss), hn::Load(d, tfs),
                             lanes.inflation, min_time),
                d, out);
    }
    lane_sections += static_cast<uint64_t>(take);
    for (int k = 0; k < take; ++k) settle(pair[k], out[k], tss[k], tfs[k], keys[k], depths[k]);
  }
  for (int i = 0; i < pair_count; ++i) {
    const int p = pairs[i];
    if (codes[p] == kOpen) codes[p] = first_code[p];
    if (used_scalar[p]) scalar[p].reset();
  }
  if (counters) {
    counters->collision_sections += lane_sections + scalar_sections;
    counters->collision_scalar_sections += scalar_sections;
  }
}

// ---------------------------------------------------------------- broad phase

// TrajectorySectionBounds (kernels/convex_obstacle.cc) for every lane (the same operations, the
// Taylor shift's multiply-adds fused), and each lane's bound on how far its boxes may be from the
// scalar ones: any lane whose touch test is not clear by it goes to the scalar test.
void SectionBoundsImpl(const TrajectoryBlock& block, BlockSectionBounds* out) {
  const D d;
  const size_t N = hn::Lanes(d);
  for (size_t i = 0; i < static_cast<size_t>(kBatchBlock); i += N) {
    const V T = hn::Load(d, block.duration + i);
    V c[6][3];
    LoadPathCoefficients(d, block, i, c);
    V scale = hn::Zero(d);
    {
      V power = hn::Set(d, 1.0);
      for (int m = 0; m < 6; ++m) {
        scale = hn::Add(scale, hn::Mul(power, Sum3(hn::Abs(c[m][0]), hn::Abs(c[m][1]), hn::Abs(c[m][2]))));
        power = hn::Mul(power, T);
      }
    }
    const V tol = hn::Add(hn::Mul(hn::Set(d, kSafety), scale), hn::Set(d, 1e-300));
    hn::Store(tol, d, out->tolerance + i);
    V union_lo[3], union_hi_plus_tol[3];
    const V h = hn::Div(T, hn::Set(d, 2.0 * kBroadPhaseSections));
    for (int section = 0; section < kBroadPhaseSections; ++section) {
      const V mid = hn::Mul(hn::Set(d, 2.0 * section + 1), h);
      for (int k = 0; k < 3; ++k) {
        V b[6];
        for (int m = 0; m < 6; ++m) b[m] = c[m][k];
        for (int a = 0; a < 5; ++a) {
          for (int j = 4; j >= a; --j) b[j] = hn::MulAdd(mid, b[j + 1], b[j]);  // see ThrustAt
        }
        V reach = hn::Zero(d), h_power = hn::Set(d, 1.0);
        for (int m = 1; m < 6; ++m) {
          h_power = hn::Mul(h_power, h);
          reach = hn::Add(reach, hn::Mul(hn::Abs(b[m]), h_power));
        }
        reach = hn::Add(hn::Mul(reach, hn::Set(d, 1 + 1e-12)), hn::Set(d, 1e-12));
        const V lo = hn::Sub(b[0], reach), hi = hn::Add(b[0], reach);
        const V hi_plus_tol = hn::Add(hi, tol);
        hn::Store(lo, d, out->lo[section][k] + i);
        hn::Store(hi, d, out->hi[section][k] + i);
        hn::Store(hn::Add(lo, tol), d, out->lo_plus_tolerance[section][k] + i);
        hn::Store(hi_plus_tol, d, out->hi_plus_tolerance[section][k] + i);
        union_lo[k] = section == 0 ? lo : hn::Min(union_lo[k], lo);
        union_hi_plus_tol[k] = section == 0 ? hi_plus_tol : hn::Max(union_hi_plus_tol[k], hi_plus_tol);
      }
    }
    for (int k = 0; k < 3; ++k) {
      hn::Store(union_lo[k], d, out->union_lo[k] + i);
      hn::Store(union_hi_plus_tol[k], d, out->union_hi_plus_tolerance[k] + i);
    }
  }
}

// Per lane, as bit i of the masks: `touched` when the obstacle's bounds [lo, hi] clearly overlap
// a section box, `missed` when they clearly miss every one; neither when that is not clear by the
// lane's tolerance. Per (section, axis): overlap when lo_s + tol <= hi and lo + tol <= hi_s, miss
// when lo_s > hi + tol or lo > hi_s + tol; every sum is the one the block's bounds or the
// obstacle's vector hold, so the answers are those of testing each section in turn. Missing the
// sections' union on one axis (union_lo > hi + tol, or lo > max_s (hi_s + tol)) is missing every
// section on that axis, exactly; a vector whose lanes all do that skips the sections. (Exactly for
// bounds without NaN: Highway's Min / Max differ between targets on NaN. Finite coefficients give
// a NaN box only when the lane's scale, and so its tolerance, has overflowed to inf, which makes
// every miss test false: the lane is then never skipped.)
void TouchCodesImpl(const BlockSectionBounds& bounds, const double* lo, const double* hi,
                    uint32_t* touched_bits, uint32_t* missed_bits) {
  const D d;
  const size_t N = hn::Lanes(d);
  static_assert(hn::MaxLanes(D()) <= 8, "one byte of mask bits a vector");
  uint32_t touched_all = 0, missed_all = 0;
  const M none = hn::FirstN(d, 0), every = hn::Not(none);
  for (size_t i = 0; i < static_cast<size_t>(kBatchBlock); i += N) {
    const V tol = hn::Load(d, bounds.tolerance + i);
    V olo[3], ohi[3], olo_plus_tol[3], ohi_plus_tol[3];
    M union_miss = none;
    for (int k = 0; k < 3; ++k) {
      olo[k] = hn::Set(d, lo[k]);
      ohi[k] = hn::Set(d, hi[k]);
      olo_plus_tol[k] = hn::Add(olo[k], tol);
      ohi_plus_tol[k] = hn::Add(ohi[k], tol);
      union_miss = hn::Or(union_miss,
                          hn::Or(hn::Gt(hn::Load(d, bounds.union_lo[k] + i), ohi_plus_tol[k]),
                                 hn::Gt(olo[k], hn::Load(d, bounds.union_hi_plus_tolerance[k] + i))));
    }
    M touched = none, all_miss = union_miss;
    if (!hn::AllTrue(d, union_miss)) {
      all_miss = every;
      for (int section = 0; section < kBroadPhaseSections; ++section) {
        M overlap = every, miss = none;
        for (int k = 0; k < 3; ++k) {
          const V slo = hn::Load(d, bounds.lo[section][k] + i);
          const V shi = hn::Load(d, bounds.hi[section][k] + i);
          const V slo_plus_tol = hn::Load(d, bounds.lo_plus_tolerance[section][k] + i);
          const V shi_plus_tol = hn::Load(d, bounds.hi_plus_tolerance[section][k] + i);
          overlap = hn::And(overlap, hn::And(hn::Le(slo_plus_tol, ohi[k]), hn::Le(olo_plus_tol[k], shi)));
          miss = hn::Or(miss, hn::Or(hn::Gt(slo, ohi_plus_tol[k]), hn::Gt(olo[k], shi_plus_tol)));
        }
        touched = hn::Or(touched, overlap);
        all_miss = hn::And(all_miss, miss);
      }
    }
    uint8_t bits[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    hn::StoreMaskBits(d, touched, bits);
    touched_all |= static_cast<uint32_t>(bits[0]) << i;
    hn::StoreMaskBits(d, hn::AndNot(touched, all_miss), bits);
    missed_all |= static_cast<uint32_t>(bits[0]) << i;
  }
  *touched_bits = touched_all;
  *missed_bits = missed_all;
}

const char* TargetNameImpl() { return hwy::TargetName(HWY_TARGET); }

}  // namespace HWY_NAMESPACE
}  // namespace rapidplan
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace rapidplan {

HWY_EXPORT(GenerateBlockImpl);
HWY_EXPORT(MinJerkCostBlockImpl);
HWY_EXPORT(FeasibilityCodesImpl);
HWY_EXPORT(ConvexPairsImpl);
HWY_EXPORT(SectionBoundsImpl);
HWY_EXPORT(TouchCodesImpl);
HWY_EXPORT(TargetNameImpl);

namespace {
constexpr double kGoodCode = 1, kBadCode = 2, kUndecidedLaneCode = 3;

bool Active(const TrajectoryBlock& block, const uint8_t* active, int i) {
  return i < block.count && (active == nullptr || active[i] != 0);
}
}  // namespace

const char* SimdTargetName() { return HWY_DYNAMIC_DISPATCH(TargetNameImpl)(); }

std::vector<int64_t> AvailableSimdTargets() { return hwy::SupportedAndGeneratedTargets(); }

std::string SimdTargetName(int64_t target) { return hwy::TargetName(target); }

void ForceSimdTargetForTest(int64_t target) { hwy::SetSupportedTargetsForTest(target); }

void GenerateBlock(const VehicleState& initial, const EndBlock& ends, TrajectoryBlock* out) {
  HWY_DYNAMIC_DISPATCH(GenerateBlockImpl)(initial, ends, out);
}

void MinJerkCostBlock(const TrajectoryBlock& block, double cost[kBatchBlock]) {
  HWY_DYNAMIC_DISPATCH(MinJerkCostBlockImpl)(block, cost);
}

void CheckInputFeasibilityBlock(const TrajectoryBlock& block, const Vec3& gravity,
                                const VehicleLimits& limits, const uint8_t* active,
                                Feasibility out[kBatchBlock], BatchCounters* counters) {
  uint8_t live[kBatchBlock];
  bool any = false;
  for (int i = 0; i < kBatchBlock; ++i) {
    live[i] = Active(block, active, i) ? 1 : 0;
    any |= live[i] != 0;
  }
  if (!any) return;
  alignas(64) double codes[kBatchBlock];
  HWY_DYNAMIC_DISPATCH(FeasibilityCodesImpl)(block, gravity, limits, live, codes);
  for (int i = 0; i < kBatchBlock; ++i) {
    if (!live[i]) continue;
    if (counters) ++counters->feasibility_lanes;
    if (codes[i] == kGoodCode) {
      out[i] = Feasibility::kFeasible;
    } else if (codes[i] == kBadCode) {
      out[i] = Feasibility::kInfeasible;
    } else if (codes[i] == kUndecidedLaneCode) {
      out[i] = Feasibility::kUndecided;
    } else {
      if (counters) ++counters->feasibility_fallbacks;
      out[i] = CheckInputFeasibility(block.Get(i), gravity, limits);
    }
  }
}

namespace {

bool RunsInLanes(const ConvexObstacle& obstacle) {
  return obstacle.kind == ConvexObstacle::Kind::kSphere || obstacle.kind == ConvexObstacle::Kind::kBox;
}

// Algorithm 1 for the live pairs of a block and a group of at most kBatchBlock spheres and boxes
// (pair p = slot * kBatchBlock + candidate), counted per pair; see ConvexPairsImpl.
void GroupLabels(const TrajectoryBlock& block, const ConvexObstacle* const* group, int count,
                 double vehicle_radius, double min_section_time, const uint8_t* live,
                 CollisionLabel* out, uint8_t collided[kBatchBlock], BatchCounters* counters) {
  alignas(64) double codes[kBatchPairs];
  uint8_t used_scalar[kBatchPairs];
  HWY_DYNAMIC_DISPATCH(ConvexPairsImpl)(block, group, count, vehicle_radius, min_section_time,
                                        live, codes, collided, used_scalar, counters);
  // Every pair's label (a pair not live has code kGood, used_scalar 0; its label is not read).
  uint64_t lanes = 0, fallbacks = 0;
  for (int p = 0; p < count * kBatchBlock; ++p) {
    out[p] = codes[p] == kBadCode         ? CollisionLabel::kCollides
             : codes[p] == kUndecidedLaneCode ? CollisionLabel::kUndecided
                                               : CollisionLabel::kFree;
    lanes += live[p] != 0;
    fallbacks += used_scalar[p];
  }
  if (counters) {
    counters->collision_lanes += lanes;
    counters->collision_fallbacks += fallbacks;
  }
}

// The scalar kernel for a kind that does not run in lanes (cylinders, polytopes).
CollisionLabel ScalarLabel(const TrajectoryBlock& block, int i, const ConvexObstacle& obstacle,
                           double vehicle_radius, double min_section_time, BatchCounters* counters) {
  if (counters) {
    ++counters->collision_lanes;
    ++counters->collision_fallbacks;
  }
  return CheckCollision(block.Get(i), obstacle, vehicle_radius, min_section_time);
}

}  // namespace

void CheckCollisionBlock(const TrajectoryBlock& block, const ConvexObstacle& obstacle,
                         double vehicle_radius, double min_section_time, const uint8_t* active,
                         CollisionLabel out[kBatchBlock], BatchCounters* counters) {
  uint8_t live[kBatchBlock];
  for (int i = 0; i < kBatchBlock; ++i) live[i] = Active(block, active, i) ? 1 : 0;
  if (RunsInLanes(obstacle)) {
    // One pair per candidate, so collided[] adds nothing to the labels.
    const ConvexObstacle* group[1] = {&obstacle};
    uint8_t collided[kBatchBlock];
    CollisionLabel labels[kBatchBlock];
    GroupLabels(block, group, 1, vehicle_radius, min_section_time, live, labels, collided, counters);
    for (int i = 0; i < kBatchBlock; ++i) {
      if (live[i]) out[i] = labels[i];
    }
    return;
  }
  for (int i = 0; i < kBatchBlock; ++i) {
    if (live[i]) out[i] = ScalarLabel(block, i, obstacle, vehicle_radius, min_section_time, counters);
  }
}

// Calls f(i) for every set bit i of `bits`, lowest first.
template <typename F>
inline void ForEachLane(uint32_t bits, F&& f) {
  for (; bits != 0; bits &= bits - 1) f(__builtin_ctz(bits));
}

// A scene's label is COLLIDES when one obstacle's is, whichever: the lanes take the spheres and
// boxes first, obstacle by obstacle, each for the candidates not yet shown colliding; the scalar
// kernel then takes the other kinds for the candidates left. As in the scalar scene check, a
// static obstacle the broad-phase test shows untouched is free for that candidate: the test runs
// in lanes (SectionBoundsImpl is bitwise TrajectorySectionBounds; the scalar test decides any lane
// whose answer is not clear by its tolerance).
void CheckCollisionBlock(const TrajectoryBlock& block, const ConvexScene& scene,
                         double vehicle_radius, double min_section_time, const uint8_t* active,
                         CollisionLabel out[kBatchBlock], BatchCounters* counters) {
  static_assert(kBatchBlock <= 32, "lane sets fit a uint32_t");
  // Lane sets as bit masks (bit i: lane i): which lanes are open and which pairs are live are as
  // good as random to a branch predictor, so the bookkeeping loops over set bits, not over bytes.
  uint32_t open_bits = 0, undecided_bits = 0;
  for (int i = 0; i < kBatchBlock; ++i) {
    if (!Active(block, active, i)) continue;
    open_bits |= 1u << i;
    out[i] = CollisionLabel::kFree;
  }
  auto take = [&](int i, CollisionLabel label) {
    if (label == CollisionLabel::kCollides) {
      out[i] = CollisionLabel::kCollides;
      open_bits &= ~(1u << i);
    } else if (label == CollisionLabel::kUndecided) {
      undecided_bits |= 1u << i;
    }
  };
  static thread_local BlockSectionBounds bounds;
  bool have_bounds = false;
  // The scalar boxes of the lanes whose test was not clear (bit i of have_scalar_bounds: computed);
  // rare, so left uninitialised until needed.
  static thread_local SectionBounds scalar_bounds[kBatchBlock];
  uint32_t have_scalar_bounds = 0;
  // The open lanes whose candidate may touch `obstacle`, as bits and as live[] (0 or 1 per lane).
  auto near = [&](const ConvexObstacle& obstacle, uint8_t live[kBatchBlock]) -> uint32_t {
    uint32_t near_bits = open_bits;
    if (!obstacle.moving) {
      if (!have_bounds) {
        HWY_DYNAMIC_DISPATCH(SectionBoundsImpl)(block, &bounds);
        have_bounds = true;
      }
      Eigen::Array3d lo, hi;
      InflatedBounds(obstacle, vehicle_radius, &lo, &hi);
      uint32_t touched = 0, skipped = 0;
      HWY_DYNAMIC_DISPATCH(TouchCodesImpl)(bounds, lo.data(), hi.data(), &touched, &skipped);
      ForEachLane(open_bits & ~(touched | skipped), [&](int i) {  // not clear: the scalar test
        if (!(have_scalar_bounds >> i & 1)) {
          scalar_bounds[i] = TrajectorySectionBounds(block.Get(i));
          have_scalar_bounds |= 1u << i;
        }
        if (!TouchesAnySection(scalar_bounds[i], lo, hi)) skipped |= 1u << i;
      });
      skipped &= open_bits;
      near_bits &= ~skipped;
      if (counters) counters->broad_phase_skips += static_cast<uint64_t>(__builtin_popcount(skipped));
    }
    for (int i = 0; i < kBatchBlock; ++i) live[i] = static_cast<uint8_t>(near_bits >> i & 1);
    return near_bits;
  };
  // The spheres and boxes in groups of up to kBatchBlock, each group's pairs in one ring.
  const ConvexObstacle* group[kBatchBlock];
  uint32_t group_bits[kBatchBlock];
  uint8_t live[kBatchPairs];
  CollisionLabel labels[kBatchPairs];
  size_t next = 0;
  while (open_bits != 0) {
    int count = 0;
    for (; next < scene.obstacles.size() && count < kBatchBlock; ++next) {
      const ConvexObstacle& obstacle = scene.obstacles[next];
      if (!RunsInLanes(obstacle)) continue;
      const uint32_t near_bits = near(obstacle, live + count * kBatchBlock);
      if (near_bits == 0) continue;
      group_bits[count] = near_bits;
      group[count++] = &obstacle;
    }
    if (count == 0) break;
    uint8_t collided[kBatchBlock];
    GroupLabels(block, group, count, vehicle_radius, min_section_time, live, labels, collided,
                counters);
    // A lane is COLLIDES once any of its pairs is, whichever: the order of the takes does not
    // change the labels.
    ForEachLane(open_bits, [&](int i) {
      if (collided[i]) take(i, CollisionLabel::kCollides);
    });
    for (int j = 0; j < count; ++j) {
      ForEachLane(group_bits[j] & open_bits, [&](int i) { take(i, labels[j * kBatchBlock + i]); });
    }
  }
  for (const ConvexObstacle& obstacle : scene.obstacles) {
    if (open_bits == 0) break;
    if (RunsInLanes(obstacle)) continue;
    uint8_t live_one[kBatchBlock];
    ForEachLane(near(obstacle, live_one), [&](int i) {
      take(i, ScalarLabel(block, i, obstacle, vehicle_radius, min_section_time, counters));
    });
  }
  ForEachLane(open_bits & undecided_bits, [&](int i) { out[i] = CollisionLabel::kUndecided; });
}

}  // namespace rapidplan
#endif  // HWY_ONCE
