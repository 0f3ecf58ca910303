// Fuzz target: 16-bit grayscale PNG decoding (scenes/depth_io.h, DecodeDepthPng) on arbitrary
// bytes, both overloads.
//
// Input: byte 0 chooses the overload (bit 0: with an expected size, as the server calls it),
// bytes 1-2 are the expected width and height (1..256), the rest is the PNG file. The unbounded
// overload may allocate up to 2^26 pixels for a few hundred bytes of header; libFuzzer's
// -rss_limit_mb catches anything beyond that.
// Checked: no crash or sanitizer report; a decoded image has values.size() = width * height and
// the expected size when one was given; encoding it (EncodeDepthPng) and decoding again gives
// the same pixels; the pixels convert to a DepthImage.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "kernels/depth_image.h"
#include "scenes/depth_io.h"

namespace {

[[noreturn]] void Fail(const char* what) {
  std::fprintf(stderr, "fuzz_depth_png: %s\n", what);
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 3) return 0;
  const bool with_size = (data[0] & 1) != 0;
  const int width = 1 + data[1], height = 1 + data[2];
  const std::string_view png(reinterpret_cast<const char*>(data + 3), size - 3);
  rapidplan::DepthPixels16 image;
  const rapidplan::Status status =
      with_size ? rapidplan::DecodeDepthPng(png, "fuzz", width, height, &image)
                : rapidplan::DecodeDepthPng(png, "fuzz", &image);
  if (!status.ok()) {
    if (status.message().rfind("fuzz: ", 0) != 0) Fail("an error message without its source name");
    return 0;
  }
  if (image.values.size() != static_cast<size_t>(image.width) * image.height) {
    Fail("values.size() is not width * height");
  }
  if (with_size && (image.width != width || image.height != height)) {
    Fail("a PNG of another size than expected was accepted");
  }
  std::string encoded;
  if (!rapidplan::EncodeDepthPng(image, &encoded).ok()) Fail("a decoded image does not encode");
  rapidplan::DepthPixels16 again;
  if (!rapidplan::DecodeDepthPng(encoded, "again", &again).ok()) Fail("an encoded image does not decode");
  if (again.width != image.width || again.height != image.height || again.values != image.values) {
    Fail("encode + decode changed the pixels");
  }
  if (static_cast<size_t>(image.width) * image.height <= (1u << 16)) {
    rapidplan::CameraIntrinsics k{image.width, image.height, 100, 100, image.width / 2.0,
                                  image.height / 2.0};
    rapidplan::DepthImage depth;
    if (!rapidplan::DepthImage::FromUint16(k, image.values.data(), image.values.size(), {}, &depth)
             .ok()) {
      Fail("decoded pixels do not make a DepthImage");
    }
  }
  return 0;
}
