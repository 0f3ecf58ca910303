// Hostile requests shared by server_limits_test and the soak's hostile client: PNG16 depth images
// built byte by byte (so their compressed stream can hold more than the image), and depth Plan
// requests carrying them.
#pragma once

#include <zlib.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "kernels/planner.h"
#include "kernels/random.h"
#include "rapidplan/v1/planner.pb.h"
#include "scenes/scenarios.h"
#include "server/wire.h"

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
  Random rng(21);
  PlanProblem problem;
  if (!DrawScenarioProblem("rappids-160x120", rng, &problem)) return {};
  v1::PlanRequest request;
  PlanProblemToProto(problem, &request);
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

// A stopping-prisms Plan request drawn from `seed` (100 candidates).
inline v1::PlanRequest ScenarioRequestFor(uint64_t seed) {
  Random rng(seed);
  PlanProblem problem;
  v1::PlanRequest request;
  if (DrawScenarioProblem("stopping-prisms", rng, &problem)) PlanProblemToProto(problem, &request);
  return request;
}

}  // namespace rapidplan::testing
