// The soak's hostile client (scripts/soak --hostile): until --seconds pass, against --target, in
// turns: PNG16 depth images with 64 MiB of zeros after their rows, PlanBatch calls asking for
// 1024 x 10000 samples, PlanStream sessions that never send a frame (held until the server ends
// them), and a flood of idle TCP connections. Prints one JSON object of outcome counts; exits 1 if
// any probe got an answer other than the refusal it should (an OK, or the wrong code).
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "rapidplan/v1/planner.grpc.pb.h"
#include "tests/support/hostile_requests.h"
#include "tests/support/http.h"
#include "tests/support/requests.h"

namespace {

using namespace std::chrono_literals;
using rapidplan::v1::Planner;

}  // namespace

int main(int argc, char** argv) {
  std::string target;
  double seconds = 60;
  int flood = 1100;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--target") target = argv[i + 1];
    else if (flag == "--seconds") seconds = std::atof(argv[i + 1]);
    else if (flag == "--flood") flood = std::atoi(argv[i + 1]);
  }
  if (target.empty()) {
    std::fprintf(stderr, "usage: soak_hostile --target HOST:PORT [--seconds S] [--flood N]\n");
    return 2;
  }
  grpc::ChannelArguments arguments;
  arguments.SetMaxReceiveMessageSize(-1);
  auto channel = grpc::CreateCustomChannel(target, grpc::InsecureChannelCredentials(), arguments);
  auto stub = Planner::NewStub(channel);
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::nanoseconds>(
                                                            std::chrono::duration<double>(seconds));
  std::mutex mutex;
  std::map<std::string, uint64_t> outcomes;
  std::atomic<bool> unexpected{false};
  auto count = [&](const std::string& probe, const grpc::Status& status, grpc::StatusCode expected) {
    std::lock_guard<std::mutex> lock(mutex);
    ++outcomes[probe + "/" + std::to_string(static_cast<int>(status.error_code()))];
    if (status.error_code() != expected && status.error_code() != grpc::StatusCode::RESOURCE_EXHAUSTED) {
      unexpected = true;
    }
  };
  const rapidplan::v1::PlanRequest bloated = rapidplan::testing::PngDepthRequest(uint64_t{64} << 20);
  rapidplan::v1::PlanBatchRequest batch;
  for (int i = 0; i < 1024; ++i) {
    rapidplan::v1::PlanRequest* p = batch.add_problems();
    rapidplan::testing::DrawScenarioRequest("stopping-prisms", static_cast<uint64_t>(i + 1), p);
    p->set_sample_points(10000);
  }
  std::vector<std::thread> workers;
  // Bloated PNGs and oversized batches, back to back.
  workers.emplace_back([&] {
    while (std::chrono::steady_clock::now() < until) {
      {
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() + 10s);
        rapidplan::v1::PlanResponse response;
        count("bloated_png", stub->Plan(&context, bloated, &response), grpc::StatusCode::INVALID_ARGUMENT);
      }
      {
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() + 10s);
        rapidplan::v1::PlanBatchResponse response;
        count("oversized_batch", stub->PlanBatch(&context, batch, &response),
              grpc::StatusCode::INVALID_ARGUMENT);
      }
      std::this_thread::sleep_for(50ms);
    }
  });
  // Idle streams, two at a time, each held until the server ends it.
  for (int k = 0; k < 2; ++k) {
    workers.emplace_back([&] {
      while (std::chrono::steady_clock::now() < until) {
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() + 60s);
        auto stream = stub->PlanStream(&context);
        rapidplan::v1::PlanResponse response;
        while (stream->Read(&response)) {
        }
        // The idle timeout cancels it; a full queue refuses it.
        const grpc::Status status = stream->Finish();
        count("idle_stream", status, grpc::StatusCode::CANCELLED);
      }
    });
  }
  // Descriptor floods: `flood` idle connections for 2 s, then 1 s without.
  workers.emplace_back([&] {
    while (std::chrono::steady_clock::now() < until) {
      std::vector<int> fds;
      for (int i = 0; i < flood; ++i) {
        const int fd = rapidplan::testing::ConnectLoopback(target);
        if (fd >= 0) fds.push_back(fd);
      }
      {
        std::lock_guard<std::mutex> lock(mutex);
        outcomes["flood_connections"] += fds.size();
      }
      std::this_thread::sleep_for(2s);
      for (int fd : fds) close(fd);
      std::this_thread::sleep_for(1s);
    }
  });
  for (std::thread& w : workers) w.join();
  std::printf("{");
  bool first = true;
  for (const auto& [key, n] : outcomes) {
    std::printf("%s\"%s\": %lu", first ? "" : ", ", key.c_str(), static_cast<unsigned long>(n));
    first = false;
  }
  std::printf("}\n");
  return unexpected ? 1 : 0;
}
