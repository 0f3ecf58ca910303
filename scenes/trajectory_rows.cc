#include "scenes/trajectory_rows.h"

#include <cstring>
#include <regex>

namespace rapidplan {
namespace {

constexpr char kMagic[] = "\x93NUMPY";

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

void AppendTrajectoryRow(const Trajectory& t, std::string* data) {
  const double row[kTrajectoryRowColumns] = {
      t.initial.position.x(), t.initial.position.y(), t.initial.position.z(),
      t.initial.velocity.x(), t.initial.velocity.y(), t.initial.velocity.z(),
      t.initial.acceleration.x(), t.initial.acceleration.y(), t.initial.acceleration.z(),
      t.alpha.x(), t.alpha.y(), t.alpha.z(), t.beta.x(), t.beta.y(), t.beta.z(),
      t.gamma.x(), t.gamma.y(), t.gamma.z(), t.duration};
  data->append(reinterpret_cast<const char*>(row), sizeof row);  // little-endian hosts
}

Trajectory TrajectoryFromRow(const double row[kTrajectoryRowColumns]) {
  Trajectory t;
  t.initial.position = Vec3(row[0], row[1], row[2]);
  t.initial.velocity = Vec3(row[3], row[4], row[5]);
  t.initial.acceleration = Vec3(row[6], row[7], row[8]);
  t.alpha = Vec3(row[9], row[10], row[11]);
  t.beta = Vec3(row[12], row[13], row[14]);
  t.gamma = Vec3(row[15], row[16], row[17]);
  t.duration = row[18];
  return t;
}

bool IsTrajectoryRowsPath(const std::string& path) { return !EndsWith(path, ".json"); }

TrajectoryRowsReader::~TrajectoryRowsReader() {
  if (file_) std::fclose(file_);
}

Status TrajectoryRowsReader::Open(const std::string& path) {
  path_ = path;
  file_ = std::fopen(path.c_str(), "rb");
  if (!file_) return Status::InvalidArgument(path + ": cannot open");
  std::fseek(file_, 0, SEEK_END);
  const long size = std::ftell(file_);
  std::fseek(file_, 0, SEEK_SET);
  char magic[8] = {};
  const size_t got = std::fread(magic, 1, 8, file_);
  if (got == 8 && std::memcmp(magic, kMagic, 6) == 0) {
    const int major = static_cast<unsigned char>(magic[6]);
    uint32_t header_length = 0;
    if (major == 1) {
      unsigned char b[2];
      if (std::fread(b, 1, 2, file_) != 2) return Status::InvalidArgument(path + ": truncated .npy header");
      header_length = b[0] | (b[1] << 8);
    } else if (major == 2 || major == 3) {
      unsigned char b[4];
      if (std::fread(b, 1, 4, file_) != 4) return Status::InvalidArgument(path + ": truncated .npy header");
      header_length = b[0] | (b[1] << 8) | (b[2] << 16) | (uint32_t(b[3]) << 24);
    } else {
      return Status::InvalidArgument(path + ": .npy version " + std::to_string(major) + " is not supported");
    }
    if (header_length > (1u << 20)) return Status::InvalidArgument(path + ": .npy header too long");
    std::string header(header_length, '\0');
    if (std::fread(header.data(), 1, header_length, file_) != header_length) {
      return Status::InvalidArgument(path + ": truncated .npy header");
    }
    std::smatch m;
    if (!std::regex_search(header, m, std::regex("'descr'\\s*:\\s*'([^']*)'")) || m[1] != "<f8") {
      return Status::InvalidArgument(path + ": the array's dtype must be float64 ('<f8'), got " +
                                     (m.size() > 1 ? "'" + m[1].str() + "'" : "none"));
    }
    if (!std::regex_search(header, std::regex("'fortran_order'\\s*:\\s*False"))) {
      return Status::InvalidArgument(path + ": the array must be in C order (fortran_order False)");
    }
    if (!std::regex_search(header, m, std::regex("'shape'\\s*:\\s*\\(([^)]*)\\)"))) {
      return Status::InvalidArgument(path + ": the .npy header has no shape");
    }
    std::smatch dims;
    const std::string shape = m[1];
    if (!std::regex_match(shape, dims, std::regex("\\s*(\\d+)\\s*,\\s*(\\d+)\\s*,?\\s*")) ||
        dims[2] != std::to_string(kTrajectoryRowColumns)) {
      return Status::InvalidArgument(path + ": the array's shape must be (N, 19), got (" + shape + ")");
    }
    rows_ = std::stoull(dims[1]);
    const long data_bytes = size - std::ftell(file_);
    if (static_cast<uint64_t>(data_bytes) != rows_ * kTrajectoryRowBytes) {
      return Status::InvalidArgument(path + ": " + std::to_string(rows_) + " rows need " +
                                     std::to_string(rows_ * kTrajectoryRowBytes) +
                                     " bytes of data, the file has " + std::to_string(data_bytes));
    }
    return Status::Ok();
  }
  std::fseek(file_, 0, SEEK_SET);
  if (size % kTrajectoryRowBytes != 0) {
    return Status::InvalidArgument(
        path + ": " + std::to_string(size) + " bytes is not a whole number of rows of 19 float64 "
        "columns (152 bytes a row; a .npy file starts with \\x93NUMPY)");
  }
  rows_ = static_cast<uint64_t>(size) / kTrajectoryRowBytes;
  return Status::Ok();
}

size_t TrajectoryRowsReader::Read(size_t max_rows, std::string* data, Status* status) {
  *status = Status::Ok();
  const size_t n = static_cast<size_t>(std::min<uint64_t>(max_rows, rows_ - read_));
  data->resize(n * kTrajectoryRowBytes);
  if (n == 0) return 0;
  if (std::fread(data->data(), 1, data->size(), file_) != data->size()) {
    *status = Status::InvalidArgument(path_ + ": read failed after " + std::to_string(read_) + " rows");
    data->clear();
    return 0;
  }
  read_ += n;
  return n;
}

std::string NpyHeader(const std::string& descr, const std::string& shape) {
  std::string dict = "{'descr': " + descr + ", 'fortran_order': False, 'shape': " + shape + ", }";
  const size_t unpadded = 10 + dict.size() + 1;
  dict.append((64 - unpadded % 64) % 64, ' ');
  dict += '\n';
  std::string out(kMagic, 6);
  out += '\x01';
  out += '\x00';
  out += static_cast<char>(dict.size() & 0xff);
  out += static_cast<char>(dict.size() >> 8);
  return out + dict;
}

Status WriteTrajectoriesNpy(const std::string& path, const std::vector<Trajectory>& trajectories) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return Status::InvalidArgument(path + ": cannot write");
  const std::string header =
      NpyHeader("'<f8'", "(" + std::to_string(trajectories.size()) + ", 19)");
  bool ok = std::fwrite(header.data(), 1, header.size(), f) == header.size();
  std::string row;
  for (const Trajectory& t : trajectories) {
    row.clear();
    AppendTrajectoryRow(t, &row);
    ok = ok && std::fwrite(row.data(), 1, row.size(), f) == row.size();
  }
  ok = (std::fclose(f) == 0) && ok;
  return ok ? Status::Ok() : Status::InvalidArgument(path + ": write failed");
}

}  // namespace rapidplan
