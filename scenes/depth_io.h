// Depth-image files: 16-bit grayscale PNG (integer units of depth_scale, REP 118 millimetres by
// default) and RPDEPTH1, a raw float32 format in metres. Used by scenes/, the client (reading an
// image to send or to check against) and the server (DEPTH_ENCODING_PNG16: a PNG file's bytes
// inside the request, decoded by DecodeDepthPng).
//
// PNG: one layout is accepted, colour type grayscale (0) at bit depth 16; every other PNG (8-bit,
// RGB, gray + alpha, palette) is rejected with a message saying what it is. Interlaced files are
// read; ancillary chunks (gAMA, sBIT, tRNS, text) are ignored and no gamma or other transformation
// is applied: a pixel's value is its 16-bit sample. Written files are non-interlaced, with default
// zlib compression.
//
// RPDEPTH1 (the float format):
//   bytes 0..: the ASCII header "RPDEPTH1 <width> <height>\n": the 8 characters RPDEPTH1, one
//              space, the width in decimal, one space, the height in decimal, one line feed (no
//              sign, no leading zeros, no other white space; both >= 1);
//   then:      width * height IEEE-754 binary32 values, little-endian, 4 bytes each, row-major
//              (row 0 is the top of the image, column 0 its left), in metres along z_C; nothing after.
//   Values are stored as given: 0, NaN, +inf and depths beyond the sensor's range are "no return"
//   when the image is used (kernels/depth_image.h), as in REP 118. A 2 x 1 image of 1.5 m and
//   no return is the 20 bytes "RPDEPTH1 2 1\n" 00 00 c0 3f 00 00 00 00.
//
// Sizes: width and height at most 32768 and width * height at most 2^26 pixels (larger inputs are
// rejected before any allocation). Errors are InvalidArgument (NotFound when a file cannot be
// opened) and start with the file name or the caller's source name, e.g.
//   "depth.png: an 8-bit grayscale PNG; expected 16-bit grayscale"
//   "depth.png: truncated: the data ends inside the image"
//   "depth.png: not a valid PNG (libpng: IHDR: CRC error)"
//   "depth.rpd: truncated: 7680 bytes of pixel data; 160 x 120 needs 76800"
//   "depth.rpd: not an RPDEPTH1 file (the header must start with \"RPDEPTH1 \")"
//   "depth.png: 640 x 480 pixels; the intrinsics say 160 x 120"
//
// Example:
//   DepthPixels16 png;
//   Status s = ReadDepthPng("scene/depth.png", &png);
//   DepthImage image;
//   if (s.ok()) s = LoadDepthImage("scene/depth.png", intrinsics, options, &image);  // either format
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "kernels/depth_image.h"
#include "kernels/status.h"

namespace rapidplan {

// Raw pixels of a 16-bit image, row-major, in units of the caller's depth_scale.
struct DepthPixels16 {
  int width = 0, height = 0;
  std::vector<uint16_t> values;
};

// Raw pixels of a float image, row-major, in metres.
struct DepthPixels32 {
  int width = 0, height = 0;
  std::vector<float> values;
};

// PNG from memory (`source_name` prefixes errors, e.g. "request.depth.image.data") and files.
// *out is replaced on success only.
Status DecodeDepthPng(std::string_view bytes, std::string_view source_name, DepthPixels16* out);
// The same, refusing (from the header, before decoding any pixel) a PNG that is not
// expected_width x expected_height: a few hundred bytes can declare a 2^26-pixel image.
Status DecodeDepthPng(std::string_view bytes, std::string_view source_name, int expected_width,
                      int expected_height, DepthPixels16* out);
Status ReadDepthPng(const std::string& path, DepthPixels16* out);
// Fails (InvalidArgument) when values.size() != width * height or a size is out of range.
Status EncodeDepthPng(const DepthPixels16& image, std::string* bytes);
Status WriteDepthPng(const std::string& path, const DepthPixels16& image);

// RPDEPTH1 from memory and files, and back.
Status DecodeDepthFloat(std::string_view bytes, std::string_view source_name, DepthPixels32* out);
Status ReadDepthFloat(const std::string& path, DepthPixels32* out);
Status EncodeDepthFloat(const DepthPixels32& image, std::string* bytes);
Status WriteDepthFloat(const std::string& path, const DepthPixels32& image);

// Reads either format (told apart by the PNG signature or the RPDEPTH1 magic, not by the file
// name), checks its size against `intrinsics` and converts it (DepthImage::FromUint16 with
// options.depth_scale for PNG, FromFloat32 for RPDEPTH1). Errors start with `path`.
Status LoadDepthImage(const std::string& path, const CameraIntrinsics& intrinsics,
                      const DepthOptions& options, DepthImage* out);

}  // namespace rapidplan
