// A grayscale PNG written by libpng into memory, for tests that need files the project's own
// writer does not make (8-bit, interlaced):
//   const std::string png = testing::GrayPngBytes(4, 3, 8, false, std::vector<png_byte>(12, 128));
#pragma once

#include <png.h>

#include <string>
#include <vector>

namespace rapidplan::testing {

// `pixels` row-major, one byte a sample at bit depth 8, two (big-endian) at 16; Adam7 when
// `interlaced`.
inline std::string GrayPngBytes(int width, int height, int bit_depth, bool interlaced,
                                const std::vector<png_byte>& pixels) {
  std::string bytes;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  png_set_write_fn(
      png, &bytes,
      [](png_structp p, png_bytep data, size_t length) {
        static_cast<std::string*>(png_get_io_ptr(p))->append(reinterpret_cast<char*>(data), length);
      },
      nullptr);
  png_set_IHDR(png, info, width, height, bit_depth, PNG_COLOR_TYPE_GRAY,
               interlaced ? PNG_INTERLACE_ADAM7 : PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  const size_t row_bytes = static_cast<size_t>(width) * (bit_depth / 8);
  std::vector<png_bytep> rows(height);
  for (int r = 0; r < height; ++r) rows[r] = const_cast<png_byte*>(pixels.data()) + row_bytes * r;
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return bytes;
}

}  // namespace rapidplan::testing
