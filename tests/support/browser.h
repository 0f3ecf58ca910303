// Headless Chromium for the tests that render a self-contained HTML report (the load-test and
// flight reports): whether it is installed, and how much of a screenshot is drawn on.
//   if (!testing::HaveChromium()) GTEST_SKIP() << "chromium is not installed";
//   const testing::ProcessResult dom = testing::ChromiumDumpDom(html);  // dom.out: the DOM
//   EXPECT_GT(testing::InkFraction(screenshot_png), 0.05);
#pragma once

#include <png.h>

#include <cstddef>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/support/process.h"

namespace rapidplan::testing {

inline bool HaveChromium() {
  return RunProcess({"sh", "-c", "command -v chromium"}).exit_code == 0;
}

// Headless Chromium on a local file: the DOM as the browser parsed it (stdout), or a screenshot
// of a width x height window written to `png_path`.
inline const std::vector<std::string>& HeadlessChromiumFlags() {
  static const std::vector<std::string> flags = {"chromium", "--headless", "--no-sandbox",
                                                 "--disable-gpu", "--virtual-time-budget=3000"};
  return flags;
}
inline ProcessResult ChromiumDumpDom(const std::string& html_path) {
  std::vector<std::string> argv = HeadlessChromiumFlags();
  argv.insert(argv.end(), {"--dump-dom", "file://" + html_path});
  return RunProcess(argv);
}
inline ProcessResult ChromiumScreenshot(const std::string& html_path, const std::string& png_path,
                                        int width, int height) {
  std::vector<std::string> argv = HeadlessChromiumFlags();
  argv.insert(argv.end(), {"--window-size=" + std::to_string(width) + "," + std::to_string(height),
                           "--screenshot=" + png_path, "file://" + html_path});
  return RunProcess(argv);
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

// Screenshots `html` in a width x height window into `shot` and expects more than 5 % of it drawn
// on (`what`: what the page shows, for the message). Both files go when it passes; the
// screenshot stays for a look when it does not.
inline void ExpectScreenshotDrawn(const std::string& html, const std::string& shot, int width,
                                  int height, const std::string& what) {
  const ProcessResult png = ChromiumScreenshot(html, shot, width, height);
  ASSERT_EQ(png.exit_code, 0) << png.err;
  const double ink = InkFraction(shot);
  EXPECT_GT(ink, 0.05) << "the screenshot " << shot << " looks blank (it should show " << what
                       << ")";
  std::remove(html.c_str());
  if (ink > 0.05) std::remove(shot.c_str());
}

}  // namespace rapidplan::testing
