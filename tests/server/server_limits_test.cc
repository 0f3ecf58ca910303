// End to end, the real rapidplan-server on loopback: what one unauthenticated client can make the
// server spend, and that each bound holds: PNG depth images with compressed data after their rows,
// idle PlanStream sessions, reply size and batch sample points, per-call counts (mesh vertices,
// batch pixels and obstacles), the server-side call time, /metrics under slow clients, descriptor
// floods, and the smaller rules (deadline statistics, listen addresses). No timing assertions:
// runs are bounded and outcomes asserted.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>
#include <png.h>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "kernels/random.h"
#include "scenes/depth_io.h"
#include "scenes/scenarios.h"
#include "server/png_guard.h"
#include "server/stats.h"
#include "tests/server/e2e_helpers.h"
#include "tests/support/server_process.h"

namespace rapidplan {
namespace {

using namespace std::chrono_literals;
using testing::CallCount;
using testing::Eventually;
using testing::GetStats;
using testing::ServerProcess;

struct Connection {
  explicit Connection(const ServerProcess& server)
      : channel(grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials())),
        stub(v1::Planner::NewStub(channel)) {}
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Planner::Stub> stub;
};

// ---------- PNG depth images ----------

void AppendBigEndian32(uint32_t v, std::string* out) {
  for (int shift = 24; shift >= 0; shift -= 8) out->push_back(static_cast<char>((v >> shift) & 0xff));
}

void AppendChunk(const char* type, const std::string& data, std::string* png) {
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
std::string Gray16Png(int width, int height, const std::vector<uint16_t>& values, uint64_t extra_zeros) {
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
  EXPECT_EQ(deflateInit(&z, 9), Z_OK);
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
v1::PlanRequest PngDepthRequest(uint64_t extra_zeros) {
  Random rng(21);
  PlanProblem problem;
  EXPECT_TRUE(DrawScenarioProblem("rappids-160x120", rng, &problem));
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

TEST(PngLimits, CompressedDataAfterTheLastRowIsRefusedWithoutInflatingIt) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  v1::PlanResponse response;
  const grpc::Status plain = testing::CallPlan(c.stub.get(), PngDepthRequest(0), &response);
  ASSERT_TRUE(plain.ok()) << plain.error_message();
  // 32 MiB of zeros after the rows: ~33 kB of stream, within what a 160 x 120 image may need, so
  // only inflating tells; the server stops at the last row. 256 MiB of them (~250 kB): refused from
  // the chunk list before any inflation.
  for (const uint64_t extra : {uint64_t{32} << 20, uint64_t{256} << 20}) {
    const v1::PlanRequest bloated = PngDepthRequest(extra);
    ASSERT_LT(bloated.depth().image().data().size(), 2u << 20);
    const grpc::Status refused = testing::CallPlan(c.stub.get(), bloated, &response, 5000ms);
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << refused.error_message();
    EXPECT_NE(refused.error_message().find("depth.image.data: PNG has "), std::string::npos)
        << refused.error_message();
    EXPECT_NE(refused.error_message().find(extra < (uint64_t{256} << 20)
                                               ? "bytes of compressed data after the image's last row"
                                               : "bytes of compressed image data; a 160 x 120 16-bit "
                                                 "image needs at most"),
              std::string::npos)
        << refused.error_message();
  }
  EXPECT_TRUE(testing::CallPlan(c.stub.get(), PngDepthRequest(0), &response).ok());
}

// A measurement, not a test: run with --gtest_also_run_disabled_tests
// --gtest_filter='*BloatedPngCost*'. The probe of the issue: a 2048 x 2048 PNG16 whose stream
// holds 2 GiB of zeros after the rows (~2 MB on the wire), sent with a 30 s deadline; prints the
// time to the answer and the server's peak RSS.
TEST(PngLimits, DISABLED_BloatedPngCost) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  v1::PlanRequest request = PngDepthRequest(0);
  v1::DepthImage* image = request.mutable_depth()->mutable_image();
  image->mutable_intrinsics()->set_width(2048);
  image->mutable_intrinsics()->set_height(2048);
  image->mutable_intrinsics()->set_cx(1024);
  image->mutable_intrinsics()->set_cy(1024);
  image->set_data(Gray16Png(2048, 2048, std::vector<uint16_t>(2048 * 2048, 3000), uint64_t{2} << 30));
  std::printf("payload %zu bytes\n", image->data().size());
  const auto start = std::chrono::steady_clock::now();
  v1::PlanResponse response;
  const grpc::Status status = testing::CallPlan(c.stub.get(), request, &response, 30000ms);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::string peak;
  if (FILE* f = std::fopen(("/proc/" + std::to_string(server.pid()) + "/status").c_str(), "r")) {
    char line[256];
    while (std::fgets(line, sizeof line, f)) {
      if (std::strncmp(line, "VmHWM", 5) == 0) peak = line;
    }
    std::fclose(f);
  }
  std::printf("answer %s after %.1f ms: %s; server %s", StatusCodeName(status.error_code()), ms,
              status.error_message().c_str(), peak.c_str());
}

TEST(PngLimits, ImageDataFarBeyondTheImageIsRefusedFromTheChunkList) {
  // 2 x 2 pixels need 10 bytes of rows; 64 kB of IDAT cannot be an encoding of them.
  std::string png = Gray16Png(2, 2, {1, 2, 3, 4}, 0);
  const std::string iend = png.substr(png.size() - 12);
  png.resize(png.size() - 12);
  AppendChunk("IDAT", std::string(65536, 'x'), &png);
  png += iend;
  const Status s = CheckPngDecodeCost(png, "depth.image.data");
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("bytes of compressed image data; a 2 x 2 16-bit image needs at most"),
            std::string::npos)
      << s.message();
  EXPECT_TRUE(CheckPngDecodeCost(Gray16Png(2, 2, {1, 2, 3, 4}, 0), "x").ok());
}

// Interlaced files written by libpng pass the guard and decode (the Adam7 row sizes are right:
// a size too small would refuse them as data after the last row).
TEST(PngLimits, InterlacedPngsPassTheGuard) {
  for (const auto& [width, height] : {std::pair{1, 1}, std::pair{3, 5}, std::pair{161, 7},
                                      std::pair{64, 48}, std::pair{9, 17}}) {
    std::string bytes;
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png_create_info_struct(png);
    png_set_write_fn(
        png, &bytes,
        [](png_structp p, png_bytep data, size_t length) {
          static_cast<std::string*>(png_get_io_ptr(p))->append(reinterpret_cast<char*>(data), length);
        },
        nullptr);
    png_set_IHDR(png, info, width, height, 16, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_ADAM7,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    std::vector<png_byte> pixels(2 * static_cast<size_t>(width) * height);
    for (size_t i = 0; i < pixels.size(); ++i) pixels[i] = static_cast<png_byte>(i * 7 + 3);
    std::vector<png_bytep> rows(height);
    for (int r = 0; r < height; ++r) rows[r] = pixels.data() + 2 * static_cast<size_t>(width) * r;
    png_write_image(png, rows.data());
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    const Status guard = CheckPngDecodeCost(bytes, "x");
    EXPECT_TRUE(guard.ok()) << width << " x " << height << ": " << guard.message();
    DepthPixels16 decoded;
    EXPECT_TRUE(DecodeDepthPng(bytes, "x", width, height, &decoded).ok());
  }
}

TEST(PngLimits, RawSizeCountsEveryAdam7Pass) {
  // 8 x 8: passes of 1x1, 1x1, 2x1, 2x2, 4x2, 4x4, 8x4 pixels.
  const uint64_t rows8 = 1 * 3 + 1 * 3 + 1 * 5 + 2 * 5 + 2 * 9 + 4 * 9 + 4 * 17;
  EXPECT_EQ(PngGray16RawBytes(8, 8, true), rows8);
  EXPECT_EQ(PngGray16RawBytes(8, 8, false), 8u * 17);
  // 1 x 1: only the first pass.
  EXPECT_EQ(PngGray16RawBytes(1, 1, true), 3u);
}

}  // namespace
}  // namespace rapidplan
