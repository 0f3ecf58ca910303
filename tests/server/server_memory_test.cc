// End to end, the real rapidplan-server on loopback under a 1 GiB address-space limit
// (RLIMIT_AS): requests whose parsed form would be many times their bytes (tens of millions of
// empty sub-messages or unknown fields, as large as --max-message-bytes allows; unary calls and
// stream messages), a 61 MB Label of rows, a PlanBatch of large PNG16 depth images, and the
// per-server budget. Each is refused (RESOURCE_EXHAUSTED naming its limit; INVALID_ARGUMENT for
// the two whose handlers refuse them once parsed), the server stays up and plans a normal request
// afterwards, and its peak RSS (VmHWM, reset before each probe) grows by at most
// kBytesPerRequestByte times the request's size, plus the walk's bound when it is parsed
// (docs/server.md, "Memory"). Also the walk's bound against what malloc hands out for the parse.
// No timing assertions.
#include <fcntl.h>
#include <malloc.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "rapidplan/v1/planner.grpc.pb.h"
#include "server/parse_cost.h"
#include "server/stats.h"
#include "tests/support/hostile_requests.h"
#include "tests/support/process.h"
#include "tests/support/server_calls.h"
#include "tests/support/server_process.h"

namespace rapidplan {
namespace {

using namespace std::chrono_literals;
using testing::Connection;
using testing::ServerProcess;

constexpr uint64_t kAddressSpace = uint64_t{1} << 30;
constexpr uint64_t kMaxMessage = uint64_t{64} << 20;  // the server's --max-message-bytes default
// What the server's peak RSS may grow by, per byte of a request, besides its parsed form (none
// when it is refused before parsing): gRPC's copy of the message and its HTTP/2 frames
// (docs/server.md, "Memory").
constexpr uint64_t kBytesPerRequestByte = 2;

// ---------- the wire format, by hand (the probes would not fit in this process parsed) ----------

void Varint(uint64_t v, std::string* out) {
  while (v >= 0x80) {
    out->push_back(static_cast<char>(v | 0x80));
    v >>= 7;
  }
  out->push_back(static_cast<char>(v));
}

// Field `number` holding `payload` (length-delimited).
std::string Field(int number, const std::string& payload) {
  std::string out;
  Varint(static_cast<uint64_t>(number) << 3 | 2, &out);
  Varint(payload.size(), &out);
  return out + payload;
}

// `count` empty sub-messages in repeated field 1: two bytes each.
std::string EmptyElements(uint64_t count) {
  std::string out;
  out.reserve(2 * count);
  for (uint64_t i = 0; i < count; ++i) out.append("\x0a\x00", 2);
  return out;
}

// ---------- the server's memory ----------

uint64_t StatusKiB(pid_t pid, const std::string& key) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(status, line);) {
    if (line.rfind(key + ":", 0) == 0) return std::stoull(line.substr(key.size() + 1));
  }
  return 0;
}

// Resets VmHWM to the current RSS (proc(5), clear_refs "5").
void ResetPeak(pid_t pid) {
  std::ofstream("/proc/" + std::to_string(pid) + "/clear_refs") << "5";
}

bool Alive(pid_t pid) {
  int status = 0;
  return waitpid(pid, &status, WNOHANG) == 0;
}

using testing::RawCall;

// One message on a bidirectional stream, then half-close: the stream's status.
grpc::Status RawStream(grpc::GenericStub* stub, const std::string& method, const std::string& bytes) {
  grpc::ClientContext context;
  context.set_deadline(testing::In(120s));
  grpc::CompletionQueue cq;
  auto call = stub->PrepareCall(&context, method, &cq);
  void* tag;
  bool ok;
  auto step = [&](int t) { EXPECT_TRUE(cq.Next(&tag, &ok) && tag == reinterpret_cast<void*>(t)); };
  call->StartCall(reinterpret_cast<void*>(1));
  step(1);
  grpc::Slice slice(bytes);
  grpc::ByteBuffer message(&slice, 1);
  call->Write(message, reinterpret_cast<void*>(2));
  step(2);
  call->WritesDone(reinterpret_cast<void*>(3));
  step(3);
  grpc::Status status;
  call->Finish(&status, reinterpret_cast<void*>(4));
  step(4);
  return status;
}

struct Probe {
  std::string name, method, bytes, limit;  // limit: what the refusal must name
  grpc::StatusCode code = grpc::StatusCode::RESOURCE_EXHAUSTED;
  // The request type when the request is parsed (its handler refuses it): its parse bound is
  // allowed on top.
  const google::protobuf::Descriptor* parsed = nullptr;
  bool stream = false;  // sent as the one message of a bidirectional stream
};

class MemoryProbes : public ::testing::Test {
 protected:
  // Sends `probe` and checks the refusal, that the server lives and plans afterwards, and its
  // peak RSS growth.
  void Run(const Probe& probe) {
    SCOPED_TRACE(probe.name);
    ASSERT_LE(probe.bytes.size(), kMaxMessage);
    const pid_t pid = server_->pid();
    ResetPeak(pid);
    const uint64_t before_kib = StatusKiB(pid, "VmRSS");
    Connection c(*server_);
    grpc::GenericStub generic(c.channel);
    const grpc::Status s = probe.stream ? RawStream(&generic, probe.method, probe.bytes)
                                        : RawCall(&generic, probe.method, probe.bytes);
    const uint64_t peak_kib = StatusKiB(pid, "VmHWM");
    ASSERT_TRUE(Alive(pid)) << "the server died on " << probe.name << " (" << s.error_code()
                            << " " << s.error_message() << ")";
    EXPECT_EQ(s.error_code(), probe.code) << s.error_message();
    EXPECT_NE(s.error_message().find(probe.limit), std::string::npos) << s.error_message();
    const uint64_t growth = (peak_kib - std::min(peak_kib, before_kib)) << 10;
    std::printf("%s: %zu bytes, peak RSS %.1f MiB (+%.1f MiB, %.2f x the request): %s\n",
                probe.name.c_str(), probe.bytes.size(), peak_kib / 1024.0, growth / 1048576.0,
                static_cast<double>(growth) / probe.bytes.size(), s.error_message().c_str());
    uint64_t parse_bound = 0;
    if (probe.parsed != nullptr) {
      std::string error;
      EXPECT_TRUE(ParseCostModel({probe.parsed}).Estimate(probe.parsed, probe.bytes, &parse_bound, &error));
    }
    EXPECT_LE(growth, kBytesPerRequestByte * probe.bytes.size() + parse_bound)
        << "peak RSS grew " << growth << ", the parse bound is " << parse_bound;
    {  // counted in the statistics under the refusal's code (a unary call's before any handler ran)
      const std::string method = probe.method.substr(probe.method.rfind('/') + 1);
      EXPECT_TRUE(testing::Eventually([&] {
        return testing::CallCount(testing::GetStats(c.stub.get()),
                                  method + "/" + StatusCodeName(probe.code)) == 1u;
      })) << method << "/" << StatusCodeName(probe.code);
    }
    // Still serving: a normal Plan.
    v1::PlanResponse reply;
    const grpc::Status plan = testing::CallPlan(c.stub.get(), testing::ScenarioRequest(1), &reply);
    EXPECT_TRUE(plan.ok()) << plan.error_code() << " " << plan.error_message();
  }

  void SetUp() override {
    server_ = std::make_unique<ServerProcess>(RAPIDPLAN_SERVER_BINARY,
                                              std::vector<std::string>{"--threads", "2"},
                                              std::vector<std::string>{}, "", kAddressSpace);
    ASSERT_FALSE(server_->address().empty()) << "the server did not start under RLIMIT_AS 1 GiB";
  }

  std::unique_ptr<ServerProcess> server_;
};

TEST_F(MemoryProbes, CheckOfThirtyMillionEmptyMeshVertices) {
  const std::string mesh = EmptyElements(30000000);
  const std::string bytes = Field(4, Field(1, Field(7, mesh)));  // convex.obstacles[0].mesh
  Run({"Check, 3e7 empty vertices", "/rapidplan.v1.Planner/Check", bytes,
       "--max-call-memory-bytes"});
}

TEST_F(MemoryProbes, PlanOfEmptyObstaclesUpToTheMessageLimit) {
  const uint64_t count = (kMaxMessage - 16) / 2;
  Run({"Plan, " + std::to_string(count) + " empty obstacles", "/rapidplan.v1.Planner/Plan",
       Field(5, EmptyElements(count)), "--max-call-memory-bytes"});
}

TEST_F(MemoryProbes, PlanStreamFrameOfEmptyObstacles) {
  const uint64_t count = (kMaxMessage - 16) / 2;
  Probe probe{"PlanStream, a frame of " + std::to_string(count) + " empty obstacles",
              "/rapidplan.v1.Planner/PlanStream", Field(5, EmptyElements(count)),
              "message 0 of the stream"};
  probe.stream = true;
  Run(probe);
}

TEST_F(MemoryProbes, LabelStreamChunkOfEmptyObstacles) {
  Probe probe{"LabelStream, a chunk of 3e7 empty obstacles", "/rapidplan.v1.Planner/LabelStream",
              Field(1, Field(4, EmptyElements(30000000))), "--max-call-memory-bytes"};
  probe.stream = true;
  Run(probe);
}

TEST_F(MemoryProbes, PlanBatchOfEmptyProblems) {
  Run({"PlanBatch, 3e7 empty problems", "/rapidplan.v1.Planner/PlanBatch",
       EmptyElements(30000000), "--max-call-memory-bytes"});
}

TEST_F(MemoryProbes, LabelOfUnknownFields) {
  // Field 100, varint 0: three bytes each, kept by the parser as unknown fields.
  std::string bytes;
  bytes.reserve(kMaxMessage);
  while (bytes.size() + 3 <= kMaxMessage - 16) bytes.append("\xa0\x06\x00", 3);
  Run({"Label, 2.2e7 unknown fields", "/rapidplan.v1.Planner/Label", bytes,
       "--max-call-memory-bytes"});
}

TEST_F(MemoryProbes, LabelOfEmptyObstacles) {
  const std::string bytes = Field(1, Field(4, EmptyElements(30000000)));  // setup.convex
  Run({"Label, 3e7 empty obstacles", "/rapidplan.v1.Planner/Label", bytes,
       "--max-call-memory-bytes"});
}

TEST_F(MemoryProbes, LabelOfSixtyMegabytesOfRows) {
  // Well-formed and parsed (its bound is ~its size): the handler refuses it, counting its rows
  // before anything else (more than --max-check-items; it has no setup either).
  const std::string rows(152 * 400000, '\0');
  Run({"Label, 4e5 rows (61 MB)", "/rapidplan.v1.Planner/Label", Field(2, Field(1, rows)),
       "--max-check-items",
       grpc::StatusCode::INVALID_ARGUMENT, v1::LabelRequest::descriptor()});
}

TEST_F(MemoryProbes, PlanBatchOfLargePng16DepthProblems) {
  v1::PlanBatchRequest batch;
  const v1::PlanRequest problem = testing::Png2048DepthRequest(0);
  for (int i = 0; i < 1024; ++i) *batch.add_problems() = problem;
  Run({"PlanBatch, 1024 PNG16 2048x2048", "/rapidplan.v1.Planner/PlanBatch",
       batch.SerializeAsString(), "--max-batch-pixels", grpc::StatusCode::INVALID_ARGUMENT,
       v1::PlanBatchRequest::descriptor()});
}

// A refused request's bytes are freed with its refusal: 40 requests of 8 MB that the walk
// refuses (not a CheckRequest; over --max-call-memory-bytes) leave the server's RSS where it was,
// rather than 320 MB higher.
TEST(ServerMemoryBudget, RefusedRequestsLeaveNoMemoryBehind) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"}, {}, "", kAddressSpace);
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  grpc::GenericStub generic(c.channel);
  const std::string garbage(8000000, '\xff');                    // no valid tag
  const std::string heavy = Field(4, Field(1, Field(7, EmptyElements(4000000))));  // ~320 MB parsed
  ASSERT_EQ(RawCall(&generic, "/rapidplan.v1.Planner/Check", garbage).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  const uint64_t before_kib = StatusKiB(server.pid(), "VmRSS");
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(RawCall(&generic, "/rapidplan.v1.Planner/Check", garbage).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_EQ(RawCall(&generic, "/rapidplan.v1.Planner/Check", heavy).error_code(),
              grpc::StatusCode::RESOURCE_EXHAUSTED);
  }
  const uint64_t after_kib = StatusKiB(server.pid(), "VmRSS");
  std::printf("[ rss ] before %.1f MiB, after 40 refused 8 MB requests %.1f MiB\n",
              before_kib / 1024.0, after_kib / 1024.0);
  EXPECT_LT(after_kib, before_kib + 64 * 1024) << "refused requests' bytes were kept";
}

// The per-server budget: a call whose request would take the calls in flight over it is refused.
TEST(ServerMemoryBudget, ACallOverTheServersBudgetIsRefusedWhileAnotherHoldsIt) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY,
                       {"--threads", "1", "--max-call-memory-bytes", "40000000",
                        "--max-server-memory-bytes", "50000000"},
                       {}, "", kAddressSpace);
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  // Holds the only planning slot for a few seconds.
  v1::PlanRequest slow = testing::TimedRequest(1, 3000);
  std::thread holder([&] {
    v1::PlanResponse reply;
    testing::CallPlan(c.stub.get(), slow, &reply, 30s);
  });
  ASSERT_TRUE(testing::Eventually([&] { return testing::GetStats(c.stub.get()).running_calls() == 1; }));
  // A request that needs ~25 MB parsed (a 25 MB unknown field) waits for the slot, holding it.
  const std::string padded =
      testing::ScenarioRequest(2).SerializeAsString() + Field(1000, std::string(25000000, 'x'));
  std::thread waiter([&] {
    grpc::GenericStub generic(c.channel);
    RawCall(&generic, "/rapidplan.v1.Planner/Plan", padded);
  });
  ASSERT_TRUE(testing::Eventually([&] { return testing::GetStats(c.stub.get()).queued_calls() == 1; }));
  grpc::GenericStub generic(c.channel);
  const grpc::Status s = RawCall(&generic, "/rapidplan.v1.Planner/Plan", padded);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  EXPECT_NE(s.error_message().find("--max-server-memory-bytes 50000000"), std::string::npos)
      << s.error_message();
  holder.join();
  waiter.join();
  // Both gone: the budget is whole again.
  EXPECT_TRUE(RawCall(&generic, "/rapidplan.v1.Planner/Plan", padded).ok());
}

TEST(ServerMemoryBudget, APerCallBudgetOverThePerServerOneIsAUsageError) {
  const auto [code, output] = testing::RunServerToExit(
      RAPIDPLAN_SERVER_BINARY, "--max-call-memory-bytes 300000000 --max-server-memory-bytes 200000000");
  EXPECT_EQ(code, 2) << output;
  EXPECT_NE(output.find("--max-call-memory-bytes 300000000 is over --max-server-memory-bytes "
                        "200000000"),
            std::string::npos)
      << output;
}

// The cost model's bound holds for what protobuf allocates: on an Arena, for the shapes above
// scaled down and for ordinary requests.
TEST(ParseCostModel, BoundsWhatTheArenaAllocates) {
  const std::vector<const google::protobuf::Descriptor*> roots = {
      v1::PlanRequest::descriptor(), v1::CheckRequest::descriptor(), v1::LabelRequest::descriptor(),
      v1::PlanBatchRequest::descriptor()};
  const ParseCostModel model(roots);
  struct Case {
    const char* name;
    const google::protobuf::Message* prototype;
    std::string bytes;
  };
  std::string unknown;
  for (int i = 0; i < 100000; ++i) unknown.append("\xa0\x06\x00", 3);
  v1::PlanBatchRequest batch;
  for (int i = 0; i < 50; ++i) *batch.add_problems() = testing::ScenarioRequest(i);
  // Mesh indices: packed varints of one byte (the repeated array grows from 4 to 10^6 entries),
  // and 64 meshes of 20000 such each.
  const std::string indices(1000000, '\x07');
  std::string meshes;
  for (int i = 0; i < 64; ++i) meshes += Field(1, Field(7, Field(2, std::string(20000, '\x05'))));
  // 100000 meshes of one index each: every one its own minimum array (24 bytes for 3 on the wire).
  std::string one_index_meshes;
  for (int i = 0; i < 100000; ++i) one_index_meshes += Field(1, Field(7, Field(2, std::string("\x05", 1))));
  // 200000 vertices with x set.
  std::string vertices;
  for (int i = 0; i < 200000; ++i) vertices += Field(1, std::string("\x09\0\0\0\0\0\0\xf0\x3f", 9));
  const std::vector<Case> cases = {
      {"60 MB of rows", &v1::LabelRequest::default_instance(),
       Field(2, Field(1, std::string(60000000, '\x01')))},
      {"mesh indices", &v1::CheckRequest::default_instance(),
       Field(4, Field(1, Field(7, Field(2, indices))))},
      {"64 meshes of indices", &v1::CheckRequest::default_instance(), Field(4, meshes)},
      {"meshes of one index", &v1::CheckRequest::default_instance(), Field(4, one_index_meshes)},
      {"vertices", &v1::CheckRequest::default_instance(), Field(4, Field(1, Field(7, vertices)))},
      {"empty vertices", &v1::CheckRequest::default_instance(),
       Field(4, Field(1, Field(7, EmptyElements(100000))))},
      {"empty obstacles", &v1::PlanRequest::default_instance(), Field(5, EmptyElements(100000))},
      {"unknown fields", &v1::LabelRequest::default_instance(), unknown},
      {"scenario", &v1::PlanRequest::default_instance(), testing::ScenarioRequest(3).SerializeAsString()},
      {"batch", &v1::PlanBatchRequest::default_instance(), batch.SerializeAsString()},
      {"png depth", &v1::PlanRequest::default_instance(),
       testing::Png2048DepthRequest(0).SerializeAsString()},
  };
  for (const Case& c : cases) {
    uint64_t bound = 0;
    std::string error;
    ASSERT_TRUE(model.Estimate(c.prototype->GetDescriptor(), c.bytes, &bound, &error))
        << c.name << ": " << error;
    // Everything parsing allocates, arena blocks and heap parts (strings' data, unknown fields)
    // alike, as malloc counts it.
    const struct mallinfo2 before = mallinfo2();
    google::protobuf::ArenaOptions options;  // as the server's
    options.max_block_size = ParseCostModel::kArenaMaxBlockBytes;
    auto arena = std::make_unique<google::protobuf::Arena>(options);
    google::protobuf::Message* message = c.prototype->New(arena.get());
    ASSERT_TRUE(message->ParseFromString(c.bytes)) << c.name;
    const struct mallinfo2 after = mallinfo2();
    const uint64_t used = (after.uordblks + after.hblkhd) - (before.uordblks + before.hblkhd);
    std::printf("%s: %zu bytes, bound %llu, allocated %llu (%.1f x the bytes)\n", c.name,
                c.bytes.size(), static_cast<unsigned long long>(bound),
                static_cast<unsigned long long>(used), static_cast<double>(used) / c.bytes.size());
    EXPECT_GE(bound, used) << c.name;
  }
  // Not well-formed: refused by the walk too.
  uint64_t bound = 0;
  std::string error;
  EXPECT_FALSE(model.Estimate(v1::PlanRequest::descriptor(), std::string("\x2a\x05\x0a\x00", 4),
                              &bound, &error));
  EXPECT_NE(error.find("truncated"), std::string::npos) << error;
}

// The soak's hostile mix (tests/server/soak_hostile.cc: PNG16 images with 64 MiB of zeros after
// their rows, PlanBatch calls asking for 1024 x 10000 samples, PlanStream sessions that never
// send, floods of 1100 idle connections) against the server under RLIMIT_AS 1 GiB, while a
// normal client plans: every hostile probe gets its refusal, every normal call is answered OK or
// RESOURCE_EXHAUSTED, and the server is still up and planning at the end.
TEST(HostileMix, TheServerUnderOneGiBRefusesItAndKeepsPlanning) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY,
                       {"--threads", "2", "--stream-idle-timeout-ms", "2000"}, {}, "",
                       kAddressSpace);
  ASSERT_FALSE(server.address().empty()) << "the server did not start under RLIMIT_AS 1 GiB";
  testing::ProcessResult hostile;
  std::atomic<bool> hostile_done{false};
  std::thread mix([&] {
    testing::RunOptions options;
    options.timeout = std::chrono::seconds(120);
    hostile = testing::RunProcess(
        {RAPIDPLAN_HOSTILE_BINARY, "--target", server.address(), "--seconds", "15"}, options);
    hostile_done = true;
  });
  Connection c(server);
  int ok = 0, exhausted = 0, other = 0;
  std::string first_other;
  while (!hostile_done) {
    v1::PlanResponse reply;
    const grpc::Status status =
        testing::CallPlan(c.stub.get(), testing::ScenarioRequest(ok + exhausted + other + 1), &reply);
    if (status.ok()) {
      ++ok;
    } else if (status.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) {
      ++exhausted;
    } else if (other++ == 0) {
      first_other = std::to_string(status.error_code()) + " " + status.error_message();
    }
    std::this_thread::sleep_for(20ms);
  }
  mix.join();
  std::printf("[ mix ] normal Plans: %d OK, %d RESOURCE_EXHAUSTED, %d other; hostile: %s",
              ok, exhausted, other, hostile.out.c_str());
  EXPECT_EQ(hostile.exit_code, 0) << hostile.output();
  EXPECT_EQ(other, 0) << first_other;
  EXPECT_GT(ok, 0);
  ASSERT_TRUE(Alive(server.pid()));
  v1::PlanResponse reply;
  EXPECT_OK(testing::CallPlan(c.stub.get(), testing::ScenarioRequest(1), &reply));
  std::printf("[ mix ] peak RSS %.1f MiB\n", StatusKiB(server.pid(), "VmHWM") / 1024.0);
}

}  // namespace
}  // namespace rapidplan
