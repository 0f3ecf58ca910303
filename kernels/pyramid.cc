// Pyramid inflation (section 6.3) and Algorithm 2; see pyramid.h for the contract.
//
// Notation. D_j = OccupiedFrom of pixel j; r' = r + kClearanceMargin; l = fov_free_within.
// For a pixel-coordinate line u = a the plane through the apex is fx x - (a - cx) z = 0; with
// N(a) = hypot(fx, a - cx), a point p with depth z that projects to u_p satisfies
//     (fx p.x - (a - cx) z) / N(a) = z (u_p - a) / N(a),                                  (*)
// so the distance from p to that plane is z |u_p - a| / N(a) (the same with fy, cy, v).
//
// INFLATEPYRAMID(s), s at depth z_s projecting to pixel coordinates (u_s, v_s):
//  1. Fail fast: s behind the camera or outside the image; or D_p < z_s + r' for the pixel p
//     nearest to (u_s, v_s) (one read: no valid pyramid contains s, its base would have to be at
//     least z_s deep and r' in front of D_p).
//  2. Grow the expanded rectangle E (pixels) from p, one pixel per side per round, left, right,
//     top, bottom, while the new strip's minimum is >= z_s + r' (one DepthMinima query per strip).
//     D_E = the minimum of D over the WHOLE of E: the query pixel and every accepted strip
//     (so nothing inside the initial rectangle can be skipped).
//     E's faces are u_L = c0 - 0.5, u_R = c1 + 0.5, v_T = r0 - 0.5, v_B = r1 + 0.5.
//     The gallop (the same E and D_E, fewer queries). Every strip of rounds 1..m lies in E grown
//     by m on each open side, R(m), and together with E they make it up; so all of them pass iff
//     min R(m) >= z_s + r' (for m up to the first side meeting the image border, so that no side
//     closes before round m). Grow finds the largest such m by doubling and bisection with
//     rectangle queries (DepthMinima::RectMin: the columns' tables for R's whole blocks of rows,
//     the other rows read in lanes), applies those m rounds at once with D_E = min(D_E, min R(m)),
//     then runs round m + 1 a strip at a time: some side stops in it, as R(m + 1) fails (or, when
//     m reached the border, the side there closed). So at most 4 gallops, each O(log m)
//     rectangle queries, replace W + H strip queries; at 640x480 a pyramid's E is often hundreds
//     of pixels across. A rectangle query reads O(width of R x 2 kBlock) values, not O(1).
//  3. Shrink to the pyramid P: pixel rectangle Q inside E, faces moved inward by
//     delta_i = mu_i N_i pixels (N_i = N(face i of E)), base at depth d. Choose d and mu_i as
//     below.
//
// Why P keeps the invariant (every p in P is at distance >= r' from occupied-or-unknown space).
// Take p in P with depth z (0 <= z <= d). Let m_i be the inward unit normal of E's face i.
// By (*), m_i . p >= z mu_i for each i (p projects at least delta_i inside the face).
//  (a) Pixels of E. Their occupied parts lie at depth >= D_E >= d + r' (d <= D_E - r'), so
//      they are >= r' from p (depth difference alone).
//  (b) A pixel j outside E, beyond face i by g >= 0 whole pixels (e.g. column c0 - 1 - g for
//      the left face). Each of its occupied points q has q_z >= D_j and, by (*), lies on the far
//      side of face i's plane with -m_i . q >= q_z g / N_i >= D_j g / N_i. Hence
//          |p - q| >= m_i . (p - q) >= z mu_i + D_j g / N_i   and   |p - q| >= q_z - z >= D_j - z.
//      The first bound grows with z, the second shrinks; the second is >= r' for
//      z <= D_j - r'. So |p - q| >= r' for every z in [0, d] when
//          D_j >= d + r'   or   max(0, D_j - r') mu_i + D_j g / N_i >= r'.               (**)
//      (**) is monotone in D_j, so it may be checked with the minimum of D over a strip of
//      pixels with the same g: the rings around E, one strip per side per ring (the pixels at
//      Chebyshev distance g + 1 from E, corners on the left / right sides): O(1) each.
//      Pixels with D_j g / N_i >= r' need nothing; as D_j >= G (the image minimum), that holds
//      for every g >= r' N_i / G, which bounds the rings. For a strip with minimum D and gap g
//      that needs something, either D >= z_s + r' and we cap d at D - r' (the pyramid stays
//      as wide; its base gets shallower, but stays >= z_s), or D < z_s + r' and face i must
//      satisfy mu_i >= (r' - D g / N_i) / (D - r'), impossible when D <= r' (fail).
//  (c) Outside the field of view F (the cone of the image's faces) beyond l. Every point of P
//      lies on a ray through a pixel-coordinate point (u, v) of Q, p = z (ray at unit depth), so
//      by (*) its distance to the outside of F is z a(u, v), a = min over the image faces of
//      (pixel distance to the face / N(face)), and |p| = z k(u, v), k = |((u - cx) / fx,
//      (v - cy) / fy, 1)|. The sphere about p meets the outside of F only if z a < r', and then
//      only within |p| + r' of the focal point, which is free if z k + r' <= l. So a ray is safe
//      at every depth in [0, d] if d <= (l - r') / k or a >= rho k, rho = r' / (l - r')
//      (for z > (l - r') / k, z a >= rho (l - r') = r'). If l <= r' nothing is valid (the apex).
//      k is convex and each face's a is affine in (u, v), so both tests hold on all of Q iff they
//      hold at its four corners. With k_Q the largest k over Q's corners before any
//      field-of-view inset: if z_s <= (l - r') / k_Q, cap d there (no inset; the widest pyramid);
//      otherwise move Q's faces in from the image's by a common angle mu_F (Delta_i = mu_F N(i)
//      pixels), the smallest for which the four corners pass a >= rho k, by bisection (a smaller
//      Q has fewer rays, so passing is monotone in mu_F; mu_F = rho k_Q passes since then
//      a >= rho k_Q >= rho k at every corner).
//  (d) Beyond max_range: every D_j <= max_range, so the base, r' in front of D_E, is too.
// Among valid choices this picks, for the given E, the widest pyramid that contains s and is as
// deep as that width allows. The sphere about p can touch the boundary of what (a)-(d) exclude
// only at distance r' = r + margin, so it stays strictly away at distance r.
//
// Failure cache (Options::cache_failures). Inflation from pixel p at depth z (threshold
// t = z + r') failed with kNoValidPyramid, Grow having returned E with D_E = expanded_depth, and
// Shrink's rectangle Q before the field-of-view inset (empty if it failed before Q existed) does
// not contain (u_s, v_s). Then every later query s' with the same nearest pixel p, z' >= z,
// t' <= D_E and (u', v') outside Q fails too (kNoValidPyramid, as it passes the same O(1)
// fail-fast checks, which run before the cache), because:
//  - Grow(p, t') = Grow(p, t) exactly: every strip Grow accepted at t is >= D_E >= t', every
//    strip it rejected is < t <= t' (t' >= t as z' >= z and rounded addition is monotone), so
//    each comparison, hence the whole sequence of strips, E and D_E, is the same.
//  - With E fixed, the rings depend on E only; a ring with D <= r' fails for any z; a ring with
//    need > 0 widens mu_i at z' whenever it did at z (D < z + r' implies D < z' + r'), so
//    mu(z') >= mu(z) per face and Q(z') is inside Q(z) (or empty: a failure).
//  - The final pyramid's rectangle is inside Q(z') (set_rect only moves faces further in), and
//    kBuilt requires (u', v') in it; (u', v') is outside Q(z), so outside it.
// Not cached (not monotone in z): failures with the query inside Q (the field-of-view inset
// depends on Q, which shrinks with z, so a deeper query may need no inset at all). The cache
// is only ever consulted to fail, never to build or to answer FREE.
//
// Near-cut pyramids. (c) asks a whole pyramid's rays to be safe at every depth from the apex,
// and the worst depth is the smallest one where the sphere can reach past l, (l - r') / k: there
// a ray needs a >= rho k, rho = r' / (l - r') (0.25 at r' = 0.2 m, l = 1 m: about 30 pixels in
// from each border at 160x120), although at depth z the sphere only needs z a >= r'. A pyramid
// cut by a near plane z = z_n (a frustum: its points have z in [z_n, d]) is safe for the field of
// view when every ray of Q has a >= r' / z_n: for z >= z_n, z a >= r'. Its other conditions are
// (a), (b), (d) unchanged (they hold for every z in [0, d], so on the frustum). When the whole
// pyramid misses the query s (z_s, ray with a_s), and z_min = r' / a_s is below z_s by the
// minimum gap (below), Shrink builds the frustum with z_n = (z_min + z_s) / 2: the query's ray passes with slack, and the inset for the
// other rays comes by the same bisection as above (min over faces of an affine a: concave, so
// the corners decide). Its validity is computed for z >= z_n (1 - 1e-9), below the plane that
// Contains and Algorithm 2 use, so rounding in depth-monotone sections cannot slip under it.
// In Algorithm 2 a section walking from its deepest point can also leave through the near
// plane; z is monotone on the section, so that crossing is found by bisection (kept on the
// inside) and bounds the lateral-face search. What remains starts at depth ~z_n and is held by
// another pyramid, frustum or the near ball.
// The minimum gap (Options::near_cut_min_gap, default 1 %). Along a trajectory that runs into the
// floor surface z a = r' (heading out of the image at depth), each frustum ends on a face or near
// plane a little short of the floor, the next query starts there, and its frustum reaches only
// half of its own (smaller) gap deeper: the gaps shrink geometrically and the check never
// arrives (it builds frusta until the pyramid cap, and later checks walk the same nested frusta
// one by one). So Shrink builds a frustum only when z_s - z_min >= near_cut_min_gap z_s: a
// trajectory crossing the floor is refused a few frusta from it (it could not be certified
// there anyway), and every frustum built reaches >= half that gap below its query.
//
// The near ball. Let R0 = DepthImage::KnownFreeRadius(): min(l, max_range, min over pixels j of
// D_j k_j), k_j the shortest ray of pixel j (|p| / z). Every point p with |p| < R0 is known free:
// inside the field of view it lies in some pixel j's frustum at depth z <= |p| / k_j < D_j;
// outside it (behind the camera included) it is within l of the focal point; and z <= |p| is
// below max_range. So the sphere of radius r about any point within R0 - r' of the focal point
// stays in known free space (strictly: r' = r + margin). Pyramids lie inside the field of view,
// so a trajectory that starts at the apex heading out of the image, or swings out of it near the
// camera, is in no pyramid there; nor is the part of a frustum's path in front of its near
// plane. Algorithm 2 then tries the ball before giving up on a section: the section's
// Bernstein control points (per axis, on the section's time interval) lie in the ball, hence so
// does the curve (convex hull); inconclusive halves are subdivided up to kNearBallDepth times.
// Cost: ~60 flops per piece, spent only on sections the pyramids could not settle.
//
// Cost of one inflation: fail fast O(1) (one pixel read); otherwise growth <= W + H + 4 strip
// queries, each O(1) (with the gallop: a few per side plus O(log(W + H)) rectangle queries of
// O(W kBlock) each), rings <= 4 max(W, H) strip queries (far fewer when the nearest obstacle
// depth G is large compared with r' f), plus O(1) arithmetic: never a scan of the image. The
// DepthMinima themselves cost O(W H) once per request.
#include "kernels/pyramid.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "kernels/bernstein.h"
#include "kernels/polynomial_roots.h"

namespace rapidplan {
namespace {

int FloorLog2(unsigned n) { return 31 - __builtin_clz(n); }

// The end point's own section, as a fraction of T (see "The end point first" in Check).
constexpr double kEndTail = 1e-9;

// Monotone sections without roots. GETMONOTONICSECTIONS cuts [0, T] at the roots of the
// z-velocity z'(t), a quartic; a root solve is most of a check with whole pyramids. When
// z' has Bernstein coefficients on [0, T] all >= -kMonotoneDip / T (or all <= kMonotoneDip / T),
// z' >= -kMonotoneDip / T on [0, T] (convex hull), so z never falls by more than kMonotoneDip
// between two times: [0, T] is one section whose depth exceeds its deep end's by at most
// kMonotoneDip = 1e-12 m (plus the coefficients' rounding, ~1e-16 T sum |e_k|: 1e-15 m for a
// trajectory at a few m/s). That is six orders below kClearanceMargin (1e-6 m), which every pyramid
// keeps on top of r at its base and, through the field-of-view inset r' / z_n, on its near plane
// (a point kMonotoneDip below it lacks at most a kMonotoneDip <= 1e-12 m of that inset), so the
// sphere of radius r stays in known free space. A plain tolerance is needed: a trajectory ending
// at rest has z'(T) = z''(T) = 0, and its last two coefficients are rounding noise about 0.
// Otherwise (z' really changes sign) the roots cut [0, T].
// (DepthMonotoneOn and kMonotoneDip, pyramid.h, are defined below, outside this namespace.)

// Walking from `deep` towards `shallow`, the first time at which n . s(t) = t q(t) turns negative
// (the section leaves the face's half-space), or `shallow` if it never does. Pre-condition: the
// point at `deep` is on the inner side. Between consecutive roots q keeps its sign, so the sign
// at the midpoint decides; tangencies (no sign change) are walked through. `known_not_positive`:
// the caller has QuarticPositiveOn(q, lo, hi) false already (PositiveFaces' lanes, the bitwise
// same test on the same interval), so it is not run again.
double FaceExit(const double q[5], double deep, double shallow, bool known_not_positive = false) {
  const double lo = std::min(deep, shallow), hi = std::max(deep, shallow);
  if (!known_not_positive && QuarticPositiveOn(q, lo, hi)) return shallow;
  const RealRoots roots = RealRootsInInterval(q, 4, lo, hi);
  const bool forward = shallow >= deep;
  const double tolerance = 1e-12 * std::max(1.0, hi);
  double current = deep;
  for (int k = 0; k < roots.count; ++k) {
    const double root = roots.t[forward ? k : roots.count - 1 - k];
    if (std::abs(root - current) <= tolerance) continue;
    if (EvaluatePolynomial(q, 4, 0.5 * (current + root)) < 0) return current;
    current = root;
  }
  if (current != shallow && EvaluatePolynomial(q, 4, 0.5 * (current + shallow)) < 0) return current;
  return shallow;
}

// True when the quintic p(t) = sum_k c[k] t^k stays within `radius` of the origin on [lo, hi],
// shown by its Bernstein control points on pieces of the interval (see "The near ball").
constexpr int kNearBallDepth = 3;
bool InBall(const Eigen::Vector3d c[6], double lo, double hi, double radius, int depth = 0) {
  // e(w) = p(lo + (hi - lo) w), w in [0, 1], per axis; then beta_i = sum_{k<=i} C(i,k)/C(5,k) e_k.
  constexpr const auto& kWeight = kBernsteinWeight5;
  const double h = hi - lo;
  double beta[6][3];
  double magnitude = 0;
  for (int axis = 0; axis < 3; ++axis) {
    double e[6];
    for (int k = 0; k < 6; ++k) e[k] = c[k][axis];
    for (int i = 0; i < 5; ++i) {
      for (int j = 4; j >= i; --j) e[j] += lo * e[j + 1];
    }
    double scale = 1;
    for (int k = 0; k < 6; ++k) {
      e[k] *= scale;
      magnitude += std::abs(e[k]);
      scale *= h;
    }
    for (int i = 0; i < 6; ++i) {
      double b = 0;
      for (int k = 0; k <= i; ++k) b += kWeight[i][k] * e[k];
      beta[i][axis] = b;
    }
  }
  // Rounding in the shift and the weights is far below this margin.
  const double limit = radius - 1e-12 * (1 + magnitude);
  bool inside = limit > 0;
  for (int i = 0; i < 6 && inside; ++i) {
    inside = beta[i][0] * beta[i][0] + beta[i][1] * beta[i][1] + beta[i][2] * beta[i][2] <
             limit * limit;
  }
  if (inside) return true;
  if (depth >= kNearBallDepth || !(limit > 0)) return false;
  // Both ends must be inside for any piece containing them to pass; test them before splitting.
  const double mid = 0.5 * (lo + hi);
  return InBall(c, lo, mid, radius, depth + 1) && InBall(c, mid, hi, radius, depth + 1);
}

}  // namespace

const char* ToString(InflationStatus status) {
  switch (status) {
    case InflationStatus::kBuilt:
      return "built";
    case InflationStatus::kQueryOccupied:
      return "query point occupied";
    case InflationStatus::kOutsideFieldOfView:
      return "outside the field of view";
    case InflationStatus::kNoValidPyramid:
      return "no valid pyramid";
    case InflationStatus::kCapReached:
      return "pyramid cap reached";
    case InflationStatus::kBudgetExhausted:
      return "inflation budget exhausted";
    case InflationStatus::kInterrupted:
      return "inflation interrupted";
  }
  return "?";
}

// ---- DepthMinima ----

namespace {

// Per-thread pool of DepthMinima buffers. A buffer keeps its size when given back, so taking it
// again with a size it already has writes nothing (vector::resize only value-initialises
// elements it adds): after a thread's first request, no allocation and no page fault.
constexpr size_t kPoolSize = 8;
thread_local std::vector<std::vector<float>> buffer_pool;

int BlocksOf(int length) { return (length + DepthMinima::kBlock - 1) / DepthMinima::kBlock; }
int LevelsOf(int length) { return FloorLog2(static_cast<unsigned>(BlocksOf(length))) + 1; }

}  // namespace

DepthMinima::Lines::Buffer::Buffer(size_t size) {
  if (size == 0) return;
  // The smallest pooled buffer that is big enough, else the biggest (grown).
  int pick = -1;
  for (int i = 0; i < static_cast<int>(buffer_pool.size()); ++i) {
    const size_t have = buffer_pool[i].size();
    if (pick < 0) {
      pick = i;
      continue;
    }
    const size_t best = buffer_pool[pick].size();
    if (have >= size ? (best < size || have < best) : (best < size && have > best)) pick = i;
  }
  if (pick >= 0) {
    storage = std::move(buffer_pool[pick]);
    buffer_pool.erase(buffer_pool.begin() + pick);
  }
  if (storage.size() < size) storage.resize(size);
  data = storage.data();
}

DepthMinima::Lines::Buffer::~Buffer() {
  if (storage.empty()) return;
  if (buffer_pool.size() < kPoolSize) buffer_pool.push_back(std::move(storage));
}

DepthMinima::Lines::Lines(const float* source, int count, int length, int line_step, int step)
    : source_(source),
      count_(count),
      length_(length),
      line_step_(line_step),
      step_(step),
      blocks_(BlocksOf(length)),
      levels_(LevelsOf(length)),
      table_(static_cast<size_t>(count) * LevelsOf(length) * BlocksOf(length)) {
  built_.assign(count, 0);
}

// table_ is line-minor: entry (level, block, line) at (level * blocks_ + block) * count_ + line,
// so that a growing rectangle's strip queries, which walk adjacent lines, share cache lines.
void DepthMinima::Lines::Build(int line) const {
  auto entry = [&](int level, int block) {
    return &table_[(static_cast<size_t>(level) * blocks_ + block) * count_];
  };
  if (step_ == 1) {  // a row: its block minima in lanes, then the levels in its table column
    thread_local std::vector<float> minima;  // no allocation after a thread's first request
    minima.resize(std::max<size_t>(minima.size(), blocks_));
    BlockMinima(source_ + static_cast<size_t>(line) * line_step_, length_, kBlock, minima.data());
    for (int b = 0; b < blocks_; ++b) entry(0, b)[line] = minima[b];
    for (int level = 1; level < levels_; ++level) {
      const int half = 1 << (level - 1);
      for (int b = 0; b + (1 << level) <= blocks_; ++b) {
        entry(level, b)[line] = std::min(entry(level - 1, b)[line], entry(level - 1, b + half)[line]);
      }
    }
    built_[line] = 1;
    return;
  }
  // Columns (line_step_ == 1): all of them at once, since one column read alone would touch a
  // cache line per value. Block b's minima of every column are the lane-wise minimum of the rows
  // in that block, read contiguously, and each level is the lane-wise minimum of two rows of the
  // level below. The first inflation at 640x480 touches nearly every column anyway; with these
  // builds it takes ~0.15 ms instead of ~1 ms (a column copied at a time, and scalar minima: one
  // chain of dependent minss per block and for the global minimum).
  for (int b = 0; b < blocks_; ++b) {
    const int begin = b * kBlock, end = std::min(length_, begin + kBlock);
    float* minima = entry(0, b);
    std::copy(source_ + static_cast<size_t>(begin) * step_,
              source_ + static_cast<size_t>(begin) * step_ + count_, minima);
    for (int i = begin + 1; i < end; ++i) {
      LaneMin(minima, source_ + static_cast<size_t>(i) * step_, minima, count_);
    }
  }
  for (int level = 1; level < levels_; ++level) {
    const int half = 1 << (level - 1);
    for (int b = 0; b + (1 << level) <= blocks_; ++b) {
      LaneMin(entry(level - 1, b), entry(level - 1, b + half), entry(level, b), count_);
    }
  }
  std::fill(built_.begin(), built_.end(), 1);
}

float DepthMinima::Lines::MinBuilt(int line, int lo, int hi) const {
  const float* v = source_ + static_cast<size_t>(line) * line_step_;
  const size_t step = static_cast<size_t>(step_);
  auto scan = [v, step](int from, int to, float m) {  // four chains of dependent minss, not one
    float m1 = m, m2 = m, m3 = m;
    int i = from;
    for (; i + 3 <= to; i += 4) {
      m = std::min(m, v[i * step]);
      m1 = std::min(m1, v[(i + 1) * step]);
      m2 = std::min(m2, v[(i + 2) * step]);
      m3 = std::min(m3, v[(i + 3) * step]);
    }
    for (; i <= to; ++i) m = std::min(m, v[i * step]);
    return std::min(std::min(m, m1), std::min(m2, m3));
  };
  const int block_lo = lo / kBlock, block_hi = hi / kBlock;
  if (block_hi - block_lo < 2) return scan(lo + 1, hi, v[lo * step]);
  float m = scan(lo + 1, (block_lo + 1) * kBlock - 1, v[lo * step]);
  m = scan(block_hi * kBlock, hi, m);
  const int inner = block_hi - block_lo - 1;
  const int level = FloorLog2(static_cast<unsigned>(inner));
  const size_t row = static_cast<size_t>(level) * blocks_;
  return std::min(m, std::min(table_[(row + block_lo + 1) * count_ + line],
                              table_[(row + block_hi - (1 << level)) * count_ + line]));
}

DepthMinima::DepthMinima(const DepthImage& image)
    : image_(image),
      rows_(image.OccupiedFromRow(0), image.height(), image.width(), image.width(), 1),
      columns_(image.OccupiedFromRow(0), image.width(), image.height(), 1, image.width()) {}

float DepthMinima::GlobalMin() const {
  if (!global_min_known_) {
    global_min_ =
        MinOfFloats(image_.OccupiedFromRow(0), static_cast<size_t>(image_.width()) * image_.height());
    global_min_known_ = true;
  }
  return global_min_;
}

float DepthMinima::Lines::BandMin(int line_lo, int line_hi, int block_lo, int block_hi) const {
  if (step_ == 1) {  // rows are built one at a time
    for (int line = line_lo; line <= line_hi; ++line) {
      if (!built_[line]) Build(line);
    }
  } else if (!built_[line_lo]) {
    Build(line_lo);  // every column at once (one check, not one per line: this is a hot path)
  }
  const int level = FloorLog2(static_cast<unsigned>(block_hi - block_lo + 1));
  const size_t n = static_cast<size_t>(line_hi - line_lo + 1);
  auto run = [&](int block) {
    return &table_[(static_cast<size_t>(level) * blocks_ + block) * count_ + line_lo];
  };
  const int second = block_hi + 1 - (1 << level);
  const float m = MinOfFloats(run(block_lo), n);
  return second == block_lo ? m : std::min(m, MinOfFloats(run(second), n));
}

float DepthMinima::RectMin(int col_lo, int col_hi, int row_lo, int row_hi) const {
  const size_t cols = static_cast<size_t>(col_hi - col_lo + 1);
  auto rows = [&](int from, int to, float m) {
    if (from > to) return m;
    return std::min(m, MinOfRows(image_.OccupiedFromRow(from) + col_lo,
                                 static_cast<size_t>(image_.width()), to - from + 1, cols));
  };
  // The blocks of rows wholly inside [row_lo, row_hi] (block b: rows b kBlock up to
  // min(height, (b + 1) kBlock) - 1).
  const int height = image_.height();
  const int block_lo = (row_lo + kBlock - 1) / kBlock;
  const int block_hi = row_hi == height - 1 ? BlocksOf(height) - 1 : (row_hi + 1) / kBlock - 1;
  const float none = std::numeric_limits<float>::infinity();
  if (block_lo > block_hi) return rows(row_lo, row_hi, none);
  float m = columns_.BandMin(col_lo, col_hi, block_lo, block_hi);
  m = rows(row_lo, block_lo * kBlock - 1, m);
  return rows((block_hi + 1) * kBlock, row_hi, m);
}

// ---- GETMONOTONICSECTIONS without roots ("Monotone sections without roots" above) ----

bool DepthMonotoneOn(const double dz[5], double T) {
  double beta[5], magnitude;
  QuarticBernstein(dz, 0, T, beta, &magnitude);
  const double tolerance = kMonotoneDip / T;
  bool rising = true, falling = true;
  for (const double b : beta) {
    rising = rising && b >= -tolerance;  // NaN: neither
    falling = falling && b <= tolerance;
  }
  return rising || falling;
}

// ---- PyramidChecker: inflation ----

PyramidChecker::PyramidChecker(const DepthImage& image, const Options& options)
    : image_(image), options_(options), minima_(image) {}

double PyramidChecker::NearBallRadius() const {
  if (near_ball_radius_ < 0) {
    const double reach = image_.KnownFreeRadius();
    near_ball_radius_ = std::max(0.0, reach - (options_.vehicle_radius + kClearanceMargin));
  }
  return near_ball_radius_;
}

bool PyramidChecker::OutOfTime(Clock::time_point now, Clock::time_point start) const {
  if (now >= options_.deadline) return true;
  return options_.inflation_budget > Clock::duration::zero() &&
         stats_.inflation_time + (now - start) >= options_.inflation_budget;
}

namespace {

// Counts strip queries and looks at the clock every kClockStride of them, so that one inflation
// cannot overrun the budget by more than kClockStride queries (well under a microsecond). A
// rectangle query of the gallop counts as the strip queries its reads are worth (a strip query
// reads at most 2 kBlock + 2 values), so a wide one reads the clock before it runs: the overrun is
// then at most one rectangle query (~0.6 us at 640x480 with AVX-512, ~14 us on Highway's scalar
// target).
constexpr int kClockStride = 32;
int RectangleQueryCost(int cols, int rows) {
  const long values = static_cast<long>(cols) * (std::min(rows, 2 * (DepthMinima::kBlock - 1)) + 2);
  return static_cast<int>(
      std::min<long>(kClockStride, 1 + values / (2 * DepthMinima::kBlock + 2)));
}

}  // namespace

InflationStatus PyramidChecker::Grow(int col, int row, double threshold, Clock::time_point start,
                                     int rect[4], double* expanded_depth) {
  const int width = image_.width(), height = image_.height();
  int& c0 = rect[0];
  int& c1 = rect[1];
  int& r0 = rect[2];
  int& r1 = rect[3];
  c0 = c1 = col;
  r0 = r1 = row;
  double depth = image_.OccupiedFrom(col, row);
  bool open[4] = {(c0 > 0), (c1 < width - 1), (r0 > 0), (r1 < height - 1)};
  int since_clock = 0;
  auto out_of_time = [&](int cost) {  // before a query worth `cost` strip queries
    since_clock += cost;
    if (since_clock >= kClockStride) {
      since_clock = 0;
      if (OutOfTime(Now(), start)) return true;
    }
    ++stats_.strip_queries;
    return false;
  };
  while (open[0] || open[1] || open[2] || open[3]) {
    if (options_.gallop) {
      // The gallop: m whole rounds at once, the most for which E grown by m on every open side has
      // its minimum >= threshold (doubling, then bisection; rectangle queries), or 0.
      int reach = std::numeric_limits<int>::max();  // rounds before an open side meets the border
      if (open[0]) reach = std::min(reach, c0);
      if (open[1]) reach = std::min(reach, width - 1 - c1);
      if (open[2]) reach = std::min(reach, r0);
      if (open[3]) reach = std::min(reach, height - 1 - r1);
      auto grown_min = [&](int m, float* min) {  // false when out of time
        const int lo_col = open[0] ? c0 - m : c0, hi_col = open[1] ? c1 + m : c1;
        const int lo_row = open[2] ? r0 - m : r0, hi_row = open[3] ? r1 + m : r1;
        if (out_of_time(RectangleQueryCost(hi_col - lo_col + 1, hi_row - lo_row + 1))) return false;
        *min = minima_.RectMin(lo_col, hi_col, lo_row, hi_row);
        return true;
      };
      int passed = 0, failed = reach + 1;  // grown by `passed` passes; by `failed`, not (or beyond)
      float passed_min = 0;
      for (int step = 1; passed < reach; step *= 2) {
        const int m = std::min(reach, passed + step);
        float v;
        if (!grown_min(m, &v)) return InflationStatus::kInterrupted;
        if (!(v >= threshold)) {
          failed = m;
          break;
        }
        passed = m;
        passed_min = v;
      }
      while (failed - passed > 1 && failed <= reach) {
        const int m = passed + (failed - passed) / 2;
        float v;
        if (!grown_min(m, &v)) return InflationStatus::kInterrupted;
        if (v >= threshold) {
          passed = m;
          passed_min = v;
        } else {
          failed = m;
        }
      }
      if (passed > 0) {
        depth = std::min<double>(depth, passed_min);
        if (open[0]) open[0] = (c0 -= passed) > 0;
        if (open[1]) open[1] = (c1 += passed) < width - 1;
        if (open[2]) open[2] = (r0 -= passed) > 0;
        if (open[3]) open[3] = (r1 += passed) < height - 1;
      }
    }
    // One round a strip at a time: at least one side stops in it (unless every open side met
    // the border in the gallop), as E grown by passed + 1 fails.
    for (int side = 0; side < 4; ++side) {
      if (!open[side]) continue;
      if (out_of_time(1)) return InflationStatus::kInterrupted;
      float strip;
      switch (side) {
        case 0:
          strip = minima_.ColumnMin(c0 - 1, r0, r1);
          break;
        case 1:
          strip = minima_.ColumnMin(c1 + 1, r0, r1);
          break;
        case 2:
          strip = minima_.RowMin(r0 - 1, c0, c1);
          break;
        default:
          strip = minima_.RowMin(r1 + 1, c0, c1);
          break;
      }
      if (!(strip >= threshold)) {
        open[side] = false;
        continue;
      }
      depth = std::min<double>(depth, strip);
      switch (side) {
        case 0:
          open[0] = --c0 > 0;
          break;
        case 1:
          open[1] = ++c1 < width - 1;
          break;
        case 2:
          open[2] = --r0 > 0;
          break;
        default:
          open[3] = ++r1 < height - 1;
          break;
      }
    }
  }
  *expanded_depth = depth;
  return InflationStatus::kBuilt;
}

namespace {

// A strip of ring m around E that needs side's face moved in by `need` (at unit depth), with
// slack = D - r' ("Near-cut pyramids").
struct RingNeed {
  int side;
  double need, slack;
};

// (b): the rings around E, from the innermost out. A strip that needs its face moved in, with
// slack = D - r': a whole pyramid needs mu >= need / slack (impossible when slack <= 0), a
// frustum cut at z_n mu >= need / max(z_n, slack). A strip deep enough behind the query lowers
// the base (`depth`) instead. Returns false when no pyramid is possible (a strip no whole pyramid
// can clear, without near cuts).
bool ScanRings(const DepthMinima& minima, int width, int height, const int rect[4],
               const double norm[4], double r, double z_s, bool near_cut, double* depth,
               double mu[4], bool* whole_possible, std::vector<RingNeed>* needs) {
  const int c0 = rect[0], c1 = rect[1], r0 = rect[2], r1 = rect[3];
  const double image_min = minima.GlobalMin();
  const double norm_max = std::max(std::max(norm[0], norm[1]), std::max(norm[2], norm[3]));
  const double ring_bound = r * norm_max / image_min;  // gaps beyond this need nothing
  const int rings =
      static_cast<int>(std::min<double>(std::max(width, height), std::ceil(ring_bound)));
  for (int m = 1; m <= rings; ++m) {
    const int gap = m - 1;
    for (int side = 0; side < 4; ++side) {
      if (image_min * gap / norm[side] >= r) continue;
      float strip;
      if (side < 2) {
        const int col = side == 0 ? c0 - m : c1 + m;
        const int lo = std::max(0, r0 - m), hi = std::min(height - 1, r1 + m);
        if (col < 0 || col >= width) continue;
        strip = minima.ColumnMin(col, lo, hi);
      } else {
        const int row = side == 2 ? r0 - m : r1 + m;
        const int lo = std::max(0, c0 - m + 1), hi = std::min(width - 1, c1 + m - 1);
        if (row < 0 || row >= height || lo > hi) continue;
        strip = minima.RowMin(row, lo, hi);
      }
      const double D = strip;
      const double need = r - D * gap / norm[side];
      if (need <= 0) continue;
      if (D >= z_s + r) {
        *depth = std::min(*depth, D - r);
        continue;
      }
      if (D > r) {
        mu[side] = std::max(mu[side], need / (D - r));
      } else {
        *whole_possible = false;
        if (!near_cut) return false;
      }
      if (near_cut) needs->push_back({side, need, D - r});
    }
  }
  return true;
}

// The faces' insets a frustum cut at z_n needs for the rings.
void RingInsets(const std::vector<RingNeed>& needs, double z_n, double out_mu[4]) {
  out_mu[0] = out_mu[1] = out_mu[2] = out_mu[3] = 0;
  for (const RingNeed& n : needs) {
    out_mu[n.side] = std::max(out_mu[n.side], n.need / std::max(z_n, n.slack));
  }
}

// The lateral faces of a pyramid being shrunk, as a rectangle of pixel coordinates in *p: E's
// faces moved in by the rings' insets (`mu`, per unit depth) and the image's faces by a uniform
// field-of-view inset.
class FaceRectangle {
 public:
  FaceRectangle(const CameraIntrinsics& k, int width, int height, const int rect[4], Pyramid* p)
      : k_(k),
        face_{rect[0] - 0.5, rect[1] + 0.5, rect[2] - 0.5, rect[3] + 0.5},
        norm_{std::hypot(k.fx, face_[0] - k.cx), std::hypot(k.fx, face_[1] - k.cx),
              std::hypot(k.fy, face_[2] - k.cy), std::hypot(k.fy, face_[3] - k.cy)},
        image_face_{-0.5, width - 0.5, -0.5, height - 0.5},
        image_norm_{std::hypot(k.fx, image_face_[0] - k.cx), std::hypot(k.fx, image_face_[1] - k.cx),
                    std::hypot(k.fy, image_face_[2] - k.cy), std::hypot(k.fy, image_face_[3] - k.cy)},
        p_(*p) {}

  const double* face() const { return face_; }
  const double* norm() const { return norm_; }
  // The rings' insets SetRect applies.
  void UseInsets(const double* mu) { mu_ = mu; }
  bool SetRect(double mu_fov) {
    p_.u_min = std::max(face_[0] + mu_[0] * norm_[0], image_face_[0] + mu_fov * image_norm_[0]);
    p_.u_max = std::min(face_[1] - mu_[1] * norm_[1], image_face_[1] - mu_fov * image_norm_[1]);
    p_.v_min = std::max(face_[2] + mu_[2] * norm_[2], image_face_[2] + mu_fov * image_norm_[2]);
    p_.v_max = std::min(face_[3] - mu_[3] * norm_[3], image_face_[3] - mu_fov * image_norm_[3]);
    return p_.u_min < p_.u_max && p_.v_min < p_.v_max;
  }
  // |p| / z on the ray through (u, v).
  double RayLength(double u, double v) const {
    return std::sqrt(1 + std::pow((u - k_.cx) / k_.fx, 2) + std::pow((v - k_.cy) / k_.fy, 2));
  }
  // The largest RayLength over the current rectangle's corners.
  double CornerLength() const {
    double corner = 0;
    for (double u : {p_.u_min, p_.u_max}) {
      for (double v : {p_.v_min, p_.v_max}) corner = std::max(corner, RayLength(u, v));
    }
    return corner;
  }
  // a(u, v): the angle to the outside of the field of view, per unit depth, by (*).
  double FovDistance(double u, double v) const {
    return std::min(
        std::min((u - image_face_[0]) / image_norm_[0], (image_face_[1] - u) / image_norm_[1]),
        std::min((v - image_face_[2]) / image_norm_[2], (image_face_[3] - v) / image_norm_[3]));
  }
  bool Holds(double u, double v) const {
    return u >= p_.u_min && u <= p_.u_max && v >= p_.v_min && v <= p_.v_max;
  }
  // Every ray of the rectangle must satisfy a >= needed(u, v), a = min over the image faces of
  // (pixel distance / image_norm) (the angle to the outside of the field of view, by (*)). For
  // one face, a - rho k is concave on the pixel rectangle (affine minus a norm), so its minimum
  // is at a corner: the four corners decide. Rays of a smaller rectangle are a subset, so the
  // smallest uniform inset that passes is found by bisection from `hi`, which passes.
  template <typename Needed>
  bool InsetUntil(double hi, Needed needed) {
    auto corners_pass = [&]() {
      for (double u : {p_.u_min, p_.u_max}) {
        for (double v : {p_.v_min, p_.v_max}) {
          if (!(FovDistance(u, v) >= needed(u, v))) return false;
        }
      }
      return true;
    };
    if (SetRect(0) && corners_pass()) return true;
    // `hi` passes in exact arithmetic, possibly with equality at a corner: widen it by a
    // rounding's worth so that it passes in floating point too.
    hi = hi * (1 + 1e-9) + 1e-12;
    double lo = 0;
    for (int i = 0; i < 40; ++i) {
      const double mid = 0.5 * (lo + hi);
      if (SetRect(mid) && corners_pass()) {
        hi = mid;
      } else {
        lo = mid;
      }
    }
    return SetRect(hi) && corners_pass();
  }
  void CopyTo(double bound[4]) const {
    bound[0] = p_.u_min;
    bound[1] = p_.u_max;
    bound[2] = p_.v_min;
    bound[3] = p_.v_max;
  }

 private:
  const CameraIntrinsics& k_;
  const double face_[4];
  const double norm_[4];
  const double image_face_[4];
  const double image_norm_[4];
  Pyramid& p_;
  const double* mu_ = nullptr;
};

// A frustum cut at z_n = (z_min + z_s) / 2, z_min the least cut at which the query's ray is
// inside every ring's inset (and, unless the frustum is shallow enough to need no inset, the
// field of view's: a_s >= r' / z_n). Sets p->near and *depth; false when none holds the query.
bool FitFrustum(FaceRectangle& rect, const std::vector<RingNeed>& needs, double u_s, double v_s,
                double z_s, double r, double l, double min_gap, double* depth, Pyramid* p) {
  const double* face = rect.face();
  const double* norm = rect.norm();
  auto query_angle = [&](int side) {  // the query's angle inside E's face, per unit depth
    switch (side) {
      case 0: return (u_s - face[0]) / norm[0];
      case 1: return (face[1] - u_s) / norm[1];
      case 2: return (v_s - face[2]) / norm[2];
      default: return (face[3] - v_s) / norm[3];
    }
  };
  double z_ring = 0;
  for (const RingNeed& n : needs) {
    if (n.slack * query_angle(n.side) >= n.need) continue;  // passes at any cut
    const double a = query_angle(n.side);
    z_ring = std::max(z_ring, a > 0 ? n.need / a : std::numeric_limits<double>::infinity());
  }
  double frustum_mu[4];
  rect.UseInsets(frustum_mu);
  auto try_frustum = [&](double z_min, bool fov_inset) {
    if (!(z_min < z_s * (1 - min_gap))) return false;
    const double z_near = 0.5 * (z_min + z_s);
    RingInsets(needs, z_near, frustum_mu);
    if (!rect.SetRect(0)) return false;
    double frustum_depth = *depth;
    if (fov_inset) {
      const double needed = r / (z_near * (1 - 1e-9));
      if (!rect.InsetUntil(needed, [&](double, double) { return needed; })) return false;
    } else {
      frustum_depth = std::min(*depth, (l - r) / rect.CornerLength());
    }
    if (!rect.Holds(u_s, v_s) || !(z_s <= frustum_depth)) return false;
    p->near = z_near;
    *depth = frustum_depth;
    return true;
  };
  const double a_s = rect.FovDistance(u_s, v_s);
  const double z_fov = a_s > 0 ? r / a_s : std::numeric_limits<double>::infinity();
  return try_frustum(z_ring, false) || try_frustum(std::max(z_ring, z_fov), true);
}

}  // namespace

InflationStatus PyramidChecker::Shrink(const Vec3& s, const int rect[4], double expanded_depth,
                                       Pyramid* out, double bound[4]) const {
  // bound: the rectangle Q before the field-of-view inset, or empty while it is not known (see
  // "Failure cache" below for why a failure with the query outside it is repeated deeper).
  bound[0] = bound[2] = std::numeric_limits<double>::infinity();
  bound[1] = bound[3] = -std::numeric_limits<double>::infinity();
  const CameraIntrinsics& k = image_.intrinsics();
  const double r = options_.vehicle_radius + kClearanceMargin;
  const double l = image_.options().fov_free_within;
  if (!(l > r)) return InflationStatus::kNoValidPyramid;
  Pyramid& p = *out;
  FaceRectangle faces(k, image_.width(), image_.height(), rect, out);
  double u_s, v_s;
  image_.Project(s, &u_s, &v_s);
  const double z_s = s.z();

  // (a), (d): the base; (b): the rings around E.
  double depth = expanded_depth - r;
  thread_local std::vector<RingNeed> needs;
  needs.clear();
  double mu[4] = {0, 0, 0, 0};
  bool whole_possible = true;
  if (!ScanRings(minima_, image_.width(), image_.height(), rect, faces.norm(), r, z_s,
                 options_.near_cut, &depth, mu, &whole_possible, &needs)) {
    return InflationStatus::kNoValidPyramid;
  }
  // (c): the field of view, by FaceRectangle. The failure cache's bound: with frusta, the
  // rectangle with the insets any frustum of a query this inflation's E serves
  // (z_n < z' <= expanded_depth - r') could have at least.
  double cache_mu[4];
  if (options_.near_cut) {
    RingInsets(needs, expanded_depth - r, cache_mu);
    faces.UseInsets(cache_mu);
    if (faces.SetRect(0)) faces.CopyTo(bound);
  }
  faces.UseInsets(mu);

  // The whole pyramid, if the rings allow one.
  bool whole = false;
  double whole_depth = depth;
  if (whole_possible && faces.SetRect(0)) {
    if (!options_.near_cut) faces.CopyTo(bound);
    const double corner = faces.CornerLength();
    const double depth_fov = (l - r) / corner;
    if (z_s <= depth_fov) {
      whole_depth = std::min(depth, depth_fov);
      whole = faces.Holds(u_s, v_s);
    } else {
      const double rho = r / (l - r);
      whole = faces.InsetUntil(rho * corner,
                               [&](double u, double v) { return rho * faces.RayLength(u, v); }) &&
              faces.Holds(u_s, v_s);
    }
  }
  if (whole) {
    depth = whole_depth;
    p.near = 0;
  } else if (!options_.near_cut ||
             !FitFrustum(faces, needs, u_s, v_s, z_s, r, l, options_.near_cut_min_gap, &depth,
                         &p)) {
    return InflationStatus::kNoValidPyramid;
  }
  p.depth = depth;
  if (!(z_s <= depth) || !(z_s >= p.near)) return InflationStatus::kNoValidPyramid;
  if (!faces.Holds(u_s, v_s)) return InflationStatus::kNoValidPyramid;
  p.normal[Pyramid::kLeft] = Vec3(k.fx, 0, -(p.u_min - k.cx)).normalized();
  p.normal[Pyramid::kRight] = Vec3(-k.fx, 0, p.u_max - k.cx).normalized();
  p.normal[Pyramid::kTop] = Vec3(0, k.fy, -(p.v_min - k.cy)).normalized();
  p.normal[Pyramid::kBottom] = Vec3(0, -k.fy, p.v_max - k.cy).normalized();
  p.col_min = rect[0];
  p.col_max = rect[1];
  p.row_min = rect[2];
  p.row_max = rect[3];
  p.expanded_depth = expanded_depth;
  return InflationStatus::kBuilt;
}

// Whether a near-cut pyramid may be built for a query at depth z on a ray at field-of-view
// distance a: z_min = r' / a below z by the minimum gap ("Near-cut pyramids"). RayCanBeValid and
// Shrink both decide by this one expression, so that they reject exactly the same queries.
bool PyramidChecker::NearCutCanHold(double a, double z) const {
  const double r = options_.vehicle_radius + kClearanceMargin;
  const double z_min = a > 0 ? r / a : std::numeric_limits<double>::infinity();
  return options_.near_cut && z_min < z * (1 - options_.near_cut_min_gap);
}

// Condition (c) for the query's own ray, O(1). A pyramid containing s contains the segment from
// the apex to s, and Shrink only succeeds if that ray passes (c): either z <= (l - r') / k on it,
// or a >= rho k; a near-cut pyramid (when enabled) needs NearCutCanHold. So this rejects, before
// any growth, exactly query points Shrink would reject for the field of view, the common failure
// for deep points near the image border.
bool PyramidChecker::RayCanBeValid(double u, double v, double z) const {
  const CameraIntrinsics& k = image_.intrinsics();
  const double r = options_.vehicle_radius + kClearanceMargin;
  const double l = image_.options().fov_free_within;
  if (!(l > r)) return false;
  const double length =
      std::sqrt(1 + std::pow((u - k.cx) / k.fx, 2) + std::pow((v - k.cy) / k.fy, 2));
  if (z * length <= l - r) return true;
  const double a = std::min(
      std::min((u + 0.5) / std::hypot(k.fx, -0.5 - k.cx),
               (image_.width() - 0.5 - u) / std::hypot(k.fx, image_.width() - 0.5 - k.cx)),
      std::min((v + 0.5) / std::hypot(k.fy, -0.5 - k.cy),
               (image_.height() - 0.5 - v) / std::hypot(k.fy, image_.height() - 0.5 - k.cy)));
  if (a >= r / (l - r) * length) return true;
  return NearCutCanHold(a, z);
}

InflationStatus PyramidChecker::AnswerWithoutGrowing(const Vec3& s, Query* query) const {
  query->cache_hit = false;
  query->fov_limited = false;
  if (options_.max_pyramids > 0 && pyramids_.size() >= options_.max_pyramids) {
    return InflationStatus::kCapReached;
  }
  if (out_of_time_) return InflationStatus::kBudgetExhausted;
  // Fail fast: one pixel read at most.
  if (!(s.z() > 0) || !s.allFinite()) return InflationStatus::kOutsideFieldOfView;
  double& u = query->u;
  double& v = query->v;
  image_.Project(s, &u, &v);
  if (!(u >= -0.5 && u < image_.width() - 0.5 && v >= -0.5 && v < image_.height() - 0.5)) {
    return InflationStatus::kOutsideFieldOfView;
  }
  query->col = std::min(image_.width() - 1, static_cast<int>(std::floor(u + 0.5)));
  query->row = std::min(image_.height() - 1, static_cast<int>(std::floor(v + 0.5)));
  query->threshold = s.z() + options_.vehicle_radius + kClearanceMargin;
  if (!(image_.OccupiedFrom(query->col, query->row) >= query->threshold)) {
    return InflationStatus::kQueryOccupied;
  }
  if (!RayCanBeValid(u, v, s.z())) {
    query->fov_limited = true;
    return InflationStatus::kNoValidPyramid;
  }
  if (options_.cache_failures && !failures_.empty()) {
    const auto found = failures_.find(query->row * image_.width() + query->col);
    if (found != failures_.end()) {
      const Failure& f = found->second;
      if (s.z() >= f.z && query->threshold <= f.grow_limit &&
          !(u >= f.bound[0] && u <= f.bound[1] && v >= f.bound[2] && v <= f.bound[3])) {
        query->cache_hit = true;
        return InflationStatus::kNoValidPyramid;
      }
    }
  }
  return InflationStatus::kBuilt;
}

InflationStatus PyramidChecker::CountWithoutGrowing(InflationStatus answer, const Query& query) {
  if (answer == InflationStatus::kCapReached || answer == InflationStatus::kBudgetExhausted) {
    ++stats_.inflations_refused;
  } else {
    stats_.failure_cache_hits += query.cache_hit;
    ++stats_.inflations_failed;
  }
  return answer;
}

InflationStatus PyramidChecker::Inflate(const Vec3& s, int* index) {
  auto refuse = [&](InflationStatus status) {
    ++stats_.inflations_refused;
    return status;
  };
  auto fail = [&](InflationStatus status) {
    ++stats_.inflations_failed;
    return status;
  };
  Query query;
  const InflationStatus answer = AnswerWithoutGrowing(s, &query);
  last_inflation_fov_limited_ = query.fov_limited;
  if (answer != InflationStatus::kBuilt) return CountWithoutGrowing(answer, query);
  const double u = query.u, v = query.v, threshold = query.threshold;
  const int col = query.col, row = query.row;

  const Clock::time_point start = Now();
  if (OutOfTime(start, start)) {
    out_of_time_ = true;
    return refuse(InflationStatus::kBudgetExhausted);
  }
  int rect[4];
  double expanded_depth;
  InflationStatus status = Grow(col, row, threshold, start, rect, &expanded_depth);
  Pyramid pyramid;
  double bound[4];
  if (status == InflationStatus::kBuilt) status = Shrink(s, rect, expanded_depth, &pyramid, bound);
  stats_.inflation_time += Now() - start;
  if (status == InflationStatus::kNoValidPyramid && options_.cache_failures &&
      !(u >= bound[0] && u <= bound[1] && v >= bound[2] && v <= bound[3])) {
    const int key = row * image_.width() + col;
    auto found = failures_.find(key);
    // One entry per pixel; the newest replaces an older one unless that covers this query
    // (it cannot have: it would have been hit), so this keeps the entry that missed least.
    const Failure failure{s.z(), expanded_depth, {bound[0], bound[1], bound[2], bound[3]}};
    if (found == failures_.end()) {
      failures_.emplace(key, failure);
    } else {
      found->second = failure;
    }
  }
  switch (status) {
    case InflationStatus::kBuilt: {
      // A point on a cached pyramid's face can grow the same pyramid again; keep one copy.
      auto same = [&](const Pyramid& q) {
        return q.u_min == pyramid.u_min && q.u_max == pyramid.u_max && q.v_min == pyramid.v_min &&
               q.v_max == pyramid.v_max && q.depth == pyramid.depth && q.near == pyramid.near;
      };
      const auto found = std::find_if(pyramids_.begin(), pyramids_.end(), same);
      const int at = static_cast<int>(found - pyramids_.begin());
      if (found == pyramids_.end()) {
        ++stats_.pyramids_built;
        stats_.near_cut_pyramids += pyramid.near > 0;
        pyramids_.push_back(pyramid);
        if (options_.batched_scan) table_.Add(pyramid.normal, pyramid.depth, pyramid.near);
      }
      if (index) *index = at;
      return status;
    }
    case InflationStatus::kInterrupted:
      out_of_time_ = true;
      ++stats_.inflations_interrupted;
      return status;
    default:
      return fail(status);
  }
}

// ---- PyramidChecker: Algorithm 2 ----

namespace {

// A trajectory of the focal point, s(t) = c1 t + ... + c5 t^5 (s(0) = 0), and its depth z(t).
struct FocalPath {
  Eigen::Vector3d c[6];
  Eigen::Vector3d Position(double t) const {
    Eigen::Vector3d p = c[5];
    for (int k = 4; k >= 1; --k) p = p * t + c[k];
    return Eigen::Vector3d(p * t);
  }
  double Depth(double t) const {
    double z = c[5].z();
    for (int k = 4; k >= 1; --k) z = z * t + c[k].z();
    return z * t;
  }
  double DepthAndSlope(double t, double* slope) const {  // Depth(t), and z'(t) on the way
    double z = c[5].z(), dz = 0;
    for (int k = 4; k >= 1; --k) {
      dz = dz * t + z;
      z = z * t + c[k].z();
    }
    *slope = dz * t + z;
    return z * t;
  }
};

// A depth-monotone piece [deep, shallow] (in either order) of a trajectory still to be covered.
struct Section {
  double deep, shallow;
  int skip;  // the pyramid this section just left (it cannot make progress on it)
};

// GETMONOTONICSECTIONS: cuts [0, T] at `turns` (the z-velocity's roots) and, when the path ends
// shallower than its last section's start, before a tail of its own ("The end point first" in
// Check); writes the sections to `stack` in time order, so the one ending at T pops first.
// Returns how many (at most 6: four turns, the tail, the end).
int MonotoneSections(const FocalPath& path, const RealRoots& turns, double T, Section stack[6]) {
  double cuts[7];  // 0, up to 4 turns, the tail, T
  int cut_count = 0;
  cuts[cut_count++] = 0;
  for (int i = 0; i < turns.count; ++i) {
    if (turns.t[i] > cuts[cut_count - 1] && turns.t[i] < T) cuts[cut_count++] = turns.t[i];
  }
  if (path.Depth(T) < path.Depth(cuts[cut_count - 1]) && T * (1 - kEndTail) > cuts[cut_count - 1]) {
    cuts[cut_count++] = T * (1 - kEndTail);
  }
  cuts[cut_count++] = T;
  int size = 0;
  for (int i = 0; i + 1 < cut_count; ++i) {
    const double a = cuts[i], b = cuts[i + 1];
    const bool deeper_at_b = path.Depth(b) >= path.Depth(a);
    stack[size++] = Section{deeper_at_b ? b : a, deeper_at_b ? a : b, -1};
  }
  return size;
}

// Where the section, walked from its deep end, first leaves a near-cut pyramid's near plane z =
// near (a time at which it is still inside), or section.shallow when it does not.
// z is monotone on the section and z(deep) >= near (deep is inside), so the crossing is bracketed
// by [inside: z >= near, outside: z < near]; `inside` is always a sound exit. Newton's method on
// z(t) - near from the secant point, z and z' by one Horner pass, kept inside the bracket (a step
// leaving it, or rounding that puts the secant point on an end, bisects instead). It stops once
// the bracket is 1e-10 s wide, or the Newton step is below 1e-10 s at an inside point (the
// crossing is then within ~that step: any point inside is sound, and a shorter remainder only
// cheaper); a step that small from an outside point is tried twice over, which lands inside when
// the iteration converges. About 3 evaluations where regula falsi (Illinois) took ~8; at most 60.
double NearPlaneExit(const FocalPath& path, double near, const Section& section, double z_deep,
                     double z_shallow) {
  double inside = section.deep, outside = section.shallow;
  const double f_in = z_deep - near, f_out = z_shallow - near;
  double t = inside + (outside - inside) * (f_in / (f_in - f_out));
  for (int i = 0; i < 60 && std::abs(outside - inside) > 1e-10; ++i) {
    if (!(t > std::min(inside, outside) && t < std::max(inside, outside))) {
      t = 0.5 * (inside + outside);
      if (t == inside || t == outside) break;
    }
    double dz;
    const double f = path.DepthAndSlope(t, &dz) - near;
    (f >= 0 ? inside : outside) = t;
    const double step = f / dz;
    if (std::abs(step) <= 1e-10) {
      if (f >= 0) break;
      t -= 2 * step;
    } else {
      t -= step;
    }
  }
  return inside;
}

// FINDDEEPESTCOLLISIONTIME: the section's depth never exceeds its deepest point's, which is
// inside the pyramid, so it cannot cross the base; the first lateral-face exit, walking from the
// deepest point, is the deepest crossing. n . s(t) = t q(t) with q the quartic
// n . (c1 + c2 t + ... + c5 t^4) (the root t = 0 factored out, as s(0) = 0).
// z_deep, z_shallow: the depths of the section's ends (the same for every pyramid tried).
// batched_scan: the four faces' Bernstein tests in lanes first.
double ExitTime(const Pyramid& pyramid, const Section& section, const FocalPath& path,
                double z_deep, double z_shallow, bool batched_scan) {
  double exit = section.shallow;
  if (pyramid.near > 0 && z_shallow < pyramid.near) {
    exit = NearPlaneExit(path, pyramid.near, section, z_deep, z_shallow);
    if (exit == section.deep) return exit;
  }
  // The faces whose Bernstein test passes on [deep, exit] leave `exit` as it is; the lanes run
  // that test for all four, and the scalar loop takes over from the first face that fails it
  // (from there on each face's interval depends on the previous faces' exits). That first face
  // has failed the test on the interval FaceExit would use (exit has not moved yet), so FaceExit
  // skips it there; later faces are tested again on their own, shorter, interval.
  const Eigen::Vector3d* c = path.c;
  int face = 0;
  bool lanes_failed = false;
  if (batched_scan) {
    const int positive = PositiveFaces(pyramid.normal, c, std::min(section.deep, exit),
                                       std::max(section.deep, exit));
    while (face < 4 && (positive >> face & 1)) ++face;
    lanes_failed = face < 4;
  }
  for (; face < 4; ++face) {
    const Eigen::Vector3d& n = pyramid.normal[face];
    const double q[5] = {PlaneDot(n, c[1]), PlaneDot(n, c[2]), PlaneDot(n, c[3]),
                         PlaneDot(n, c[4]), PlaneDot(n, c[5])};
    // Only the part up to the best exit so far matters.
    exit = FaceExit(q, section.deep, exit, lanes_failed);
    lanes_failed = false;
    if (exit == section.deep) break;
  }
  return exit;
}

}  // namespace

int PyramidChecker::LastContaining(const Vec3& p, int from) const {
  if (options_.batched_scan) return table_.LastContaining(p, from);
  while (from >= 0 && !pyramids_[from].Contains(p)) --from;
  return from;
}

bool PyramidChecker::InNearBall(const Vec3& p) const {
  if (!options_.near_ball) return false;
  const double radius = NearBallRadius();
  return p.squaredNorm() < radius * radius;
}

CollisionLabel PyramidChecker::Check(const Trajectory& traj) {
  ++stats_.checks;
  const double T = traj.duration;
  FocalPath path;
  const Vec3* const c = path.c;
  traj.PositionCoefficients(path.c);
  bool finite = std::isfinite(T);
  for (const Vec3& ck : path.c) finite = finite && ck.allFinite();
  auto collides = [&](InflationStatus cause) {
    ++stats_.collides_by[static_cast<int>(cause)];
    return CollisionLabel::kCollides;
  };
  if (!finite || !(T > 0) || c[0].norm() > 1e-12) {
    return collides(InflationStatus::kOutsideFieldOfView);
  }

  // The end point's scan below (FINDCONTAININGPYRAMID's, newest first: LastContaining), kept for
  // the first section's (the same point, most often).
  Vec3 scanned_point(0, 0, 0);
  int scanned_from = -2, scanned_index = -1;
  // GETMONOTONICSECTIONS: cut [0, T] at the roots of the z-velocity, a quartic.
  const double dz[5] = {c[1].z(), 2 * c[2].z(), 3 * c[3].z(), 4 * c[4].z(), 5 * c[5].z()};
  // Most trajectories keep going one way in depth: their z-velocity's Bernstein coefficients on
  // [0, T] show it without root finding ("Monotone sections without roots" above).
  RealRoots turns;
  if (!DepthMonotoneOn(dz, T)) {
    // The end point before the turns: every point of a FREE trajectory is in a cached pyramid
    // or the near ball, x(T) included. When x(T) is in no cached pyramid, outside the near ball,
    // and Inflate answers it without growing (a refusal, or a one-pixel failure), the check is
    // COLLIDES whatever the turns, and the z-velocity quartic, most of such a check's time, is
    // not solved. Solving first gives the same answer and counters whenever the first section
    // popped below, the one ending at T, has x(T) as its deepest point. It may instead have
    // x(T (1 - kEndTail)), when it is the tail (see "The end point first"): at rest at T (every
    // planner candidate) that is x(T) up to rounding; with an end velocity v it is |v| T kEndTail
    // away (~1e-8 m), and where the two points are answered differently (a point within that of a
    // pyramid's face, or the tail walked to a short remainder, UNDECIDED), this answer is the
    // conservative one. On the 10^6-case depth verify set no label changed.
    const Vec3 end = path.Position(T);
    scanned_point = end;
    scanned_from = static_cast<int>(pyramids_.size()) - 1;
    scanned_index = LastContaining(end, scanned_from);
    if (scanned_index < 0 && !InNearBall(end)) {
      Query query;
      const InflationStatus answer = AnswerWithoutGrowing(end, &query);
      if (answer != InflationStatus::kBuilt) {
        ++stats_.sections;
        ++stats_.end_points_first;
        CountWithoutGrowing(answer, query);  // the refusal or failure, as Inflate counts it
        return collides(query.fov_limited ? InflationStatus::kOutsideFieldOfView : answer);
      }
    }
    turns = RealRootsInInterval(dz, 4, 0, T);
  }
  // The end point first. A trajectory that ends shallower than its last section's start (it
  // turned back in depth on its way to rest) would walk that section from the deep start and
  // reach its end point last, yet the end point, where the vehicle stops, is where most checks
  // fail. So a short tail [T (1 - kEndTail), T] is cut off as a section of its own (a piece of a
  // depth-monotone section is one), and being last on the stack it is popped first: a check
  // whose end point no pyramid holds fails in one step, and the first pass inflates there.
  // Each pop pushes at most one section back, so the stack never outgrows the initial sections.
  Section stack[6];
  int size = MonotoneSections(path, turns, T, stack);

  int popped = 0;
  while (size > 0) {
    if (++popped > kMaxSections) return CollisionLabel::kUndecided;
    ++stats_.sections;
    const Section section = stack[--size];
    const Vec3 deepest = path.Position(section.deep);
    // The ends' depths, for every pyramid tried (deepest.z() is Depth(section.deep)).
    const double z_deep = deepest.z(), z_shallow = path.Depth(section.shallow);
    int used = -1;
    double exit = section.deep;
    // FINDCONTAININGPYRAMID, from the newest pyramid (an earlier section may have built some).
    const int newest_now = static_cast<int>(pyramids_.size()) - 1;
    const int first = newest_now == scanned_from && deepest == scanned_point
                          ? scanned_index
                          : LastContaining(deepest, newest_now);
    for (int i = first; i >= 0; i = LastContaining(deepest, i - 1)) {
      if (i == section.skip) continue;
      exit = ExitTime(pyramids_[i], section, path, z_deep, z_shallow, options_.batched_scan);
      if (exit != section.deep) {
        used = i;
        break;
      }
    }
    if (used < 0) {
      // No cached pyramid: the near ball may hold the whole section (both ends inside it is
      // necessary, and cheap to test first).
      if (InNearBall(deepest) && InNearBall(path.Position(section.shallow)) &&
          InBall(c, std::min(section.deep, section.shallow),
                 std::max(section.deep, section.shallow), NearBallRadius())) {
        ++stats_.near_ball_sections;
        continue;
      }
      // A remainder this short that no cached pyramid covers is typically the tail of a
      // trajectory leaving the field of view at the apex, shrinking with every pyramid.
      if (section.skip >= 0 &&
          std::abs(section.shallow - section.deep) < options_.min_section_time) {
        return CollisionLabel::kUndecided;
      }
      const InflationStatus inflated = Inflate(deepest, &used);
      if (inflated != InflationStatus::kBuilt) {
        return collides(last_inflation_fov_limited_ ? InflationStatus::kOutsideFieldOfView
                                                    : inflated);
      }
      exit = ExitTime(pyramids_[used], section, path, z_deep, z_shallow, options_.batched_scan);
      if (exit == section.deep) return collides(InflationStatus::kNoValidPyramid);
    }
    if (exit != section.shallow) stack[size++] = Section{exit, section.shallow, used};
  }
  return CollisionLabel::kFree;
}

}  // namespace rapidplan
