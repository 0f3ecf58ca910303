// Fuzz target: the minimum-jerk primitive, input feasibility and the room-box check
// (kernels/min_jerk.h, kernels/feasibility.h) within the preconditions the wire layer enforces
// (finite values of magnitude <= 1e12, 0 < duration <= 60 s, min_section_time >= 1e-4 s).
//
// Checked: FEASIBLE is never wrong (thrust within [thrust_min, thrust_max] and body rate
// |j x f| / |f|^2 <= body_rate_max at dense samples, up to rounding), StaysInBox = true means
// every sample is inside the shrunk box, and the batched test (CheckInputFeasibilityBlock) gives
// the scalar label (fuzz/batched_oracle.h; one SIMD target per input, picked by a byte). Trajectories whose coefficients overflow (the primitive
// with a tiny duration) are outside the kernels' preconditions and only have to not crash.
// Input: a mode byte (bit 0: explicit coefficients, else the primitive), the state, the end
// state or coefficients, the duration, gravity, limits, the box.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include <Eigen/Geometry>

#include "fuzz/batched_oracle.h"
#include "fuzz/fuzz_bytes.h"
#include "kernels/feasibility.h"
#include "kernels/min_jerk.h"

namespace {

using rapidplan::Trajectory;
using rapidplan::Vec3;
using rapidplan::fuzz::FuzzBytes;

Vec3 ReadVec(FuzzBytes& in, int max_exp) {
  const double x = in.Scaled(max_exp), y = in.Scaled(max_exp), z = in.Scaled(max_exp);
  return {x, y, z};
}

bool Finite(const Trajectory& t) {
  return t.initial.position.allFinite() && t.initial.velocity.allFinite() &&
         t.initial.acceleration.allFinite() && t.alpha.allFinite() && t.beta.allFinite() &&
         t.gamma.allFinite() && std::isfinite(t.duration);
}

void Print(const char* what, const Trajectory& t) {
  std::fprintf(stderr, "fuzz_feasibility: %s\n  p0 %.17g %.17g %.17g  v0 %.17g %.17g %.17g  "
               "a0 %.17g %.17g %.17g\n  alpha %.17g %.17g %.17g  beta %.17g %.17g %.17g  "
               "gamma %.17g %.17g %.17g  T %.17g\n", what,
               t.initial.position.x(), t.initial.position.y(), t.initial.position.z(),
               t.initial.velocity.x(), t.initial.velocity.y(), t.initial.velocity.z(),
               t.initial.acceleration.x(), t.initial.acceleration.y(), t.initial.acceleration.z(),
               t.alpha.x(), t.alpha.y(), t.alpha.z(), t.beta.x(), t.beta.y(), t.beta.z(),
               t.gamma.x(), t.gamma.y(), t.gamma.z(), t.duration);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  FuzzBytes in(data, size);
  const uint8_t mode = in.Byte();
  rapidplan::VehicleState start;
  start.position = ReadVec(in, 3);
  start.velocity = ReadVec(in, 3);
  start.acceleration = ReadVec(in, 3);
  Trajectory traj;
  if (mode & 1) {
    traj.initial = start;
    traj.alpha = ReadVec(in, 6);
    traj.beta = ReadVec(in, 6);
    traj.gamma = ReadVec(in, 6);
    traj.duration = in.Real(0, 60);
  } else {
    rapidplan::EndState end;
    end.position = ReadVec(in, 3);
    end.velocity = ReadVec(in, 3);
    end.acceleration = ReadVec(in, 3);
    const uint8_t free_bits = in.Byte(), free_bits2 = in.Byte();
    for (int i = 0; i < 3; ++i) {
      end.free_position[i] = (free_bits >> i) & 1;
      end.free_velocity[i] = (free_bits >> (i + 3)) & 1;
      end.free_acceleration[i] = (free_bits2 >> i) & 1;
    }
    // Durations down to ~1e-12 s: the wire layer only requires > 0.
    const double duration = std::pow(10.0, in.Real(-12, std::log10(60.0)));
    traj = rapidplan::MinJerkTrajectory(start, end, duration);
    (void)traj.Cost();
  }
  if (!(traj.duration > 0)) traj.duration = 1e-3;
  const Vec3 gravity = ReadVec(in, 2);
  rapidplan::VehicleLimits limits;
  limits.thrust_min = in.Real(0, 20);
  limits.thrust_max = limits.thrust_min + in.Real(1e-3, 40);
  limits.body_rate_max = in.Real(1e-3, 40);
  limits.min_section_time = in.Real(1e-4, 0.1);
  rapidplan::OrientedBox box;
  box.center = ReadVec(in, 2);
  box.half_extents = Vec3(in.Real(1e-3, 50), in.Real(1e-3, 50), in.Real(1e-3, 50));
  const Eigen::Quaterniond q(in.Real(-1, 1), in.Real(-1, 1), in.Real(-1, 1), in.Real(-1, 1));
  if (q.norm() > 1e-3) box.R_WB = q.normalized().toRotationMatrix();
  const double margin = in.Real(0, 1);
  const uint8_t active_low = in.Byte(), active_high = in.Byte(), count_byte = in.Byte();
  const uint8_t target_pick = in.Byte();

  if (!Finite(traj)) {
    // Outside the preconditions: exercise for crashes and sanitizer reports only.
    (void)rapidplan::CheckInputFeasibility(traj, gravity, limits);
    (void)rapidplan::StaysInBox(traj, box, margin);
    return 0;
  }

  const rapidplan::Feasibility feasible = rapidplan::CheckInputFeasibility(traj, gravity, limits);
  const bool in_box = rapidplan::StaysInBox(traj, box, margin);

  // The scalar recursion can reach T / min_section_time leaves, up to ~2^19 here. Beyond 2^14
  // the lanes hand any tree that deep to the scalar kernel (kMaxFeasibilityDepth), so the oracle
  // would compare the scalar kernel with itself at the cost of seconds: it is skipped there, and
  // a few lanes and one target per input keep the rest within the fuzzer's time limit.
  if (traj.duration / limits.min_section_time <= 16384) {
    const bool deep = traj.duration / limits.min_section_time > 1024;
    const rapidplan::fuzz::BatchedBlock batch(traj, active_low, active_high, count_byte,
                                              deep ? 4 : rapidplan::kBatchBlock);
    rapidplan::Feasibility expected[rapidplan::kBatchBlock];
    for (int k = 0; k < rapidplan::kBatchBlock; ++k) {
      if (batch.Labelled(k)) expected[k] = rapidplan::CheckInputFeasibility(batch.lanes[k], gravity, limits);
    }
    batch.OnOneTarget(target_pick, [&](const std::string& target) {
      // An out-of-range value in the lanes it must not write (compared as bytes, not as enum).
      rapidplan::Feasibility got[rapidplan::kBatchBlock];
      std::memset(got, 0x5a, sizeof got);
      rapidplan::CheckInputFeasibilityBlock(batch.block, gravity, limits, batch.active, got, nullptr);
      for (int k = 0; k < rapidplan::kBatchBlock; ++k) {
        if (!batch.Labelled(k)) {
          rapidplan::Feasibility sentinel;
          std::memset(&sentinel, 0x5a, sizeof sentinel);
          if (std::memcmp(&got[k], &sentinel, sizeof sentinel) != 0) {
            rapidplan::fuzz::UntouchedLaneWritten("fuzz_feasibility", target, k);
          }
          continue;
        }
        if (got[k] != expected[k]) {
          Print("batched label differs", batch.lanes[k]);
          rapidplan::fuzz::BatchedMismatch("fuzz_feasibility", "feasibility", target, k,
                                           rapidplan::ToString(got[k]),
                                           rapidplan::ToString(expected[k]), batch.lanes[k].duration);
        }
      }
    });
  }

  constexpr int kSamples = 1000;
  for (int i = 0; i <= kSamples; ++i) {
    const double t = traj.duration * i / kSamples;
    if (feasible == rapidplan::Feasibility::kFeasible) {
      const Vec3 a = traj.Acceleration(t);
      const Vec3 thrust = a - gravity;
      const double f = thrust.norm();
      // Rounding of a - g and of the polynomial itself.
      const double tol = 1e-9 * (a.norm() + gravity.norm() + limits.thrust_max) + 1e-12;
      if (f < limits.thrust_min - tol || f > limits.thrust_max + tol) {
        Print("FEASIBLE but the thrust leaves [thrust_min, thrust_max]", traj);
        std::fprintf(stderr, "  t %.17g thrust %.17g limits [%.17g, %.17g] g %.17g %.17g %.17g\n",
                     t, f, limits.thrust_min, limits.thrust_max, gravity.x(), gravity.y(),
                     gravity.z());
        std::abort();
      }
      if (f > 1e-6) {
        const Vec3 j = traj.Jerk(t);
        const double rate = j.cross(thrust).norm() / (f * f);
        const double rate_tol = 1e-9 * (limits.body_rate_max + j.norm() * tol / (f * f)) + 1e-12;
        if (rate > limits.body_rate_max + rate_tol) {
          Print("FEASIBLE but the body rate exceeds body_rate_max", traj);
          std::fprintf(stderr, "  t %.17g rate %.17g limit %.17g\n", t, rate,
                       limits.body_rate_max);
          std::abort();
        }
      }
    }
    if (in_box) {
      const Vec3 p_B = box.R_WB.transpose() * (traj.Position(t) - box.center);
      const double scale = traj.Position(t).norm() + box.center.norm() + 1;
      for (int k = 0; k < 3; ++k) {
        if (std::fabs(p_B[k]) > box.half_extents[k] - margin + 1e-9 * scale) {
          Print("StaysInBox says inside but a sample is outside", traj);
          std::fprintf(stderr, "  t %.17g axis %d |p| %.17g limit %.17g\n", t, k,
                       std::fabs(p_B[k]), box.half_extents[k] - margin);
          std::abort();
        }
      }
    }
  }
  return 0;
}
