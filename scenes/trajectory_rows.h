// Binary trajectory files for `rapidplan-client check` (documented in scenes/README.md): rows of
// 19 little-endian float64 columns (p0 xyz, v0 xyz, a0 xyz, alpha xyz, beta xyz, gamma xyz,
// duration), the layout of the Label RPC's TrajectoryRows, either as a NumPy .npy file (dtype
// '<f8', C order, shape (N, 19)) or as raw rows with no header (any other name but .json).
// Read in chunks, so a file of any size needs memory for one chunk only.
//
// Example:
//   TrajectoryRowsReader reader;
//   Status s = reader.Open("trajectories.npy");
//   std::string chunk;
//   while (reader.Read(65536, &chunk, &s) > 0) send(chunk);   // s: a read error, if any
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "kernels/min_jerk.h"
#include "kernels/status.h"

namespace rapidplan {

inline constexpr int kTrajectoryRowColumns = 19;
inline constexpr size_t kTrajectoryRowBytes = 8 * kTrajectoryRowColumns;

// One trajectory as a row (appended to `data`), and back.
void AppendTrajectoryRow(const Trajectory& t, std::string* data);
Trajectory TrajectoryFromRow(const double row[kTrajectoryRowColumns]);

// True for the names the binary reader takes (anything but *.json).
bool IsTrajectoryRowsPath(const std::string& path);

class TrajectoryRowsReader {
 public:
  TrajectoryRowsReader() = default;
  ~TrajectoryRowsReader();
  TrajectoryRowsReader(const TrajectoryRowsReader&) = delete;
  TrajectoryRowsReader& operator=(const TrajectoryRowsReader&) = delete;

  // Opens the file and reads a .npy header; errors name the file and what is wrong with it (a
  // dtype other than '<f8', Fortran order, a shape other than (N, 19), a raw file whose size is
  // not a whole number of 152-byte rows).
  Status Open(const std::string& path);
  uint64_t rows() const { return rows_; }

  // Reads up to `max_rows` further rows into `data` (replacing it); returns the rows read, 0 at
  // the end or on an error (then *status says which).
  size_t Read(size_t max_rows, std::string* data, Status* status);

 private:
  std::string path_;
  std::FILE* file_ = nullptr;
  uint64_t rows_ = 0, read_ = 0;
};

// Writes trajectories as a .npy file of shape (N, 19) (tests and examples).
Status WriteTrajectoriesNpy(const std::string& path, const std::vector<Trajectory>& trajectories);

// A .npy header (magic, version 1.0, padded to 64 bytes) for `descr` and `shape`, e.g.
// NpyHeader("'<f8'", "(10, 19)").
std::string NpyHeader(const std::string& descr, const std::string& shape);

}  // namespace rapidplan
