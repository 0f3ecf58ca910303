// Label and LabelStream end to end, the real server on loopback: the same labels as Check on the
// same trajectories (convex scenes with and without the ground truth, a depth scene; end states
// against Check's generated items), streamed chunks in order, and bad input (ragged rows, NaN, a
// chunk over the limit, a setup mid-stream, a missing setup, both row kinds) answered with an
// error naming the chunk and row, the server still serving after.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "kernels/min_jerk.h"
#include "kernels/planner.h"
#include "kernels/random.h"
#include "scenes/scenarios.h"
#include "scenes/trajectory_rows.h"
#include "server/wire.h"
#include "tests/support/server_calls.h"
#include "tests/support/server_process.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

using namespace std::chrono_literals;
using testing::ServerProcess;

// A convex scenario's problem and `n` candidates drawn from its sampler.
struct Job {
  PlanProblem problem;
  std::vector<Trajectory> trajectories;
};

Job ConvexJob(const char* scenario, uint64_t seed, int n) {
  Job job;
  Random rng(seed);
  EXPECT_TRUE(DrawScenarioProblem(scenario, rng, &job.problem));
  for (int i = 0; i < n; ++i) {
    job.trajectories.push_back(DrawCandidate(job.problem.initial, job.problem.sampler, rng));
  }
  return job;
}

// A depth scenario's image, and `n` at-rest trajectories from its state to points in front of
// the camera (camera frame).
Job DepthJob(uint64_t seed, int n, double max_offset = 0) {
  Job job;
  Random rng(seed);
  EXPECT_TRUE(DrawScenarioProblem("rappids-160x120", rng, &job.problem));
  EXPECT_TRUE(job.problem.depth.has_value());
  job.problem.limits.radius = std::max(job.problem.limits.radius, 0.2);
  for (int i = 0; i < n; ++i) {
    EndState end;
    end.position = Vec3(rng.Uniform(-2, 2), rng.Uniform(-1, 1), rng.Uniform(0.5, 6));
    VehicleState start = job.problem.initial;
    // A start off the focal point (the centre of mass behind the camera): the vehicle's own
    // space and the fast checker's radius then depend on the call's largest offset.
    if (max_offset > 0) start.position += Vec3(0, 0, -rng.Uniform(0, max_offset));
    job.trajectories.push_back(MinJerkTrajectory(start, end, rng.Uniform(0.5, 3)));
  }
  return job;
}

// The Check request for the job (explicit items) and the Label setup with the same fields.
v1::CheckRequest CheckRequestFor(const Job& job, bool ground_truth) {
  v1::PlanRequest plan;
  PlanProblemToProto(job.problem, &plan);
  v1::CheckRequest request;
  request.set_state_frame(plan.state_frame());
  *request.mutable_gravity() = plan.gravity();
  *request.mutable_limits() = plan.limits();
  if (plan.has_depth()) *request.mutable_depth() = plan.depth();
  else *request.mutable_convex() = plan.convex();
  request.set_ground_truth(ground_truth);
  for (const Trajectory& t : job.trajectories) {
    v1::Trajectory* item = request.add_items()->mutable_explicit_();
    *item = TrajectoryToProto(t);
    item->set_frame(plan.has_depth() ? v1::FRAME_CAMERA : v1::FRAME_WORLD);
  }
  return request;
}

v1::LabelSetup SetupFor(const v1::CheckRequest& check) {
  v1::LabelSetup setup;
  setup.set_state_frame(check.state_frame());
  *setup.mutable_gravity() = check.gravity();
  *setup.mutable_limits() = check.limits();
  if (check.has_depth()) *setup.mutable_depth() = check.depth();
  else *setup.mutable_convex() = check.convex();
  setup.set_ground_truth(check.ground_truth());
  return setup;
}

std::string Rows(const std::vector<Trajectory>& trajectories, size_t begin, size_t end) {
  std::string data;
  for (size_t i = begin; i < end; ++i) AppendTrajectoryRow(trajectories[i], &data);
  return data;
}

// A convex scenario's problem and `n` end states drawn from its sampler (DrawCandidateEnd), the
// free axes of its end condition shared by all of them (EndStateRows holds one set a message).
struct EndStateJob {
  PlanProblem problem;
  std::vector<EndState> ends;
  std::vector<double> durations;
};

EndStateJob ConvexEndStateJob(const char* scenario, uint64_t seed, int n) {
  EndStateJob job;
  Random rng(seed);
  EXPECT_TRUE(DrawScenarioProblem(scenario, rng, &job.problem));
  for (int i = 0; i < n; ++i) {
    EndState end;
    double duration;
    DrawCandidateEnd(job.problem.sampler, rng, &end, &duration);
    job.ends.push_back(end);
    job.durations.push_back(duration);
  }
  return job;
}

void AppendVec3(const Vec3& v, std::string* data) {
  for (int k = 0; k < 3; ++k) {
    const double x = v[k];
    data->append(reinterpret_cast<const char*>(&x), 8);
  }
}

// End-state rows (EndStateRows' layout) of the job's ends `begin` to `end`, all from its initial
// state.
std::string EndStateRowsOf(const EndStateJob& job, size_t begin, size_t end) {
  std::string data;
  for (size_t i = begin; i < end; ++i) {
    AppendVec3(job.problem.initial.position, &data);
    AppendVec3(job.problem.initial.velocity, &data);
    AppendVec3(job.problem.initial.acceleration, &data);
    AppendVec3(job.ends[i].position, &data);
    AppendVec3(job.ends[i].velocity, &data);
    AppendVec3(job.ends[i].acceleration, &data);
    data.append(reinterpret_cast<const char*>(&job.durations[i]), 8);
  }
  return data;
}

void SetAxes(const Eigen::Array<bool, 3, 1>& flags, v1::Axes* out) {
  out->set_x(flags[0]);
  out->set_y(flags[1]);
  out->set_z(flags[2]);
}

// EndStateRows for the job's ends `begin` to `end`, with the first end's free axes.
v1::EndStateRows EndStatesOf(const EndStateJob& job, size_t begin, size_t end) {
  v1::EndStateRows rows;
  rows.set_data(EndStateRowsOf(job, begin, end));
  SetAxes(job.ends[0].free_position, rows.mutable_free_position());
  SetAxes(job.ends[0].free_velocity, rows.mutable_free_velocity());
  SetAxes(job.ends[0].free_acceleration, rows.mutable_free_acceleration());
  return rows;
}

// The Check request of the job's end states as generated items.
v1::CheckRequest GeneratedCheckRequestFor(const EndStateJob& job, bool ground_truth) {
  Job scene{job.problem, {}};
  v1::CheckRequest request = CheckRequestFor(scene, ground_truth);
  for (size_t i = 0; i < job.ends.size(); ++i) {
    v1::GeneratedTrajectory* g = request.add_items()->mutable_generated();
    *g->mutable_initial()->mutable_position() = ToProto(job.problem.initial.position);
    *g->mutable_initial()->mutable_velocity() = ToProto(job.problem.initial.velocity);
    *g->mutable_initial()->mutable_acceleration() = ToProto(job.problem.initial.acceleration);
    v1::TrajectorySpec* spec = g->mutable_spec();
    *spec->mutable_end_position() = ToProto(job.ends[i].position);
    *spec->mutable_end_velocity() = ToProto(job.ends[i].velocity);
    *spec->mutable_end_acceleration() = ToProto(job.ends[i].acceleration);
    SetAxes(job.ends[0].free_position, spec->mutable_free_position());
    SetAxes(job.ends[0].free_velocity, spec->mutable_free_velocity());
    SetAxes(job.ends[0].free_acceleration, spec->mutable_free_acceleration());
    spec->set_duration(job.durations[i]);
  }
  return request;
}

double DoubleAt(const std::string& column, size_t i) {
  double v;
  std::memcpy(&v, column.data() + 8 * i, 8);
  return v;
}

// Row i of `columns` against Check's result, field by field (bit for bit for the doubles).
void ExpectSameAsCheck(const v1::CheckResult& r, const v1::LabelColumns& columns, size_t i,
                       bool ground_truth, const std::string& where) {
  ASSERT_EQ(static_cast<int>(uint8_t(columns.feasibility()[i])), r.feasibility()) << where;
  ASSERT_EQ(static_cast<int>(uint8_t(columns.fast()[i])), r.fast()) << where;
  ASSERT_EQ(static_cast<int>(uint8_t(columns.bounds()[i])), r.bounds()) << where;
  if (!ground_truth) {
    ASSERT_TRUE(columns.ground_truth().empty());
    return;
  }
  ASSERT_EQ(static_cast<int>(uint8_t(columns.ground_truth()[i])), r.ground_truth()) << where;
  const double clearance = DoubleAt(columns.clearance(), i), expected = r.clearance();
  ASSERT_EQ(std::memcmp(&clearance, &expected, 8), 0) << where << ": " << clearance;
  if (r.ground_truth() == v1::LABEL_COLLIDES) {
    const double t = DoubleAt(columns.first_contact_time(), i), expected = r.first_contact_time();
    ASSERT_EQ(std::memcmp(&t, &expected, 8), 0) << where;
  } else {
    ASSERT_TRUE(std::isnan(DoubleAt(columns.first_contact_time(), i))) << where;
  }
  ASSERT_EQ(columns.ground_truth_query_limit_reached()[i] != 0, r.ground_truth_query_limit_reached())
      << where;
}

class LabelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(server_.address().empty()) << "the server did not start";
    stub_ = v1::Planner::NewStub(
        grpc::CreateChannel(server_.address(), grpc::InsecureChannelCredentials()));
  }

  v1::CheckResponse CallCheck(const v1::CheckRequest& request) {
    grpc::ClientContext context;
    context.set_deadline(testing::In(60s));
    v1::CheckResponse response;
    const grpc::Status status = stub_->Check(&context, request, &response);
    EXPECT_OK(status);
    return response;
  }

  grpc::Status CallLabel(const v1::LabelRequest& request, v1::LabelResponse* response) {
    grpc::ClientContext context;
    context.set_deadline(testing::In(60s));
    return stub_->Label(&context, request, response);
  }

  // Sends `chunks` on one stream (all written by a writer thread while the results are read),
  // returns the results and the status.
  grpc::Status Stream(const std::vector<v1::LabelChunk>& chunks,
                      std::vector<v1::LabelChunkResult>* results) {
    grpc::ClientContext context;
    context.set_deadline(testing::In(60s));
    auto stream = stub_->LabelStream(&context);
    std::thread writer([&] {
      for (const v1::LabelChunk& chunk : chunks) {
        if (!stream->Write(chunk)) break;
      }
      stream->WritesDone();
    });
    v1::LabelChunkResult result;
    while (stream->Read(&result)) results->push_back(result);
    writer.join();
    return stream->Finish();
  }

  // A stream of the job's trajectories in chunks of `chunk_rows`, the setup on the first.
  static std::vector<v1::LabelChunk> Chunks(const Job& job, const v1::LabelSetup& setup,
                                            size_t chunk_rows) {
    std::vector<v1::LabelChunk> chunks;
    for (size_t begin = 0; begin < job.trajectories.size(); begin += chunk_rows) {
      v1::LabelChunk chunk;
      if (begin == 0) *chunk.mutable_setup() = setup;
      chunk.mutable_trajectories()->set_data(
          Rows(job.trajectories, begin, std::min(begin + chunk_rows, job.trajectories.size())));
      chunks.push_back(std::move(chunk));
    }
    return chunks;
  }

  void ExpectServing() {
    v1::ServerInfo info;
    grpc::ClientContext context;
    context.set_deadline(testing::In(10s));
    EXPECT_OK(stub_->GetServerInfo(&context, v1::GetServerInfoRequest(), &info));
  }

  ServerProcess server_{RAPIDPLAN_SERVER_BINARY, {"--threads", "2", "--max-check-items", "2000"}};
  std::unique_ptr<v1::Planner::Stub> stub_;
};

TEST_F(LabelTest, LabelGivesCheckLabels) {
  for (const char* scenario : {"random-sphere", "forest", "stopping-prisms"}) {
    for (bool ground_truth : {false, true}) {
      const Job job = ConvexJob(scenario, 7, ground_truth ? 400 : 2000);
      const v1::CheckRequest check = CheckRequestFor(job, ground_truth);
      const v1::CheckResponse expected = CallCheck(check);
      ASSERT_EQ(expected.results_size(), static_cast<int>(job.trajectories.size()));
      v1::LabelRequest request;
      *request.mutable_setup() = SetupFor(check);
      request.mutable_trajectories()->set_data(Rows(job.trajectories, 0, job.trajectories.size()));
      v1::LabelResponse response;
      const grpc::Status status = CallLabel(request, &response);
      ASSERT_OK(status);
      const v1::LabelColumns& columns = response.results();
      ASSERT_EQ(columns.count(), job.trajectories.size());
      ASSERT_EQ(columns.fast().size(), job.trajectories.size());
      EXPECT_TRUE(columns.fast_us().empty());  // per-item timings only when asked
      for (size_t i = 0; i < job.trajectories.size(); ++i) {
        ExpectSameAsCheck(expected.results(static_cast<int>(i)), columns, i, ground_truth,
                          std::string(scenario) + " row " + std::to_string(i));
      }
      EXPECT_GT(response.timings().check_ms(), 0);
    }
  }
}

TEST_F(LabelTest, DepthSceneLabelGivesCheckLabels) {
  for (bool ground_truth : {false, true}) {
    const Job job = DepthJob(3, 200);
    const v1::CheckRequest check = CheckRequestFor(job, ground_truth);
    const v1::CheckResponse expected = CallCheck(check);
    ASSERT_EQ(expected.results_size(), 200);
    v1::LabelRequest request;
    *request.mutable_setup() = SetupFor(check);
    request.mutable_setup()->set_item_timings(true);
    request.mutable_trajectories()->set_data(Rows(job.trajectories, 0, job.trajectories.size()));
    v1::LabelResponse response;
    const grpc::Status status = CallLabel(request, &response);
    ASSERT_OK(status);
    // Per-trajectory times when asked: the fast checker's, and the ground truth's with it.
    EXPECT_EQ(response.results().fast_us().size(), 8 * job.trajectories.size());
    EXPECT_EQ(response.results().ground_truth_us().size(),
              ground_truth ? 8 * job.trajectories.size() : 0u);
    int free = 0;
    for (size_t i = 0; i < job.trajectories.size(); ++i) {
      ExpectSameAsCheck(expected.results(static_cast<int>(i)), response.results(), i, ground_truth,
                        "row " + std::to_string(i));
      free += expected.results(static_cast<int>(i)).fast() == v1::LABEL_FREE;
    }
    EXPECT_GT(free, 0);  // the comparison covers both labels
    EXPECT_LT(free, 200);
    // The image's report, as Check's.
    ASSERT_TRUE(response.has_depth_frame());
    EXPECT_GT(response.depth_frame().known_free_radius(), 0);
    EXPECT_EQ(response.depth_frame().SerializeAsString(), expected.depth_frame().SerializeAsString());
    ASSERT_EQ(response.diagnostics_size(), expected.diagnostics_size());
    for (int k = 0; k < response.diagnostics_size(); ++k) {
      EXPECT_EQ(response.diagnostics(k).SerializeAsString(),
                expected.diagnostics(k).SerializeAsString());
    }
  }
}

TEST_F(LabelTest, StreamedChunksGiveCheckLabelsInOrder) {
  for (bool ground_truth : {false, true}) {
    const Job job = ConvexJob("forest", 11, ground_truth ? 900 : 5000);
    const v1::CheckRequest whole = CheckRequestFor(job, ground_truth);
    const size_t chunk_rows = ground_truth ? 250 : 1500;
    const v1::LabelSetup setup = SetupFor(whole);
    std::vector<v1::LabelChunkResult> results;
    const grpc::Status status = Stream(Chunks(job, setup, chunk_rows), &results);
    ASSERT_OK(status);
    ASSERT_EQ(results.size(), (job.trajectories.size() + chunk_rows - 1) / chunk_rows);
    for (size_t k = 0; k < results.size(); ++k) {
      const v1::LabelChunkResult& r = results[k];
      ASSERT_EQ(r.chunk_index(), k);
      ASSERT_EQ(r.first_row(), k * chunk_rows);
      // Check (at most --max-check-items a call) on the chunk's trajectories.
      Job part = job;
      part.trajectories.assign(job.trajectories.begin() + r.first_row(),
                               job.trajectories.begin() + r.first_row() + r.results().count());
      const v1::CheckResponse expected = CallCheck(CheckRequestFor(part, ground_truth));
      ASSERT_EQ(expected.results_size(), static_cast<int>(r.results().count()));
      for (size_t i = 0; i < r.results().count(); ++i) {
        ExpectSameAsCheck(expected.results(static_cast<int>(i)), r.results(), i, ground_truth,
                          "chunk " + std::to_string(k) + " row " + std::to_string(i));
      }
    }
  }
}

TEST_F(LabelTest, DepthStreamGivesCheckLabelsPerChunk) {
  const Job job = DepthJob(5, 300);
  const v1::CheckRequest whole = CheckRequestFor(job, false);
  std::vector<v1::LabelChunkResult> results;
  const grpc::Status status = Stream(Chunks(job, SetupFor(whole), 100), &results);
  ASSERT_OK(status);
  ASSERT_EQ(results.size(), 3u);
  // Every chunk's trajectories start at the focal point: one checker radius, so the image's
  // report comes with the first chunk only.
  EXPECT_TRUE(results[0].has_depth_frame());
  EXPECT_FALSE(results[1].has_depth_frame());
  EXPECT_FALSE(results[2].has_depth_frame());
  for (const v1::LabelChunkResult& r : results) {
    Job part = job;
    part.trajectories.assign(job.trajectories.begin() + r.first_row(),
                             job.trajectories.begin() + r.first_row() + r.results().count());
    const v1::CheckResponse expected = CallCheck(CheckRequestFor(part, false));
    if (r.has_depth_frame()) {
      EXPECT_EQ(r.depth_frame().SerializeAsString(), expected.depth_frame().SerializeAsString());
      EXPECT_EQ(r.diagnostics_size(), expected.diagnostics_size());
    }
    for (size_t i = 0; i < r.results().count(); ++i) {
      ExpectSameAsCheck(expected.results(static_cast<int>(i)), r.results(), i, false,
                        "chunk " + std::to_string(r.chunk_index()) + " row " + std::to_string(i));
    }
  }
}

// Offsets from the focal point that differ between chunks: each chunk's own space and radius are
// its own, as a Check of that chunk has them (a stream must not carry one chunk's over).
TEST_F(LabelTest, DepthOffsetsPerChunkGiveCheckLabels) {
  Job job = DepthJob(8, 300, 0.15);
  for (size_t i = 0; i < 100; ++i) job.trajectories[i].initial.position.setZero();  // chunk 0: none
  for (bool ground_truth : {false, true}) {
    const v1::CheckRequest whole = CheckRequestFor(job, ground_truth);
    v1::LabelRequest request;
    *request.mutable_setup() = SetupFor(whole);
    request.mutable_trajectories()->set_data(Rows(job.trajectories, 0, job.trajectories.size()));
    v1::LabelResponse response;
    ASSERT_OK(CallLabel(request, &response));
    const v1::CheckResponse expected = CallCheck(whole);
    for (size_t i = 0; i < job.trajectories.size(); ++i) {
      ExpectSameAsCheck(expected.results(static_cast<int>(i)), response.results(), i, ground_truth,
                        "one call, row " + std::to_string(i));
    }
    std::vector<v1::LabelChunkResult> results;
    ASSERT_OK(Stream(Chunks(job, SetupFor(whole), 100), &results));
    ASSERT_EQ(results.size(), 3u);
    for (const v1::LabelChunkResult& r : results) {
      Job part = job;
      part.trajectories.assign(job.trajectories.begin() + r.first_row(),
                               job.trajectories.begin() + r.first_row() + r.results().count());
      const v1::CheckResponse chunk_expected = CallCheck(CheckRequestFor(part, ground_truth));
      // Chunk 0 (no offsets) and chunks with offsets of their own have radii of their own: each
      // reports the image as a Check of the chunk does.
      EXPECT_TRUE(r.has_depth_frame()) << "chunk " << r.chunk_index();
      EXPECT_EQ(r.depth_frame().SerializeAsString(),
                chunk_expected.depth_frame().SerializeAsString());
      EXPECT_EQ(r.diagnostics_size(), chunk_expected.diagnostics_size());
      for (size_t i = 0; i < r.results().count(); ++i) {
        ExpectSameAsCheck(chunk_expected.results(static_cast<int>(i)), r.results(), i, ground_truth,
                          "chunk " + std::to_string(r.chunk_index()) + " row " + std::to_string(i));
      }
    }
  }
}

// End states: the trajectories the server generates are the ones Check generates for the same
// GeneratedTrajectory items, and so are the labels (bit for bit), in one call and in a stream
// whose chunks mix end states and explicit rows.
TEST_F(LabelTest, EndStatesGiveCheckGeneratedLabels) {
  for (const char* scenario : {"random-sphere", "forest", "stopping-prisms"}) {
    for (bool ground_truth : {false, true}) {
      const EndStateJob job = ConvexEndStateJob(scenario, 5, ground_truth ? 300 : 1500);
      const size_t n = job.ends.size();
      const v1::CheckRequest check = GeneratedCheckRequestFor(job, ground_truth);
      const v1::CheckResponse expected = CallCheck(check);
      ASSERT_EQ(expected.results_size(), static_cast<int>(n));
      v1::LabelRequest request;
      *request.mutable_setup() = SetupFor(check);
      *request.mutable_end_states() = EndStatesOf(job, 0, n);
      v1::LabelResponse response;
      ASSERT_OK(CallLabel(request, &response));
      ASSERT_EQ(response.results().count(), n);
      int free = 0;
      for (size_t i = 0; i < n; ++i) {
        ExpectSameAsCheck(expected.results(static_cast<int>(i)), response.results(), i,
                          ground_truth, std::string(scenario) + " row " + std::to_string(i));
        free += expected.results(static_cast<int>(i)).fast() == v1::LABEL_FREE;
      }
      if (std::string(scenario) == "forest") {
        EXPECT_GT(free, 0);  // the comparison covers both labels
      }

      // A stream: end states, then Check's generated trajectories as explicit rows, then end
      // states again.
      std::vector<Trajectory> generated;
      for (const v1::CheckResult& r : expected.results()) {
        generated.push_back(TrajectoryFromProto(r.trajectory()));
      }
      const size_t third = n / 3;
      std::vector<v1::LabelChunk> chunks(3);
      *chunks[0].mutable_setup() = request.setup();
      *chunks[0].mutable_end_states() = EndStatesOf(job, 0, third);
      chunks[1].mutable_trajectories()->set_data(Rows(generated, third, 2 * third));
      *chunks[2].mutable_end_states() = EndStatesOf(job, 2 * third, n);
      std::vector<v1::LabelChunkResult> results;
      ASSERT_OK(Stream(chunks, &results));
      ASSERT_EQ(results.size(), 3u);
      for (const v1::LabelChunkResult& chunk : results) {
        for (size_t i = 0; i < chunk.results().count(); ++i) {
          const size_t row = chunk.first_row() + i;
          ExpectSameAsCheck(expected.results(static_cast<int>(row)), chunk.results(), i,
                            ground_truth, std::string(scenario) + " stream row " +
                                              std::to_string(row));
        }
      }
    }
  }
}

TEST_F(LabelTest, BadEndStatesNameTheFieldRowAndColumn) {
  const EndStateJob job = ConvexEndStateJob("random-sphere", 1, 50);
  const v1::LabelSetup setup = SetupFor(GeneratedCheckRequestFor(job, false));
  const v1::EndStateRows good = EndStatesOf(job, 0, 50);
  struct Case {
    v1::LabelRequest request;
    std::vector<std::string> expected;
  };
  auto with = [&](const std::string& data) {
    v1::LabelRequest request;
    *request.mutable_setup() = setup;
    *request.mutable_end_states() = good;
    request.mutable_end_states()->set_data(data);
    return request;
  };
  std::string nan_row = good.data(), zero_duration = good.data(), far = good.data();
  const double nan = std::nan(""), zero = 0.0, huge = 1e8, short_duration = 1e-3;
  std::memcpy(&nan_row[17 * 152 + 12 * 8], &nan, 8);         // row 17, end_velocity.x
  std::memcpy(&zero_duration[3 * 152 + 18 * 8], &zero, 8);   // row 3, duration
  std::memcpy(&far[40 * 152 + 9 * 8], &huge, 8);             // row 40: end 10^8 m away in 1 ms
  std::memcpy(&far[40 * 152 + 18 * 8], &short_duration, 8);
  std::vector<Case> cases = {
      {with(good.data().substr(0, good.data().size() - 8)),
       {"end_states.data has 7592 bytes", "19 float64 columns"}},
      {with(nan_row), {"end_states row 17", "end_velocity.x", "column 12", "NaN"}},
      {with(zero_duration), {"end_states row 3", "duration", "column 18", "positive"}},
      {with(far), {"end_states row 40", "(the trajectory as checked)"}},
      {with(""), {"end_states.data is empty"}},
  };
  {
    Case both{with(good.data()), {"trajectories and end_states are both set"}};
    both.request.mutable_trajectories()->set_data(std::string(152, '\0'));
    cases.push_back(both);
  }
  for (const Case& c : cases) {
    v1::LabelResponse response;
    const grpc::Status status = CallLabel(c.request, &response);
    ASSERT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
    for (const std::string& part : c.expected) {
      EXPECT_NE(status.error_message().find(part), std::string::npos)
          << "'" << status.error_message() << "' lacks '" << part << "'";
    }
  }
  // In a stream: the chunk, its stream rows and the row.
  std::vector<v1::LabelChunk> chunks(3);
  *chunks[0].mutable_setup() = setup;
  *chunks[0].mutable_end_states() = good;
  *chunks[1].mutable_end_states() = good;
  *chunks[2].mutable_end_states() = good;
  chunks[1].mutable_end_states()->set_data(nan_row);
  std::vector<v1::LabelChunkResult> results;
  const grpc::Status status = Stream(chunks, &results);
  ASSERT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
  EXPECT_EQ(results.size(), 1u);
  for (const char* part : {"chunk 1", "stream rows from 50", "end_states row 17", "column 12"}) {
    EXPECT_NE(status.error_message().find(part), std::string::npos)
        << "'" << status.error_message() << "' lacks '" << part << "'";
  }
  ExpectServing();
}

TEST_F(LabelTest, BadRowsNameTheRowAndColumn) {
  const Job job = ConvexJob("random-sphere", 1, 50);
  const v1::LabelSetup setup = SetupFor(CheckRequestFor(job, false));
  const std::string good = Rows(job.trajectories, 0, 50);
  struct Case {
    std::string data;
    std::vector<std::string> expected;
  };
  std::string nan_row = good, bad_duration = good, huge = good;
  const double nan = std::nan(""), negative = -1.0, big = 1e300;
  std::memcpy(&nan_row[17 * 152 + 10 * 8], &nan, 8);         // row 17, alpha.y
  std::memcpy(&bad_duration[3 * 152 + 18 * 8], &negative, 8);  // row 3, duration
  std::memcpy(&huge[40 * 152 + 0 * 8], &big, 8);               // row 40, position.x
  const std::vector<Case> cases = {
      {good.substr(0, good.size() - 8), {"7592 bytes", "19 float64 columns"}},  // ragged: 18 columns at the end
      {"", {"empty"}},
      {nan_row, {"row 17", "alpha.y", "column 10", "NaN"}},
      {bad_duration, {"row 3", "duration", "positive"}},
      {huge, {"row 40", "initial.position.x", "1e+300"}},
      {Rows(ConvexJob("random-sphere", 2, 2001).trajectories, 0, 2001), {"2001 rows", "2000"}},
  };
  for (const Case& c : cases) {
    v1::LabelRequest request;
    *request.mutable_setup() = setup;
    request.mutable_trajectories()->set_data(c.data);
    v1::LabelResponse response;
    const grpc::Status status = CallLabel(request, &response);
    ASSERT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
    for (const std::string& part : c.expected) {
      EXPECT_NE(status.error_message().find(part), std::string::npos)
          << "'" << status.error_message() << "' lacks '" << part << "'";
    }
  }
  // The setup's errors name the setup's field.
  v1::LabelRequest request;
  *request.mutable_setup() = setup;
  request.mutable_setup()->clear_limits();
  request.mutable_trajectories()->set_data(good);
  v1::LabelResponse response;
  const grpc::Status status = CallLabel(request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("setup.limits is missing"), std::string::npos)
      << status.error_message();
  ExpectServing();
}

TEST_F(LabelTest, BadChunksEndTheStreamNamingChunkAndRow) {
  const Job job = ConvexJob("random-sphere", 1, 1000);
  const v1::LabelSetup setup = SetupFor(CheckRequestFor(job, false));
  auto three_chunks = [&] { return Chunks(job, setup, 300); };  // rows 0, 300, 600, 900
  struct Case {
    std::vector<v1::LabelChunk> chunks;
    size_t results_before_error;
    std::vector<std::string> expected;
  };
  std::vector<Case> cases;
  {
    Case c{three_chunks(), 2, {"chunk 2", "stream rows from 600", "row 5", "gamma.z", "NaN"}};
    std::string data = c.chunks[2].trajectories().data();
    const double nan = std::nan("");
    std::memcpy(&data[5 * 152 + 17 * 8], &nan, 8);
    c.chunks[2].mutable_trajectories()->set_data(data);
    cases.push_back(c);
  }
  {
    Case c{three_chunks(), 1, {"chunk 1", "setup is set again"}};
    *c.chunks[1].mutable_setup() = setup;
    c.chunks[1].mutable_setup()->mutable_convex()->clear_obstacles();  // another scene
    cases.push_back(c);
  }
  {
    Case c{three_chunks(), 0, {"chunk 0", "setup is missing"}};
    c.chunks[0].clear_setup();
    cases.push_back(c);
  }
  {
    Case c{three_chunks(), 3, {"chunk 3", "2001 rows", "limit is 2000"}};
    c.chunks[3].mutable_trajectories()->set_data(
        Rows(ConvexJob("random-sphere", 2, 2001).trajectories, 0, 2001));
    cases.push_back(c);
  }
  {
    Case c{three_chunks(), 1, {"chunk 1", "not a whole number of rows"}};
    c.chunks[1].mutable_trajectories()->mutable_data()->append("xyz");
    cases.push_back(c);
  }
  for (const Case& c : cases) {
    std::vector<v1::LabelChunkResult> results;
    const grpc::Status status = Stream(c.chunks, &results);
    ASSERT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
    EXPECT_EQ(results.size(), c.results_before_error) << status.error_message();
    for (const std::string& part : c.expected) {
      EXPECT_NE(status.error_message().find(part), std::string::npos)
          << "'" << status.error_message() << "' lacks '" << part << "'";
    }
    ExpectServing();
  }
}

// A stream whose client never reads: the server labels a chunk, blocks on writing its result once
// flow control fills, and stops reading; the client's writes then block too. Cancelling ends it.
TEST_F(LabelTest, UnreadStreamIsHeldBackAndCancelEndsIt) {
  const Job job = ConvexJob("random-sphere", 4, 2000);
  const v1::LabelSetup setup = SetupFor(CheckRequestFor(job, false));
  grpc::ClientContext context;
  context.set_deadline(testing::In(60s));
  auto stream = stub_->LabelStream(&context);
  std::atomic<int> written{0};
  std::thread writer([&] {
    std::vector<v1::LabelChunk> chunks = Chunks(job, setup, 2000);
    v1::LabelChunk next = chunks[0];
    for (int k = 0; k < 100000; ++k) {
      if (!stream->Write(next)) break;
      ++written;
      next.clear_setup();
    }
  });
  // The writes stall far short of 100,000 chunks (3 * 10^8 bytes) while nothing is read.
  EXPECT_TRUE(testing::Eventually([&] {
    const int before = written.load();
    std::this_thread::sleep_for(500ms);
    return written.load() == before && before > 0;
  }));
  EXPECT_LT(written.load(), 100000);
  context.TryCancel();
  writer.join();
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);
  ExpectServing();
}

TEST_F(LabelTest, StreamDeadlineEndsIt) {
  const Job job = ConvexJob("forest", 4, 2000);
  v1::LabelSetup setup = SetupFor(CheckRequestFor(job, true));  // the ground truth: slow chunks
  grpc::ClientContext context;
  context.set_deadline(testing::In(300ms));
  auto stream = stub_->LabelStream(&context);
  std::thread writer([&] {
    std::vector<v1::LabelChunk> chunks = Chunks(job, setup, 2000);
    v1::LabelChunk next = chunks[0];
    for (int k = 0; k < 1000; ++k) {
      if (!stream->Write(next)) break;
      next.clear_setup();
    }
    stream->WritesDone();
  });
  v1::LabelChunkResult result;
  while (stream->Read(&result)) {
  }
  writer.join();
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  ExpectServing();
}

// The reply's size is estimated from the row count and the columns asked for before any row is
// read: over --max-reply-bytes is RESOURCE_EXHAUSTED naming the estimate (a call, a chunk).
TEST(LabelLimitsTest, ReplyOverMaxReplyBytesIsRefusedNamingTheEstimate) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY,
                       {"--threads", "2", "--max-check-items", "2000", "--max-reply-bytes", "20000"});
  ASSERT_FALSE(server.address().empty()) << "the server did not start";
  auto stub = v1::Planner::NewStub(
      grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()));
  const Job job = ConvexJob("random-sphere", 3, 2000);
  v1::LabelRequest request;
  *request.mutable_setup() = SetupFor(CheckRequestFor(job, false));
  request.mutable_trajectories()->set_data(Rows(job.trajectories, 0, 2000));
  auto call = [&](v1::LabelResponse* response) {
    grpc::ClientContext context;
    context.set_deadline(testing::In(60s));
    return stub->Label(&context, request, response);
  };
  v1::LabelResponse response;
  ASSERT_OK(call(&response));  // 3 bytes a row: within the limit
  EXPECT_EQ(response.results().count(), 2000u);
  // The ground truth's columns: 21 bytes a row. A bad row too: refused before it is read.
  request.mutable_setup()->set_ground_truth(true);
  std::string data = request.trajectories().data();
  const double nan = std::nan("");
  std::memcpy(&data[7 * 152], &nan, 8);
  request.mutable_trajectories()->set_data(data);
  grpc::Status status = call(&response);
  ASSERT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << status.error_message();
  for (const char* part : {"2000 rows", "the ground truth's columns", "46608 bytes",
                           "--max-reply-bytes", "20000"}) {
    EXPECT_NE(status.error_message().find(part), std::string::npos)
        << "'" << status.error_message() << "' lacks '" << part << "'";
  }
  // A stream: the chunk whose result would be too large, named.
  std::vector<v1::LabelChunk> chunks(2);
  *chunks[0].mutable_setup() = request.setup();
  chunks[0].mutable_trajectories()->set_data(Rows(job.trajectories, 0, 500));
  chunks[1].mutable_trajectories()->set_data(Rows(job.trajectories, 0, 2000));
  grpc::ClientContext context;
  context.set_deadline(testing::In(60s));
  auto stream = stub->LabelStream(&context);
  for (const v1::LabelChunk& chunk : chunks) ASSERT_TRUE(stream->Write(chunk));
  stream->WritesDone();
  v1::LabelChunkResult result;
  int results = 0;
  while (stream->Read(&result)) ++results;
  status = stream->Finish();
  EXPECT_EQ(results, 1);
  ASSERT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << status.error_message();
  for (const char* part : {"chunk 1", "stream rows from 500", "2000 rows", "--max-reply-bytes"}) {
    EXPECT_NE(status.error_message().find(part), std::string::npos)
        << "'" << status.error_message() << "' lacks '" << part << "'";
  }
}

// Label takes its slot after the cheap checks on the byte lengths and before it reads a row: with
// the one slot held (by a stream) and no queue, a call whose rows are ragged is refused as such,
// one whose rows hold a NaN is refused as busy, and once the slot is free it is refused naming
// the NaN.
TEST(LabelLimitsTest, LabelAdmitsAfterCountingAndBeforeReadingRows) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--max-queued-calls", "0"});
  ASSERT_FALSE(server.address().empty()) << "the server did not start";
  auto stub = v1::Planner::NewStub(
      grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()));
  const Job job = ConvexJob("random-sphere", 4, 100);
  const v1::LabelSetup setup = SetupFor(CheckRequestFor(job, false));
  std::string nan_rows = Rows(job.trajectories, 0, 100);
  const double nan = std::nan("");
  std::memcpy(&nan_rows[9 * 152 + 4 * 8], &nan, 8);  // row 9, initial.velocity.y
  auto label = [&](const std::string& data) {
    v1::LabelRequest request;
    *request.mutable_setup() = setup;
    request.mutable_trajectories()->set_data(data);
    grpc::ClientContext context;
    context.set_deadline(testing::In(60s));
    v1::LabelResponse response;
    return stub->Label(&context, request, &response);
  };
  {
    // The stream holds the slot once its first result is back.
    grpc::ClientContext context;
    context.set_deadline(testing::In(60s));
    auto stream = stub->LabelStream(&context);
    v1::LabelChunk chunk;
    *chunk.mutable_setup() = setup;
    chunk.mutable_trajectories()->set_data(Rows(job.trajectories, 0, 100));
    ASSERT_TRUE(stream->Write(chunk));
    v1::LabelChunkResult result;
    ASSERT_TRUE(stream->Read(&result));

    grpc::Status status = label(nan_rows.substr(0, 1000));
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
    EXPECT_NE(status.error_message().find("not a whole number of rows"), std::string::npos)
        << status.error_message();
    status = label(nan_rows);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << status.error_message();
    EXPECT_NE(status.error_message().find("server busy"), std::string::npos)
        << status.error_message();
    stream->WritesDone();
    while (stream->Read(&result)) {
    }
    EXPECT_OK(stream->Finish());
  }
  // The stream's slot is given back when its call ends, just after Finish returns here.
  grpc::Status status;
  for (int attempt = 0; attempt < 100; ++attempt) {
    status = label(nan_rows);
    if (status.error_code() != grpc::StatusCode::RESOURCE_EXHAUSTED) break;
    std::this_thread::sleep_for(20ms);
  }
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
  EXPECT_NE(status.error_message().find("row 9.initial.velocity.y"), std::string::npos)
      << status.error_message();
}

}  // namespace
}  // namespace rapidplan
