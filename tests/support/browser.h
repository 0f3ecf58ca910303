// Headless Chromium for the tests that render a self-contained HTML report (the load-test and
// flight reports): whether it is installed, and how much of a screenshot is drawn on.
//   if (!testing::HaveChromium()) GTEST_SKIP() << "chromium is not installed";
//   EXPECT_GT(testing::InkFraction(screenshot_png), 0.05);
#pragma once

#include <png.h>

#include <cstddef>
#include <cstring>
#include <string>
#include <vector>

#include "tests/support/process.h"

namespace rapidplan::testing {

inline bool HaveChromium() {
  return RunProcess({"sh", "-c", "command -v chromium"}).exit_code == 0;
}

// Fraction of pixels of a PNG that are not (near) white; -1 if it cannot be read.
inline double InkFraction(const std::string& path) {
  png_image image;
  std::memset(&image, 0, sizeof image);
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&image, path.c_str())) return -1;
  image.format = PNG_FORMAT_GRAY;
  std::vector<png_byte> pixels(PNG_IMAGE_SIZE(image));
  if (!png_image_finish_read(&image, nullptr, pixels.data(), 0, nullptr)) return -1;
  std::size_t ink = 0;
  for (png_byte p : pixels) ink += p < 200 ? 1 : 0;
  return pixels.empty() ? -1 : static_cast<double>(ink) / pixels.size();
}

}  // namespace rapidplan::testing
