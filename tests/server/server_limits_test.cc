// End to end, the real rapidplan-server on loopback: what one unauthenticated client can make the
// server spend, and that each bound holds: PNG depth images with compressed data after their rows,
// idle PlanStream sessions, reply size and batch sample points, per-call counts (mesh vertices,
// batch pixels and obstacles), the server-side call time, /metrics under slow clients, descriptor
// floods, and the smaller rules (deadline statistics, listen addresses). No timing assertions:
// runs are bounded and outcomes asserted.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>
#include <png.h>
#include <zlib.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "kernels/planner.h"
#include "kernels/random.h"
#include "scenes/depth_io.h"
#include "scenes/scenarios.h"
#include "server/png_guard.h"
#include "server/planner_service.h"
#include "server/stats.h"
#include "tests/support/server_calls.h"
#include "tests/support/hostile_requests.h"
#include "tests/support/png_bytes.h"
#include "tests/support/server_process.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

using namespace std::chrono_literals;
using testing::CallCount;
using testing::Eventually;
using testing::GetStats;
using testing::AppendChunk;
using testing::BatchOf;
using testing::Bipyramid32;
using testing::CallBatch;
using testing::Gray16Png;
using testing::PngDepthRequest;
using testing::Connection;
using testing::ServerProcess;

// ---------- PNG depth images ----------

TEST(PngLimits, CompressedDataAfterTheLastRowIsRefusedWithoutInflatingIt) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  v1::PlanResponse response;
  const grpc::Status plain = testing::CallPlan(c.stub.get(), PngDepthRequest(0), &response);
  ASSERT_OK(plain);
  // 32 MiB of zeros after the rows: ~33 kB of stream, within what a 160 x 120 image may need, so
  // only inflating tells; the server stops at the last row. 256 MiB of them (~250 kB): refused from
  // the chunk list before any inflation.
  for (const uint64_t extra : {uint64_t{32} << 20, uint64_t{256} << 20}) {
    const v1::PlanRequest bloated = PngDepthRequest(extra);
    ASSERT_LT(bloated.depth().image().data().size(), 2u << 20);
    const grpc::Status refused = testing::CallPlan(c.stub.get(), bloated, &response, 5000ms);
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << refused.error_message();
    EXPECT_NE(refused.error_message().find("depth.image.data: PNG has "), std::string::npos)
        << refused.error_message();
    EXPECT_NE(refused.error_message().find(extra < (uint64_t{256} << 20)
                                               ? "bytes of compressed data after the image's last row"
                                               : "bytes of compressed image data; a 160 x 120 16-bit "
                                                 "image needs at most"),
              std::string::npos)
        << refused.error_message();
  }
  EXPECT_OK(testing::CallPlan(c.stub.get(), PngDepthRequest(0), &response));
}

TEST(PngLimits, ImageDataFarBeyondTheImageIsRefusedFromTheChunkList) {
  // 2 x 2 pixels need 10 bytes of rows; 64 kB of IDAT cannot be an encoding of them.
  std::string png = Gray16Png(2, 2, {1, 2, 3, 4}, 0);
  const std::string iend = png.substr(png.size() - 12);
  png.resize(png.size() - 12);
  AppendChunk("IDAT", std::string(65536, 'x'), &png);
  png += iend;
  const Status s = CheckPngDecodeCost(png, "depth.image.data");
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("bytes of compressed image data; a 2 x 2 16-bit image needs at most"),
            std::string::npos)
      << s.message();
  EXPECT_OK(CheckPngDecodeCost(Gray16Png(2, 2, {1, 2, 3, 4}, 0), "x"));
}

// Interlaced files written by libpng pass the guard and decode (the Adam7 row sizes are right:
// a size too small would refuse them as data after the last row).
TEST(PngLimits, InterlacedPngsPassTheGuard) {
  for (const auto& [width, height] : {std::pair{1, 1}, std::pair{3, 5}, std::pair{161, 7},
                                      std::pair{64, 48}, std::pair{9, 17}}) {
    std::vector<png_byte> pixels(2 * static_cast<size_t>(width) * height);
    for (size_t i = 0; i < pixels.size(); ++i) pixels[i] = static_cast<png_byte>(i * 7 + 3);
    const std::string bytes = testing::GrayPngBytes(width, height, 16, true, pixels);
    const Status guard = CheckPngDecodeCost(bytes, "x");
    EXPECT_TRUE(guard.ok()) << width << " x " << height << ": " << guard.message();
    DepthPixels16 decoded;
    EXPECT_OK(DecodeDepthPng(bytes, "x", width, height, &decoded));
  }
}

TEST(PngLimits, RawSizeCountsEveryAdam7Pass) {
  // 8 x 8: passes of 1x1, 1x1, 2x1, 2x2, 4x2, 4x4, 8x4 pixels.
  const uint64_t rows8 = 1 * 3 + 1 * 3 + 1 * 5 + 2 * 5 + 2 * 9 + 4 * 9 + 4 * 17;
  EXPECT_EQ(PngGray16RawBytes(8, 8, true), rows8);
  EXPECT_EQ(PngGray16RawBytes(8, 8, false), 8u * 17);
  // 1 x 1: only the first pass.
  EXPECT_EQ(PngGray16RawBytes(1, 1, true), 3u);
}

// ---------- PlanStream sessions ----------

// --threads 1 and one stream that never sends a frame: it used to hold the only slot for its life,
// locking every other call out. It holds none now, and the idle timeout ends it.
TEST(StreamLimits, AnIdleSessionHoldsNoSlotAndEnds) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY,
                       {"--threads", "1", "--stream-idle-timeout-ms", "300"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  grpc::ClientContext context;
  context.set_deadline(testing::In(60s));
  auto stream = c.stub->PlanStream(&context);
  v1::PlanResponse response;
  const grpc::Status plan =
      testing::CallPlan(c.stub.get(), testing::ScenarioRequest(1), &response, 20000ms);
  EXPECT_OK(plan);
  // The client sees its stream cancelled; the server counts the reason.
  EXPECT_FALSE(stream->Finish().ok());
  EXPECT_TRUE(Eventually(
      [&] { return CallCount(GetStats(c.stub.get()), "PlanStream/DEADLINE_EXCEEDED") == 1; }));
}

// Between frames a session gives its slot back: a Plan on a --threads 1 server is served while a
// session that has had its answer stays open (the default 10 s idle timeout is far off).
TEST(StreamLimits, ASessionBetweenFramesHoldsNoSlot) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  grpc::ClientContext context;
  context.set_deadline(testing::In(60s));
  auto stream = c.stub->PlanStream(&context);
  v1::PlanRequest frame = testing::ScenarioRequest(1);
  frame.set_frame_id(1);
  ASSERT_TRUE(stream->Write(frame));
  v1::PlanResponse reply;
  ASSERT_TRUE(stream->Read(&reply));
  v1::PlanResponse response;
  const grpc::Status plan =
      testing::CallPlan(c.stub.get(), testing::ScenarioRequest(2), &response, 5000ms);
  EXPECT_OK(plan);
  // The session still works.
  frame.set_frame_id(2);
  ASSERT_TRUE(stream->Write(frame));
  ASSERT_TRUE(stream->Read(&reply));
  EXPECT_EQ(reply.frame_id(), 2u);
  stream->WritesDone();
  EXPECT_OK(stream->Finish());
}

// A session whose frames keep coming is not idle, however long its frames take to plan: the idle
// time counts from the last frame or reply.
TEST(StreamLimits, ABusySessionIsNotIdle) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY,
                       {"--threads", "1", "--stream-idle-timeout-ms", "1000"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  grpc::ClientContext context;
  context.set_deadline(testing::In(60s));
  auto stream = c.stub->PlanStream(&context);
  // Each frame plans for 1500 ms, longer than the idle timeout; the next is sent after its reply.
  int replies = 0;
  for (int k = 1; k <= 3; ++k) {
    v1::PlanRequest frame = testing::TimedRequest(k, 1500);
    frame.set_frame_id(k);
    ASSERT_TRUE(stream->Write(frame));
    v1::PlanResponse response;
    if (!stream->Read(&response)) break;
    ++replies;
  }
  EXPECT_EQ(replies, 3);
  stream->WritesDone();
  EXPECT_OK(stream->Finish());
}

// ---------- reply size ----------

// The probe: 1024 problems x 10000 samples (~350 kB) asked for a ~300 MB reply.
TEST(ReplyLimits, ABatchAskingForTooManySamplesIsRefusedBeforePlanning) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(server.address().empty());
  grpc::ChannelArguments arguments;
  arguments.SetMaxReceiveMessageSize(-1);
  auto stub = v1::Planner::NewStub(
      grpc::CreateCustomChannel(server.address(), grpc::InsecureChannelCredentials(), arguments));
  Connection c(server);
  v1::PlanBatchResponse response;
  const grpc::Status refused = CallBatch(stub.get(), BatchOf(1024, 10000), &response);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << refused.error_message();
  EXPECT_EQ(refused.error_message(),
            "problems: the batch asks for 10240000 sample points in all; the limit is 1000000 "
            "(--max-batch-sample-points)");
  EXPECT_EQ(GetStats(c.stub.get()).candidates_evaluated(), 0u);
  // 100 x 10000 is within it, and the reply is within its estimate.
  const grpc::Status ok = CallBatch(stub.get(), BatchOf(100, 10000), &response);
  ASSERT_OK(ok);
  uint64_t bound = 0;
  for (int i = 0; i < 100; ++i) bound += PlanReplyBytesBound(10000) + 8;
  EXPECT_LE(response.ByteSizeLong(), bound);
}

TEST(ReplyLimits, RepliesOverMaxReplyBytesAreRefusedBeforeAnyWork) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--max-reply-bytes", "100000"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  {
    grpc::ClientContext context;
    v1::ServerInfo info;
    ASSERT_OK(c.stub->GetServerInfo(&context, {}, &info));
    EXPECT_EQ(info.limits().max_reply_bytes(), 100000u);
    EXPECT_EQ(info.limits().max_call_ms(), 120000u);
    EXPECT_EQ(info.limits().max_batch_sample_points(), 1000000u);
    EXPECT_EQ(info.limits().max_batch_pixels(), 1u << 24);
    EXPECT_EQ(info.limits().max_batch_obstacles(), 1u << 18);
    EXPECT_EQ(info.limits().stream_idle_timeout_ms(), 10000u);
    EXPECT_EQ(info.limits().max_call_memory_bytes(), uint64_t{256} << 20);
    EXPECT_EQ(info.limits().max_server_memory_bytes(), uint64_t{512} << 20);
    EXPECT_EQ(info.limits().max_connections(), 10000u);  // plaintext TCP: the capped listener
  }
  v1::PlanRequest request = testing::ScenarioRequest(3);
  request.set_sample_points(10000);
  v1::PlanResponse response;
  const grpc::Status refused = testing::CallPlan(c.stub.get(), request, &response);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(refused.error_message(),
            "the reply could reach 324096 bytes (sample_points 10000); the limit is 100000 "
            "(--max-reply-bytes)");
  request.set_sample_points(1000);
  const grpc::Status ok = testing::CallPlan(c.stub.get(), request, &response);
  ASSERT_OK(ok);
  EXPECT_LE(response.ByteSizeLong(), PlanReplyBytesBound(1000));
  EXPECT_EQ(GetStats(c.stub.get()).candidates_evaluated(), 100u);  // the refused call planned none
}

// ---------- counts per call, before anything is built ----------

TEST(CountLimits, BatchPixelsAreCountedBeforeAnyImageIsDecoded) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  // Five 2048 x 2048 PNG16 problems of ~9 kB each would decode to 8 MiB of pixels each.
  v1::PlanRequest big = testing::Png2048DepthRequest(0);
  v1::DepthImage* image = big.mutable_depth()->mutable_image();
  ASSERT_LT(image->data().size(), 64u << 10);
  v1::PlanBatchRequest batch;
  for (int i = 0; i < 5; ++i) *batch.add_problems() = big;
  v1::PlanBatchResponse response;
  const grpc::Status refused = CallBatch(c.stub.get(), batch, &response);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(refused.error_message(),
            "problems: the batch decodes to 20971520 pixels; the limit is 16777216 "
            "(--max-batch-pixels)");
}

TEST(CountLimits, BatchObstaclesAreCountedBeforeAnyIsBuilt) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--max-batch-obstacles", "250"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  v1::PlanBatchResponse response;
  const grpc::Status refused = CallBatch(c.stub.get(), BatchOf(3, 0, "forest"), &response);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(refused.error_message(),
            "problems: the batch has 300 obstacles in all; the limit is 250 (--max-batch-obstacles)");
  EXPECT_OK(CallBatch(c.stub.get(), BatchOf(2, 0, "forest"), &response));
}

// A mesh's vertices are counted before any is converted: 3 x 10^6 of them per scene at most (3 per
// triangle of the 10^6-triangle limit). Empty vertices cost 2 bytes each on the wire.
TEST(CountLimits, MeshVerticesAreCountedBeforeAnyIsBuilt) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  Random rng(4);
  PlanProblem problem;
  ASSERT_TRUE(DrawScenarioProblem("stopping-prisms", rng, &problem));
  v1::PlanRequest plan;
  PlanProblemToProto(problem, &plan);
  v1::CheckRequest request;
  *request.mutable_gravity() = plan.gravity();
  *request.mutable_limits() = plan.limits();
  v1::Mesh* mesh = request.mutable_convex()->add_obstacles()->mutable_mesh();
  for (int i = 0; i < 3000001; ++i) mesh->add_vertices();
  for (int i = 0; i < 3; ++i) mesh->add_indices(static_cast<uint32_t>(i));
  request.set_skip_fast(true);
  request.set_ground_truth(true);
  *request.add_items()->mutable_explicit_() =
      TrajectoryToProto(DrawCandidate(problem.initial, problem.sampler, rng));
  grpc::ClientContext context;
  context.set_deadline(testing::In(60s));
  v1::CheckResponse response;
  const grpc::Status refused = c.stub->Check(&context, request, &response);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(refused.error_message(),
            "convex.obstacles[0].mesh.vertices: the scene's meshes have 3000001 vertices so far; "
            "the limit is 3000000");
}

// ---------- call time ----------

// `n` items through a stopping-prisms scene, each labelled by the ground truth (~0.1 ms or more
// each: far beyond any bound the tests set).
v1::CheckRequest LongCheck(int n) { return testing::DrawCheckRequest("stopping-prisms", 6, n, true); }

TEST(CallTime, MaxCallMsEndsCallsWithoutADeadline) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--max-call-ms", "300"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  {
    grpc::ClientContext context;  // no deadline
    v1::CheckResponse response;
    const grpc::Status status = c.stub->Check(&context, LongCheck(100000), &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
    EXPECT_NE(status.error_message().find("deadline (--max-call-ms 300) reached"), std::string::npos)
        << status.error_message();
  }
  {
    // A count-only plan of 10^8 candidates: minutes without the bound.
    v1::PlanRequest request = testing::ScenarioRequest(5);
    request.mutable_budget()->set_max_candidates(100000000);
    grpc::ClientContext context;
    v1::PlanResponse response;
    const grpc::Status status = c.stub->Plan(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
    EXPECT_NE(status.error_message().find("deadline (--max-call-ms 300) reached after"),
              std::string::npos)
        << status.error_message();
  }
  EXPECT_EQ(GetStats(c.stub.get()).running_calls(), 0u);
}

// 2000 polytopes of 64 planes take seconds to validate (0.5-8 ms each on the machines here,
// ~6.5 MB, so the call arrives long before its 1 s deadline; 400 of them could finish within it), which passes inside validation: it stops there and is
// counted as DEADLINE_EXCEEDED. Validated to the end before admission, the call used to be
// admitted past its deadline and counted as CANCELLED.
TEST(CallTime, ValidationStopsAtTheDeadline) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  v1::CheckRequest request = LongCheck(1);
  for (int i = 0; i < 2000; ++i) {
    *request.mutable_convex()->add_obstacles() = Bipyramid32(100 + 3 * (i % 100), 3 * (i / 100));
  }
  grpc::ClientContext context;
  context.set_deadline(testing::In(1000ms));
  v1::CheckResponse response;
  const grpc::Status status = c.stub->Check(&context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << status.error_message();
  ASSERT_TRUE(Eventually([&] {
    const v1::ServerStats s = GetStats(c.stub.get());
    return s.running_calls() == 0 && CallCount(s, "Check/DEADLINE_EXCEEDED") +
                                             CallCount(s, "Check/CANCELLED") == 1;
  }));
  const v1::ServerStats stats = GetStats(c.stub.get());
  EXPECT_EQ(CallCount(stats, "Check/DEADLINE_EXCEEDED"), 1u);
  EXPECT_EQ(CallCount(stats, "Check/CANCELLED"), 0u);
}

// The server's CPU time so far (user + system), from /proc.
double CpuSeconds(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::istringstream fields(stat.substr(stat.rfind(')') + 2));  // after "pid (comm) "
  std::string field;
  unsigned long long utime = 0, stime = 0;
  for (int i = 3; i <= 15 && fields >> field; ++i) {
    if (i == 14) utime = std::stoull(field);
    if (i == 15) stime = std::stoull(field);
  }
  return static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

// A depth Check of `items` copies of one long ground-truth item: a path from the focal point
// 1.5e-6 rad off the shadow wall x = 0 (near pixels on the left at 1 m, far ones at 8 m), which
// needs the whole default query budget (10^6 distance queries, ~0.7 s here).
v1::CheckRequest LongDepthCheck(int items) {
  const CameraIntrinsics in{64, 48, 40, 40, 31.5, 23.5};
  std::vector<float> metres(64 * 48, 8.0f);
  for (int row = 0; row < 48; ++row) {
    for (int col = 0; col < 32; ++col) metres[static_cast<size_t>(row) * 64 + col] = 1.0f;
  }
  auto image = std::make_shared<DepthImage>();
  EXPECT_OK(DepthImage::FromFloat32(in, metres.data(), metres.size(), DepthOptions(), image.get()));
  PlanProblem problem;
  problem.depth.emplace();
  problem.depth->image = image;
  problem.limits.radius = 0;
  v1::PlanRequest plan;
  PlanProblemToProto(problem, &plan);
  v1::CheckRequest request;
  request.set_state_frame(v1::FRAME_CAMERA);
  *request.mutable_gravity() = plan.gravity();
  *request.mutable_limits() = plan.limits();
  *request.mutable_depth() = plan.depth();
  request.set_skip_fast(true);
  request.set_ground_truth(true);
  Trajectory path;
  path.initial.velocity = Vec3(6 * 1.5e-6, 0, 6);
  path.duration = 1;
  for (int i = 0; i < items; ++i) {
    *request.add_items()->mutable_explicit_() = TrajectoryToProto(path);
    request.mutable_items(i)->mutable_explicit_()->set_frame(v1::FRAME_CAMERA);
  }
  return request;
}

// The depth ground truth polls the deadline inside an item, not only between items: a 50 ms
// deadline ends a call whose first item alone needs ~10^6 queries after a fraction of that item's
// work. Measured as the server's CPU time against the same item run to its end in the same test
// (a ratio, not a time): polled only between items, the stopped call still did the whole item.
TEST(CallTime, TheDepthGroundTruthStopsInsideAnItem) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(server.address().empty());
  Connection c(server);
  double whole_item_s = 0;
  {
    const double before = CpuSeconds(server.pid());
    grpc::ClientContext context;
    context.set_deadline(testing::In(60s));
    v1::CheckResponse response;
    ASSERT_OK(c.stub->Check(&context, LongDepthCheck(1), &response));
    ASSERT_EQ(response.results_size(), 1);
    EXPECT_EQ(response.results(0).ground_truth(), v1::LABEL_COLLIDES);
    EXPECT_TRUE(response.results(0).ground_truth_query_limit_reached());
    whole_item_s = CpuSeconds(server.pid()) - before;
  }
  const double before = CpuSeconds(server.pid());
  grpc::ClientContext context;
  context.set_deadline(testing::In(50ms));
  v1::CheckResponse response;
  const grpc::Status status = c.stub->Check(&context, LongDepthCheck(8), &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << status.error_message();
  ASSERT_TRUE(Eventually([&] { return GetStats(c.stub.get()).running_calls() == 0; }));
  const double stopped_s = CpuSeconds(server.pid()) - before;
  std::printf("[ cpu ] whole item %.3f s, call stopped at 50 ms %.3f s\n", whole_item_s, stopped_s);
  EXPECT_LT(stopped_s, 0.5 * whole_item_s);
  EXPECT_EQ(CallCount(GetStats(c.stub.get()), "Check/DEADLINE_EXCEEDED"), 1u);
}

// ---------- /metrics ----------

// The probe: 20 silent connections and 5 that trickle a byte every 100 ms. One connection at a
// time with 2 s each, a scrape behind them waited ~50 s (HttpExchange gives up after 5 s).
TEST(MetricsLimits, SilentAndTricklingClientsDoNotDelayAScrape) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--metrics-listen", "127.0.0.1:0"});
  ASSERT_FALSE(server.metrics_address().empty());
  std::vector<int> silent, trickling;
  for (int i = 0; i < 20; ++i) silent.push_back(testing::ConnectLoopback(server.metrics_address()));
  for (int i = 0; i < 5; ++i) trickling.push_back(testing::ConnectLoopback(server.metrics_address()));
  std::atomic<bool> done{false};
  std::thread trickle([&] {
    const std::string head = "GET /metrics HTTP/1.1\r\nX-Slow: 1\r\n\r\n";
    for (size_t k = 0; !done && k < head.size(); ++k) {
      for (int fd : trickling) send(fd, head.data() + k, 1, MSG_NOSIGNAL);
      std::this_thread::sleep_for(100ms);
    }
  });
  for (int k = 0; k < 3; ++k) {
    const std::string reply = testing::HttpExchange(server.metrics_address(), "GET /metrics HTTP/1.1\r\n\r\n");
    EXPECT_EQ(reply.rfind("HTTP/1.1 200", 0), 0u) << "scrape " << k << ": " << reply.substr(0, 80);
  }
  done = true;
  trickle.join();
  for (int fd : silent) close(fd);
  for (int fd : trickling) close(fd);
}

// 200 connections at once (above the 64 served together): the oldest are closed, and a scrape
// still gets through.
TEST(MetricsLimits, AConnectionFloodClosesTheOldestAndServesTheNewest) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--metrics-listen", "127.0.0.1:0"});
  ASSERT_FALSE(server.metrics_address().empty());
  std::vector<int> flood;
  for (int i = 0; i < 200; ++i) flood.push_back(testing::ConnectLoopback(server.metrics_address()));
  const std::string reply = testing::HttpExchange(server.metrics_address(), "GET /metrics HTTP/1.1\r\n\r\n");
  EXPECT_EQ(reply.rfind("HTTP/1.1 200", 0), 0u) << reply.substr(0, 80);
  for (int fd : flood) close(fd);
}

// ---------- descriptor floods ----------

// The server starts with a soft descriptor limit of 256 (the test lowers its own for the child,
// then restores it); 300 idle TCP connections used to exhaust it, and the listener never accepted
// again. The server raises the soft limit to the hard one at start.
TEST(DescriptorLimits, AFloodAboveTheSoftLimitAtStartLeavesTheListenerAccepting) {
  rlimit saved{};
  ASSERT_EQ(getrlimit(RLIMIT_NOFILE, &saved), 0);
  if (saved.rlim_max < 2048) GTEST_SKIP() << "hard descriptor limit " << saved.rlim_max;
  rlimit low = saved;
  low.rlim_cur = 256;
  ASSERT_EQ(setrlimit(RLIMIT_NOFILE, &low), 0);
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_EQ(setrlimit(RLIMIT_NOFILE, &saved), 0);
  ASSERT_FALSE(server.address().empty());
  std::vector<int> flood;
  for (int i = 0; i < 300; ++i) flood.push_back(testing::ConnectLoopback(server.address()));
  {
    Connection c(server);  // a new connection, after the flood
    v1::PlanResponse response;
    const grpc::Status status =
        testing::CallPlan(c.stub.get(), testing::ScenarioRequest(1), &response, 10000ms);
    EXPECT_OK(status);
  }
  for (int fd : flood) close(fd);
  Connection c(server);
  v1::PlanResponse response;
  EXPECT_OK(testing::CallPlan(c.stub.get(), testing::ScenarioRequest(2), &response, 10000ms));
}

// A connection that never completes its handshake is closed after --handshake-timeout-ms.
TEST(DescriptorLimits, ConnectionsThatNeverHandshakeAreClosed) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--handshake-timeout-ms", "300"});
  ASSERT_FALSE(server.address().empty());
  const int fd = testing::ConnectLoopback(server.address());
  ASSERT_GE(fd, 0);
  timeval timeout{20, 0};  // bounds the test; the server closes it long before
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  // The server's SETTINGS frame may come first; then an orderly close (0), not the timeout (-1).
  char buffer[256];
  ssize_t n;
  while ((n = recv(fd, buffer, sizeof buffer, 0)) > 0) {
  }
  EXPECT_EQ(n, 0);
  close(fd);
}

// With the hard limit too low to raise (lowered on the running server with prlimit), a flood
// exhausts the descriptors of gRPC's own listener (--max-connections 0; TLS uses it too): health
// checks then say NOT_SERVING rather than SERVING over a dead listener.
TEST(DescriptorLimits, HealthSaysNotServingWhileTheListenerIsDead) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--listener-probe-ms", "200",
                                                 "--max-connections", "0"});
  ASSERT_FALSE(server.address().empty());
  auto channel = grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials());
  // grpc.health.v1.Health/Check of the empty request; the reply's bytes: 08 01 SERVING, 08 02
  // NOT_SERVING ("" when the call fails).
  auto status_of = [&] { return testing::HealthStatus(channel); };
  const std::string kServing = "SERVING", kNotServing = "NOT_SERVING";
  ASSERT_EQ(status_of(), kServing);
  std::vector<int> flood;
  ASSERT_TRUE(testing::FloodUnderLimit(server.pid(), server.address(), 128, 200, &flood));
  EXPECT_TRUE(Eventually([&] { return status_of() == kNotServing; }));
  for (int fd : flood) close(fd);
}

// The flood and the recovery on gRPC's own listener (--max-connections 0; TLS uses it too): with
// 128 descriptors (prlimit on the running server) 200 idle connections make gRPC's accept4 fail
// with EMFILE, after which gRPC 1.51's listener never accepts again. Once the flood is gone the
// server listens again by itself: health says SERVING again on the channel that saw NOT_SERVING,
// and a new connection's call is served.
TEST(DescriptorLimits, TheServerListensAgainAfterAFlood) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--listener-probe-ms", "200",
                                                 "--max-connections", "0"});
  ASSERT_FALSE(server.address().empty());
  auto channel = grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials());
  auto status_of = [&] { return testing::HealthStatus(channel); };
  const std::string kServing = "SERVING", kNotServing = "NOT_SERVING";
  ASSERT_EQ(status_of(), kServing);
  std::vector<int> flood;
  ASSERT_TRUE(testing::FloodUnderLimit(server.pid(), server.address(), 128, 200, &flood));
  ASSERT_TRUE(Eventually([&] { return status_of() == kNotServing; }));
  for (int fd : flood) close(fd);
  EXPECT_TRUE(Eventually([&] { return status_of() == kServing; }));
  for (int round = 0; round < 3; ++round) {
    // A channel of its own each round: a new TCP connection, not one shared from gRPC's pool.
    grpc::ChannelArguments own;
    own.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
    auto stub = v1::Planner::NewStub(
        grpc::CreateCustomChannel(server.address(), grpc::InsecureChannelCredentials(), own));
    v1::PlanResponse response;
    EXPECT_OK(testing::CallPlan(stub.get(), testing::ScenarioRequest(round + 1), &response,
                                10000ms));
  }
}

// The same while the flooding client keeps its connections open: the server closes those it
// accepted after --handshake-timeout-ms, and the rebuild resets those still queued on the dead
// listener, so it listens again without the flood's help.
TEST(DescriptorLimits, TheServerListensAgainWhileTheFloodHoldsItsConnections) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--listener-probe-ms", "200",
                                                 "--handshake-timeout-ms", "2000",
                                                 "--max-connections", "0"});
  ASSERT_FALSE(server.address().empty());
  auto channel = grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials());
  auto status_of = [&] { return testing::HealthStatus(channel); };
  const std::string kServing = "SERVING", kNotServing = "NOT_SERVING";
  ASSERT_EQ(status_of(), kServing);
  std::vector<int> flood;
  ASSERT_TRUE(testing::FloodUnderLimit(server.pid(), server.address(), 128, 200, &flood));
  ASSERT_TRUE(Eventually([&] { return status_of() == kNotServing; }));
  EXPECT_TRUE(Eventually([&] { return status_of() == kServing; }));
  grpc::ChannelArguments own;
  own.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  auto stub = v1::Planner::NewStub(
      grpc::CreateCustomChannel(server.address(), grpc::InsecureChannelCredentials(), own));
  v1::PlanResponse response;
  EXPECT_OK(testing::CallPlan(stub.get(), testing::ScenarioRequest(1), &response, 10000ms));
  for (int fd : flood) close(fd);
}

// A new channel of its own: a new TCP connection, not one shared from gRPC's subchannel pool.
std::unique_ptr<v1::Planner::Stub> FreshStub(const ServerProcess& server) {
  grpc::ChannelArguments own;
  own.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  return v1::Planner::NewStub(
      grpc::CreateCustomChannel(server.address(), grpc::InsecureChannelCredentials(), own));
}

// The plaintext listener with its cap (the default --max-connections, cut to the descriptor
// limit less 64): under 128 descriptors a flood of 200 idle connections finds 64 places, the
// rest are closed at once, and the listener never runs out of descriptors: health stays SERVING
// and, once the flood is gone, a new connection is served at once.
TEST(DescriptorLimits, TheCapKeepsTheListenerAliveUnderAFlood) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--listener-probe-ms", "200"});
  ASSERT_FALSE(server.address().empty());
  auto channel = grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials());
  auto status_of = [&] { return testing::HealthStatus(channel); };
  const std::string kServing = "SERVING";
  ASSERT_EQ(status_of(), kServing);
  std::vector<int> flood;
  ASSERT_TRUE(testing::FloodUnderLimit(server.pid(), server.address(), 128, 200, &flood));
  // The last one is beyond the cap: closed by the server (an orderly close, 0), not left waiting.
  timeval timeout{10, 0};
  setsockopt(flood.back(), SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  char byte;
  EXPECT_EQ(recv(flood.back(), &byte, 1, 0), 0);
  std::this_thread::sleep_for(1000ms);  // five probes
  EXPECT_EQ(status_of(), kServing);
  for (int fd : flood) close(fd);
  auto stub = FreshStub(server);
  v1::PlanResponse response;
  EXPECT_OK(testing::CallPlan(stub.get(), testing::ScenarioRequest(1), &response, 10000ms));
}

// --max-connections 20: connections beyond 20 are closed at once; those that send nothing are
// closed after --handshake-timeout-ms (before gRPC sees them), which frees their places for new
// clients while the flooding client still holds its end.
TEST(DescriptorLimits, ConnectionsBeyondTheCapAreClosedAndIdleOnesTimeOut) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--max-connections", "20",
                                                 "--handshake-timeout-ms", "1000"});
  ASSERT_FALSE(server.address().empty());
  std::vector<int> flood;
  for (int i = 0; i < 30; ++i) flood.push_back(testing::ConnectLoopback(server.address()));
  // Each of them is closed by the server: 10 at once, 20 after the handshake timeout.
  int closed = 0;
  for (int fd : flood) {
    timeval timeout{20, 0};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
    char byte;
    if (recv(fd, &byte, 1, 0) == 0) ++closed;
  }
  EXPECT_EQ(closed, 30);
  auto stub = FreshStub(server);
  v1::PlanResponse response;
  EXPECT_OK(testing::CallPlan(stub.get(), testing::ScenarioRequest(1), &response, 10000ms));
  for (int fd : flood) close(fd);
}

// A connection that sends part of the HTTP/2 preface and stops is closed after
// --handshake-timeout-ms too (the listener waits for the whole preface before gRPC sees it;
// --max-connection-idle-ms 0 leaves no other bound).
TEST(DescriptorLimits, AConnectionThatStopsInsideThePrefaceIsClosed) {
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1", "--handshake-timeout-ms", "500",
                                                 "--max-connection-idle-ms", "0"});
  ASSERT_FALSE(server.address().empty());
  const int fd = testing::ConnectLoopback(server.address());
  ASSERT_GE(fd, 0);
  const std::string part = "PRI * HTTP/2.0\r\n";
  ASSERT_EQ(send(fd, part.data(), part.size(), MSG_NOSIGNAL), static_cast<ssize_t>(part.size()));
  timeval timeout{20, 0};  // bounds the test; the server closes it long before
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  char buffer[256];
  ssize_t n;
  while ((n = recv(fd, buffer, sizeof buffer, 0)) > 0) {
  }
  // Closed (an orderly close, or a reset: the server did not read the bytes), not timed out.
  EXPECT_TRUE(n == 0 || errno == ECONNRESET) << std::strerror(errno);
  close(fd);
}

// ---------- addresses and logs ----------

// Runs the server with `args` and returns its exit code and output; it should refuse at once.
std::pair<int, std::string> RunRefused(const std::string& args) {
  return testing::RunServerToExit(RAPIDPLAN_SERVER_BINARY, args + " --listener-probe-ms 0");
}

TEST(Addresses, AListenAddressWithoutAPortIsRefused) {
  // gRPC took "127.0.0.1" as port 443.
  const auto [code, output] = RunRefused("--listen 127.0.0.1");
  EXPECT_EQ(code, 2) << output;
  EXPECT_NE(output.find("--listen 127.0.0.1 is not HOST:PORT"), std::string::npos) << output;
  const auto [metrics_code, metrics_output] = RunRefused("--listen 127.0.0.1:0 --metrics-listen 127.0.0.1");
  EXPECT_EQ(metrics_code, 2) << metrics_output;
  EXPECT_NE(metrics_output.find("--metrics-listen 127.0.0.1 is not HOST:PORT"), std::string::npos);
}

TEST(Addresses, ANameIsLoopbackOnlyIfItResolvesToLoopback) {
  // Spelled like 127.x but a name (.invalid never resolves): refused by the loopback rule.
  const auto [code, output] = RunRefused("--listen 127.attacker.invalid:0");
  EXPECT_EQ(code, 2) << output;
  EXPECT_NE(output.find("is not a loopback address"), std::string::npos) << output;
}

// 200 invalid requests in a burst log at most ~20 lines a second, and the next line says how many
// were left out.
TEST(Logs, RejectedRequestsAreLoggedAtABoundedRate) {
  const std::string log_path = testing::TempPath("server.log");
  {
    ServerProcess server(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"}, {}, log_path);
    ASSERT_FALSE(server.address().empty());
    Connection c(server);
    v1::PlanRequest bad = testing::ScenarioRequest(1);
    bad.mutable_state()->mutable_velocity()->set_x(std::nan(""));
    v1::PlanResponse response;
    for (int i = 0; i < 200; ++i) {
      EXPECT_EQ(testing::CallPlan(c.stub.get(), bad, &response).error_code(),
                grpc::StatusCode::INVALID_ARGUMENT);
    }
    // One more after the window: it carries the count of those not logged.
    std::this_thread::sleep_for(1100ms);
    EXPECT_EQ(testing::CallPlan(c.stub.get(), bad, &response).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
  }
  FILE* f = std::fopen(log_path.c_str(), "r");
  ASSERT_NE(f, nullptr);
  int lines = 0;
  bool noted = false;
  char line[1024];
  while (std::fgets(line, sizeof line, f)) {
    if (std::strstr(line, "state.velocity.x is NaN")) ++lines;
    if (std::strstr(line, "similar lines not logged")) noted = true;
  }
  std::fclose(f);
  std::remove(log_path.c_str());
  EXPECT_GE(lines, 2);
  EXPECT_LE(lines, 100);  // 20 a second; the burst takes a few seconds at most on a loaded machine
  EXPECT_TRUE(noted);
}

}  // namespace
}  // namespace rapidplan
