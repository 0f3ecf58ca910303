// Bounds on what a PNG16 depth image in a request may cost to decode, checked before libpng sees
// it. libpng inflates a PNG's compressed stream to its end even after the image's last row has
// been read (png_read_finish_IDAT), so a few megabytes of trailing compressed data can make it
// inflate gigabytes; it also inflates compressed ancillary chunks (zTXt, iTXt, iCCP) that a depth
// image does not use. This guard walks the chunk list (no inflation), refuses compressed data far
// larger than the image could need, then inflates the image data itself only as far as the
// image's rows reach (the output never exceeds the rows' size) and refuses a stream that goes on
// after them. The decoder then inflates at most the same bytes again.
#pragma once

#include <cstdint>
#include <string_view>

#include "kernels/status.h"

namespace rapidplan {

// Bytes of compressed image data allowed after the image's last row: the end of the deflate
// stream and its checksum (an encoder may close with an empty block or two).
inline constexpr uint64_t kMaxPngBytesAfterRows = 64;
// Compressed ancillary chunks (zTXt, iTXt, iCCP) allowed in all: libpng inflates them, and a depth
// image needs none.
inline constexpr uint64_t kMaxPngCompressedAncillaryBytes = 4096;

// InvalidArgument naming `source_name` (e.g. "depth.image.data") when `bytes` is a PNG whose
// decoding would cost more than its image: not a PNG chunk list, image data beyond what
// width x height can need, a compressed stream longer than the rows, or too many compressed
// ancillary bytes. OK otherwise, including for a PNG with other faults the decoder reports itself
// (a bad header, a corrupt or short stream).
Status CheckPngDecodeCost(std::string_view bytes, std::string_view source_name);

// Bytes of the filtered image data of a 16-bit grayscale image: a filter byte and 2 bytes per
// pixel on every row, summed over the seven Adam7 passes when interlaced.
uint64_t PngGray16RawBytes(uint32_t width, uint32_t height, bool interlaced);

}  // namespace rapidplan
