#include "scenes/depth_io.h"

#include <png.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/random.h"
#include "tests/support/png_bytes.h"
#include "tests/support/temp_files.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

using testing::TempPath;

void WriteBytes(const std::string& path, const std::string& bytes) {
  ASSERT_TRUE(testing::WriteFile(path, bytes)) << path;
}

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

DepthPixels16 RandomPixels16(int width, int height, uint64_t seed) {
  Random rng(seed);
  DepthPixels16 image;
  image.width = width;
  image.height = height;
  for (int i = 0; i < width * height; ++i) image.values.push_back(static_cast<uint16_t>(rng.Next()));
  if (!image.values.empty()) {
    image.values.front() = 0;
    image.values.back() = 65535;
  }
  return image;
}

// An 8-bit grayscale PNG, written with libpng directly (DepthIo writes 16-bit only).
std::string EightBitPng(int width, int height) {
  return testing::GrayPngBytes(width, height, 8, false,
                               std::vector<png_byte>(static_cast<size_t>(width) * height, 128));
}

TEST(DepthPng, WritesAndReadsBack16BitValuesAndSizes) {
  for (const auto& [width, height] : {std::pair{1, 1}, std::pair{3, 5}, std::pair{64, 48}, std::pair{161, 7}}) {
    const DepthPixels16 image = RandomPixels16(width, height, width * 1000 + height);
    const std::string path = TempPath("roundtrip.png");
    ASSERT_OK(WriteDepthPng(path, image));
    DepthPixels16 back;
    const Status s = ReadDepthPng(path, &back);
    ASSERT_OK(s);
    EXPECT_EQ(back.width, width);
    EXPECT_EQ(back.height, height);
    EXPECT_EQ(back.values, image.values);
    std::remove(path.c_str());
  }
}

TEST(DepthPng, EncodesAndDecodesInMemory) {
  const DepthPixels16 image = RandomPixels16(20, 10, 3);
  std::string bytes;
  ASSERT_OK(EncodeDepthPng(image, &bytes));
  EXPECT_EQ(bytes.substr(1, 3), "PNG");
  DepthPixels16 back;
  ASSERT_OK(DecodeDepthPng(bytes, "request.depth.image.data", &back));
  EXPECT_EQ(back.values, image.values);
  EXPECT_EQ(back.width, 20);
}

// Found in review: a 130 KB PNG declaring 8192 x 8192 was decoded in full (~256 MB) before its
// size was compared with the request's intrinsics. The expected size is now checked first.
TEST(DepthPng, AnUnexpectedSizeIsRefusedFromTheHeader) {
  std::string bytes;
  ASSERT_OK(EncodeDepthPng(RandomPixels16(64, 48, 4), &bytes));
  DepthPixels16 out;
  const Status s = DecodeDepthPng(bytes, "depth.png", 32, 24, &out);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("a 64 x 48 PNG; expected 32 x 24"), std::string::npos) << s.message();
  EXPECT_TRUE(out.values.empty());
  EXPECT_OK(DecodeDepthPng(bytes, "depth.png", 64, 48, &out));
}

TEST(DepthPng, RejectsAnEightBitPng) {
  DepthPixels16 out;
  const Status s = DecodeDepthPng(EightBitPng(4, 3), "gray8.png", &out);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(s.message(), "gray8.png: a 8-bit grayscale PNG; expected 16-bit grayscale");
  EXPECT_EQ(out.width, 0);
}

TEST(DepthPng, RejectsTruncatedFiles) {
  std::string bytes;
  ASSERT_OK(EncodeDepthPng(RandomPixels16(64, 48, 4), &bytes));
  // Cut inside the image data, inside the header chunk, and just before the end chunk's CRC.
  for (const size_t keep : {bytes.size() / 2, size_t{20}, bytes.size() - 2}) {
    const std::string path = TempPath("truncated.png");
    WriteBytes(path, bytes.substr(0, keep));
    DepthPixels16 out;
    const Status s = ReadDepthPng(path, &out);
    EXPECT_EQ(s.code(), Status::Code::kInvalidArgument) << keep;
    EXPECT_TRUE(Contains(s.message(), path + ": truncated")) << s.message();
    std::remove(path.c_str());
  }
}

TEST(DepthPng, RejectsWhatIsNotAPng) {
  DepthPixels16 out;
  Status s = DecodeDepthPng("RPDEPTH1 1 1\n\0\0\0\0", "x.png", &out);
  EXPECT_EQ(s.message(), "x.png: not a PNG file (no PNG signature)");
  std::string bytes;
  ASSERT_OK(EncodeDepthPng(RandomPixels16(8, 8, 5), &bytes));
  bytes[40] ^= 0x5a;  // inside a chunk: its CRC no longer matches
  s = DecodeDepthPng(bytes, "corrupt.png", &out);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_TRUE(Contains(s.message(), "corrupt.png: not a valid PNG (libpng: ")) << s.message();
  s = ReadDepthPng(TempPath("missing.png"), &out);
  EXPECT_EQ(s.code(), Status::Code::kNotFound);
}

TEST(DepthPng, EncodeRejectsInconsistentSizes) {
  DepthPixels16 image = RandomPixels16(4, 4, 6);
  image.values.pop_back();
  std::string bytes;
  const Status s = EncodeDepthPng(image, &bytes);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(s.message(), "image: 15 values; width * height is 16");
  image.width = 0;
  EXPECT_FALSE(EncodeDepthPng(image, &bytes).ok());
}

TEST(DepthFloat, RoundTripsEveryFloatIncludingNoReturns) {
  DepthPixels32 image;
  image.width = 5;
  image.height = 3;
  image.values = {0.0f, 1.5f, std::numeric_limits<float>::quiet_NaN(),
                  std::numeric_limits<float>::infinity(), 123.456f, -1.0f, 1e-30f, 3.0f, 2.25f,
                  9.99f, 10.0f, 0.1f, 7.0f, 8.0f, 65.535f};
  const std::string path = TempPath("roundtrip.rpd");
  ASSERT_OK(WriteDepthFloat(path, image));
  DepthPixels32 back;
  const Status s = ReadDepthFloat(path, &back);
  ASSERT_OK(s);
  EXPECT_EQ(back.width, 5);
  EXPECT_EQ(back.height, 3);
  ASSERT_EQ(back.values.size(), image.values.size());
  for (size_t i = 0; i < image.values.size(); ++i) {
    EXPECT_EQ(std::memcmp(&back.values[i], &image.values[i], 4), 0) << i;
  }
  std::remove(path.c_str());
}

TEST(DepthFloat, MatchesTheDocumentedByteLayout) {
  DepthPixels32 image;
  image.width = 2;
  image.height = 1;
  image.values = {1.5f, 0.0f};
  std::string bytes;
  ASSERT_OK(EncodeDepthFloat(image, &bytes));
  EXPECT_EQ(bytes, std::string("RPDEPTH1 2 1\n\x00\x00\xc0\x3f\x00\x00\x00\x00", 21));
}

TEST(DepthFloat, RejectsBadHeadersAndSizes) {
  const std::string pixel("\x00\x00\xc0\x3f", 4);
  struct Case {
    std::string bytes, message;
  };
  const Case cases[] = {
      {"RPDEPTH2 1 1\n" + pixel, "d.rpd: not an RPDEPTH1 file (the header must start with \"RPDEPTH1 \")"},
      {"RPDEPTH1 01 1\n" + pixel, "d.rpd: bad RPDEPTH1 header"},
      {"RPDEPTH1 1\n" + pixel, "d.rpd: bad RPDEPTH1 header"},
      {"RPDEPTH1 1 1" + pixel, "d.rpd: bad RPDEPTH1 header"},
      {"RPDEPTH1 -1 1\n" + pixel, "d.rpd: bad RPDEPTH1 header"},
      {"RPDEPTH1 0 1\n", "d.rpd: bad RPDEPTH1 header"},
      {"RPDEPTH1 40000 1\n", "d.rpd: size 40000 x 1 is out of range"},
      {"RPDEPTH1 2 1\n" + pixel, "d.rpd: truncated: 4 bytes of pixel data; 2 x 1 needs 8"},
      {"RPDEPTH1 1 1\n" + pixel + "x", "d.rpd: 1 bytes after the pixel data of a 1 x 1 image"},
  };
  for (const Case& c : cases) {
    DepthPixels32 out;
    const Status s = DecodeDepthFloat(c.bytes, "d.rpd", &out);
    EXPECT_EQ(s.code(), Status::Code::kInvalidArgument) << c.message;
    EXPECT_EQ(s.message().substr(0, c.message.size()), c.message) << s.message();
    EXPECT_EQ(out.width, 0);
  }
}

TEST(LoadDepthImage, ReadsBothFormatsAndChecksTheSize) {
  CameraIntrinsics in;
  in.width = 4;
  in.height = 2;
  in.fx = in.fy = 3;
  in.cx = 1.5;
  in.cy = 0.5;
  DepthOptions options;

  DepthPixels16 png;
  png.width = 4;
  png.height = 2;
  png.values = {1500, 0, 2000, 3000, 4000, 5000, 6000, 7000};
  const std::string png_path = TempPath("load.png");
  ASSERT_OK(WriteDepthPng(png_path, png));
  DepthImage image;
  Status s = LoadDepthImage(png_path, in, options, &image);
  ASSERT_OK(s);
  EXPECT_FLOAT_EQ(image.OccupiedFrom(0, 0), 1.5f);
  EXPECT_FLOAT_EQ(image.OccupiedFrom(3, 1), 7.0f);

  DepthPixels32 rpd;
  rpd.width = 4;
  rpd.height = 2;
  rpd.values = {2.5f, 1, 1, 1, 1, 1, 1, 1};
  const std::string rpd_path = TempPath("load.rpd");
  ASSERT_OK(WriteDepthFloat(rpd_path, rpd));
  s = LoadDepthImage(rpd_path, in, options, &image);
  ASSERT_OK(s);
  EXPECT_FLOAT_EQ(image.OccupiedFrom(0, 0), 2.5f);

  in.width = 8;
  s = LoadDepthImage(png_path, in, options, &image);
  EXPECT_EQ(s.message(), png_path + ": 4 x 2 pixels; the intrinsics say 8 x 2");
  s = LoadDepthImage(rpd_path, in, options, &image);
  EXPECT_EQ(s.message(), rpd_path + ": 4 x 2 pixels; the intrinsics say 8 x 2");

  const std::string other = TempPath("load.txt");
  WriteBytes(other, "hello");
  s = LoadDepthImage(other, in, options, &image);
  EXPECT_EQ(s.message(), other + ": neither a PNG nor an RPDEPTH1 file");
  for (const std::string& path : {png_path, rpd_path, other}) std::remove(path.c_str());
}

}  // namespace
}  // namespace rapidplan
