// `rapidplan-client check`: labels the trajectories of a file against a convex scene with the
// server's Check RPC (fast checker and/or the Embree ground truth), and prints one row per
// trajectory plus a summary that counts, above all, FREE labels the ground truth contradicts.
//
// A binary trajectory file (.npy or raw float64 rows, scenes/trajectory_rows.h) of any size goes
// through LabelStream instead, `chunk_rows` rows a chunk, read from the file as they are sent; the
// summary (and, with `output_path`, every row's labels as a .npy file) instead of a row per
// trajectory, and a progress line on stderr while it runs.
//
// Example:
//   CheckOptions options;
//   options.target = "127.0.0.1:50051";
//   options.scene_path = "scenes/examples/room.json";
//   options.trajectories_path = "scenes/examples/room-trajectories.json";
//   options.ground_truth = true;
//   return RunCheckCommand(options);   // the process exit code
#pragma once

#include <string>
#include <vector>

#include "kernels/labels.h"
#include "client/plan_command.h"
#include "kernels/min_jerk.h"
#include "rapidplan/v1/planner.pb.h"

namespace rapidplan {

struct CheckCommandOptions {
  std::string target;
  std::string scene_path;
  std::string trajectories_path;
  std::vector<std::string> mesh_paths;  // OBJ files, static obstacles for the ground truth only
  DepthImageOptions depth;              // instead of scene_path: a depth image (depth.path set)
  Vec3 gravity = Vec3(0, 0, -9.81);
  VehicleLimits limits;
  bool ground_truth = false;
  bool skip_fast = false;
  double tolerance = 1e-6;
  double deadline_ms = 60000.0;  // binary files: the whole stream's; 0 = none
  bool json = false;
  // Binary trajectory files.
  // 4096: a chunk's rows, trajectories and results stay in cache between the server's decoding,
  // checking and encoding (bench/RESULTS.md, "Label service": chunk size).
  uint32_t chunk_rows = 4096;
  std::string output_path;  // .npy of the labels (LabelRecord rows), "" for none
  // The binary file's rows are end states (EndStateRows: p0, v0, a0, end position, velocity,
  // acceleration, duration; scenes/README.md) the server generates the trajectories from, the end
  // axes named in free_* ("", "z", "xyz") left free for every row.
  bool end_states = false;
  std::string free_position, free_velocity, free_acceleration;
  bool progress = false;    // a progress line on stderr
};

// The labels of one trajectory as `check --output` writes them: a NumPy structured array with
// the fields, in order, feasibility, fast, bounds, ground_truth (u1, the proto enums' values),
// query_limit_reached (u1), clearance, first_contact_time ('<f8'; NaN without the ground truth,
// first_contact_time NaN unless ground_truth is COLLIDES): 21 bytes a row, packed.
inline constexpr char kLabelRecordDescr[] =
    "[('feasibility', '|u1'), ('fast', '|u1'), ('bounds', '|u1'), ('ground_truth', '|u1'), "
    "('query_limit_reached', '|u1'), ('clearance', '<f8'), ('first_contact_time', '<f8')]";

// Reads the files and builds the request; a usage message on failure.
std::string BuildCheckRequest(const CheckCommandOptions& options, v1::CheckRequest* request);
// The same scene, limits and options as a Label setup (a binary trajectory file's).
std::string BuildLabelSetup(const CheckCommandOptions& options, v1::LabelSetup* setup);

// Sends it and prints the answer. Returns 0 on success, 1 on an RPC error or when a FREE label
// is contradicted by the ground truth, 2 on a usage error (bad options or unreadable files).
// `deadline_given`: --deadline-ms was given (a binary file's stream has no deadline otherwise).
int RunCheckCommand(const CheckCommandOptions& options, bool deadline_given = true);

}  // namespace rapidplan
