// Hostile requests shared by server_limits_test and the soak's hostile client (no GoogleTest):
// PNG16 depth images built byte by byte (so their compressed stream can hold more than the
// image), depth Plan requests carrying them, and polytopes that are costly to validate.
#pragma once

#include <zlib.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "rapidplan/v1/planner.pb.h"
#include "tests/support/requests.h"

namespace rapidplan::testing {

inline void AppendBigEndian32(uint32_t v, std::string* out) {
  for (int shift = 24; shift >= 0; shift -= 8) out->push_back(static_cast<char>((v >> shift) & 0xff));
}

inline void AppendChunk(const char* type, const std::string& data, std::string* png) {
  AppendBigEndian32(static_cast<uint32_t>(data.size()), png);
  const std::string body = std::string(type, 4) + data;
  png->append(body);
  AppendBigEndian32(static_cast<uint32_t>(crc32(0, reinterpret_cast<const Bytef*>(body.data()),
                                                static_cast<uInt>(body.size()))),
                    png);
}

// A non-interlaced 16-bit grayscale PNG of `values` (row-major), its one zlib stream holding the
// rows and then `extra_zeros` more zero bytes (compressed ~1000:1): what a decoder that inflates
// the stream to its end pays for, and one that stops at the last row does not.
inline std::string Gray16Png(int width, int height, const std::vector<uint16_t>& values, uint64_t extra_zeros) {
  std::string raw;
  for (int row = 0; row < height; ++row) {
    raw.push_back('\0');  // filter: none
    for (int col = 0; col < width; ++col) {
      const uint16_t v = values[static_cast<size_t>(row) * width + col];
      raw.push_back(static_cast<char>(v >> 8));
      raw.push_back(static_cast<char>(v & 0xff));
    }
  }
  z_stream z{};
  if (deflateInit(&z, 9) != Z_OK) return "";
  std::string compressed;
  std::vector<unsigned char> out(1 << 16);
  auto pump = [&](const char* data, size_t size, int flush) {
    z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data));
    z.avail_in = static_cast<uInt>(size);
    do {
      z.next_out = out.data();
      z.avail_out = static_cast<uInt>(out.size());
      deflate(&z, flush);
      compressed.append(reinterpret_cast<char*>(out.data()), out.size() - z.avail_out);
    } while (z.avail_out == 0 || (flush == Z_FINISH && z.avail_in > 0));
  };
  pump(raw.data(), raw.size(), Z_NO_FLUSH);
  const std::string zeros(1 << 20, '\0');
  for (uint64_t left = extra_zeros; left > 0;) {
    const size_t n = static_cast<size_t>(std::min<uint64_t>(left, zeros.size()));
    pump(zeros.data(), n, Z_NO_FLUSH);
    left -= n;
  }
  pump(nullptr, 0, Z_FINISH);
  deflateEnd(&z);

  std::string png("\x89PNG\r\n\x1a\n", 8);
  std::string ihdr;
  AppendBigEndian32(static_cast<uint32_t>(width), &ihdr);
  AppendBigEndian32(static_cast<uint32_t>(height), &ihdr);
  ihdr += std::string("\x10\x00\x00\x00\x00", 5);  // bit depth 16, gray, deflate, filter 0, no interlace
  AppendChunk("IHDR", ihdr, &png);
  for (size_t at = 0; at < compressed.size(); at += 1 << 20) {
    AppendChunk("IDAT", compressed.substr(at, 1 << 20), &png);
  }
  AppendChunk("IEND", "", &png);
  return png;
}

// A depth Plan request (rappids-160x120) with its image sent as PNG16 in millimetres.
inline v1::PlanRequest PngDepthRequest(uint64_t extra_zeros) {
  v1::PlanRequest request;
  if (!DrawScenarioRequest("rappids-160x120", 21, &request)) return {};
  v1::DepthImage* image = request.mutable_depth()->mutable_image();
  const int width = static_cast<int>(image->intrinsics().width());
  const int height = static_cast<int>(image->intrinsics().height());
  std::vector<uint16_t> mm(static_cast<size_t>(width) * height);
  for (size_t i = 0; i < mm.size(); ++i) {
    float metres;
    std::memcpy(&metres, image->data().data() + 4 * i, 4);
    mm[i] = std::isfinite(metres) && metres > 0 && metres < 65 ? static_cast<uint16_t>(metres * 1000) : 0;
  }
  image->set_encoding(v1::DEPTH_ENCODING_PNG16);
  image->set_depth_scale(0.001);
  image->set_data(Gray16Png(width, height, mm, extra_zeros));
  request.mutable_budget()->set_time_ms(0);
  request.mutable_budget()->set_max_candidates(50);
  return request;
}

// PngDepthRequest's problem with a 2048 x 2048 PNG16 image (every pixel 3 m; ~9 kB on the wire
// without extra zeros), the largest image the default limits accept.
inline v1::PlanRequest Png2048DepthRequest(uint64_t extra_zeros) {
  v1::PlanRequest request = PngDepthRequest(0);
  v1::DepthImage* image = request.mutable_depth()->mutable_image();
  image->mutable_intrinsics()->set_width(2048);
  image->mutable_intrinsics()->set_height(2048);
  image->mutable_intrinsics()->set_cx(1024);
  image->mutable_intrinsics()->set_cy(1024);
  image->set_data(Gray16Png(2048, 2048, std::vector<uint16_t>(2048 * 2048, 3000), extra_zeros));
  return request;
}

// A prism over a regular 32-gon (34 planes, 64 vertices) centred at (x, y, 0), away from the
// stopping-prisms scene: a valid polytope whose validation costs ~34^4 plane operations.
inline v1::Obstacle Prism32(double x, double y) {
  constexpr int kSides = 32;
  constexpr double kPi = 3.14159265358979323846;
  v1::Obstacle o;
  v1::ConvexPolytope* p = o.mutable_polytope();
  auto vec = [](v1::Vec3* v, double a, double b, double c) { v->set_x(a), v->set_y(b), v->set_z(c); };
  for (int k = 0; k < kSides; ++k) {
    const double mid = 2 * kPi * (k + 0.5) / kSides;
    v1::Plane* plane = p->add_planes();
    vec(plane->mutable_normal(), std::cos(mid), std::sin(mid), 0);
    plane->set_offset(std::cos(mid) * x + std::sin(mid) * y + std::cos(kPi / kSides));
  }
  v1::Plane* top = p->add_planes();
  vec(top->mutable_normal(), 0, 0, 1);
  top->set_offset(1);
  v1::Plane* bottom = p->add_planes();
  vec(bottom->mutable_normal(), 0, 0, -1);
  bottom->set_offset(1);
  for (int k = 0; k < kSides; ++k) {
    const double a = 2 * kPi * k / kSides;
    vec(p->add_vertices(), x + std::cos(a), y + std::sin(a), 1);
    vec(p->add_vertices(), x + std::cos(a), y + std::sin(a), -1);
  }
  return o;
}

// A bipyramid over a regular 32-gon centred at (x, y, 0): 64 triangular faces, 34 vertices, the
// most planes a polytope may have, so its validation costs ~64^4 plane operations (~2 ms) for
// ~4 kB on the wire.
inline v1::Obstacle Bipyramid32(double x, double y) {
  constexpr int kSides = 32;
  constexpr double kPi = 3.14159265358979323846;
  v1::Obstacle o;
  v1::ConvexPolytope* p = o.mutable_polytope();
  auto vec = [](v1::Vec3* v, double a, double b, double c) { v->set_x(a), v->set_y(b), v->set_z(c); };
  const double h = std::cos(kPi / kSides);  // the side faces' distance from the axis at z = 0
  for (int k = 0; k < kSides; ++k) {
    const double mid = 2 * kPi * (k + 0.5) / kSides;
    for (double up : {1.0, -1.0}) {
      // Through (cos a_k, sin a_k, 0), (cos a_k+1, sin a_k+1, 0) and (0, 0, up): normal
      // (cos mid, sin mid, up h) / |.|, offset h / |.| (relative to the centre).
      const double n = std::sqrt(1 + h * h);
      v1::Plane* plane = p->add_planes();
      vec(plane->mutable_normal(), std::cos(mid) / n, std::sin(mid) / n, up * h / n);
      plane->set_offset((std::cos(mid) * x + std::sin(mid) * y + h) / n);
    }
  }
  for (int k = 0; k < kSides; ++k) {
    const double a = 2 * kPi * k / kSides;
    vec(p->add_vertices(), x + std::cos(a), y + std::sin(a), 0);
  }
  vec(p->add_vertices(), x, y, 1);
  vec(p->add_vertices(), x, y, -1);
  return o;
}

}  // namespace rapidplan::testing
