#include "client/fly.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <memory>
#include <mutex>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "client/fly_report.h"
#include "client/json_output.h"
#include "client/latency.h"
#include "client/rpc.h"
#include "kernels/camera_frame.h"
#include "kernels/depth_render.h"
#include "kernels/ground_truth.h"
#include "kernels/random.h"
#include "rapidplan/v1/planner.grpc.pb.h"
#include "scenes/depth_io.h"
#include "server/wire.h"

namespace rapidplan {
namespace {

constexpr double kTolerance = 1e-6;  // m, the ground truth's contact tolerance
constexpr double kAtRestSpeed = 0.05;  // m/s: below it the vehicle counts as at rest

uint64_t Mix(uint64_t a, uint64_t b, uint64_t c = 0) {
  Random rng(a * 0x9e3779b97f4a7c15ULL ^ (b + 0x632be59bd9b4e019ULL) * 0xbf58476d1ce4e5b9ULL ^
             (c + 1) * 0x94d049bb133111ebULL);
  return rng.Next();
}

// A standard normal draw (Box-Muller), from the project's generator.
double Normal(Random& rng) {
  const double u = std::max(rng.Uniform(), 1e-300), v = rng.Uniform();
  return std::sqrt(-2 * std::log(u)) * std::cos(2 * M_PI * v);
}

// The same motion from time s on: the state at s, the jerk polynomial re-expanded about s.
Trajectory ShiftedBy(const Trajectory& t, double s, double duration) {
  Trajectory out;
  out.initial = {t.Position(s), t.Velocity(s), t.Acceleration(s)};
  out.alpha = t.alpha;
  out.beta = t.beta + t.alpha * s;
  out.gamma = t.gamma + t.beta * s + t.alpha * (s * s / 2);
  out.duration = duration;
  return out;
}

// The level camera looking along the horizontal unit `forward` (x_C right, y_C down, z_C forward).
CameraPose LevelCamera(const Vec3& p_W, const Vec3& forward) {
  CameraPose c;
  c.R_WC.col(2) = forward;
  c.R_WC.col(0) = forward.cross(Vec3::UnitZ());
  c.R_WC.col(1) = -Vec3::UnitZ();
  c.p_WC = p_W;
  return c;
}

Vec3 TurnRight(const Vec3& d) { return Vec3(d.y(), -d.x(), 0); }

// The plan the vehicle tracks: `traj` from simulated time t0 (its t = 0), then hovering at its end.
// Without one the vehicle hovers at `hover`.
struct Tracked {
  bool valid = false;
  Trajectory traj;
  double t0 = 0;
  Vec3 hover = Vec3::Zero();

  VehicleState At(double t) const {
    if (!valid) return {hover, Vec3::Zero(), Vec3::Zero()};
    const double tau = t - t0;
    if (tau >= traj.duration) return {traj.Position(traj.duration), Vec3::Zero(), Vec3::Zero()};
    return {traj.Position(tau), traj.Velocity(tau), traj.Acceleration(tau)};
  }
};

// The sensor model beyond what RenderDepth draws (noise, independent dropout): no returns on the
// far side of depth edges (a projector's shadow) and in round blobs.
void AddStructuredDropout(const FlyOptions& o, Random& rng, int width, int height,
                          std::vector<float>* depth) {
  std::vector<float>& d = *depth;
  const std::vector<float> source = d;
  if (o.edge_dropout > 0) {
    for (int row = 0; row < height; ++row) {
      for (int col = 0; col < width; ++col) {
        const float z = source[row * width + col];
        if (!(z > 0)) continue;
        bool far_side = false;
        const int dc[4] = {1, -1, 0, 0}, dr[4] = {0, 0, 1, -1};
        for (int k = 0; k < 4 && !far_side; ++k) {
          const int c = col + dc[k], r = row + dr[k];
          if (c < 0 || r < 0 || c >= width || r >= height) continue;
          const float n = source[r * width + c];
          far_side = n > 0 && n < z - std::max(0.1f, 0.05f * z);
        }
        if (far_side && rng.Uniform() < o.edge_dropout) d[row * width + col] = 0;
      }
    }
  }
  for (int b = 0; b < o.blobs; ++b) {
    const double cu = rng.Uniform(0, width), cv = rng.Uniform(0, height);
    const double radius = rng.Uniform(2, 10);
    for (int row = std::max(0, int(cv - radius)); row <= std::min(height - 1, int(cv + radius)); ++row) {
      for (int col = std::max(0, int(cu - radius)); col <= std::min(width - 1, int(cu + radius)); ++col) {
        if ((col - cu) * (col - cu) + (row - cv) * (row - cv) <= radius * radius) {
          d[row * width + col] = 0;
        }
      }
    }
  }
}

// An 8-bit thumbnail of a depth image, `factor` times smaller (near bright, no return black).
FlyFrameShot Thumbnail(const std::vector<float>& depth, int width, int height, int factor,
                       double max_range) {
  FlyFrameShot shot;
  shot.width = width / factor;
  shot.height = height / factor;
  shot.gray.resize(static_cast<size_t>(shot.width) * shot.height);
  for (int row = 0; row < shot.height; ++row) {
    for (int col = 0; col < shot.width; ++col) {
      const float z = depth[(row * factor) * width + col * factor];
      shot.gray[row * shot.width + col] =
          z > 0 ? static_cast<uint8_t>(std::clamp(255.0 * (1 - z / max_range), 20.0, 255.0)) : 0;
    }
  }
  return shot;
}

class Flight {
 public:
  Flight(const FlyOptions& o, const FlyWorld& world, const GroundTruth& truth, int index,
         uint64_t world_seed, v1::Planner::Stub* stub)
      : o_(o), world_(world), truth_(truth), stub_(stub) {
    result_.index = index;
    result_.world_seed = world_seed;
    intrinsics_.width = o.width;
    intrinsics_.height = o.height;
    intrinsics_.fx = intrinsics_.fy = o.focal_px;
    intrinsics_.cx = o.width / 2.0;
    intrinsics_.cy = o.height / 2.0;
  }

  FlightResult Run();

 private:
  // Judges the flown path on [ta, tb] under the tracked plan; false on contact.
  bool Judge(double ta, double tb);
  void Record(double t) {
    const VehicleState s = tracked_.At(t);
    result_.path.push_back({t, s.position, s.velocity.norm()});
  }
  v1::PlanRequest Request(const VehicleState& state, const CameraPose& camera, std::string png);

  using Stream = grpc::ClientReaderWriter<v1::PlanRequest, v1::PlanResponse>;
  // One camera frame: the true state, the estimate sent, the camera, its depth image, the request.
  struct Frame {
    double tk = 0;  // its camera tick's time
    VehicleState state, estimate;
    double speed = 0;
    CameraPose camera;
    std::vector<float> depth;
    v1::PlanRequest request;
  };
  // The stages of one frame, in Run's order. A stage returning false ends the flight and has set
  // result_.end.
  // Renders the frame at tk (turning the direction toward the goal under goal guidance first).
  bool Capture(double tk, Frame* f);
  // Sends the request and takes its reply; on failure the stream is finished.
  bool RoundTrip(Stream* stream, const v1::PlanRequest& req, v1::PlanResponse* reply,
                 double* latency_ms);
  // Judges and records the path flown under the old plan until the reply's arrival.
  bool FlyUntil(double arrival);
  // Adds the reply's statistics to the stage log and the flight's totals.
  void LogStage(const Frame& f, const v1::PlanResponse& reply, double latency_ms);
  // A found plan: tracks it from the frame's tick, judging the switch's jump; with `shot`, draws
  // the plan into it.
  bool SwitchPlan(const Frame& f, const v1::PlanResponse& reply, FlyFrameShot* shot);
  // No plan found: keeps the old one; turns right when at rest and stuck for --stuck-stages.
  void KeepPlan();
  // True (result_.end "goal") when the vehicle is in the goal region at t_.
  bool AtGoal();
  void FinishStream(Stream* stream);
  // The flight's totals, speeds, latency percentiles, progress and kept depth frames.
  void Summarise(std::vector<double> latencies);

  const FlyOptions& o_;
  const FlyWorld& world_;
  const GroundTruth& truth_;
  v1::Planner::Stub* stub_;
  CameraIntrinsics intrinsics_;
  Tracked tracked_;
  FlightResult result_;
  Vec3 direction_ = Vec3::Zero();  // the exploration direction
  int stuck_ = 0;                  // stages at rest that found nothing, since the last turn
  double t_ = 0;                   // the path is judged up to here
  uint64_t tick_index_ = 0;        // the current frame's camera tick
};

bool Flight::Judge(double ta, double tb) {
  if (tb <= ta) return true;
  double t_end = ta;  // the path is judged up to here
  if (tracked_.valid && ta - tracked_.t0 < tracked_.traj.duration) {
    const double s = ta - tracked_.t0;
    const double d = std::min(tb - tracked_.t0, tracked_.traj.duration) - s;
    const Trajectory piece = ShiftedBy(tracked_.traj, s, d);
    const GroundTruthResult r = truth_.Check(piece, o_.radius, kTolerance);
    result_.min_clearance = std::min(result_.min_clearance, r.clearance);
    if (r.label != CollisionLabel::kFree) {
      result_.collided = true;
      result_.collision_time = ta + (std::isfinite(r.first_contact_time) ? r.first_contact_time : 0);
      result_.collision_point = piece.Position(result_.collision_time - ta);
      return false;
    }
    t_end = ta + d;
  }
  if (t_end < tb) {
    // Hovering: one point for the rest of the interval (the world is static).
    const Vec3 p = tracked_.At(t_end).position;
    const double c = truth_.SignedDistance(p, 0) - o_.radius;
    result_.min_clearance = std::min(result_.min_clearance, c);
    if (c <= kTolerance) {
      result_.collided = true;
      result_.collision_time = t_end;
      result_.collision_point = p;
      return false;
    }
  }
  return true;
}

v1::PlanRequest Flight::Request(const VehicleState& state, const CameraPose& camera,
                                std::string png) {
  v1::PlanRequest req;
  *req.mutable_state()->mutable_position() = ToProto(state.position);
  *req.mutable_state()->mutable_velocity() = ToProto(state.velocity);
  *req.mutable_state()->mutable_acceleration() = ToProto(state.acceleration);
  req.set_state_frame(v1::FRAME_WORLD);
  *req.mutable_gravity() = ToProto(Vec3(0, 0, -9.81));
  v1::VehicleLimits* limits = req.mutable_limits();
  limits->set_thrust_min(o_.thrust_min);
  limits->set_thrust_max(o_.thrust_max);
  limits->set_body_rate_max(o_.body_rate_max);
  limits->set_radius(o_.radius);
  limits->set_min_section_time(o_.min_section_time);
  v1::DepthScene* depth = req.mutable_depth();
  v1::DepthImage* image = depth->mutable_image();
  v1::CameraIntrinsics* k = image->mutable_intrinsics();
  k->set_width(intrinsics_.width);
  k->set_height(intrinsics_.height);
  k->set_fx(intrinsics_.fx);
  k->set_fy(intrinsics_.fy);
  k->set_cx(intrinsics_.cx);
  k->set_cy(intrinsics_.cy);
  image->set_encoding(v1::DEPTH_ENCODING_PNG16);
  image->set_depth_scale(0.001);
  image->set_data(std::move(png));
  depth->set_min_range(o_.min_range);
  depth->set_max_range(o_.max_range);
  depth->set_fov_free_within(o_.fov_free_within);
  *depth->mutable_camera_in_world()->mutable_position() = ToProto(camera.p_WC);
  const Eigen::Quaterniond q(camera.R_WC);
  v1::Quaternion* qo = depth->mutable_camera_in_world()->mutable_orientation();
  qo->set_w(q.w());
  qo->set_x(q.x());
  qo->set_y(q.y());
  qo->set_z(q.z());
  v1::CandidateSampler* sampler = req.mutable_sampler();
  sampler->mutable_pixel()->mutable_depth()->set_min(o_.target_depth_min);
  sampler->mutable_pixel()->mutable_depth()->set_max(o_.target_depth_max);
  sampler->mutable_duration()->set_min(o_.duration_min);
  sampler->mutable_duration()->set_max(o_.duration_max);
  sampler->set_end(v1::END_CONDITION_AT_REST);
  return req;
}

FlightResult Flight::Run() {
  FlightResult& r = result_;
  r.min_clearance = std::numeric_limits<double>::infinity();
  tracked_.hover = world_.start;
  direction_ = world_.initial_direction;
  const double tick = 1.0 / o_.rate_hz;
  const bool record_shots = r.index == 0 && o_.frames_per_report > 0;
  const int shot_every = std::max(1, static_cast<int>(std::lround(o_.rate_hz)));
  std::vector<double> latencies;
  bool finished = false;  // the stream's status is in
  grpc::ClientContext context;
  PrepareCall(&context, (o_.max_time_s * 20 + 60) * 1000);
  std::unique_ptr<Stream> stream = stub_->PlanStream(&context);
  Record(0);
  while (true) {
    const double tk = tick_index_ * tick;
    if (tk >= o_.max_time_s) {
      r.end = "timeout";
      break;
    }
    Frame frame;
    if (!Capture(tk, &frame)) break;
    v1::PlanResponse reply;
    double latency_ms = 0;
    if (!RoundTrip(stream.get(), frame.request, &reply, &latency_ms)) {
      finished = true;
      break;
    }
    latencies.push_back(latency_ms);
    const double delay_s =
        ((o_.sim_latency_ms >= 0 ? o_.sim_latency_ms : latency_ms) + o_.extra_delay_ms) / 1000;
    if (!FlyUntil(tk + delay_s)) break;
    LogStage(frame, reply, latency_ms);

    FlyFrameShot shot;
    const bool take_shot = record_shots && tick_index_ % shot_every == 0;
    if (take_shot) {
      const int factor = std::max(1, o_.width / 160);
      shot = Thumbnail(frame.depth, o_.width, o_.height, factor, o_.max_range);
      shot.t = tk;
      shot.found = reply.found();
    }
    if (reply.found()) {
      if (!SwitchPlan(frame, reply, take_shot ? &shot : nullptr)) break;
    } else {
      KeepPlan();
    }
    if (take_shot) r.shots.push_back(std::move(shot));
    if (AtGoal()) break;
    // The next frame: the first camera tick not before the reply's arrival.
    const uint64_t next_tick = std::max<uint64_t>(tick_index_ + 1, std::ceil(t_ / tick - 1e-9));
    r.frames_skipped += next_tick - tick_index_ - 1;
    tick_index_ = next_tick;
  }
  if (!finished) FinishStream(stream.get());
  Summarise(std::move(latencies));
  return r;
}

bool Flight::Capture(double tk, Frame* f) {
  FlightResult& r = result_;
  f->tk = tk;
  f->state = tracked_.At(tk);
  f->speed = f->state.velocity.norm();
  if (o_.guidance == "goal" && f->speed >= kAtRestSpeed) {
    Vec3 to_goal = world_.goal - f->state.position;
    to_goal.z() = 0;
    if (to_goal.norm() > 1e-6) direction_ = to_goal.normalized();
  }
  f->camera = LevelCamera(f->state.position, direction_);
  Random rng(Mix(o_.seed, r.index, tick_index_ + 1));
  RenderOptions render;
  render.max_range = o_.max_range;
  render.background = RenderOptions::Background::kMaxRange;
  if (o_.noise) {
    render.noise_sigma0 = o_.noise_sigma0;
    render.noise_sigma2 = o_.noise_sigma2;
    render.dropout = o_.dropout;
  }
  render.seed = rng.Next();
  Status s = RenderDepth(world_.obstacles_W, world_.meshes_W, f->camera, intrinsics_, render,
                         &f->depth);
  if (!s.ok()) {
    r.end = "error";
    r.error = "render: " + s.message();
    return false;
  }
  if (o_.noise) AddStructuredDropout(o_, rng, o_.width, o_.height, &f->depth);
  DepthPixels16 pixels;
  pixels.width = o_.width;
  pixels.height = o_.height;
  pixels.values.resize(f->depth.size());
  for (size_t i = 0; i < f->depth.size(); ++i) {
    const float z = f->depth[i];
    pixels.values[i] = z > 0 ? static_cast<uint16_t>(std::min(65535.0, std::round(z * 1000.0))) : 0;
  }
  std::string png;
  s = EncodeDepthPng(pixels, &png);
  if (!s.ok()) {
    r.end = "error";
    r.error = "png: " + s.message();
    return false;
  }
  f->estimate = f->state;
  for (int i = 0; i < 3; ++i) {
    f->estimate.position[i] += o_.state_noise_position * Normal(rng);
    f->estimate.velocity[i] += o_.state_noise_velocity * Normal(rng);
  }
  v1::PlanRequest& req = f->request;
  req = Request(f->estimate, f->camera, std::move(png));
  if (o_.guidance == "goal") {
    *req.mutable_cost()->mutable_goal()->mutable_goal() = ToProto(world_.goal);
  } else {
    *req.mutable_cost()->mutable_exploration()->mutable_direction() = ToProto(direction_);
  }
  req.mutable_budget()->set_time_ms(o_.budget_ms);
  req.mutable_budget()->set_max_candidates(o_.candidates);
  req.mutable_budget()->set_seed(rng.Next());
  req.set_frame_id(tick_index_ + 1);
  return true;
}

bool Flight::RoundTrip(Stream* stream, const v1::PlanRequest& req, v1::PlanResponse* reply,
                       double* latency_ms) {
  const auto sent = std::chrono::steady_clock::now();
  if (!stream->Write(req) || !stream->Read(reply)) {
    const grpc::Status status = stream->Finish();
    result_.end = "error";
    result_.error = "PlanStream: " + FormatRpcError(status);
    return false;
  }
  *latency_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - sent).count();
  return true;
}

bool Flight::FlyUntil(double arrival) {
  if (!Judge(t_, arrival)) {
    result_.end = "collision";
    return false;
  }
  t_ = arrival;
  Record(t_);
  return true;
}

void Flight::LogStage(const Frame& f, const v1::PlanResponse& reply, double latency_ms) {
  FlightResult& r = result_;
  FlyStage stage;
  stage.t = f.tk;
  stage.position = f.state.position;
  stage.speed = f.speed;
  stage.found = reply.found();
  stage.fallback = !reply.found();
  stage.latency_ms = latency_ms;
  stage.candidates = reply.stats().candidates();
  stage.pyramids = reply.stats().pyramids();
  stage.start_clearance = reply.depth_frame().start_clearance();
  r.stage_log.push_back(stage);
  ++r.stages;
  r.infeasible += reply.stats().infeasible();
  r.collision_free_candidates += reply.stats().collision_free();
  r.colliding_occupied += reply.stats().colliding_occupied();
  r.colliding_left_fov += reply.stats().colliding_left_field_of_view();
  r.colliding_no_pyramid += reply.stats().colliding_no_pyramid();
  r.colliding_refused += reply.stats().colliding_refused();
  for (const v1::Diagnostic& d : reply.diagnostics()) {
    ++r.diagnostics[DiagnosticName(d.code())];
    r.stage_log.back().diagnostic += (r.stage_log.back().diagnostic.empty() ? "" : ",") +
                                     DiagnosticName(d.code());
  }
}

bool Flight::SwitchPlan(const Frame& f, const v1::PlanResponse& reply, FlyFrameShot* shot) {
  FlightResult& r = result_;
  ++r.stages_found;
  stuck_ = 0;
  Tracked next;
  next.valid = true;
  next.traj = TrajectoryFromProto(reply.trajectory());
  next.t0 = f.tk;
  // The plan starts from the estimate; the vehicle flies it from where it is.
  next.traj.initial.position += f.state.position - f.estimate.position;
  // The switch moves the vehicle from the old plan's position to the new one's: that
  // straight segment is judged too, so no jump can pass through an obstacle unseen.
  const Vec3 from = tracked_.At(t_).position, to = next.At(t_).position;
  const double jump = (to - from).norm();
  r.max_switch_jump = std::max(r.max_switch_jump, jump);
  if (jump > 0) {
    constexpr double kJumpTime = 1e-3;  // s, nominal: only the swept segment matters
    const GroundTruthResult g = truth_.Check(
        Trajectory::ConstantVelocity(from, (to - from) / kJumpTime, kJumpTime), o_.radius,
        kTolerance);
    r.min_clearance = std::min(r.min_clearance, g.clearance);
    if (g.label != CollisionLabel::kFree) {
      r.collided = true;
      r.collision_time = t_;
      r.collision_point = from + (to - from) * std::clamp(
          std::isfinite(g.first_contact_time) ? g.first_contact_time / kJumpTime : 0.0, 0.0, 1.0);
      r.end = "collision";
      return false;
    }
  }
  tracked_ = next;
  Record(t_);
  if (shot) {
    const double factor = static_cast<double>(o_.width) / shot->width;
    for (int i = 0; i <= 40; ++i) {
      const Vec3 p_C = f.camera.R_WC.transpose() *
                       (next.traj.Position(next.traj.duration * i / 40) - f.camera.p_WC);
      if (p_C.z() <= 0.05) continue;
      const double u = intrinsics_.fx * p_C.x() / p_C.z() + intrinsics_.cx;
      const double v = intrinsics_.fy * p_C.y() / p_C.z() + intrinsics_.cy;
      shot->plan_px.emplace_back(u / factor, v / factor);
    }
  }
  return true;
}

void Flight::KeepPlan() {
  ++result_.fallbacks;
  if (tracked_.At(t_).velocity.norm() < kAtRestSpeed && ++stuck_ >= o_.stuck_stages) {
    direction_ = TurnRight(direction_);
    ++result_.turns;
    stuck_ = 0;
  }
}

bool Flight::AtGoal() {
  const Vec3 p = tracked_.At(t_).position;
  if ((p - world_.goal).norm() > world_.goal_radius) return false;
  result_.end = "goal";
  result_.reached_goal = true;
  return true;
}

void Flight::FinishStream(Stream* stream) {
  stream->WritesDone();
  const grpc::Status status = stream->Finish();
  if (!status.ok() && result_.end != "error" && result_.end != "collision") {
    result_.end = "error";
    result_.error = "PlanStream: " + FormatRpcError(status);
  }
}

void Flight::Summarise(std::vector<double> latencies) {
  FlightResult& r = result_;
  r.time_s = r.collided ? r.collision_time : t_;
  if (r.collided) r.path.push_back({r.collision_time, r.collision_point, 0});
  for (size_t i = 1; i < r.path.size(); ++i) {
    r.distance_m += (r.path[i].position - r.path[i - 1].position).norm();
  }
  for (const FlyStage& st : r.stage_log) r.top_speed = std::max(r.top_speed, st.speed);
  for (const FlyPathPoint& pp : r.path) r.top_speed = std::max(r.top_speed, pp.speed);
  r.mean_speed = r.time_s > 0 ? r.distance_m / r.time_s : 0;
  uint64_t candidates = 0, pyramids = 0, found_candidates = 0, found_pyramids = 0;
  for (const FlyStage& st : r.stage_log) {
    candidates += st.candidates;
    pyramids += st.pyramids;
    if (st.found) {
      found_candidates += st.candidates;
      found_pyramids += st.pyramids;
    }
  }
  if (r.stages > 0) {
    r.candidates_per_stage = static_cast<double>(candidates) / r.stages;
    r.pyramids_per_stage = static_cast<double>(pyramids) / r.stages;
  }
  if (r.stages_found > 0) {
    r.candidates_per_found_stage = static_cast<double>(found_candidates) / r.stages_found;
    r.pyramids_per_found_stage = static_cast<double>(found_pyramids) / r.stages_found;
  }
  std::sort(latencies.begin(), latencies.end());
  if (!latencies.empty()) {
    r.latency_p50_ms = NearestRankPercentile(latencies, 50);
    r.latency_p99_ms = NearestRankPercentile(latencies, 99);
  }
  const Vec3 final_position = r.path.empty() ? world_.start : r.path.back().position;
  r.goal_distance = (final_position - world_.goal).norm();
  r.route_length = RouteLength(world_);
  r.progress = r.reached_goal ? r.route_length : RouteProgress(world_, final_position);
  if (!std::isfinite(r.min_clearance)) r.min_clearance = 0;
  // Keep a few evenly spaced depth frames.
  if (static_cast<int>(r.shots.size()) > o_.frames_per_report) {
    std::vector<FlyFrameShot> kept;
    for (int i = 0; i < o_.frames_per_report; ++i) {
      kept.push_back(std::move(r.shots[(r.shots.size() - 1) * i / std::max(1, o_.frames_per_report - 1)]));
    }
    r.shots = std::move(kept);
  }
}

int CountAddresses(const std::string& target) {
  return 1 + static_cast<int>(std::count(target.begin(), target.end(), ','));
}

}  // namespace

std::string ValidateFlyOptions(const FlyOptions& o) {
  if (o.target.empty()) return "--target is required";
  if (o.flights < 1) return "--flights must be at least 1";
  if (o.parallel < 0 || o.parallel > 64) return "--parallel must be in [0, 64]";
  if (!(o.rate_hz > 0 && o.rate_hz <= 1000)) return "--rate must be in (0, 1000] Hz";
  if (o.width < 8 || o.height < 8 || o.width > 2048 || o.height > 2048) {
    return "--resolution: width and height must be in [8, 2048]";
  }
  if (!(o.focal_px > 0)) return "--focal must be positive";
  if (!(o.min_range > 0 && o.min_range < o.max_range)) {
    return "--min-range must be positive and below --max-range";
  }
  if (o.max_range > 65) return "--max-range must be at most 65 m (16-bit millimetres)";
  if (!(o.fov_free_within >= 0)) return "--fov-free-within must be >= 0";
  if (o.noise_sigma0 < 0 || o.noise_sigma2 < 0) return "--noise-sigma0 / --noise-sigma2 must be >= 0";
  if (!(o.dropout >= 0 && o.dropout <= 1)) return "--dropout must be in [0, 1]";
  if (!(o.edge_dropout >= 0 && o.edge_dropout <= 1)) return "--edge-dropout must be in [0, 1]";
  if (o.blobs < 0) return "--blobs must be >= 0";
  if (o.state_noise_position < 0 || o.state_noise_velocity < 0) {
    return "--state-noise-position / --state-noise-velocity must be >= 0";
  }
  if (o.budget_ms < 0) return "--budget-ms must be >= 0";
  if (o.budget_ms == 0 && o.candidates == 0) return "--budget-ms 0 needs --candidates > 0";
  if (!(o.target_depth_min > 0 && o.target_depth_min <= o.target_depth_max)) {
    return "--target-depth-min must be positive and at most --target-depth-max";
  }
  if (!(o.duration_min > 0 && o.duration_min <= o.duration_max)) {
    return "--duration-min must be positive and at most --duration-max";
  }
  if (o.guidance != "explore" && o.guidance != "goal") return "--guidance must be explore or goal";
  if (o.stuck_stages < 1) return "--stuck-stages must be at least 1";
  if (!(o.thrust_min >= 0 && o.thrust_max > o.thrust_min)) {
    return "--thrust-max must exceed --thrust-min (>= 0)";
  }
  if (!(o.body_rate_max > 0)) return "--body-rate-max must be positive";
  if (!(o.radius >= 0)) return "--radius must be >= 0";
  if (o.extra_delay_ms < 0) return "--extra-delay-ms must be >= 0";
  if (!(o.max_time_s > 0)) return "--max-time must be positive";
  return "";
}

std::string RunFlights(const FlyOptions& options, FlyReport* report) {
  const std::string problem = ValidateFlyOptions(options);
  if (!problem.empty()) return problem;
  report->options = options;
  report->flights.assign(options.flights, FlightResult());
  report->worlds.assign(options.flights, FlyWorld());
  std::vector<std::unique_ptr<GroundTruth>> truths(options.flights);
  for (int i = 0; i < options.flights; ++i) {
    const uint64_t world_seed = Mix(options.seed, i);
    std::string error = MakeFlyWorld(options.world, world_seed, options.overrides, &report->worlds[i]);
    if (!error.empty()) return error;
    const FlyWorld& w = report->worlds[i];
    Status s = GroundTruth::Create(w.obstacles_W, w.meshes_W, &truths[i]);
    if (!s.ok()) return "--world: " + s.message();
    if (truths[i]->SignedDistance(w.start, 0) - options.radius <= kTolerance) {
      return "--start: the vehicle (radius " + std::to_string(options.radius) +
             " m) at the start touches an obstacle";
    }
  }
  report->world = report->worlds[0];
  std::shared_ptr<grpc::Channel> channel = MakeChannel(options.target, /*own_connection=*/false);
  std::unique_ptr<v1::Planner::Stub> stub = v1::Planner::NewStub(channel);
  const int parallel = std::min(options.flights,
                                options.parallel > 0 ? options.parallel : CountAddresses(options.target));
  std::atomic<int> next{0};
  std::mutex print;
  const auto start = std::chrono::steady_clock::now();
  std::vector<std::thread> workers;
  for (int w = 0; w < parallel; ++w) {
    workers.emplace_back([&] {
      for (int i = next++; i < options.flights; i = next++) {
        Flight flight(options, report->worlds[i], *truths[i], i, Mix(options.seed, i), stub.get());
        report->flights[i] = flight.Run();
        if (!options.quiet) {
          const FlightResult& f = report->flights[i];
          std::lock_guard<std::mutex> lock(print);
          std::fprintf(stderr,
                       "flight %d: %s after %.1f s, %.1f m, top %.2f m/s, stages %llu (%.0f%% found)%s%s\n",
                       i, f.end.c_str(), f.time_s, f.distance_m, f.top_speed,
                       static_cast<unsigned long long>(f.stages),
                       f.stages ? 100.0 * f.stages_found / f.stages : 0.0,
                       f.error.empty() ? "" : ": ", f.error.c_str());
        }
      }
    });
  }
  for (std::thread& w : workers) w.join();
  report->wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return "";
}

int RunFlyCommand(const FlyOptions& options) {
  FlyReport report;
  const std::string error = RunFlights(options, &report);
  if (!error.empty()) {
    std::fprintf(stderr, "error: %s\n", error.c_str());
    return 2;
  }
  std::printf("%s", FlySummaryText(report).c_str());
  if (!options.report_json.empty()) {
    std::ofstream out(options.report_json);
    out << FlyReportToJson(report) << "\n";
    if (!out) {
      std::fprintf(stderr, "error: --report-json: cannot write %s\n", options.report_json.c_str());
      return 1;
    }
  }
  if (!options.report_html.empty()) {
    std::ofstream out(options.report_html);
    out << FlyReportToHtml(report);
    if (!out) {
      std::fprintf(stderr, "error: --report-html: cannot write %s\n", options.report_html.c_str());
      return 1;
    }
  }
  for (const FlightResult& f : report.flights) {
    if (f.collided || f.end == "error") return 1;
  }
  return 0;
}

}  // namespace rapidplan
