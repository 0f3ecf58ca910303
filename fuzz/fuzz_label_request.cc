// Fuzz target: a LabelRequest as the server receives it (bytes -> ParseFromArray), the setup's
// and the rows' validation and conversion (server/wire.h, the server's default limits) and, when
// the request is valid and small, the labelling twice: as Label runs it (PrepareCheck once, then
// CheckTrajectories with it, as a stream's chunk) and as Check would (the same rows as a
// CheckRequest's explicit items, or its end states as generated items, CheckProblemFromProto,
// CheckTrajectories on its own).
//
// Small: at most 8 rows (4 with the ground truth), 16 obstacles, 256 mesh triangles, 4096 depth
// pixels (1024 with the ground truth); the ground truth at room scale only, 10^4 queries an item
// (as fuzz_check_request, for the same reasons).
// Checked: no crash, hang or sanitizer report; a rejection has a message; a valid Label request's
// rows are also a valid Check request; both give the same labels, bit for bit; the columns have
// one entry per row and the reply serializes.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <vector>

#include "fuzz/check_problem_bounds.h"
#include "fuzz/request_target.h"
#include "kernels/check_trajectories.h"
#include "rapidplan/v1/planner.pb.h"
#include "scenes/trajectory_rows.h"
#include "server/wire.h"

namespace {

using rapidplan::CheckProblem;

[[noreturn]] void Fail(const char* what, const std::string& detail = "") {
  std::fprintf(stderr, "fuzz_label_request: %s%s%s\n", what, detail.empty() ? "" : ": ",
               detail.c_str());
  std::abort();
}

// The same setup and rows as a CheckRequest of explicit items.
rapidplan::v1::CheckRequest AsCheck(const rapidplan::v1::LabelRequest& label) {
  const rapidplan::v1::LabelSetup& s = label.setup();
  rapidplan::v1::CheckRequest check;
  check.set_state_frame(s.state_frame());
  if (s.has_gravity()) *check.mutable_gravity() = s.gravity();
  if (s.has_limits()) *check.mutable_limits() = s.limits();
  if (s.has_convex()) *check.mutable_convex() = s.convex();
  if (s.has_depth()) *check.mutable_depth() = s.depth();
  check.set_skip_fast(s.skip_fast());
  check.set_ground_truth(s.ground_truth());
  check.set_ground_truth_tolerance(s.ground_truth_tolerance());
  check.set_threads(s.threads());
  const bool generated = label.has_end_states();
  const std::string& data = generated ? label.end_states().data() : label.trajectories().data();
  auto vec3 = [](const double* v) {
    rapidplan::v1::Vec3 out;
    out.set_x(v[0]);
    out.set_y(v[1]);
    out.set_z(v[2]);
    return out;
  };
  for (size_t at = 0; at + 152 <= data.size(); at += 152) {
    double row[19];
    std::memcpy(row, data.data() + at, sizeof row);
    if (!generated) {
      rapidplan::v1::Trajectory* t = check.add_items()->mutable_explicit_();
      *t = rapidplan::TrajectoryToProto(rapidplan::TrajectoryFromRow(row));
      t->set_frame(rapidplan::v1::FRAME_UNSPECIFIED);
      continue;
    }
    rapidplan::v1::GeneratedTrajectory* g = check.add_items()->mutable_generated();
    *g->mutable_initial()->mutable_position() = vec3(row);
    *g->mutable_initial()->mutable_velocity() = vec3(row + 3);
    *g->mutable_initial()->mutable_acceleration() = vec3(row + 6);
    rapidplan::v1::TrajectorySpec* spec = g->mutable_spec();
    *spec->mutable_end_position() = vec3(row + 9);
    *spec->mutable_end_velocity() = vec3(row + 12);
    *spec->mutable_end_acceleration() = vec3(row + 15);
    *spec->mutable_free_position() = label.end_states().free_position();
    *spec->mutable_free_velocity() = label.end_states().free_velocity();
    *spec->mutable_free_acceleration() = label.end_states().free_acceleration();
    spec->set_duration(row[18]);
  }
  return check;
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  rapidplan::fuzz::SilenceProtobufLogs();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  rapidplan::v1::LabelRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  const rapidplan::WireLimits limits;
  CheckProblem problem;
  std::shared_ptr<const rapidplan::DepthImage> image;
  rapidplan::Status status =
      rapidplan::LabelSetupFromProto(request.setup(), limits, &problem, &image);
  if (status.ok()) {
    status = rapidplan::LabelRowsFromProto(request, limits, image, &problem);
  }
  if (!rapidplan::fuzz::CheckValidation("fuzz_label_request", status)) return 0;
  rapidplan::v1::CheckRequest check_request = AsCheck(request);
  CheckProblem check_problem;
  const rapidplan::Status check_status =
      rapidplan::CheckProblemFromProto(check_request, limits, &check_problem);
  if (!check_status.ok()) Fail("valid as Label, rejected as Check", check_status.message());
  if (!rapidplan::fuzz::SmallCheckProblem(problem)) return 0;
  const bool room_scale = rapidplan::fuzz::RoomScale(problem);
  bool something_to_check = true;
  for (CheckProblem* p : {&problem, &check_problem}) {
    something_to_check &= rapidplan::fuzz::BoundLabelling(room_scale, p);
  }
  if (!something_to_check) return 0;

  rapidplan::PreparedCheck prepared;
  status = rapidplan::PrepareCheck(problem, &prepared);
  if (!status.ok()) Fail("a validated setup fails to prepare", status.message());
  std::vector<rapidplan::TrajectoryCheck> labelled, checked;
  status = rapidplan::CheckTrajectories(problem, &labelled, nullptr, &prepared);
  if (!status.ok()) Fail("a validated Label request fails in the kernels", status.message());
  status = rapidplan::CheckTrajectories(check_problem, &checked);
  if (!status.ok()) Fail("a validated Check request fails in the kernels", status.message());
  if (labelled.size() != checked.size() || labelled.size() != problem.trajectories.size()) {
    Fail("result counts differ");
  }
  for (size_t i = 0; i < labelled.size(); ++i) {
    const rapidplan::TrajectoryCheck& a = labelled[i];
    const rapidplan::TrajectoryCheck& b = checked[i];
    const bool same = a.feasibility == b.feasibility && a.fast_checked == b.fast_checked &&
                      a.fast == b.fast && a.bounds_checked == b.bounds_checked &&
                      a.in_bounds == b.in_bounds &&
                      a.ground_truth_checked == b.ground_truth_checked &&
                      a.ground_truth.label == b.ground_truth.label &&
                      SameBits(a.ground_truth.clearance, b.ground_truth.clearance) &&
                      a.ground_truth.query_limit_reached == b.ground_truth.query_limit_reached;
    if (!same) Fail("Label and Check disagree", "row " + std::to_string(i));
  }
  rapidplan::v1::LabelColumns columns;
  rapidplan::LabelResultsToProto(problem, labelled, /*item_timings=*/true, &columns);
  if (columns.count() != labelled.size() || columns.fast().size() != labelled.size() ||
      columns.feasibility().size() != labelled.size() || columns.bounds().size() != labelled.size() ||
      columns.fast_us().size() != 8 * labelled.size()) {
    Fail("columns of the wrong length");
  }
  std::string bytes;
  if (!columns.SerializeToString(&bytes)) Fail("the reply does not serialize");
  return 0;
}
