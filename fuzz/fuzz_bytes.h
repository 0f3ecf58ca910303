// How the kernel fuzz targets read numbers out of the fuzzer's bytes, and how the seed generator
// (make_seeds.cc) writes them: one layout, consumed front to back, so a hand-made seed is a list
// of values written in the order the target reads them.
//
// Every read is total: past the end of the input it returns the range's lower end (or 0), so
// every byte string is a valid input. Numbers come in three kinds:
//   Unit()                 4 bytes -> [0, 1]
//   Real(lo, hi)           4 bytes -> [lo, hi] (finite)
//   Scaled(max_exp)        1 + 4 bytes -> mantissa in [-1, 1] times 10^e, |e| <= max_exp
//   Any(max_exp)           1 tag byte, then: NaN, +inf, -inf, -0, a raw IEEE-754 double
//                          (8 bytes, any bit pattern), a subnormal, or a Scaled value
// Example:
//   FuzzBytes in(data, size);
//   const double c0 = in.Scaled(12);
//   const int degree = in.Int(0, 4);
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>

namespace rapidplan::fuzz {

class FuzzBytes {
 public:
  FuzzBytes(const uint8_t* data, size_t size) : data_(data), size_(size) {}

  size_t remaining() const { return size_ - pos_; }

  uint8_t Byte() { return pos_ < size_ ? data_[pos_++] : 0; }
  uint32_t U32() {
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<uint32_t>(Byte()) << (8 * i);
    return v;
  }
  uint64_t U64() {
    const uint64_t lo = U32();
    return lo | (static_cast<uint64_t>(U32()) << 32);
  }
  bool Bool() { return (Byte() & 1) != 0; }
  // An integer in [lo, hi] from one byte (hi - lo < 256) or four.
  int Int(int lo, int hi) {
    const uint64_t span = static_cast<uint64_t>(static_cast<int64_t>(hi) - lo) + 1;
    const uint64_t raw = span <= 256 ? Byte() : U32();
    return static_cast<int>(lo + static_cast<int64_t>(raw % span));
  }

  double Unit() { return U32() / 4294967295.0; }
  double Real(double lo, double hi) { return lo + (hi - lo) * Unit(); }
  double Scaled(int max_exp) {
    const int e = static_cast<int>(static_cast<int8_t>(Byte())) % (max_exp + 1);
    return (2.0 * Unit() - 1.0) * std::pow(10.0, e);
  }
  double Any(int max_exp) {
    switch (Byte() % 16) {
      case 0: return std::numeric_limits<double>::quiet_NaN();
      case 1: return std::numeric_limits<double>::infinity();
      case 2: return -std::numeric_limits<double>::infinity();
      case 3: return -0.0;
      case 4: {
        const uint64_t bits = U64();
        double v;
        std::memcpy(&v, &bits, sizeof v);
        return v;
      }
      case 5: return std::numeric_limits<double>::denorm_min() * (1 + Byte());
      default: return Scaled(max_exp);
    }
  }

 private:
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
};

// The inverse, for make_seeds.cc: appends the bytes that make the reads above return (about)
// the given values.
class FuzzBytesWriter {
 public:
  void Byte(uint8_t v) { bytes_.push_back(static_cast<char>(v)); }
  void U32(uint32_t v) {
    for (int i = 0; i < 4; ++i) Byte(static_cast<uint8_t>(v >> (8 * i)));
  }
  void Bool(bool v) { Byte(v ? 1 : 0); }
  void Int(int lo, int hi, int v) {
    const uint64_t span = static_cast<uint64_t>(static_cast<int64_t>(hi) - lo) + 1;
    if (span <= 256) {
      Byte(static_cast<uint8_t>(v - lo));
    } else {
      U32(static_cast<uint32_t>(v - lo));
    }
  }
  void Unit(double u) { U32(static_cast<uint32_t>(std::lround(Clamp01(u) * 4294967295.0))); }
  void Real(double lo, double hi, double v) { Unit((v - lo) / (hi - lo)); }
  // v = m * 10^e with |m| <= 1: the smallest e >= 0 that fits (or negative for small values).
  void Scaled(int max_exp, double v) {
    int e = 0;
    if (v != 0) {
      e = static_cast<int>(std::ceil(std::log10(std::fabs(v))));
      if (e > max_exp) e = max_exp;
      if (e < -max_exp) e = -max_exp;
    }
    Byte(static_cast<uint8_t>(static_cast<int8_t>(e)));
    Unit((v / std::pow(10.0, e) + 1.0) / 2.0);
  }
  // Any(): a finite value as Scaled (tag 6), or the special tags.
  void AnyScaled(int max_exp, double v) {
    Byte(6);
    Scaled(max_exp, v);
  }
  void AnyNaN() { Byte(0); }
  void AnyInf(bool negative) { Byte(negative ? 2 : 1); }

  const std::string& bytes() const { return bytes_; }

 private:
  static double Clamp01(double u) { return u < 0 ? 0 : (u > 1 ? 1 : u); }
  std::string bytes_;
};

}  // namespace rapidplan::fuzz
