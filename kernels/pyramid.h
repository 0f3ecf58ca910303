// Pyramids of known free space in a depth image, and Algorithm 2 of chapter 6 (RAPPIDS): a
// trajectory s_C(t) starting at the camera's focal point is FREE when it stays inside the union
// of pyramids, each of which keeps the vehicle sphere out of occupied-or-unknown space.
//
// Frame C and pixels as in depth_image.h (z forward, x right, y down; pixel (col, row) is the
// square of pixel coordinates [col - 0.5, col + 0.5) x [row - 0.5, row + 0.5)). A pyramid has its
// apex at the origin of C, four lateral planes through the apex (the pixel-coordinate lines
// u = u_min, u = u_max, v = v_min, v = v_max) and a base perpendicular to z_C at `depth`.
//
// The invariant (docs/depth-semantics.md): every point of a pyramid this
// file builds is at distance >= r (the vehicle radius) from occupied-or-unknown space: the
// occupied part of every pixel's frustum, the space outside the field of view farther than
// fov_free_within (l) from the camera, and everything beyond max_range. So the vehicle sphere
// centred on any point of a pyramid touches neither seen nor occluded obstacles. pyramid.cc
// proves it for the construction; tests/kernels/pyramid_test.cc checks it by brute force.
//
// Consequences of planes through the apex (documented here because they decide what is FREE):
//  - A pyramid is only valid if l > r: its apex is the camera and the sphere there pokes out of
//    the field of view. Near the apex the sphere also reaches neighbouring pixels' frusta; a
//    pyramid whose lateral faces are close to a nearer obstacle (in the image) is narrowed by an
//    angle, not a distance, so it stays valid all the way to the apex.
//  - A pyramid contains the segment from the camera to each of its points, so a point deeper than
//    about (l - r) / |ray| is only in a pyramid if its ray is at least r / (l - r) * |ray|
//    radians inside the field of view (|ray| = |p| / z): with l = 1 m, r = 0.25 m and 160x120
//    at f = 96.66, about 40 pixels from the image border. The exact ground truth frees curved
//    trajectories that reach such points; no pyramid can.
//  - Free space that no pyramid can hold (out of the field of view within l, behind the camera)
//    is never used: a trajectory leaving the field of view is not FREE.
//  - With no_return = kUnknown, a no-return pixel is unknown from min_range: if min_range <= r,
//    the sphere at the camera already touches it, and nothing near that pixel is FREE.
//
// Not thread-safe: Check and Inflate update the cache and the statistics.
//
// Example (one checker per request; pyramids are built on demand and reused by all candidates):
//   DepthImage image;
//   Status status = DepthImage::FromUint16(intrinsics, data, count, options, &image);
//   PyramidChecker::Options opts;
//   opts.vehicle_radius = limits.radius;
//   opts.max_pyramids = 0;                                   // no cap
//   opts.inflation_budget = std::chrono::microseconds(1810); // the paper's 1.81 ms
//   PyramidChecker checker(image, opts);
//   for (const Trajectory& s_C : candidates) label = checker.Check(s_C);
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "kernels/batch/pyramid_lanes.h"
#include "kernels/depth_image.h"
#include "kernels/labels.h"
#include "kernels/min_jerk.h"

namespace rapidplan {

// Minima of OccupiedFrom over 1-pixel-wide strips of the image, O(1) per query: per row and per
// column, a sparse table over blocks of kBlock pixels (the minimum of every run of 2^k blocks);
// a query reads two table entries for the whole blocks it covers and scans the partial blocks
// at its ends (at most 2 kBlock - 1 values, read in the image itself: strided for a column).
//
// Built lazily: the constructor only takes two buffers from a per-thread pool; a row's table is
// built on the row's first query, every column's on the first column query (all at once, rows of
// the image read contiguously, in SIMD lanes), GlobalMin on its first call (in lanes). From a
// thread's second request on, the constructor reuses buffers already faulted in; a thread's first
// request pays their first touch once.
// Memory when every line is built: about 0.7 floats per pixel (0.05 MB at 160x120, 0.8 MB at
// 640x480). `image` must outlive it. The const queries fill the lazy tables: not thread-safe.
class DepthMinima {
 public:
  static constexpr int kBlock = 16;

  explicit DepthMinima(const DepthImage& image);
  DepthMinima(const DepthMinima&) = delete;  // holds pointers into its own buffers
  DepthMinima& operator=(const DepthMinima&) = delete;

  // Minimum over pixels (col_lo..col_hi, row), resp. (col, row_lo..row_hi), bounds inclusive.
  // Pre-condition: a non-empty range inside the image.
  float RowMin(int row, int col_lo, int col_hi) const { return rows_.Min(row, col_lo, col_hi); }
  float ColumnMin(int col, int row_lo, int row_hi) const {
    return columns_.Min(col, row_lo, row_hi);
  }
  // Minimum over a rectangle of pixels, bounds inclusive: its whole blocks of kBlock rows from the
  // columns' tables (two runs of col_hi - col_lo + 1 values, in lanes), its other rows (at most
  // 2 (kBlock - 1)) read in lanes.
  float RectMin(int col_lo, int col_hi, int row_lo, int row_hi) const;
  // Minimum over the whole image (O(width * height) on the first call, then O(1)).
  float GlobalMin() const;

 private:
  // `count` lines of `length` values each; line i's value j is source[i * line_step + j * step].
  // Read in place. step == 1 (rows): each line's table is built when first queried; otherwise
  // (columns; line_step must be 1) every line's table is built at the first query, rows of the
  // source at a time (pyramid.cc).
  class Lines {
   public:
    Lines(const float* source, int count, int length, int line_step, int step);
    float Min(int line, int lo, int hi) const {
      if (!built_[line]) Build(line);
      return MinBuilt(line, lo, hi);
    }
    // Minimum over lines line_lo..line_hi of their blocks block_lo..block_hi (whole blocks; the
    // last block of a line ends with the line): two runs of adjacent table entries, in lanes.
    float BandMin(int line_lo, int line_hi, int block_lo, int block_hi) const;

   private:
    void Build(int line) const;
    float MinBuilt(int line, int lo, int hi) const;

    const float* source_;
    int count_, length_, line_step_, step_, blocks_, levels_;
    // A buffer taken from a per-thread pool and given back on destruction, so that requests
    // after the first on a thread reuse pages already faulted in (no per-request heap churn).
    struct Buffer {
      explicit Buffer(size_t size);
      ~Buffer();
      Buffer(const Buffer&) = delete;
      Buffer& operator=(const Buffer&) = delete;
      float& operator[](size_t i) const { return data[i]; }
      std::vector<float> storage;
      float* data = nullptr;
    };
    // Lazily filled (the contents are not part of the logical state).
    Buffer table_;  // [level][block][line]: min over blocks [block, block + 2^level)
    mutable std::vector<uint8_t> built_;
  };

  const DepthImage& image_;
  Lines rows_, columns_;
  mutable bool global_min_known_ = false;
  mutable float global_min_ = 0;
};

// A rectangular pyramid with its apex at the origin of C, possibly cut by a near plane (a
// frustum). Inside iff normal[i] . p_C >= 0 for all four lateral planes and
// near <= p_C.z() <= depth (the lateral planes already exclude z < 0).
struct Pyramid {
  using Vec3 = Eigen::Vector3d;
  enum Face { kLeft = 0, kRight = 1, kTop = 2, kBottom = 3 };

  Vec3 normal[4];  // inward unit normals, indexed by Face; planes pass through the apex
  double depth = 0;
  // 0 for a whole pyramid; > 0 for a near-cut one (pyramid.cc, "Near-cut pyramids").
  double near = 0;
  // The lateral planes in pixel coordinates: u = u_min, u = u_max, v = v_min, v = v_max.
  double u_min = 0, u_max = 0, v_min = 0, v_max = 0;
  // Bookkeeping: the expanded pixel rectangle it was shrunk from (inclusive) and that
  // rectangle's minimum OccupiedFrom.
  int col_min = 0, col_max = 0, row_min = 0, row_max = 0;
  double expanded_depth = 0;

  // The plane tests are PlaneDot's, the operations PyramidTable's lanes repeat
  // (kernels/batch/pyramid_lanes.h).
  bool Contains(const Vec3& p_C) const {
    return p_C.z() <= depth && p_C.z() >= near && PlaneDot(normal[0], p_C) >= 0 &&
           PlaneDot(normal[1], p_C) >= 0 && PlaneDot(normal[2], p_C) >= 0 &&
           PlaneDot(normal[3], p_C) >= 0;
  }
};

// GETMONOTONICSECTIONS without roots (pyramid.cc, "Monotone sections without roots"): true when
// the z-velocity z'(t) = dz[0] + dz[1] t + ... + dz[4] t^4 has Bernstein coefficients on [0, T]
// all >= -kMonotoneDip / T or all <= kMonotoneDip / T, so that z(t) never moves against that
// direction by more than kMonotoneDip (m) within [0, T]. False on NaN. Pre-condition: T > 0.
inline constexpr double kMonotoneDip = 1e-12;
bool DepthMonotoneOn(const double dz[5], double T);

enum class InflationStatus {
  kBuilt,               // a pyramid containing the query point is in the cache (new, or an
                        // identical one built before)
  kQueryOccupied,       // the nearest pixel is occupied before the query depth + r (one read)
  kOutsideFieldOfView,  // the query point is behind the camera or projects outside the image
  kNoValidPyramid,      // no pyramid grown from the query pixel keeps the invariant and contains it
  kCapReached,          // max_pyramids pyramids exist already
  kBudgetExhausted,     // the inflation time budget or the deadline was reached before starting
  kInterrupted,         // ... or while growing (the partial pyramid is discarded)
};

const char* ToString(InflationStatus status);

class PyramidChecker {
 public:
  using Clock = std::chrono::steady_clock;
  using Vec3 = Eigen::Vector3d;

  struct Options {
    // r, the radius of the sphere S_C about s_C(t) (section 6.2: it contains the vehicle's
    // sphere about its centre of mass). Finite, >= 0.
    double vehicle_radius = 0.0;
    // At most this many pyramids in the cache; 0 = no cap.
    size_t max_pyramids = 0;
    // Total wall-clock time inflation may spend over the checker's life; zero = no limit.
    Clock::duration inflation_budget = Clock::duration::zero();
    // No inflation starts or continues after this instant (e.g. the request's deadline).
    Clock::time_point deadline = Clock::time_point::max();
    // A remainder section (the part of a section left after it exits a pyramid) shorter than
    // this, in no cached pyramid, answers UNDECIDED instead of inflating (s, > 0).
    double min_section_time = 0.002;
    // The clock for budget and deadline; tests inject a fake one. Empty = Clock::now.
    std::function<Clock::time_point()> now;
    // Remember, per query pixel, inflations that failed in a way every deeper query in that
    // pixel would repeat, and fail those in O(1) (pyramid.cc, "Failure cache"). Only failures
    // are cached, so it never makes anything FREE; with no budget and no deadline the labels are
    // identical with and without it (tests/kernels/pyramid_test.cc checks this).
    bool cache_failures = true;
    // Also accept sections that stay in the near ball (pyramid.cc, "The near ball"): the free
    // ball about the focal point that holds trajectories leaving the field of view near the
    // camera, which no pyramid can. Only ever adds FREE where the space is known free.
    bool near_ball = true;
    // When no whole pyramid can hold a query point for the field of view (a deep point near the
    // image border), build one cut by a near plane (pyramid.cc, "Near-cut pyramids"). On by
    // default: it halves the conservativeness and, in a planning budget, more candidates are
    // certified free early, so more are then rejected by cost; false gives
    // the paper's whole pyramids only, for comparison.
    bool near_cut = true;
    // A near-cut pyramid is built only for a query at least this fraction of its depth above its
    // ray's floor z_min = r' / a (z_s - z_min >= near_cut_min_gap * z_s), so that it reaches at
    // least half that fraction deeper than the query. Without it a trajectory that runs into the
    // floor (which no pyramid can hold) builds a Zeno staircase of ever thinner frusta
    // (pyramid.cc, "Near-cut pyramids"). In [0, 1); 0 builds one for any query above its floor.
    double near_cut_min_gap = 0.01;
    // Grow the expanded rectangle by whole rounds at once where a rectangle query shows that
    // every strip of them passes (pyramid.cc, "The gallop"): the same rectangle and pyramid in
    // far fewer queries. false grows a strip at a time, the reference the tests compare against.
    bool gallop = true;
    // FINDCONTAININGPYRAMID tests a SIMD vector of cached pyramids at a time (PyramidTable), and
    // FINDDEEPESTCOLLISIONTIME a pyramid's four faces at once (PositiveFaces); false runs both one
    // pyramid and one face at a time, the scalar reference. Same labels either way.
    bool batched_scan = true;
  };

  struct Stats {
    uint64_t checks = 0;
    uint64_t sections = 0;  // sections popped by Algorithm 2, over all checks
    uint64_t pyramids_built = 0;
    uint64_t inflations_failed = 0;   // kQueryOccupied, kOutsideFieldOfView, kNoValidPyramid
    uint64_t inflations_refused = 0;  // kCapReached, kBudgetExhausted
    uint64_t inflations_interrupted = 0;
    uint64_t strip_queries = 0;  // DepthMinima strip and rectangle queries made while growing
    // Inflations answered kNoValidPyramid by the failure cache (also in inflations_failed).
    uint64_t failure_cache_hits = 0;
    // Sections no pyramid settled that the near ball did.
    uint64_t near_ball_sections = 0;
    // Checks answered COLLIDES at their end point before the z-velocity's turns were solved
    // (pyramid.cc, "The end point before the turns"; also in sections).
    uint64_t end_points_first = 0;
    // Pyramids built with a near plane (also in pyramids_built).
    uint64_t near_cut_pyramids = 0;
    // COLLIDES answers by what decided them, indexed by InflationStatus: the answer of the
    // inflation at the point no pyramid held (kQueryOccupied: occupied or unknown space within r
    // of it; kOutsideFieldOfView, also a point whose sphere reaches outside the field of view
    // beyond l; kNoValidPyramid, also a new pyramid that could not hold the section; kCapReached,
    // kBudgetExhausted, kInterrupted). A COLLIDES for bad input counts as kOutsideFieldOfView.
    // Sums to the checks answered COLLIDES.
    uint64_t collides_by[7] = {};
    // Wall-clock time in inflations that passed the O(1) fail-fast checks.
    Clock::duration inflation_time = Clock::duration::zero();
  };

  // Builds the image's DepthMinima (O(width * height)). `image` must outlive the checker.
  // Not copyable (it holds the minima); one per request.
  PyramidChecker(const DepthImage& image, const Options& options);

  // Algorithm 2 for s_C(t), t in [0, duration], given in frame C.
  // Pre-conditions: s_C(0) = 0 (the trajectory starts at the focal point; the lateral-face
  // crossings rely on it), duration > 0, finite coefficients; violated, the answer is COLLIDES.
  //   FREE      - every point of s_C lies in a cached pyramid or the near ball (so the sphere of
  //               radius r about it stays in known free space for all t in [0, duration]);
  //   COLLIDES  - some section's deepest point is in no pyramid and none could be built (occupied,
  //               unknown, outside the field of view, or cap / budget / deadline reached);
  //   UNDECIDED - a remainder section shorter than min_section_time is in no cached pyramid, or
  //               the section count limit (kMaxSections) was reached.
  CollisionLabel Check(const Trajectory& s_C);

  // INFLATEPYRAMID from a query point p_C (section 6.3). On kBuilt, *index (if given) is the new
  // pyramid's index in pyramids(). Cost: O(1) to fail fast, otherwise O(width + height) strip
  // queries (growth and the clearance rings), never a rescan of the image.
  InflationStatus Inflate(const Vec3& p_C, int* index = nullptr);

  // No inflation from now on: Check uses the cached pyramids and the near ball only, and a
  // section they do not hold is COLLIDES (refusals count as kBudgetExhausted). Table 6.1's
  // setting: pyramids are built within a time allowance, then trajectories are checked with them.
  void StopInflating() { out_of_time_ = true; }

  const std::vector<Pyramid>& pyramids() const { return pyramids_; }
  const Stats& stats() const { return stats_; }
  const DepthMinima& minima() const { return minima_; }

  // Sections Algorithm 2 may pop in one check before answering UNDECIDED.
  static constexpr int kMaxSections = 64;
  // Added to r in every clearance the construction guarantees, so rounding (float depths, the
  // plane tests, root polishing) can never turn a graze into FREE.
  static constexpr double kClearanceMargin = 1e-6;

 private:
  Clock::time_point Now() const { return options_.now ? options_.now() : Clock::now(); }
  bool OutOfTime(Clock::time_point now, Clock::time_point start) const;
  bool RayCanBeValid(double u, double v, double z) const;
  bool NearCutCanHold(double a, double z) const;
  // Inflate's answer when it needs no growing, without its side effects: a refusal (kCapReached,
  // kBudgetExhausted) or a one-pixel failure (cache_hit: from the failure cache); kBuilt when a
  // pyramid would have to be grown (the query pixel and threshold are then in `query`).
  struct Query {
    double u = 0, v = 0, threshold = 0;
    int col = 0, row = 0;
    bool cache_hit = false;
    // kNoValidPyramid because the sphere about the point reaches outside the field of view
    // beyond l (RayCanBeValid): counted in Stats::collides_by as kOutsideFieldOfView.
    bool fov_limited = false;
  };
  InflationStatus AnswerWithoutGrowing(const Vec3& s_C, Query* query) const;
  // FINDCONTAININGPYRAMID's scan: the largest i <= from whose pyramid holds p, -1 for none
  // (newest first: a new pyramid was built for points like these).
  int LastContaining(const Vec3& p, int from) const;
  // Whether p is inside the near ball (Options::near_ball on, radius NearBallRadius()).
  bool InNearBall(const Vec3& p) const;
  // Counts such an answer in stats_ as Inflate does (refused or failed, failure-cache hits);
  // returns it.
  InflationStatus CountWithoutGrowing(InflationStatus answer, const Query& query);
  InflationStatus Grow(int col, int row, double threshold, Clock::time_point start, int rect[4],
                       double* expanded_depth);
  InflationStatus Shrink(const Vec3& p_C, const int rect[4], double expanded_depth, Pyramid* out,
                         double bound[4]) const;

  // A failed inflation from query pixel `key` at depth `z` (see pyramid.cc, "Failure cache").
  struct Failure {
    double z;            // the query depth
    double grow_limit;   // Grow's result is the same for every threshold in [threshold(z), this]
    double bound[4];     // u_min, u_max, v_min, v_max: no deeper query's pyramid leaves it
  };

  const DepthImage& image_;
  Options options_;
  DepthMinima minima_;
  mutable double near_ball_radius_ = -1;  // R0 - r' (pyramid.cc, "The near ball"); < 0 until computed
  double NearBallRadius() const;
  std::vector<Pyramid> pyramids_;
  PyramidTable table_;  // pyramids_' containment tests, when options_.batched_scan
  std::unordered_map<int, Failure> failures_;  // by query pixel, row * width + col
  bool last_inflation_fov_limited_ = false;    // the last Inflate's Query::fov_limited
  Stats stats_;
  bool out_of_time_ = false;
};

}  // namespace rapidplan
