// `rapidplan-client check` with binary trajectory files (.npy and raw float64 rows) end to end:
// the real client binary streams the file through LabelStream to the real server on loopback.
// Its labels (--output) equal those of the JSON path (Check) for the same trajectories; a bad file
// or a bad row is an error naming the file, or the chunk and row; an end-state file labels as the
// trajectories generated from it; several servers. And loadtest --rpc label.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "kernels/min_jerk.h"
#include "kernels/random.h"
#include "rapidplan/v1/planner.grpc.pb.h"
#include "scenes/trajectory_rows.h"
#include "tests/support/process.h"
#include "tests/support/server_calls.h"
#include "tests/support/server_process.h"
#include "tests/support/temp_files.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

using nlohmann::json;

using testing::ProcessResult;
using testing::ReadFile;
using testing::RunClient;
using testing::TempPath;

// Trajectories through the room of scenes/examples/room.json (some hit the ball or the pillar,
// some leave the room).
std::vector<Trajectory> RoomTrajectories(int n) {
  Random rng(21);
  std::vector<Trajectory> out(n);
  for (Trajectory& t : out) {
    t.initial.position = Vec3(rng.Uniform(-1.5, 1.5), rng.Uniform(-2.5, 2.5), rng.Uniform(-1, 1));
    t.initial.velocity = Vec3(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    t.alpha = Vec3(rng.Uniform(-3, 3), rng.Uniform(-3, 3), rng.Uniform(-3, 3));
    t.beta = Vec3(rng.Uniform(-3, 3), rng.Uniform(-3, 3), rng.Uniform(-3, 3));
    t.gamma = Vec3(rng.Uniform(-3, 3), rng.Uniform(-3, 3), rng.Uniform(-3, 3));
    t.duration = rng.Uniform(0.5, 2);
  }
  return out;
}

std::string JsonVec(const Vec3& v) {
  char buffer[96];
  std::snprintf(buffer, sizeof buffer, "[%.17g, %.17g, %.17g]", v.x(), v.y(), v.z());
  return buffer;
}

void WriteJsonTrajectories(const std::string& path, const std::vector<Trajectory>& trajectories) {
  std::ofstream out(path);
  out << "{\"trajectories\": [";
  for (size_t i = 0; i < trajectories.size(); ++i) {
    const Trajectory& t = trajectories[i];
    char duration[32];
    std::snprintf(duration, sizeof duration, "%.17g", t.duration);
    out << (i ? ",\n" : "\n") << "{\"initial\": {\"position\": " << JsonVec(t.initial.position)
        << ", \"velocity\": " << JsonVec(t.initial.velocity)
        << ", \"acceleration\": " << JsonVec(t.initial.acceleration) << "}, \"alpha\": "
        << JsonVec(t.alpha) << ", \"beta\": " << JsonVec(t.beta) << ", \"gamma\": "
        << JsonVec(t.gamma) << ", \"duration\": " << duration << "}";
  }
  out << "]}\n";
}

const char* kNames[] = {"?", "FREE", "COLLIDES", "UNDECIDED", "-"};
const char* kFeasibility[] = {"?", "FEASIBLE", "INFEASIBLE", "UNDECIDED"};

class CheckRowsTest : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_FALSE(server_.address().empty()) << "the server did not start"; }

  std::vector<std::string> Args(const std::string& trajectories) {
    return {"check", "--target", server_.address(), "--scene",
            std::string(RAPIDPLAN_SOURCE_DIR) + "/scenes/examples/room.json", "--trajectories",
            trajectories, "--radius", "0.1"};
  }

  testing::ServerProcess server_{RAPIDPLAN_SERVER_BINARY, {"--threads", "2"}};
};

TEST_F(CheckRowsTest, BinaryFileGivesTheLabelsOfTheJsonFile) {
  const std::vector<Trajectory> trajectories = RoomTrajectories(3000);
  const std::string json_path = TempPath("t.json"), npy_path = TempPath("t.npy"),
                    raw_path = TempPath("t.f64"), labels_path = TempPath("labels.npy");
  WriteJsonTrajectories(json_path, trajectories);
  ASSERT_OK(WriteTrajectoriesNpy(npy_path, trajectories));
  {
    std::string raw;
    for (const Trajectory& t : trajectories) AppendTrajectoryRow(t, &raw);
    std::ofstream(raw_path, std::ios::binary) << raw;
  }
  std::vector<std::string> args = Args(json_path);
  args.insert(args.end(), {"--ground-truth", "--json"});
  const ProcessResult check = RunClient(args);
  ASSERT_EQ(check.exit_code, 0) << check.err;
  const json expected = json::parse(check.out);
  ASSERT_EQ(expected["count"], 3000);

  args = Args(npy_path);
  args.insert(args.end(), {"--ground-truth", "--json", "--chunk-rows", "700", "--output",
                           labels_path, "--progress", "on"});
  const ProcessResult label = RunClient(args);
  ASSERT_EQ(label.exit_code, 0) << label.err;
  const json summary = json::parse(label.out);
  EXPECT_EQ(summary["count"], 3000);
  EXPECT_EQ(summary["fast_free"], expected["fast_free"]);
  EXPECT_EQ(summary["ground_truth_collides"], expected["ground_truth_collides"]);
  EXPECT_EQ(summary["contradicted_free"], 0);
  EXPECT_NE(label.err.find("labelled"), std::string::npos) << label.err;  // the progress line

  // The labels file: a .npy header, then 21-byte records in row order.
  const std::string labels = ReadFile(labels_path);
  ASSERT_GT(labels.size(), 10u);
  ASSERT_EQ(labels.compare(0, 6, "\x93NUMPY"), 0);
  const size_t data_start = 10 + (uint8_t(labels[8]) | (uint8_t(labels[9]) << 8));
  EXPECT_NE(labels.substr(0, data_start).find("(3000,)"), std::string::npos);
  ASSERT_EQ(labels.size() - data_start, 3000u * 21);
  int fast_free = 0, truth_collides = 0, out_of_room = 0;
  for (int i = 0; i < 3000; ++i) {
    const char* r = labels.data() + data_start + 21 * i;
    const json& e = expected["results"][i];
    ASSERT_EQ(kFeasibility[uint8_t(r[0])], e["feasibility"].get<std::string>()) << "row " << i;
    ASSERT_EQ(kNames[uint8_t(r[1])], e["fast"].get<std::string>()) << "row " << i;
    ASSERT_EQ(kNames[uint8_t(r[2])], e["bounds"].get<std::string>()) << "row " << i;
    ASSERT_EQ(kNames[uint8_t(r[3])], e["ground_truth"].get<std::string>()) << "row " << i;
    double clearance;
    std::memcpy(&clearance, r + 5, 8);
    ASSERT_NEAR(clearance, e["clearance"].get<double>(), 1e-8 * (1 + std::abs(clearance))) << "row " << i;
    fast_free += uint8_t(r[1]) == 1;
    truth_collides += uint8_t(r[3]) == 2;
    out_of_room += uint8_t(r[2]) == 2;
  }
  EXPECT_GT(fast_free, 0);
  EXPECT_GT(truth_collides, 0);
  EXPECT_GT(out_of_room, 0);

  // Raw rows: the same summary.
  args = Args(raw_path);
  args.insert(args.end(), {"--ground-truth", "--json", "--chunk-rows", "1024"});
  const ProcessResult raw = RunClient(args);
  ASSERT_EQ(raw.exit_code, 0) << raw.err;
  const json raw_summary = json::parse(raw.out);
  for (const char* key : {"count", "feasible", "fast_free", "fast_collides", "ground_truth_collides"}) {
    EXPECT_EQ(raw_summary[key], summary[key]) << key;
  }
}

TEST_F(CheckRowsTest, BadFilesAndRowsAreNamed) {
  // A .npy of 18 columns.
  const std::string npy18 = TempPath("18.npy");
  {
    std::ofstream out(npy18, std::ios::binary);
    out << NpyHeader("'<f8'", "(2, 18)") << std::string(2 * 18 * 8, '\0');
  }
  ProcessResult run = RunClient(Args(npy18));
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("shape must be (N, 19), got (2, 18)"), std::string::npos) << run.err;

  // float32 data.
  const std::string f4 = TempPath("f4.npy");
  {
    std::ofstream out(f4, std::ios::binary);
    out << NpyHeader("'<f4'", "(2, 19)") << std::string(2 * 19 * 4, '\0');
  }
  run = RunClient(Args(f4));
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("float64"), std::string::npos) << run.err;

  // Raw rows that are not whole.
  const std::string ragged = TempPath("ragged.f64");
  std::ofstream(ragged, std::ios::binary) << std::string(152 * 3 + 8, '\0');
  run = RunClient(Args(ragged));
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("not a whole number of rows"), std::string::npos) << run.err;

  // A NaN in row 1500 of the file: chunk 2 of 700-row chunks, its row 100.
  std::vector<Trajectory> trajectories = RoomTrajectories(2000);
  trajectories[1500].beta.y() = std::nan("");
  const std::string nan_path = TempPath("nan.npy");
  ASSERT_OK(WriteTrajectoriesNpy(nan_path, trajectories));
  std::vector<std::string> args = Args(nan_path);
  args.insert(args.end(), {"--chunk-rows", "700"});
  run = RunClient(args);
  EXPECT_EQ(run.exit_code, 1);
  for (const char* part : {"INVALID_ARGUMENT", "chunk 2", "stream rows from 1400", "row 100",
                           "beta.y", "NaN"}) {
    EXPECT_NE(run.err.find(part), std::string::npos) << part << " not in: " << run.err;
  }
}

// --end-states: a file of end-state rows labels as the file of the trajectories generated from
// them (the same primitive, MinJerkTrajectory, with the same free axes), byte for byte; a bad row
// is named as an end-state row; a JSON file with --end-states is a usage error.
TEST_F(CheckRowsTest, EndStateFileGivesTheLabelsOfItsTrajectories) {
  Random rng(5);
  std::vector<Trajectory> trajectories;
  std::string ends;
  auto put = [&ends](const Vec3& v) { ends.append(reinterpret_cast<const char*>(v.data()), 24); };
  for (int i = 0; i < 3000; ++i) {
    VehicleState start;
    start.position = Vec3(rng.Uniform(-1.5, 1.5), rng.Uniform(-2.5, 2.5), rng.Uniform(-1, 1));
    start.velocity = Vec3(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    EndState end;
    end.position = Vec3(rng.Uniform(-2, 2), rng.Uniform(-3, 3), rng.Uniform(-1, 1));
    end.velocity = Vec3(rng.Uniform(-1, 1), rng.Uniform(-1, 1), 0);
    end.acceleration = Vec3(5, 5, 5);  // read, then left free
    end.free_acceleration.setConstant(true);
    const double duration = rng.Uniform(0.5, 2);
    trajectories.push_back(MinJerkTrajectory(start, end, duration));
    for (const Vec3* v : {&start.position, &start.velocity, &start.acceleration, &end.position,
                          &end.velocity, &end.acceleration}) {
      put(*v);
    }
    ends.append(reinterpret_cast<const char*>(&duration), 8);
  }
  const std::string rows_path = TempPath("t.npy"), ends_path = TempPath("ends.f64"),
                    expected_path = TempPath("expected.npy"), labels_path = TempPath("labels.npy");
  ASSERT_OK(WriteTrajectoriesNpy(rows_path, trajectories));
  std::ofstream(ends_path, std::ios::binary) << ends;
  std::vector<std::string> args = Args(rows_path);
  args.insert(args.end(), {"--ground-truth", "--chunk-rows", "700", "--output", expected_path});
  ProcessResult run = RunClient(args);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  args = Args(ends_path);
  args.insert(args.end(), {"--ground-truth", "--chunk-rows", "700", "--output", labels_path,
                           "--end-states", "--free-acceleration", "xyz"});
  run = RunClient(args);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const std::string expected = ReadFile(expected_path);
  EXPECT_GT(expected.size(), 3000u * 21);
  EXPECT_TRUE(ReadFile(labels_path) == expected) << "the labels differ";

  // Row 1500 (chunk 2, its row 100): a NaN end velocity.
  const double nan = std::nan("");
  std::memcpy(&ends[1500 * 152 + 13 * 8], &nan, 8);
  std::ofstream(ends_path, std::ios::binary | std::ios::trunc) << ends;
  args = Args(ends_path);
  args.insert(args.end(), {"--chunk-rows", "700", "--end-states"});
  run = RunClient(args);
  EXPECT_EQ(run.exit_code, 1);
  for (const char* part : {"chunk 2", "end_states row 100.end_velocity.y (column 13) is NaN"}) {
    EXPECT_NE(run.err.find(part), std::string::npos) << part << " not in: " << run.err;
  }
  const std::string json_path = TempPath("t.json");
  WriteJsonTrajectories(json_path, trajectories);
  args = Args(json_path);
  args.push_back("--end-states");
  run = RunClient(args);
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("--end-states is for binary files"), std::string::npos) << run.err;
  args = Args(ends_path);
  args.insert(args.end(), {"--end-states", "--free-velocity", "w"});
  run = RunClient(args);
  EXPECT_NE(run.exit_code, 0);
  EXPECT_NE(run.err.find("axes are letters of xyz"), std::string::npos) << run.err;
}

// Two servers, as a comma list and as an ipv4: URI (a stream each carrying the setup once, chunks
// dealt out in turn), one as a dns: name: the labels file byte for byte the one server's, each
// server sent the setup once; an error names the file chunk, its rows and the server.
TEST_F(CheckRowsTest, TwoServersGiveOneServersLabels) {
  testing::ServerProcess second(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(second.address().empty());
  std::vector<Trajectory> trajectories = RoomTrajectories(5000);
  const std::string npy = TempPath("t.npy"), one = TempPath("one.npy"), two = TempPath("two.npy");
  ASSERT_OK(WriteTrajectoriesNpy(npy, trajectories));
  std::vector<std::string> args = Args(npy);
  args.insert(args.end(), {"--ground-truth", "--chunk-rows", "600", "--output", one});
  ProcessResult run = RunClient(args);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  args = Args(npy);
  args[2] = server_.address() + "," + second.address();
  args.insert(args.end(), {"--ground-truth", "--chunk-rows", "600", "--output", two});
  run = RunClient(args);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const std::string a = ReadFile(one), b = ReadFile(two);
  EXPECT_GT(a.size(), 5000u * 21);
  EXPECT_TRUE(a == b) << "the labels differ";
  // A URI naming both (as a DNS name with two records would): a stream to each.
  const std::string uri = "ipv4:" + server_.address() + "," + second.address();
  const std::string three = TempPath("three.npy");
  args = Args(npy);
  args[2] = uri;
  args.insert(args.end(), {"--ground-truth", "--chunk-rows", "300", "--output", three});
  run = RunClient(args);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_TRUE(ReadFile(three) == a) << "the labels differ (ipv4: URI)";
  // Each server got one LabelStream per job, and no Label call: the setup went once to each.
  for (const std::string& address : {server_.address(), second.address()}) {
    auto stub = v1::Planner::NewStub(
        grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
    grpc::ClientContext context;
    context.set_deadline(testing::In(std::chrono::seconds(10)));
    v1::ServerStats stats;
    ASSERT_TRUE(stub->GetStats(&context, v1::GetStatsRequest(), &stats).ok());
    const auto& calls = stats.calls_by_method_and_code();
    EXPECT_EQ(calls.count("Label/OK"), 0u) << address;
    ASSERT_EQ(calls.count("LabelStream/OK"), 1u) << address;
    EXPECT_EQ(calls.at("LabelStream/OK"), address == server_.address() ? 3u : 2u) << address;
  }
  // A dns: name (localhost: one address here): a stream to it, the same labels.
  const std::string port = server_.address().substr(server_.address().rfind(':') + 1);
  const std::string four = TempPath("four.npy");
  args = Args(npy);
  args[2] = "dns:///localhost:" + port;
  args.insert(args.end(), {"--ground-truth", "--chunk-rows", "700", "--output", four});
  run = RunClient(args);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_TRUE(ReadFile(four) == a) << "the labels differ (dns:)";

  // Row 2000 is in file chunk 3 (rows 1800-2399): the second server's chunk 1, its row 200.
  trajectories[2000].duration = 100;
  ASSERT_OK(WriteTrajectoriesNpy(npy, trajectories));
  args = Args(npy);
  args[2] = server_.address() + "," + second.address();
  args.insert(args.end(), {"--chunk-rows", "600"});
  run = RunClient(args);
  EXPECT_EQ(run.exit_code, 1);
  for (const std::string& part :
       {"chunk 3 (file rows from 1800, " + second.address() + "'s chunk 1",
        std::string("row 200"), std::string("duration")}) {
    EXPECT_NE(run.err.find(part), std::string::npos) << part << " not in: " << run.err;
  }
  // The URI: the file's chunk 6 of 300-row chunks (rows 1800-2099), the first server's chunk 3,
  // its row 200.
  args = Args(npy);
  args[2] = uri;
  args.insert(args.end(), {"--chunk-rows", "300"});
  run = RunClient(args);
  EXPECT_EQ(run.exit_code, 1);
  for (const std::string& part : {"chunk 6 (file rows from 1800, ipv4:" + server_.address() +
                                      "'s chunk 3",
                                  std::string("row 200"), std::string("duration")}) {
    EXPECT_NE(run.err.find(part), std::string::npos) << part << " not in: " << run.err;
  }
}

// loadtest --rpc label sends the candidates --rpc check sends (same seed, same requests), as
// trajectory rows or as end states the server generates from: the same label counts, and a
// `label` object in the report; --verify re-checks the FREE labels of either.
TEST_F(CheckRowsTest, LoadtestLabelCountsEqualCheckCounts) {
  struct Run {
    const char* rpc;
    const char* rows;
    bool verify;
  };
  const Run runs[4] = {{"check", "trajectories", false},
                       {"label", "trajectories", false},
                       {"label", "end-states", false},
                       {"label", "end-states", true}};
  json reports[4];
  for (int k = 0; k < 4; ++k) {
    const std::string path = TempPath("loadtest-" + std::to_string(k) + ".json");
    std::vector<std::string> args = {
        "loadtest", "--target", server_.address(), "--scenario", "random-sphere", "--rpc",
        runs[k].rpc, "--label-rows", runs[k].rows, "--requests", "4",
        "--trajectories-per-call", "500", "--concurrency", "2", "--quiet", "--report-json", path};
    if (runs[k].verify) args.push_back("--verify");
    const ProcessResult run = RunClient(args);
    ASSERT_EQ(run.exit_code, 0) << run.err;
    reports[k] = json::parse(ReadFile(path));
  }
  const json& check = reports[0]["check"];
  for (int k = 1; k < 4; ++k) {
    const json& label = reports[k]["label"];
    ASSERT_TRUE(label.is_object()) << reports[k].dump();
    EXPECT_EQ(label["trajectories"], 2000);
    EXPECT_EQ(label["rows"], runs[k].rows);
    EXPECT_GT(label["trajectories_per_second"].get<double>(), 0);
    for (const char* key : {"trajectories", "free", "collides", "undecided", "infeasible"}) {
      EXPECT_EQ(label[key], check[key]) << key << " with --label-rows " << runs[k].rows;
    }
    EXPECT_GT(label["free"].get<int>(), 0);
    EXPECT_GT(label["collides"].get<int>(), 0);
    EXPECT_TRUE(label.contains("server_decode_us"));
  }
  const json& verification = reports[3]["verification"];
  EXPECT_EQ(verification["enabled"], true) << reports[3].dump();
  EXPECT_GT(verification["checked"].get<int>(), 0) << reports[3].dump();
  EXPECT_EQ(verification["failed_answers"], 0) << reports[3].dump();
}

}  // namespace
}  // namespace rapidplan
