#include "scenes/depth_io.h"

#include <png.h>

#include <csetjmp>
#include <cstring>
#include <fstream>

#include "kernels/text.h"

namespace rapidplan {
namespace {

constexpr int kMaxSide = 32768;
constexpr int64_t kMaxPixels = int64_t{1} << 26;
constexpr std::string_view kFloatMagic = "RPDEPTH1 ";

std::string Prefix(std::string_view source_name) { return std::string(source_name) + ": "; }

std::string SizeText(int64_t width, int64_t height) {
  return std::to_string(width) + " x " + std::to_string(height);
}

// Checks a size read from a file or given by a caller.
Status CheckSize(int64_t width, int64_t height, std::string_view source_name) {
  if (width < 1 || height < 1 || width > kMaxSide || height > kMaxSide ||
      width * height > kMaxPixels) {
    return Status::InvalidArgument(Prefix(source_name) + "size " + SizeText(width, height) +
                                   " is out of range (1 to 32768 per side, at most 2^26 pixels)");
  }
  return Status::Ok();
}

// An image to encode: its size in range and one value a pixel.
template <typename Pixels>
Status CheckImage(const Pixels& image) {
  if (Status s = CheckSize(image.width, image.height, "image"); !s.ok()) return s;
  const size_t count = static_cast<size_t>(image.width) * image.height;
  if (image.values.size() != count) {
    return Status::InvalidArgument("image: " + std::to_string(image.values.size()) +
                                   " values; width * height is " + std::to_string(count));
  }
  return Status::Ok();
}

Status WriteFile(const std::string& path, const std::string& bytes) {
  std::ofstream file(path, std::ios::binary | std::ios::trunc);
  if (!file) return Status::NotFound(path + ": cannot open for writing");
  file.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  file.close();
  if (!file) return Status::InvalidArgument(path + ": write error");
  return Status::Ok();
}

bool HasPngSignature(std::string_view bytes) {
  return bytes.size() >= 8 &&
         png_sig_cmp(reinterpret_cast<png_const_bytep>(bytes.data()), 0, 8) == 0;
}

// libpng reports errors through a callback that must not return: it longjmps back to a setjmp.
// Each setjmp here sits in a small function that only makes libpng calls and touches this state
// through a pointer (no C++ object is constructed between the setjmp and a possible jump, and no
// automatic variable is changed), so the jump skips no destructor; the callers, which build
// strings and vectors, never call setjmp. The callbacks keep no C++ objects alive across a jump.
struct PngState {
  std::string_view input;  // reading
  size_t offset = 0;
  std::string output;            // writing: the encoded file
  std::string error;             // the first error libpng or a callback reported
  png_uint_32 width = 0, height = 0;
  int bit_depth = 0, colour_type = 0;
  std::vector<png_byte> buffer;  // the image's rows, big-endian 16-bit samples
  std::vector<png_bytep> rows;   // reading: row pointers into buffer
};

[[noreturn]] void OnPngError(png_structp png, png_const_charp message) {
  auto* state = static_cast<PngState*>(png_get_error_ptr(png));
  if (state->error.empty()) state->error = message != nullptr ? message : "libpng error";
  png_longjmp(png, 1);
}

void IgnorePngWarning(png_structp, png_const_charp) {}

void ReadPngBytes(png_structp png, png_bytep out, size_t length) {
  auto* state = static_cast<PngState*>(png_get_io_ptr(png));
  if (length > state->input.size() - state->offset) {
    png_error(png, "truncated: the data ends inside the image");
  }
  std::memcpy(out, state->input.data() + state->offset, length);
  state->offset += length;
}

void WritePngBytes(png_structp png, png_bytep data, size_t length) {
  auto* state = static_cast<PngState*>(png_get_io_ptr(png));
  state->output.append(reinterpret_cast<const char*>(data), length);
}

void FlushPng(png_structp) {}

// libpng's read or write structures, released on every path.
struct PngHandle {
  bool writing;
  png_structp png = nullptr;
  png_infop info = nullptr;

  PngHandle(bool write, PngState* state) : writing(write) {
    png = writing ? png_create_write_struct(PNG_LIBPNG_VER_STRING, state, OnPngError, IgnorePngWarning)
                  : png_create_read_struct(PNG_LIBPNG_VER_STRING, state, OnPngError, IgnorePngWarning);
    if (png != nullptr) info = png_create_info_struct(png);
  }
  ~PngHandle() {
    if (png == nullptr) return;
    if (writing) {
      png_destroy_write_struct(&png, info != nullptr ? &info : nullptr);
    } else {
      png_destroy_read_struct(&png, info != nullptr ? &info : nullptr, nullptr);
    }
  }
  PngHandle(const PngHandle&) = delete;
  PngHandle& operator=(const PngHandle&) = delete;
};

// Reads up to the image data: size, bit depth, colour type into the state. False on a libpng error.
bool ReadPngHeader(png_structp png, png_infop info, PngState* state) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_set_read_fn(png, state, ReadPngBytes);
  png_set_user_limits(png, kMaxSide, kMaxSide);
  png_read_info(png, info);
  state->width = png_get_image_width(png, info);
  state->height = png_get_image_height(png, info);
  state->bit_depth = png_get_bit_depth(png, info);
  state->colour_type = png_get_color_type(png, info);
  return true;
}

// Reads the image into state->rows (allocated by the caller) and the chunks after it, up to IEND.
bool ReadPngRows(png_structp png, png_infop info, PngState* state) {
  if (setjmp(png_jmpbuf(png))) return false;
  if (png_get_interlace_type(png, info) != PNG_INTERLACE_NONE) png_set_interlace_handling(png);
  png_read_update_info(png, info);
  png_read_image(png, state->rows.data());
  png_read_end(png, nullptr);
  return true;
}

// Writes a 16-bit grayscale PNG of `image` into state->output; state->buffer holds one row.
bool WritePngImage(png_structp png, png_infop info, const DepthPixels16& image, PngState* state) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_set_write_fn(png, state, WritePngBytes, FlushPng);
  png_set_IHDR(png, info, image.width, image.height, 16, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int row = 0; row < image.height; ++row) {
    const uint16_t* values = image.values.data() + static_cast<size_t>(row) * image.width;
    for (int col = 0; col < image.width; ++col) {
      state->buffer[2 * col] = static_cast<png_byte>(values[col] >> 8);
      state->buffer[2 * col + 1] = static_cast<png_byte>(values[col] & 0xff);
    }
    png_write_row(png, state->buffer.data());
  }
  png_write_end(png, nullptr);
  return true;
}

// A reading error for people: the truncation this file detects itself, or libpng's own message.
std::string ReadErrorText(const std::string& error) {
  return error.rfind("truncated", 0) == 0 ? error : "not a valid PNG (libpng: " + error + ")";
}

std::string ColourTypeName(int colour_type) {
  switch (colour_type) {
    case PNG_COLOR_TYPE_GRAY: return "grayscale";
    case PNG_COLOR_TYPE_GRAY_ALPHA: return "grayscale + alpha";
    case PNG_COLOR_TYPE_RGB: return "RGB";
    case PNG_COLOR_TYPE_RGB_ALPHA: return "RGBA";
    case PNG_COLOR_TYPE_PALETTE: return "palette";
  }
  return "colour type " + std::to_string(colour_type);
}

}  // namespace

Status DecodeDepthPng(std::string_view bytes, std::string_view source_name, DepthPixels16* out) {
  return DecodeDepthPng(bytes, source_name, 0, 0, out);
}

Status DecodeDepthPng(std::string_view bytes, std::string_view source_name, int expected_width,
                      int expected_height, DepthPixels16* out) {
  if (!HasPngSignature(bytes)) {
    return Status::InvalidArgument(Prefix(source_name) + "not a PNG file (no PNG signature)");
  }
  PngState state;
  state.input = bytes;
  PngHandle handle(/*write=*/false, &state);
  if (handle.info == nullptr) return Status::Internal(Prefix(source_name) + "libpng set-up failed");
  if (!ReadPngHeader(handle.png, handle.info, &state)) {
    return Status::InvalidArgument(Prefix(source_name) + ReadErrorText(state.error));
  }
  if (state.colour_type != PNG_COLOR_TYPE_GRAY || state.bit_depth != 16) {
    return Status::InvalidArgument(Prefix(source_name) + "a " + std::to_string(state.bit_depth) +
                                   "-bit " + ColourTypeName(state.colour_type) +
                                   " PNG; expected 16-bit grayscale");
  }
  if (Status s = CheckSize(state.width, state.height, source_name); !s.ok()) return s;
  // Before any pixel is decoded: a small file can declare a huge image.
  if (expected_width > 0 &&
      (state.width != static_cast<png_uint_32>(expected_width) ||
       state.height != static_cast<png_uint_32>(expected_height))) {
    return Status::InvalidArgument(Prefix(source_name) + "a " + std::to_string(state.width) + " x " +
                                   std::to_string(state.height) + " PNG; expected " +
                                   std::to_string(expected_width) + " x " +
                                   std::to_string(expected_height));
  }
  const size_t row_bytes = 2 * static_cast<size_t>(state.width);
  state.buffer.resize(row_bytes * state.height);
  state.rows.resize(state.height);
  for (png_uint_32 row = 0; row < state.height; ++row) {
    state.rows[row] = state.buffer.data() + row * row_bytes;
  }
  if (!ReadPngRows(handle.png, handle.info, &state)) {
    return Status::InvalidArgument(Prefix(source_name) + ReadErrorText(state.error));
  }

  DepthPixels16 result;
  result.width = static_cast<int>(state.width);
  result.height = static_cast<int>(state.height);
  result.values.resize(static_cast<size_t>(state.width) * state.height);
  for (size_t i = 0; i < result.values.size(); ++i) {
    result.values[i] = static_cast<uint16_t>(state.buffer[2 * i] << 8 | state.buffer[2 * i + 1]);
  }
  *out = std::move(result);
  return Status::Ok();
}

Status ReadDepthPng(const std::string& path, DepthPixels16* out) {
  std::string bytes;
  if (Status s = ReadFile(path, &bytes); !s.ok()) return s;
  return DecodeDepthPng(bytes, path, out);
}

Status EncodeDepthPng(const DepthPixels16& image, std::string* bytes) {
  if (Status s = CheckImage(image); !s.ok()) return s;
  PngState state;
  state.buffer.resize(2 * static_cast<size_t>(image.width));
  PngHandle handle(/*write=*/true, &state);
  if (handle.info == nullptr) return Status::Internal("libpng set-up failed");
  if (!WritePngImage(handle.png, handle.info, image, &state)) {
    return Status::Internal("libpng: " + state.error);
  }
  *bytes = std::move(state.output);
  return Status::Ok();
}

Status WriteDepthPng(const std::string& path, const DepthPixels16& image) {
  std::string bytes;
  if (Status s = EncodeDepthPng(image, &bytes); !s.ok()) {
    return Status(s.code(), path + ": " + s.message());
  }
  return WriteFile(path, bytes);
}

namespace {

// A decimal size field of the RPDEPTH1 header: 1 to 5 digits, no leading zero, ended by `end`.
bool ParseSizeField(std::string_view bytes, size_t* pos, char end, int64_t* value) {
  size_t i = *pos;
  *value = 0;
  while (i < bytes.size() && i - *pos < 6 && bytes[i] >= '0' && bytes[i] <= '9') {
    *value = *value * 10 + (bytes[i] - '0');
    ++i;
  }
  const size_t digits = i - *pos;
  if (digits == 0 || digits > 5 || bytes[*pos] == '0' || i >= bytes.size() || bytes[i] != end) {
    return false;
  }
  *pos = i + 1;
  return true;
}

}  // namespace

Status DecodeDepthFloat(std::string_view bytes, std::string_view source_name, DepthPixels32* out) {
  if (bytes.substr(0, kFloatMagic.size()) != kFloatMagic) {
    return Status::InvalidArgument(Prefix(source_name) +
                                   "not an RPDEPTH1 file (the header must start with \"RPDEPTH1 \")");
  }
  size_t pos = kFloatMagic.size();
  int64_t width = 0, height = 0;
  if (!ParseSizeField(bytes, &pos, ' ', &width) || !ParseSizeField(bytes, &pos, '\n', &height)) {
    return Status::InvalidArgument(
        Prefix(source_name) +
        "bad RPDEPTH1 header (expected \"RPDEPTH1 <width> <height>\\n\", decimal sizes without "
        "leading zeros)");
  }
  if (Status s = CheckSize(width, height, source_name); !s.ok()) return s;
  const size_t count = static_cast<size_t>(width * height);
  const size_t data_bytes = bytes.size() - pos;
  if (data_bytes < 4 * count) {
    return Status::InvalidArgument(Prefix(source_name) + "truncated: " + std::to_string(data_bytes) +
                                   " bytes of pixel data; " + SizeText(width, height) + " needs " +
                                   std::to_string(4 * count));
  }
  if (data_bytes > 4 * count) {
    return Status::InvalidArgument(Prefix(source_name) + std::to_string(data_bytes - 4 * count) +
                                   " bytes after the pixel data of a " + SizeText(width, height) +
                                   " image");
  }
  DepthPixels32 result;
  result.width = static_cast<int>(width);
  result.height = static_cast<int>(height);
  result.values.resize(count);
  const auto* data = reinterpret_cast<const unsigned char*>(bytes.data() + pos);
  for (size_t i = 0; i < count; ++i) {
    const uint32_t word = uint32_t{data[4 * i]} | uint32_t{data[4 * i + 1]} << 8 |
                          uint32_t{data[4 * i + 2]} << 16 | uint32_t{data[4 * i + 3]} << 24;
    std::memcpy(&result.values[i], &word, 4);
  }
  *out = std::move(result);
  return Status::Ok();
}

Status ReadDepthFloat(const std::string& path, DepthPixels32* out) {
  std::string bytes;
  if (Status s = ReadFile(path, &bytes); !s.ok()) return s;
  return DecodeDepthFloat(bytes, path, out);
}

Status EncodeDepthFloat(const DepthPixels32& image, std::string* bytes) {
  if (Status s = CheckImage(image); !s.ok()) return s;
  const size_t count = image.values.size();  // width * height, checked
  std::string encoded = std::string(kFloatMagic) + std::to_string(image.width) + " " +
                        std::to_string(image.height) + "\n";
  const size_t header = encoded.size();
  encoded.resize(header + 4 * count);
  for (size_t i = 0; i < count; ++i) {
    uint32_t word;
    std::memcpy(&word, &image.values[i], 4);
    for (int k = 0; k < 4; ++k) encoded[header + 4 * i + k] = static_cast<char>(word >> (8 * k));
  }
  *bytes = std::move(encoded);
  return Status::Ok();
}

Status WriteDepthFloat(const std::string& path, const DepthPixels32& image) {
  std::string bytes;
  if (Status s = EncodeDepthFloat(image, &bytes); !s.ok()) {
    return Status(s.code(), path + ": " + s.message());
  }
  return WriteFile(path, bytes);
}

Status LoadDepthImage(const std::string& path, const CameraIntrinsics& intrinsics,
                      const DepthOptions& options, DepthImage* out) {
  std::string bytes;
  if (Status s = ReadFile(path, &bytes); !s.ok()) return s;
  auto check_size = [&](int width, int height) {
    if (width == intrinsics.width && height == intrinsics.height) return Status::Ok();
    return Status::InvalidArgument(path + ": " + SizeText(width, height) +
                                   " pixels; the intrinsics say " +
                                   SizeText(intrinsics.width, intrinsics.height));
  };
  auto prefixed = [&](const Status& s) {
    return s.ok() ? s : Status(s.code(), path + ": " + s.message());
  };
  if (HasPngSignature(bytes)) {
    DepthPixels16 pixels;
    if (Status s = DecodeDepthPng(bytes, path, &pixels); !s.ok()) return s;
    if (Status s = check_size(pixels.width, pixels.height); !s.ok()) return s;
    return prefixed(DepthImage::FromUint16(intrinsics, pixels.values.data(), pixels.values.size(),
                                           options, out));
  }
  if (bytes.substr(0, kFloatMagic.size()) == kFloatMagic) {
    DepthPixels32 pixels;
    if (Status s = DecodeDepthFloat(bytes, path, &pixels); !s.ok()) return s;
    if (Status s = check_size(pixels.width, pixels.height); !s.ok()) return s;
    return prefixed(DepthImage::FromFloat32(intrinsics, pixels.values.data(), pixels.values.size(),
                                            options, out));
  }
  return Status::InvalidArgument(path + ": neither a PNG nor an RPDEPTH1 file");
}

}  // namespace rapidplan
