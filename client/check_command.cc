#include "client/check_command.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <condition_variable>
#include <mutex>
#include <functional>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "client/loadtest.h"
#include "client/rpc.h"
#include "rapidplan/v1/planner.grpc.pb.h"
#include "scenes/obj_mesh.h"
#include "scenes/scene_json.h"
#include "scenes/trajectory_json.h"
#include "scenes/trajectory_rows.h"
#include "server/wire.h"

namespace rapidplan {
namespace {

const char* LabelName(v1::Label label) {
  switch (label) {
    case v1::LABEL_FREE: return "FREE";
    case v1::LABEL_COLLIDES: return "COLLIDES";
    case v1::LABEL_UNDECIDED: return "UNDECIDED";
    case v1::LABEL_NOT_CHECKED: return "-";
    default: return "?";
  }
}

const char* FeasibilityName(v1::Feasibility f) {
  switch (f) {
    case v1::FEASIBILITY_FEASIBLE: return "FEASIBLE";
    case v1::FEASIBILITY_INFEASIBLE: return "INFEASIBLE";
    case v1::FEASIBILITY_UNDECIDED: return "UNDECIDED";
    default: return "?";
  }
}

void SetVec3(const Vec3& v, v1::Vec3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

// Everything of the request but the items.
std::string BuildCheckScene(const CheckCommandOptions& options, v1::CheckRequest* request,
                            bool* is_depth_scene) {
  ConvexScene scene;
  v1::DepthScene depth;
  const bool depth_scene = !options.depth.path.empty();
  *is_depth_scene = depth_scene;
  Status s;
  if (depth_scene) {
    const std::string problem = DepthSceneFromFile(options.depth, &depth);
    if (!problem.empty()) return "--depth: " + problem;
  } else {
    s = LoadConvexSceneFile(options.scene_path, &scene);
    if (!s.ok()) return s.message();
  }
  request->Clear();
  SetVec3(options.gravity, request->mutable_gravity());
  v1::VehicleLimits* limits = request->mutable_limits();
  limits->set_thrust_min(options.limits.thrust_min);
  limits->set_thrust_max(options.limits.thrust_max);
  limits->set_body_rate_max(options.limits.body_rate_max);
  limits->set_radius(options.limits.radius);
  limits->set_min_section_time(options.limits.min_section_time);
  if (depth_scene) {
    request->set_state_frame(v1::FRAME_CAMERA);
    *request->mutable_depth() = std::move(depth);
  } else {
    ConvexSceneToProto(scene, request->mutable_convex());
  }
  for (const std::string& path : options.mesh_paths) {
    TriangleMesh mesh;
    s = ReadObjMeshFile(path, &mesh);
    if (!s.ok()) return s.message();
    v1::Mesh* out = request->mutable_convex()->add_obstacles()->mutable_mesh();
    for (const Vec3& v : mesh.vertices_W) SetVec3(v, out->add_vertices());
    for (const Eigen::Vector3i& t : mesh.triangles) {
      for (int k = 0; k < 3; ++k) out->add_indices(static_cast<uint32_t>(t[k]));
    }
  }
  request->set_skip_fast(options.skip_fast);
  request->set_ground_truth(options.ground_truth);
  request->set_ground_truth_tolerance(options.tolerance);
  return "";
}

}  // namespace

std::string BuildCheckRequest(const CheckCommandOptions& options, v1::CheckRequest* request) {
  std::vector<TrajectoryEntry> entries;
  Status s = LoadTrajectoriesFile(options.trajectories_path, &entries);
  if (!s.ok()) return s.message();
  if (entries.empty()) return options.trajectories_path + ": no trajectories";
  bool depth_scene = false;
  const std::string problem = BuildCheckScene(options, request, &depth_scene);
  if (!problem.empty()) return problem;
  for (const TrajectoryEntry& e : entries) {
    v1::CheckItem* item = request->add_items();
    if (e.generated) {
      v1::GeneratedTrajectory* g = item->mutable_generated();
      SetVec3(e.initial.position, g->mutable_initial()->mutable_position());
      SetVec3(e.initial.velocity, g->mutable_initial()->mutable_velocity());
      SetVec3(e.initial.acceleration, g->mutable_initial()->mutable_acceleration());
      v1::TrajectorySpec* spec = g->mutable_spec();
      SetVec3(e.end.position, spec->mutable_end_position());
      SetVec3(e.end.velocity, spec->mutable_end_velocity());
      SetVec3(e.end.acceleration, spec->mutable_end_acceleration());
      for (auto [flags, out] : {std::pair{&e.end.free_position, spec->mutable_free_position()},
                                std::pair{&e.end.free_velocity, spec->mutable_free_velocity()},
                                std::pair{&e.end.free_acceleration, spec->mutable_free_acceleration()}}) {
        out->set_x((*flags)[0]);
        out->set_y((*flags)[1]);
        out->set_z((*flags)[2]);
      }
      spec->set_duration(e.duration);
    } else {
      *item->mutable_explicit_() = TrajectoryToProto(e.explicit_trajectory);
      item->mutable_explicit_()->set_frame(depth_scene ? v1::FRAME_CAMERA : v1::FRAME_WORLD);
    }
  }
  return "";
}

std::string BuildLabelSetup(const CheckCommandOptions& options, v1::LabelSetup* setup) {
  v1::CheckRequest request;
  bool depth_scene = false;
  const std::string problem = BuildCheckScene(options, &request, &depth_scene);
  if (!problem.empty()) return problem;
  setup->Clear();
  setup->set_state_frame(request.state_frame());
  *setup->mutable_gravity() = request.gravity();
  *setup->mutable_limits() = request.limits();
  if (depth_scene) *setup->mutable_depth() = std::move(*request.mutable_depth());
  else *setup->mutable_convex() = std::move(*request.mutable_convex());
  setup->set_skip_fast(request.skip_fast());
  setup->set_ground_truth(request.ground_truth());
  setup->set_ground_truth_tolerance(request.ground_truth_tolerance());
  return "";
}

namespace {

// Counts over a job's labels.
struct LabelTally {
  uint64_t rows = 0, feasible = 0, infeasible = 0;
  uint64_t fast_free = 0, fast_collides = 0, fast_undecided = 0;
  uint64_t truth_free = 0, truth_collides = 0, contradicted = 0, unsettled = 0;
  double decode_ms = 0, check_ms = 0, encode_ms = 0, fast_ms = 0, feasibility_ms = 0;

  void Add(const v1::LabelColumns& c, const v1::LabelTimings& t) {
    const bool truth = !c.ground_truth().empty();
    for (uint32_t i = 0; i < c.count(); ++i) {
      const int feasibility = static_cast<uint8_t>(c.feasibility()[i]);
      const int fast = static_cast<uint8_t>(c.fast()[i]);
      feasible += feasibility == v1::FEASIBILITY_FEASIBLE;
      infeasible += feasibility == v1::FEASIBILITY_INFEASIBLE;
      fast_free += fast == v1::LABEL_FREE;
      fast_collides += fast == v1::LABEL_COLLIDES;
      fast_undecided += fast == v1::LABEL_UNDECIDED;
      if (truth) {
        const int label = static_cast<uint8_t>(c.ground_truth()[i]);
        const bool limit = c.ground_truth_query_limit_reached()[i] != 0;
        truth_free += label == v1::LABEL_FREE;
        truth_collides += label == v1::LABEL_COLLIDES;
        contradicted += fast == v1::LABEL_FREE && label == v1::LABEL_COLLIDES && !limit;
        unsettled += limit;
      }
    }
    rows += c.count();
    decode_ms += t.decode_ms();
    check_ms += t.check_ms();
    encode_ms += t.encode_ms();
    fast_ms += t.fast_ms();
    feasibility_ms += t.feasibility_ms();
  }
};

// The chunk's labels as LabelRecord rows (check_command.h).
std::string LabelRecords(const v1::LabelColumns& c) {
  constexpr size_t kRecord = 5 + 16;
  std::string out(c.count() * kRecord, '\0');
  const bool truth = !c.ground_truth().empty();
  const double nan = std::nan("");
  for (uint32_t i = 0; i < c.count(); ++i) {
    char* r = &out[i * kRecord];
    r[0] = c.feasibility()[i];
    r[1] = c.fast()[i];
    r[2] = c.bounds()[i];
    r[3] = truth ? c.ground_truth()[i] : static_cast<char>(v1::LABEL_NOT_CHECKED);
    r[4] = truth ? c.ground_truth_query_limit_reached()[i] : 0;
    std::memcpy(r + 5, truth ? c.clearance().data() + 8 * i : reinterpret_cast<const char*>(&nan), 8);
    std::memcpy(r + 13, truth ? c.first_contact_time().data() + 8 * i : reinterpret_cast<const char*>(&nan), 8);
  }
  return out;
}

// The bytes field a chunk's rows go into: trajectories, or end_states with the free axes.
template <typename Message>
std::string* RowsData(const CheckCommandOptions& options, Message* m) {
  if (!options.end_states) return m->mutable_trajectories()->mutable_data();
  v1::EndStateRows* rows = m->mutable_end_states();
  for (auto [axes, out] : {std::pair{&options.free_position, rows->mutable_free_position()},
                           std::pair{&options.free_velocity, rows->mutable_free_velocity()},
                           std::pair{&options.free_acceleration, rows->mutable_free_acceleration()}}) {
    out->set_x(axes->find('x') != std::string::npos);
    out->set_y(axes->find('y') != std::string::npos);
    out->set_z(axes->find('z') != std::string::npos);
  }
  return rows->mutable_data();
}

// Label calls in flight at once for a URI target that ServerTargets does not expand (round robin
// spreads them over the servers).
constexpr size_t kCallsInFlight = 8;

// A DNS name's addresses that accept a connection within 5 s, as round_robin would use only the
// ready ones (a name may also resolve to an address nothing listens on, e.g. ::1).
std::vector<std::string> ReachableTargets(const std::vector<std::string>& targets,
                                          const std::string& authority) {
  std::vector<std::shared_ptr<grpc::Channel>> channels;
  for (const std::string& target : targets) {
    channels.push_back(MakeChannel(target, /*own_connection=*/true, authority));
    channels.back()->GetState(/*try_to_connect=*/true);
  }
  const auto deadline = std::chrono::system_clock::now() + std::chrono::seconds(5);
  std::vector<std::string> out;
  for (size_t i = 0; i < targets.size(); ++i) {
    if (channels[i]->WaitForConnected(deadline)) out.push_back(targets[i]);
  }
  return out;
}

// The calls mode of RunLabelCommand: chunk k goes to slot k mod kCallsInFlight as one Label call
// on a round-robin channel; `merge` takes each result (as a LabelChunkResult) with its chunk index.
// A slot holds one chunk, so the reader runs at most kCallsInFlight chunks ahead of the slowest
// call. The first failure (by chunk) is returned, naming its chunk, rows and server.
grpc::Status LabelCalls(const CheckCommandOptions& options, const v1::LabelSetup& setup,
                        std::chrono::system_clock::time_point deadline, TrajectoryRowsReader* reader,
                        Status* read_status,
                        const std::function<void(uint64_t, v1::LabelChunkResult&&)>& merge) {
  auto stub = v1::Planner::NewStub(MakeChannel(options.target, /*own_connection=*/true));
  struct Slot {
    std::mutex mutex;
    std::condition_variable changed;
    bool full = false, closed = false;
    uint64_t chunk = 0, first_row = 0;
    v1::LabelRequest request;
  };
  std::vector<Slot> slots(kCallsInFlight);
  std::atomic<bool> failed{false};
  std::mutex error_mutex;
  uint64_t error_chunk = UINT64_MAX;
  grpc::Status error;
  std::vector<std::thread> callers;
  for (size_t w = 0; w < kCallsInFlight; ++w) {
    callers.emplace_back([&, w] {
      Slot& slot = slots[w];
      for (;;) {
        std::unique_lock<std::mutex> lock(slot.mutex);
        slot.changed.wait(lock, [&] { return slot.full || slot.closed; });
        if (!slot.full) return;
        grpc::ClientContext context;
        PrepareCall(&context, 0);
        context.set_deadline(deadline);
        v1::LabelResponse response;
        const grpc::Status s = failed ? grpc::Status(grpc::StatusCode::CANCELLED, "job ended")
                                      : stub->Label(&context, slot.request, &response);
        const uint64_t chunk = slot.chunk, first_row = slot.first_row;
        slot.full = false;
        slot.changed.notify_all();
        lock.unlock();
        if (!s.ok()) {
          std::lock_guard<std::mutex> guard(error_mutex);
          if (s.error_code() != grpc::StatusCode::CANCELLED || !failed) {
            if (chunk < error_chunk) {
              error_chunk = chunk;
              error = grpc::Status(s.error_code(),
                                   "chunk " + std::to_string(chunk) + " (file rows from " +
                                       std::to_string(first_row) + ", " + context.peer() +
                                       "): " + s.error_message());
            }
          }
          failed = true;
          continue;
        }
        v1::LabelChunkResult result;
        result.set_chunk_index(chunk);
        result.set_first_row(first_row);
        *result.mutable_results() = std::move(*response.mutable_results());
        *result.mutable_timings() = response.timings();
        merge(chunk, std::move(result));
      }
    });
  }
  uint64_t first_row = 0;
  std::string rows;
  for (uint64_t k = 0; !failed; ++k) {
    const size_t n = reader->Read(options.chunk_rows, &rows, read_status);
    if (n == 0) break;
    Slot& slot = slots[k % kCallsInFlight];
    std::unique_lock<std::mutex> lock(slot.mutex);
    slot.changed.wait(lock, [&] { return !slot.full; });
    slot.request.Clear();
    *slot.request.mutable_setup() = setup;
    *RowsData(options, &slot.request) = rows;
    slot.chunk = k;
    slot.first_row = first_row;
    slot.full = true;
    slot.changed.notify_all();
    first_row += n;
  }
  for (Slot& slot : slots) {
    std::lock_guard<std::mutex> lock(slot.mutex);
    slot.closed = true;
    slot.changed.notify_all();
  }
  for (std::thread& c : callers) c.join();
  return failed ? error : grpc::Status::OK;
}

// The job's inputs: the setup from the flags, the rows file opened, and the output file created
// with its .npy header (none without --output). Returns the problem to report, or "".
std::string OpenLabelJob(const CheckCommandOptions& options, v1::LabelSetup* setup,
                         TrajectoryRowsReader* reader, std::FILE** output) {
  *output = nullptr;
  std::string problem = BuildLabelSetup(options, setup);
  if (problem.empty()) {
    const Status s = reader->Open(options.trajectories_path);
    if (!s.ok()) {
      problem = s.message();
    } else if (reader->rows() == 0) {
      problem = options.trajectories_path + ": no trajectories";
    }
  }
  if (problem.empty() && !options.output_path.empty()) {
    *output = std::fopen(options.output_path.c_str(), "wb");
    if (!*output) problem = options.output_path + ": cannot write";
  }
  if (problem.empty() && *output) {
    const std::string header =
        NpyHeader(std::string("") + kLabelRecordDescr, "(" + std::to_string(reader->rows()) + ",)");
    std::fwrite(header.data(), 1, header.size(), *output);
  }
  return problem;
}

// --progress: a line on stderr every 250 ms on a terminal (rewritten in place), every second
// otherwise, and a last one at Stop().
class LabelProgress {
 public:
  // Rates count from `start`, the job's.
  LabelProgress(bool enabled, std::chrono::steady_clock::time_point start, uint64_t rows,
                const std::atomic<uint64_t>* labelled)
      : start_(start), rows_(rows), labelled_(labelled) {
    if (enabled) thread_ = std::thread([this] { Run(); });
  }

  void Stop() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      done_ = true;
    }
    wake_.notify_all();
    if (thread_.joinable()) thread_.join();
  }

 private:
  void Run() {
    const bool terminal = isatty(STDERR_FILENO) == 1;
    const auto period = std::chrono::milliseconds(terminal ? 250 : 1000);
    auto line = [&](bool last) {
      const double s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
      const uint64_t n = labelled_->load();
      std::fprintf(stderr, "%slabelled %llu of %llu (%.1f %%), %.0f trajectories/s%s",
                   terminal ? "\r" : "", static_cast<unsigned long long>(n),
                   static_cast<unsigned long long>(rows_), 100.0 * n / rows_, s > 0 ? n / s : 0.0,
                   terminal && !last ? "\x1b[K" : (terminal ? "\x1b[K\n" : "\n"));
      std::fflush(stderr);
    };
    std::unique_lock<std::mutex> lock(mutex_);
    while (!wake_.wait_for(lock, period, [&] { return done_; })) line(false);
    line(true);
  }

  const std::chrono::steady_clock::time_point start_;
  const uint64_t rows_;
  const std::atomic<uint64_t>* const labelled_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool done_ = false;
  std::thread thread_;
};

// The streams mode of RunLabelCommand: one LabelStream per server in `targets` (ServerTargets:
// a comma list's addresses, a URI's, a DNS name's records; `authority` the name for channels to
// a name's addresses), the setup once on each, chunk k to stream k mod S; `merge` takes each
// result with its file chunk index. Returns the first real error (the other streams are cancelled
// because of it), naming its file chunk, rows and server.
grpc::Status LabelStreams(const CheckCommandOptions& options, const v1::LabelSetup& setup,
                          const std::vector<std::string>& targets, const std::string& authority,
                          double deadline_ms, TrajectoryRowsReader* reader_in, Status* read_status,
                          const std::function<void(uint64_t, v1::LabelChunkResult&&)>& merge) {
  TrajectoryRowsReader& reader = *reader_in;
  const size_t streams_count = targets.size();
  grpc::Status status;
  struct Stream {
    std::unique_ptr<v1::Planner::Stub> stub;
    grpc::ClientContext context;
    std::unique_ptr<grpc::ClientReaderWriter<v1::LabelChunk, v1::LabelChunkResult>> stream;
    std::atomic<bool> writes_done{false};
  };
  std::vector<std::unique_ptr<Stream>> streams;
  for (const std::string& target : targets) {
    auto s = std::make_unique<Stream>();
    s->stub = v1::Planner::NewStub(MakeChannel(target, /*own_connection=*/true, authority));
    PrepareCall(&s->context, deadline_ms);
    s->stream = s->stub->LabelStream(&s->context);
    streams.push_back(std::move(s));
  }
  // The writer reads the file a chunk at a time as the streams take them (gRPC flow control
  // blocks Write while a server is behind), so memory holds a few chunks, whatever the file.
  std::thread writer([&] {
    std::vector<v1::LabelChunk> chunks(streams_count);
    for (v1::LabelChunk& chunk : chunks) *chunk.mutable_setup() = setup;
    for (uint64_t k = 0;; ++k) {
      const size_t s = k % streams_count;
      v1::LabelChunk& chunk = chunks[s];
      if (reader.Read(options.chunk_rows, RowsData(options, &chunk), read_status) == 0) {
        break;
      }
      if (!streams[s]->stream->Write(chunk)) break;  // that stream failed: Finish says why
      chunk.clear_setup();
    }
    // The flag first: a stream that ends right after its half-close has not ended early.
    for (auto& st : streams) {
      st->writes_done = true;
      st->stream->WritesDone();
    }
  });
  std::atomic<bool> cancelling{false};
  std::vector<uint64_t> answered(streams_count, 0);  // each reader's own
  std::vector<std::thread> readers;
  for (size_t s = 0; s < streams_count; ++s) {
    readers.emplace_back([&, s] {
      v1::LabelChunkResult result;
      while (streams[s]->stream->Read(&result)) {
        const uint64_t chunk = result.chunk_index() * streams_count + s;
        ++answered[s];
        merge(chunk, std::move(result));
      }
      // The server ends a stream before the client's half-close only on an error: then end the
      // job (cancelling the others also unblocks the writer), and Finish below tells why.
      // Only the first to end early does: a stream it cancelled must not cancel the one that
      // failed, which keeps the server's status.
      if (!streams[s]->writes_done && !cancelling.exchange(true)) {
        for (size_t o = 0; o < streams_count; ++o) {
          if (o != s) streams[o]->context.TryCancel();
        }
      }
    });
  }
  for (std::thread& r : readers) r.join();
  writer.join();
  std::vector<grpc::Status> statuses;
  for (auto& st : streams) statuses.push_back(st->stream->Finish());
  // The first real error (the others were cancelled because of it). With several servers the
  // server's chunk numbers are its own stream's: say which file chunk that is (the stream's first
  // unanswered one) and which server.
  size_t failed = 0;
  for (int pass = 0; pass < 2 && status.ok(); ++pass) {
    for (size_t s = 0; s < streams_count && status.ok(); ++s) {
      if (pass == 1 || statuses[s].error_code() != grpc::StatusCode::CANCELLED) {
        status = statuses[s];
        failed = s;
      }
    }
  }
  if (!status.ok() && streams_count > 1) {
    const uint64_t chunk = answered[failed] * streams_count + failed;
    status = grpc::Status(status.error_code(),
                          "chunk " + std::to_string(chunk) + " (file rows from " +
                              std::to_string(chunk * options.chunk_rows) + ", " +
                              targets[failed] + "'s chunk " + std::to_string(answered[failed]) +
                              "): " + status.error_message());
  }
  return status;
}

// The job's summary on stdout: one JSON object with --json, else two or three lines.
void PrintLabelTally(const CheckCommandOptions& options, const LabelTally& tally, double seconds) {
  const double rate = seconds > 0 ? tally.rows / seconds : 0;
  if (options.json) {
    std::printf("{\"count\": %llu, \"seconds\": %.6f, \"trajectories_per_second\": %.1f, "
                "\"feasible\": %llu, \"infeasible\": %llu, \"fast_free\": %llu, "
                "\"fast_collides\": %llu, \"fast_undecided\": %llu, \"ground_truth_free\": %llu, "
                "\"ground_truth_collides\": %llu, \"contradicted_free\": %llu, "
                "\"ground_truth_query_limit_reached\": %llu, \"server_ms\": {\"decode\": %.3f, "
                "\"check\": %.3f, \"fast\": %.3f, \"feasibility\": %.3f, \"encode\": %.3f}}\n",
                static_cast<unsigned long long>(tally.rows), seconds, rate,
                static_cast<unsigned long long>(tally.feasible),
                static_cast<unsigned long long>(tally.infeasible),
                static_cast<unsigned long long>(tally.fast_free),
                static_cast<unsigned long long>(tally.fast_collides),
                static_cast<unsigned long long>(tally.fast_undecided),
                static_cast<unsigned long long>(tally.truth_free),
                static_cast<unsigned long long>(tally.truth_collides),
                static_cast<unsigned long long>(tally.contradicted),
                static_cast<unsigned long long>(tally.unsettled), tally.decode_ms, tally.check_ms,
                tally.fast_ms, tally.feasibility_ms, tally.encode_ms);
  } else {
    std::printf("%llu trajectories in %.3f s (%.0f trajectories/s): feasible %llu, infeasible %llu; "
                "fast FREE %llu, COLLIDES %llu, UNDECIDED %llu",
                static_cast<unsigned long long>(tally.rows), seconds, rate,
                static_cast<unsigned long long>(tally.feasible),
                static_cast<unsigned long long>(tally.infeasible),
                static_cast<unsigned long long>(tally.fast_free),
                static_cast<unsigned long long>(tally.fast_collides),
                static_cast<unsigned long long>(tally.fast_undecided));
    if (options.ground_truth) {
      std::printf("; ground truth FREE %llu, COLLIDES %llu, contradicted FREE %llu",
                  static_cast<unsigned long long>(tally.truth_free),
                  static_cast<unsigned long long>(tally.truth_collides),
                  static_cast<unsigned long long>(tally.contradicted));
    }
    std::printf("\nserver: decode %.1f ms, check %.1f ms (feasibility %.1f ms, fast checker %.1f ms), "
                "encode %.1f ms\n", tally.decode_ms, tally.check_ms, tally.feasibility_ms,
                tally.fast_ms, tally.encode_ms);
    if (tally.unsettled > 0) {
      std::printf("%llu ground-truth labels are COLLIDES only because its query budget ran out\n",
                  static_cast<unsigned long long>(tally.unsettled));
    }
  }
}

int RunLabelCommand(const CheckCommandOptions& options, bool deadline_given) {
  v1::LabelSetup setup;
  TrajectoryRowsReader reader;
  std::FILE* output = nullptr;
  const std::string problem = OpenLabelJob(options, &setup, &reader, &output);
  if (!problem.empty()) {
    std::fprintf(stderr, "error: %s\n", problem.c_str());
    return 2;
  }
  // One stream per server, the setup sent once on each, chunk k to stream k mod S: the servers of
  // a comma list, of an ipv4:/ipv6: URI, or a dns: name's addresses as it resolves now
  // (ServerTargets). A URI it does not expand (a dns: target with its own DNS server, unix:,
  // other schemes): Label calls of one chunk on the target's own channel, kCallsInFlight at a
  // time, which gRPC spreads round robin. Either way the results are merged back in chunk order.
  std::string authority, resolve_error;
  std::vector<std::string> targets = ServerTargets(options.target, &authority, &resolve_error);
  if (!resolve_error.empty()) {
    std::fprintf(stderr, "error: UNAVAILABLE: %s\n", resolve_error.c_str());
    return 1;
  }
  if (!authority.empty()) {
    const size_t resolved = targets.size();
    targets = ReachableTargets(targets, authority);
    if (targets.empty()) {
      std::fprintf(stderr, "error: UNAVAILABLE: %s: none of its %zu addresses accepted a "
                   "connection within 5 s\n", options.target.c_str(), resolved);
      return 1;
    }
  }
  const bool calls_mode = targets.empty();
  const double deadline_ms = deadline_given && options.deadline_ms > 0 ? options.deadline_ms : 1e11;
  const auto deadline = std::chrono::system_clock::now() +
                        std::chrono::duration_cast<std::chrono::system_clock::duration>(
                            std::chrono::duration<double, std::milli>(deadline_ms));
  LabelTally tally;
  std::atomic<uint64_t> labelled{0};
  const auto start = std::chrono::steady_clock::now();
  LabelProgress progress(options.progress, start, reader.rows(), &labelled);
  // Results wait in `pending` until every earlier chunk is written out.
  std::mutex merge_mutex;
  std::map<uint64_t, v1::LabelChunkResult> pending;
  uint64_t next_chunk = 0;
  bool output_ok = true;
  auto merge = [&](uint64_t chunk, v1::LabelChunkResult&& result) {
    std::lock_guard<std::mutex> lock(merge_mutex);
    pending.emplace(chunk, std::move(result));
    for (auto it = pending.begin(); it != pending.end() && it->first == next_chunk;
         it = pending.erase(it), ++next_chunk) {
      tally.Add(it->second.results(), it->second.timings());
      labelled = tally.rows;
      if (output) {
        const std::string records = LabelRecords(it->second.results());
        output_ok =
            output_ok && std::fwrite(records.data(), 1, records.size(), output) == records.size();
      }
    }
  };
  Status read_status;
  const grpc::Status status =
      calls_mode ? LabelCalls(options, setup, deadline, &reader, &read_status, merge)
                 : LabelStreams(options, setup, targets, authority, deadline_ms, &reader,
                                &read_status, merge);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  progress.Stop();
  if (output) output_ok = (std::fclose(output) == 0) && output_ok;
  if (!read_status.ok()) {
    std::fprintf(stderr, "error: %s\n", read_status.message().c_str());
    return 2;
  }
  if (!status.ok()) {
    std::fprintf(stderr, "error: %s\n", FormatRpcError(status).c_str());
    return 1;
  }
  if (!output_ok) {
    std::fprintf(stderr, "error: %s: write failed\n", options.output_path.c_str());
    return 1;
  }
  PrintLabelTally(options, tally, seconds);
  return tally.contradicted > 0 ? 1 : 0;
}

}  // namespace

int RunCheckCommand(const CheckCommandOptions& options, bool deadline_given) {
  if (IsTrajectoryRowsPath(options.trajectories_path)) return RunLabelCommand(options, deadline_given);
  if (options.end_states) {
    std::fprintf(stderr, "error: --end-states is for binary files (.npy or raw rows); a JSON "
                         "file gives end states as \"end\" entries\n");
    return 2;
  }
  v1::CheckRequest request;
  const std::string problem = BuildCheckRequest(options, &request);
  if (!problem.empty()) {
    std::fprintf(stderr, "error: %s\n", problem.c_str());
    return 2;
  }
  auto stub = v1::Planner::NewStub(MakeChannel(options.target, /*own_connection=*/false));
  grpc::ClientContext context;
  PrepareCall(&context, options.deadline_ms);
  v1::CheckResponse response;
  const grpc::Status status = stub->Check(&context, request, &response);
  if (!status.ok()) {
    std::fprintf(stderr, "error: %s\n", FormatRpcError(status).c_str());
    return 1;
  }
  int contradicted = 0, fast_free = 0, truth_collides = 0, unsettled = 0;
  for (const v1::CheckResult& r : response.results()) {
    fast_free += r.fast() == v1::LABEL_FREE;
    truth_collides += r.ground_truth() == v1::LABEL_COLLIDES;
    // A COLLIDES from a spent query budget is a "could not settle", not a contact.
    contradicted += r.fast() == v1::LABEL_FREE && r.ground_truth() == v1::LABEL_COLLIDES &&
                    !r.ground_truth_query_limit_reached();
    unsettled += r.ground_truth_query_limit_reached();
  }
  if (options.json) {
    std::printf("{\"results\": [");
    for (int i = 0; i < response.results_size(); ++i) {
      const v1::CheckResult& r = response.results(i);
      std::printf("%s\n  {\"index\": %d, \"feasibility\": \"%s\", \"fast\": \"%s\", "
                  "\"ground_truth\": \"%s\", \"bounds\": \"%s\", \"clearance\": %.9g, "
                  "\"first_contact_time\": %.9g, \"fast_us\": %.3f, \"ground_truth_us\": %.3f}",
                  i ? "," : "", i, FeasibilityName(r.feasibility()), LabelName(r.fast()),
                  LabelName(r.ground_truth()), LabelName(r.bounds()),
                  r.ground_truth() == v1::LABEL_NOT_CHECKED ? 0.0 : r.clearance(),
                  r.first_contact_time(), r.fast_us(), r.ground_truth_us());
    }
    std::printf("\n], \"count\": %d, \"fast_free\": %d, \"ground_truth_collides\": %d, "
                "\"contradicted_free\": %d, \"ground_truth_query_limit_reached\": %d}\n",
                response.results_size(), fast_free, truth_collides, contradicted, unsettled);
  } else {
    std::printf("%5s  %-10s  %-9s  %-12s  %-9s  %12s  %10s  %9s  %9s\n", "item", "inputs", "fast",
                "ground truth", "bounds", "clearance m", "contact s", "fast us", "truth us");
    for (int i = 0; i < response.results_size(); ++i) {
      const v1::CheckResult& r = response.results(i);
      const bool truth = r.ground_truth() != v1::LABEL_NOT_CHECKED;
      char clearance[32] = "-", contact[32] = "-";
      if (truth) std::snprintf(clearance, sizeof clearance, "%.6g", r.clearance());
      if (r.ground_truth() == v1::LABEL_COLLIDES) {
        std::snprintf(contact, sizeof contact, "%.4f", r.first_contact_time());
      }
      std::printf("%5d  %-10s  %-9s  %-12s  %-9s  %12s  %10s  %9.2f  %9.2f%s\n", i,
                  FeasibilityName(r.feasibility()), LabelName(r.fast()), LabelName(r.ground_truth()),
                  LabelName(r.bounds()), clearance, contact, r.fast_us(), r.ground_truth_us(),
                  r.fast() == v1::LABEL_FREE && r.ground_truth() == v1::LABEL_COLLIDES
                      ? "  <- FREE contradicted by the ground truth"
                      : "");
    }
    std::printf("\n%d trajectories: fast FREE %d, ground truth COLLIDES %d, contradicted FREE %d\n",
                response.results_size(), fast_free, truth_collides, contradicted);
    std::printf("%s", FormatDiagnostics(response.diagnostics(), response.has_depth_frame()
                                                                    ? &response.depth_frame()
                                                                    : nullptr).c_str());
    if (unsettled > 0) {
      std::printf("%d ground-truth labels are COLLIDES only because its query budget ran out\n",
                  unsettled);
    }
  }
  return contradicted > 0 ? 1 : 0;
}

}  // namespace rapidplan
