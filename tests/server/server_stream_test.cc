// PlanStream end to end, the real server on loopback: frames offered at 30 Hz and at 200 Hz (the
// latter beyond what a 20 ms frame budget can serve), latest-frame-wins dropping that loses no frame
// silently, the section 6.5 fallback, and an invalid frame ending the session with its error.
#include <signal.h>
#include <sys/wait.h>

#include <atomic>
#include <cstdio>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "tests/support/server_calls.h"
#include "tests/support/server_process.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

using namespace std::chrono_literals;
using testing::ServerProcess;

struct StreamRun {
  uint64_t sent = 0;
  std::vector<v1::PlanResponse> replies;
  grpc::Status status;
};

// Offers `frames` frames at `rate_hz` from a writer thread (each a stopping-prisms problem with a
// `budget_ms` time budget, frame_id 1, 2, ...), reads every reply, half-closes, finishes.
StreamRun OfferFrames(v1::Planner::Stub* stub, double rate_hz, uint64_t frames, double budget_ms) {
  StreamRun run;
  grpc::ClientContext context;
  context.set_deadline(testing::In(120s));
  auto stream = stub->PlanStream(&context);
  std::thread writer([&] {
    const auto start = std::chrono::steady_clock::now();
    for (uint64_t k = 0; k < frames; ++k) {
      std::this_thread::sleep_until(start + std::chrono::duration_cast<std::chrono::nanoseconds>(
                                                std::chrono::duration<double>(k / rate_hz)));
      v1::PlanRequest frame = testing::TimedRequest(k + 1, budget_ms);
      frame.set_frame_id(k + 1);
      if (!stream->Write(frame)) break;
      ++run.sent;
    }
    stream->WritesDone();
  });
  v1::PlanResponse response;
  while (stream->Read(&response)) run.replies.push_back(response);
  writer.join();
  run.status = stream->Finish();
  return run;
}

void ExpectNoFrameLostSilently(const StreamRun& run) {
  ASSERT_OK(run.status);
  ASSERT_FALSE(run.replies.empty());
  uint64_t dropped = 0, previous = 0;
  for (const v1::PlanResponse& r : run.replies) {
    EXPECT_GT(r.frame_id(), previous) << "frame ids must increase";
    // Frames dropped since the last reply are exactly the ids skipped.
    EXPECT_EQ(r.frames_dropped(), r.frame_id() - previous - 1) << "frame " << r.frame_id();
    previous = r.frame_id();
    dropped += r.frames_dropped();
  }
  EXPECT_EQ(run.replies.size() + dropped, run.sent);
  EXPECT_EQ(run.replies.back().frame_id(), run.sent) << "the newest frame is always answered";
}

class StreamTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(server_.address().empty());
    channel_ = grpc::CreateChannel(server_.address(), grpc::InsecureChannelCredentials());
    stub_ = v1::Planner::NewStub(channel_);
  }
  ServerProcess server_{RAPIDPLAN_SERVER_BINARY, {"--threads", "2"}};
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Planner::Stub> stub_;
};

TEST_F(StreamTest, ThirtyHertzFramesAreAnsweredInOrder) {
  const StreamRun run = OfferFrames(stub_.get(), 30, 30, 5);
  ExpectNoFrameLostSilently(run);
  EXPECT_EQ(run.sent, 30u);
  std::printf("30 Hz offered: %llu frames sent, %zu answered\n",
              static_cast<unsigned long long>(run.sent), run.replies.size());
  for (const v1::PlanResponse& r : run.replies) EXPECT_GT(r.stats().candidates(), 0u);
}

// 200 Hz with a 20 ms budget per frame offers at least four times what one session can plan:
// stale frames are dropped, each counted in the next reply, the newest always answered.
TEST_F(StreamTest, TwoHundredHertzDropsStaleFramesAndCountsThem) {
  const StreamRun run = OfferFrames(stub_.get(), 200, 200, 20);
  ExpectNoFrameLostSilently(run);
  uint64_t dropped = 0;
  for (const v1::PlanResponse& r : run.replies) dropped += r.frames_dropped();
  EXPECT_GT(dropped, 0u);
  EXPECT_LT(run.replies.size(), run.sent);
  std::printf("200 Hz offered: %llu frames sent, %zu answered, %llu dropped\n",
              static_cast<unsigned long long>(run.sent), run.replies.size(),
              static_cast<unsigned long long>(dropped));
  const v1::ServerStats stats = testing::GetStats(stub_.get());
  EXPECT_EQ(stats.frames_dropped(), dropped);
  EXPECT_EQ(testing::CallCount(stats, "PlanStream/OK"), 1u);
}

// Frames sent one at a time (each after the previous reply), so none is dropped.
class LockstepStream {
 public:
  explicit LockstepStream(v1::Planner::Stub* stub) {
    context_.set_deadline(testing::In(60s));
    stream_ = stub->PlanStream(&context_);
  }
  bool Send(const v1::PlanRequest& frame, v1::PlanResponse* reply) {
    return stream_->Write(frame) && stream_->Read(reply);
  }
  grpc::Status Finish() {
    stream_->WritesDone();
    v1::PlanResponse extra;
    while (stream_->Read(&extra)) {
    }
    return stream_->Finish();
  }

 private:
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientReaderWriter<v1::PlanRequest, v1::PlanResponse>> stream_;
};

v1::PlanRequest Hopeless(uint64_t frame_id) {
  // Thrust at most 1 m/s^2 against 9.81 of gravity: no candidate is feasible.
  v1::PlanRequest frame = testing::ScenarioRequest(frame_id);
  frame.mutable_limits()->set_thrust_min(0);
  frame.mutable_limits()->set_thrust_max(1);
  frame.set_frame_id(frame_id);
  return frame;
}

TEST_F(StreamTest, AFrameWithoutATrajectoryGetsTheLastFeasibleOneAsFallback) {
  LockstepStream stream(stub_.get());
  v1::PlanResponse reply;
  ASSERT_TRUE(stream.Send(Hopeless(1), &reply));
  EXPECT_FALSE(reply.found());
  EXPECT_FALSE(reply.fallback()) << "nothing feasible yet: no fallback";
  EXPECT_FALSE(reply.has_trajectory());

  v1::PlanRequest good = testing::ScenarioRequest(4);
  good.set_frame_id(2);
  v1::PlanResponse found;
  ASSERT_TRUE(stream.Send(good, &found));
  ASSERT_TRUE(found.found());
  EXPECT_FALSE(found.fallback());

  for (uint64_t id = 3; id <= 4; ++id) {
    ASSERT_TRUE(stream.Send(Hopeless(id), &reply));
    EXPECT_EQ(reply.frame_id(), id);
    EXPECT_FALSE(reply.found());
    EXPECT_TRUE(reply.fallback());
    EXPECT_EQ(reply.fallback_frame_id(), 2u);
    EXPECT_EQ(reply.trajectory().SerializeAsString(), found.trajectory().SerializeAsString());
    EXPECT_EQ(reply.stats().infeasible() + reply.stats().feasibility_undecided(),
              reply.stats().candidates());
  }
  EXPECT_OK(stream.Finish());
}

TEST_F(StreamTest, AnInvalidFrameEndsTheSessionWithItsFieldNamed) {
  LockstepStream stream(stub_.get());
  v1::PlanRequest good = testing::ScenarioRequest(4);
  good.set_frame_id(7);
  v1::PlanResponse reply;
  ASSERT_TRUE(stream.Send(good, &reply));
  v1::PlanRequest bad = good;
  bad.set_frame_id(8);
  bad.mutable_state()->mutable_velocity()->set_x(std::nan(""));
  stream.Send(bad, &reply);  // no reply comes: the session ends
  const grpc::Status status = stream.Finish();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("frame 1 (frame_id 8): state.velocity.x is NaN"),
            std::string::npos)
      << status.error_message();
  // The server keeps serving.
  v1::PlanResponse response;
  EXPECT_OK(testing::CallPlan(stub_.get(), testing::ScenarioRequest(1), &response));
}

TEST_F(StreamTest, AnEmptySessionEndsCleanly) {
  const StreamRun run = OfferFrames(stub_.get(), 30, 0, 5);
  EXPECT_OK(run.status);
  EXPECT_TRUE(run.replies.empty());
}

// SIGTERM with a session open and idle: the session ends (not OK), the server exits 0.
TEST_F(StreamTest, SigtermEndsOpenSessions) {
  grpc::ClientContext context;
  context.set_deadline(testing::In(60s));
  auto stream = stub_->PlanStream(&context);
  v1::PlanRequest frame = testing::ScenarioRequest(4);
  frame.set_frame_id(1);
  v1::PlanResponse reply;
  ASSERT_TRUE(stream->Write(frame));
  ASSERT_TRUE(stream->Read(&reply));
  EXPECT_EQ(reply.frame_id(), 1u);
  kill(server_.pid(), SIGTERM);
  EXPECT_FALSE(stream->Read(&reply));
  const grpc::Status status = stream->Finish();
  EXPECT_FALSE(status.ok());
  std::printf("session at SIGTERM ended with %d: %s\n", static_cast<int>(status.error_code()),
              status.error_message().c_str());
  ASSERT_TRUE(server_.WaitForExit(std::chrono::seconds(15)));
  EXPECT_TRUE(WIFEXITED(server_.exit_status()));
  EXPECT_EQ(WEXITSTATUS(server_.exit_status()), 0);
}

// SIGTERM while the client keeps sending frames (every 5 ms, 20 ms budgets): the session ends
// after the frame in hand with the documented UNAVAILABLE "server shutting down", not a
// cancellation, and the server exits 0.
TEST_F(StreamTest, SigtermAnswersASessionWhoseClientIsStillSending) {
  grpc::ClientContext context;
  context.set_deadline(testing::In(60s));
  auto stream = stub_->PlanStream(&context);
  std::atomic<bool> stop_writing{false};
  std::atomic<uint64_t> sent{0};
  std::thread writer([&] {
    for (uint64_t k = 1; !stop_writing; ++k) {
      v1::PlanRequest frame = testing::TimedRequest(k, 20);
      frame.set_frame_id(k);
      if (!stream->Write(frame)) break;
      ++sent;
      std::this_thread::sleep_for(5ms);
    }
  });
  v1::PlanResponse reply;
  ASSERT_TRUE(stream->Read(&reply));
  kill(server_.pid(), SIGTERM);
  while (stream->Read(&reply)) {
  }
  stop_writing = true;
  writer.join();
  const grpc::Status status = stream->Finish();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE)
      << status.error_code() << ": " << status.error_message() << " (" << sent << " frames sent)";
  EXPECT_NE(status.error_message().find("server shutting down"), std::string::npos)
      << status.error_message();
  ASSERT_TRUE(server_.WaitForExit(std::chrono::seconds(15)));
  EXPECT_TRUE(WIFEXITED(server_.exit_status()));
  EXPECT_EQ(WEXITSTATUS(server_.exit_status()), 0);
}

TEST_F(StreamTest, ACancelledSessionFreesItsSlot) {
  ServerProcess one(RAPIDPLAN_SERVER_BINARY, {"--threads", "1"});
  ASSERT_FALSE(one.address().empty());
  auto stub = v1::Planner::NewStub(grpc::CreateChannel(one.address(), grpc::InsecureChannelCredentials()));
  {
    grpc::ClientContext context;
    auto stream = stub->PlanStream(&context);
    v1::PlanRequest frame = testing::TimedRequest(1, 5000);
    frame.set_frame_id(1);
    ASSERT_TRUE(stream->Write(frame));
    ASSERT_TRUE(testing::Eventually([&] { return testing::GetStats(stub.get()).running_calls() == 1; }));
    context.TryCancel();
    EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);
  }
  v1::PlanResponse response;
  const grpc::Status status =
      testing::CallPlan(stub.get(), testing::ScenarioRequest(2), &response, 3000ms);
  EXPECT_OK(status);
}

}  // namespace
}  // namespace rapidplan
