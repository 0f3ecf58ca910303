// Fuzz target: RPDEPTH1 float depth decoding (scenes/depth_io.h, DecodeDepthFloat) on arbitrary
// bytes.
//
// Checked: no crash or sanitizer report; an accepted file is exactly its header plus
// 4 * width * height bytes, values.size() = width * height; encoding it (EncodeDepthFloat) gives
// back the same bytes (the format has one spelling per image: no leading zeros, no other white
// space), and the pixels convert to a DepthImage.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "kernels/depth_image.h"
#include "scenes/depth_io.h"

namespace {

[[noreturn]] void Fail(const char* what) {
  std::fprintf(stderr, "fuzz_depth_float: %s\n", what);
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  rapidplan::DepthPixels32 image;
  const rapidplan::Status status = rapidplan::DecodeDepthFloat(bytes, "fuzz", &image);
  if (!status.ok()) {
    if (status.message().rfind("fuzz: ", 0) != 0) Fail("an error message without its source name");
    return 0;
  }
  if (image.values.size() != static_cast<size_t>(image.width) * image.height) {
    Fail("values.size() is not width * height");
  }
  std::string encoded;
  if (!rapidplan::EncodeDepthFloat(image, &encoded).ok()) Fail("a decoded image does not encode");
  if (encoded != bytes) Fail("encoding the decoded image does not give the input back");
  rapidplan::CameraIntrinsics k{image.width, image.height, 100, 100, image.width / 2.0,
                                image.height / 2.0};
  rapidplan::DepthImage depth;
  if (!rapidplan::DepthImage::FromFloat32(k, image.values.data(), image.values.size(), {}, &depth)
           .ok()) {
    Fail("decoded pixels do not make a DepthImage");
  }
  return 0;
}
