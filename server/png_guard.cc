#include "server/png_guard.h"

#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <functional>
#include <string>

namespace rapidplan {
namespace {

constexpr unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
constexpr uint32_t kMaxChunkLength = 0x7fffffffu;  // the PNG specification's 2^31 - 1

uint32_t ReadBigEndian32(const unsigned char* p) {
  return uint32_t{p[0]} << 24 | uint32_t{p[1]} << 16 | uint32_t{p[2]} << 8 | uint32_t{p[3]};
}

std::string Prefix(std::string_view source_name) { return std::string(source_name) + ": "; }

// Calls `visit(type, data, length)` for each chunk up to IEND or the end of the bytes (a chunk cut
// short by the end is visited with the part present). False on a length beyond 2^31 - 1.
bool ForEachChunk(std::string_view bytes,
                  const std::function<void(const char* type, const unsigned char* data,
                                           uint64_t length)>& visit) {
  const auto* base = reinterpret_cast<const unsigned char*>(bytes.data());
  uint64_t pos = 8;
  while (pos + 8 <= bytes.size()) {
    const uint32_t length = ReadBigEndian32(base + pos);
    if (length > kMaxChunkLength) return false;
    char type[5] = {};
    std::memcpy(type, base + pos + 4, 4);
    const uint64_t data = pos + 8;
    const uint64_t present = std::min<uint64_t>(length, bytes.size() - std::min<uint64_t>(data, bytes.size()));
    visit(type, base + data, present);
    if (std::strcmp(type, "IEND") == 0) break;
    pos = data + uint64_t{length} + 4;  // data and CRC
  }
  return true;
}

}  // namespace

uint64_t PngGray16RawBytes(uint32_t width, uint32_t height, bool interlaced) {
  auto rows = [](uint64_t w, uint64_t h) { return w == 0 || h == 0 ? 0 : h * (1 + 2 * w); };
  if (!interlaced) return rows(width, height);
  // Adam7: each pass's first column and row, and its steps.
  static constexpr int kPass[7][4] = {{0, 0, 8, 8}, {4, 0, 8, 8}, {0, 4, 4, 8}, {2, 0, 4, 4},
                                      {0, 2, 2, 4}, {1, 0, 2, 2}, {0, 1, 1, 2}};
  uint64_t total = 0;
  for (const auto& p : kPass) {
    const uint64_t w = width > uint32_t(p[0]) ? (width - p[0] + p[2] - 1) / p[2] : 0;
    const uint64_t h = height > uint32_t(p[1]) ? (height - p[1] + p[3] - 1) / p[3] : 0;
    total += rows(w, h);
  }
  return total;
}

Status CheckPngDecodeCost(std::string_view bytes, std::string_view source_name) {
  // Not a PNG, or no IHDR first: the decoder says what is wrong (it reads no image data then).
  const auto* base = reinterpret_cast<const unsigned char*>(bytes.data());
  if (bytes.size() < 8 + 8 + 13 || std::memcmp(base, kSignature, 8) != 0 ||
      std::memcmp(base + 12, "IHDR", 4) != 0 || ReadBigEndian32(base + 8) != 13) {
    return Status::Ok();
  }
  const uint32_t width = ReadBigEndian32(base + 16);
  const uint32_t height = ReadBigEndian32(base + 20);
  const bool interlaced = base[28] != 0;
  // The decoder refuses other layouts and sizes from the header, before any image data.
  if (base[24] != 16 || base[25] != 0 || width == 0 || height == 0 || width > 32768 ||
      height > 32768) {
    return Status::Ok();
  }
  const uint64_t raw = PngGray16RawBytes(width, height, interlaced);

  uint64_t image_data = 0, compressed_ancillary = 0;
  const bool parsed = ForEachChunk(bytes, [&](const char* type, const unsigned char*, uint64_t length) {
    if (std::strcmp(type, "IDAT") == 0) image_data += length;
    if (std::strcmp(type, "zTXt") == 0 || std::strcmp(type, "iTXt") == 0 ||
        std::strcmp(type, "iCCP") == 0) {
      compressed_ancillary += length;
    }
  });
  if (!parsed) {
    return Status::InvalidArgument(Prefix(source_name) +
                                   "not a valid PNG (a chunk length exceeds 2^31 - 1)");
  }
  if (compressed_ancillary > kMaxPngCompressedAncillaryBytes) {
    return Status::InvalidArgument(
        Prefix(source_name) + "PNG has " + std::to_string(compressed_ancillary) +
        " bytes of compressed ancillary chunks (zTXt, iTXt, iCCP); at most " +
        std::to_string(kMaxPngCompressedAncillaryBytes) + " are accepted (a depth image uses none)");
  }
  // Deflate's stored blocks cost 5 bytes per 65535; the allowance here is far above any encoder's.
  const uint64_t most = raw + raw / 64 + 4096;
  if (image_data > most) {
    return Status::InvalidArgument(
        Prefix(source_name) + "PNG has " + std::to_string(image_data) +
        " bytes of compressed image data; a " + std::to_string(width) + " x " +
        std::to_string(height) + " 16-bit image needs at most " + std::to_string(most));
  }

  // Inflate the image data into a scratch buffer until the rows are complete, never further.
  z_stream z{};
  if (inflateInit(&z) != Z_OK) return Status::Internal(Prefix(source_name) + "zlib set-up failed");
  unsigned char scratch[32768];
  uint64_t produced = 0;
  bool stream_over = false;  // ended, or a fault the decoder reports
  uint64_t consumed_at_rows = 0;
  bool rows_complete = false;
  ForEachChunk(bytes, [&](const char* type, const unsigned char* data, uint64_t length) {
    if (rows_complete || stream_over || std::strcmp(type, "IDAT") != 0) return;
    z.next_in = const_cast<unsigned char*>(data);
    z.avail_in = static_cast<uInt>(length);
    while (z.avail_in > 0 && produced < raw) {
      z.next_out = scratch;
      z.avail_out = static_cast<uInt>(std::min<uint64_t>(sizeof scratch, raw - produced));
      const uInt before = z.avail_out;
      const int result = inflate(&z, Z_NO_FLUSH);
      produced += before - z.avail_out;
      if (result != Z_OK) {
        stream_over = true;
        break;
      }
    }
    if (produced >= raw) {
      rows_complete = true;
      consumed_at_rows = z.total_in;
    }
  });
  inflateEnd(&z);
  if (!rows_complete) return Status::Ok();  // short or corrupt: the decoder says so
  const uint64_t after_rows = image_data - consumed_at_rows;
  if (after_rows > kMaxPngBytesAfterRows) {
    return Status::InvalidArgument(Prefix(source_name) + "PNG has " + std::to_string(after_rows) +
                                   " bytes of compressed data after the image's last row (at most " +
                                   std::to_string(kMaxPngBytesAfterRows) +
                                   ": the end of the stream and its checksum)");
  }
  return Status::Ok();
}

}  // namespace rapidplan
