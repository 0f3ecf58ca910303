// The one random generator of rapidplan: xoshiro256++ (Blackman and Vigna), seeded through
// splitmix64. Chosen over <random> because its output, and so every Monte Carlo draw, is the same
// on every standard library: a seed named in a request or report repeats a run exactly.
#pragma once

#include <cstdint>

#include <Eigen/Core>

namespace rapidplan {

// splitmix64 (Steele, Lea and Flood): advances `*state` and returns its next output, a bijection
// of the new state that spreads every input bit. Seeds Random, and derives independent seeds from
// (seed, stream, index) tuples: SplitMix64(&z) with a copy z of the input.
inline uint64_t SplitMix64(uint64_t* state) {
  uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

class Random {
 public:
  explicit Random(uint64_t seed) {
    for (uint64_t& word : s_) word = SplitMix64(&seed);
  }

  uint64_t Next() {
    const uint64_t result = Rotl(s_[0] + s_[3], 23) + s_[0];
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }

  // Uniform on [0, 1) with 53 random bits.
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  // Uniform on [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
};

// A vector with each coordinate uniform on [lo[i], hi[i]), drawn x, y, z in that order.
inline Eigen::Vector3d UniformIn(Random& rng, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  const double x = rng.Uniform(lo.x(), hi.x());
  const double y = rng.Uniform(lo.y(), hi.y());
  return Eigen::Vector3d(x, y, rng.Uniform(lo.z(), hi.z()));
}

// Each coordinate uniform on [lo, hi).
inline Eigen::Vector3d UniformIn(Random& rng, double lo, double hi) {
  return UniformIn(rng, Eigen::Vector3d::Constant(lo), Eigen::Vector3d::Constant(hi));
}

}  // namespace rapidplan
