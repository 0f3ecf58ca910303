// Writes the hand-made seed corpus of every fuzz target into <out>/<target>/ (the committed
// fuzz/corpus/): small, valid inputs that reach deep into each target, which libFuzzer then
// mutates. Requests are written in protobuf text format here and serialized; kernel inputs use
// the byte layout of fuzz_bytes.h, value by value in the order each target reads them.
//
// Usage (from the repository root, after building build-fuzz/):
//   build-fuzz/fuzz/fuzz_make_seeds . fuzz/corpus
#include <google/protobuf/text_format.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "fuzz/fuzz_bytes.h"
#include "kernels/text.h"
#include "rapidplan/v1/planner.pb.h"
#include "scenes/depth_io.h"

namespace {

using rapidplan::fuzz::FuzzBytesWriter;

std::string g_out;

void Write(const std::string& target, const std::string& name, const std::string& bytes) {
  const std::string path = g_out + "/" + target + "/" + name;
  std::ofstream file(path, std::ios::binary | std::ios::trunc);
  file.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!file) {
    std::fprintf(stderr, "fuzz_make_seeds: cannot write %s\n", path.c_str());
    std::exit(1);
  }
}

// The file's bytes; exits with a message when it cannot be read.
std::string ReadOrExit(const std::string& path) {
  std::string bytes;
  if (!rapidplan::ReadFile(path, &bytes).ok()) {
    std::fprintf(stderr, "fuzz_make_seeds: cannot read %s\n", path.c_str());
    std::exit(1);
  }
  return bytes;
}

template <typename Message>
std::string FromText(const std::string& text) {
  Message message;
  if (!google::protobuf::TextFormat::ParseFromString(text, &message)) {
    std::fprintf(stderr, "fuzz_make_seeds: bad text proto:\n%s\n", text.c_str());
    std::exit(1);
  }
  return message.SerializeAsString();
}

// Raw little-endian pixel buffers for depth scenes, as text-format bytes literals.
std::string Escaped(const std::string& bytes) {
  std::string out;
  char buffer[8];
  for (unsigned char c : bytes) {
    std::snprintf(buffer, sizeof buffer, "\\%03o", c);
    out += buffer;
  }
  return out;
}

std::string Uint16Pixels(int width, int height) {
  std::string bytes;
  for (int row = 0; row < height; ++row) {
    for (int col = 0; col < width; ++col) {
      // A wall at 4 m with a nearer box at 1.5 m in the middle and a no-return corner.
      uint16_t mm = 4000;
      if (col >= width / 3 && col < 2 * width / 3 && row >= height / 3) mm = 1500;
      if (col == 0 && row == 0) mm = 0;
      bytes.push_back(static_cast<char>(mm & 0xff));
      bytes.push_back(static_cast<char>(mm >> 8));
    }
  }
  return bytes;
}

std::string Float32Pixels(int width, int height) {
  std::string bytes;
  for (int row = 0; row < height; ++row) {
    for (int col = 0; col < width; ++col) {
      float depth = col < width / 2 ? 3.0f : 6.0f;
      if (row == height - 1) depth = NAN;
      char raw[4];
      std::memcpy(raw, &depth, 4);
      bytes.append(raw, 4);
    }
  }
  return bytes;
}

std::string Png16(int width, int height) {
  rapidplan::DepthPixels16 image;
  image.width = width;
  image.height = height;
  for (int i = 0; i < width * height; ++i) image.values.push_back(static_cast<uint16_t>(1000 + 97 * i));
  std::string bytes;
  if (!rapidplan::EncodeDepthPng(image, &bytes).ok()) std::exit(1);
  return bytes;
}

const char* kLimits =
    "limits { thrust_min: 5 thrust_max: 30 body_rate_max: 20 radius: 0.1 min_section_time: 0.002 }";

void PlanRequests() {
  const std::string common = std::string(kLimits) +
      " gravity { z: -9.81 } sampler { box { min { x: -1 y: -2 z: -1 } max { x: 1.5 y: 2 z: 1 } }"
      " duration { min: 0.5 max: 2 } end: END_CONDITION_AT_REST } budget { max_candidates: 24 seed: 7 }";
  Write("fuzz_plan_request", "convex-shapes", FromText<rapidplan::v1::PlanRequest>(
      "state { position { x: -1.5 } velocity { x: 2 } } " + common +
      " sample_points: 5 convex {"
      "  obstacles { id: 'ball' sphere { center { x: 0.5 z: 0.2 } radius: 0.3 } }"
      "  obstacles { box { center { x: -0.6 y: 0.8 } half_extents { x: 0.2 y: 0.2 z: 1.5 }"
      "              orientation { w: 0.92 z: 0.38 } } }"
      "  obstacles { cylinder { base_center { y: -1 z: -1 } axis { z: 1 } radius: 0.2 height: 2 } }"
      "  obstacles { sphere { center { x: 2 } radius: 0.1 }"
      "              motion { coefficients { x: -4 z: 3 } coefficients { z: -4.905 } } }"
      "  bounds { center { } half_extents { x: 1.7 y: 2.7 z: 1.55 } } }"));
  // A cube as a polytope: six planes, eight vertices.
  std::string cube = "obstacles { polytope {";
  const char* normals[6] = {"x: 1", "x: -1", "y: 1", "y: -1", "z: 1", "z: -1"};
  for (const char* n : normals) cube += std::string(" planes { normal { ") + n + " } offset: 0.25 }";
  for (int i = 0; i < 8; ++i) {
    char v[96];
    std::snprintf(v, sizeof v, " vertices { x: %g y: %g z: %g }", i & 1 ? 0.25 : -0.25,
                  i & 2 ? 0.25 : -0.25, i & 4 ? 0.25 : -0.25);
    cube += v;
  }
  cube += " } }";
  Write("fuzz_plan_request", "convex-polytope-exploration", FromText<rapidplan::v1::PlanRequest>(
      "state { velocity { x: 1 } } " + common + " convex { " + cube + " }"
      " cost { exploration { direction { x: 1 } } }"));
  Write("fuzz_plan_request", "convex-goal-free-end", FromText<rapidplan::v1::PlanRequest>(
      "state { } " + std::string(kLimits) +
      " sampler { box { min { x: -2 y: -2 z: -1 } max { x: 2 y: 2 z: 1 } } duration { min: 1 max: 3 }"
      " end: END_CONDITION_FREE_VELOCITY_AND_ACCELERATION"
      " end_velocity { min { x: -1 } max { x: 1 } } }"
      " cost { goal { goal { x: 2 } jerk_weight: 0.01 } } budget { max_candidates: 16 }"
      " convex { obstacles { sphere { center { x: 1 } radius: 0.4 } } }"));
  const std::string depth_common = std::string(kLimits) +
      " gravity { y: 9.81 } sampler { pixel { depth { min: 1 max: 3 } } duration { min: 1 max: 3 }"
      " end: END_CONDITION_AT_REST } budget { max_candidates: 24 max_pyramids: 8 }";
  Write("fuzz_plan_request", "depth-uint16", FromText<rapidplan::v1::PlanRequest>(
      "state { velocity { z: 1 } } state_frame: FRAME_CAMERA " + depth_common +
      " depth { image { intrinsics { width: 16 height: 12 fx: 10 fy: 10 cx: 8 cy: 6 }"
      " encoding: DEPTH_ENCODING_UINT16 data: '" + Escaped(Uint16Pixels(16, 12)) + "' }"
      " max_range: 8 fov_free_within: 1 }"));
  Write("fuzz_plan_request", "depth-float32-world", FromText<rapidplan::v1::PlanRequest>(
      "state { position { x: 1 y: 2 z: 1 } velocity { x: 1 } } state_frame: FRAME_WORLD " +
      std::string(kLimits) +
      " gravity { z: -9.81 } sampler { pixel { depth { min: 1 max: 2.5 } } duration { min: 1 max: 2 } }"
      " budget { max_candidates: 16 } cost { exploration { direction { x: 1 } } }"
      " depth { image { intrinsics { width: 8 height: 6 fx: 6 fy: 6 cx: 4 cy: 3 }"
      " encoding: DEPTH_ENCODING_FLOAT32 data: '" + Escaped(Float32Pixels(8, 6)) + "' }"
      " no_return: NO_RETURN_FREE_TO_MAX_RANGE max_range: 7"
      " camera_in_world { position { x: 1 y: 2 z: 1 } orientation { w: 0.5 x: -0.5 y: 0.5 z: -0.5 } }"
      " camera_offset { x: 0.05 } }"));
  Write("fuzz_plan_request", "depth-png16", FromText<rapidplan::v1::PlanRequest>(
      "state { velocity { z: 0.5 } } " + depth_common +
      " depth { image { intrinsics { width: 6 height: 5 fx: 5 fy: 5 cx: 2.5 cy: 2 }"
      " encoding: DEPTH_ENCODING_PNG16 data: '" + Escaped(Png16(6, 5)) + "' } }"));
}

void CheckRequests() {
  const std::string items =
      " items { explicit { initial { position { x: -1.2 z: 0.2 } velocity { x: 1.2 } } duration: 2 } }"
      " items { generated { initial { position { x: -1 y: -2 } velocity { x: 0.5 y: 1 } }"
      "         spec { end_position { x: 1.2 y: 2 z: 0.5 } duration: 2.5 } } }"
      " items { generated { initial { position { x: -1 y: 2 } }"
      "         spec { end_position { x: 1 y: -2 } free_acceleration { x: true y: true z: true }"
      "                duration: 2 } } }";
  const std::string room =
      " convex { obstacles { sphere { center { x: 0.5 z: 0.2 } radius: 0.3 } }"
      " obstacles { box { center { x: -0.6 y: 0.8 } half_extents { x: 0.2 y: 0.2 z: 1.5 } } }"
      " obstacles { cylinder { base_center { x: 1 y: -1 z: -1 } axis { x: 0.1 z: 1 } radius: 0.2 height: 2 } }"
      " obstacles { sphere { center { x: 2 } radius: 0.1 }"
      "             motion { coefficients { x: -4 z: 3 } coefficients { z: -4.905 } } }"
      " bounds { half_extents { x: 1.7 y: 2.7 z: 1.55 } } }";
  Write("fuzz_check_request", "convex-fast", FromText<rapidplan::v1::CheckRequest>(
      std::string(kLimits) + room + items));
  Write("fuzz_check_request", "convex-ground-truth", FromText<rapidplan::v1::CheckRequest>(
      std::string(kLimits) + room + items + " ground_truth: true"));
  Write("fuzz_check_request", "mesh-ground-truth", FromText<rapidplan::v1::CheckRequest>(
      std::string(kLimits) +
      " convex { obstacles { mesh { vertices { x: 0 y: -1 z: -1 } vertices { x: 0 y: 1 z: -1 }"
      " vertices { x: 0 y: 0 z: 1 } indices: 0 indices: 1 indices: 2 } } }" + items +
      " skip_fast: true ground_truth: true ground_truth_tolerance: 0.001"));
  Write("fuzz_check_request", "depth-ground-truth", FromText<rapidplan::v1::CheckRequest>(
      std::string(kLimits) +
      " gravity { y: 9.81 } depth { image { intrinsics { width: 8 height: 6 fx: 6 fy: 6 cx: 4 cy: 3 }"
      " encoding: DEPTH_ENCODING_FLOAT32 data: '" + Escaped(Float32Pixels(8, 6)) + "' } max_range: 7 }"
      " items { explicit { initial { velocity { z: 1 } } duration: 1.5 } }"
      " items { generated { initial { velocity { z: 1 } } spec { end_position { x: 0.3 z: 2 } duration: 2 } } }"
      " ground_truth: true"));
}

void Texts(const std::string& repo) {
  for (const char* name : {"room.json", "stopping-prisms.json", "thrown-ball.json"}) {
    Write("fuzz_scene_json", name, ReadOrExit(repo + "/scenes/examples/" + name));
  }
  Write("fuzz_scene_json", "shapes.json",
        R"({"obstacles": [
  {"cylinder": {"base_center": [1, 0, -1], "axis": [0, 0.2, 1], "radius": 0.2, "height": 2}},
  {"box": {"center": [0, 2, 0], "half_extents": [0.25, 0.25, 2.5], "orientation": [0.9, 0, 0, 0.43]}},
  {"polytope": {"planes": [{"normal": [0, 0, -1], "offset": 0}, {"normal": [0, -1, 0], "offset": 0},
                           {"normal": [-1, 0, 0], "offset": 0}, {"normal": [1, 1, 1], "offset": 1}],
                "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]}}
]})");
  Write("fuzz_trajectory_json", "room-trajectories.json",
        ReadOrExit(repo + "/scenes/examples/room-trajectories.json"));
  Write("fuzz_trajectory_json", "flags.json",
        R"({"trajectories": [{"initial": {"position": [0, 0, 0]},
  "end": {"position": [2, 1, 0], "velocity": [1, 0, 0], "free_velocity": [false, false, true],
          "free_position": [false, true, false]}, "duration": 1.5}]})");
}

void DepthFiles(const std::string& repo) {
  // fuzz_depth_png: mode byte, expected width - 1, expected height - 1, then the PNG.
  Write("fuzz_depth_png", "strips-160x120-sized",
        std::string("\x01\x9f\x77", 3) + ReadOrExit(repo + "/scenes/examples/strips-160x120.png"));
  Write("fuzz_depth_png", "small-6x5", std::string("\x00\x05\x04", 3) + Png16(6, 5));
  Write("fuzz_depth_png", "small-6x5-sized", std::string("\x01\x05\x04", 3) + Png16(6, 5));
  rapidplan::DepthPixels32 image{3, 2, {1.5f, 0.0f, NAN, INFINITY, 2.25f, 10.0f}};
  std::string bytes;
  if (!rapidplan::EncodeDepthFloat(image, &bytes).ok()) std::exit(1);
  Write("fuzz_depth_float", "small-3x2", bytes);
  rapidplan::DepthPixels32 one{2, 1, {1.5f, 0.0f}};
  if (!rapidplan::EncodeDepthFloat(one, &bytes).ok()) std::exit(1);
  Write("fuzz_depth_float", "doc-2x1", bytes);
}

void Kernels() {
  {  // fuzz_roots: mode, degree, c0..c4, lo, hi
    struct Case { const char* name; int degree; double c[5]; double lo, hi; };
    const Case cases[] = {
        {"quartic-four-roots", 4, {24, -50, 35, -10, 1}, 0, 5},           // (t-1)(t-2)(t-3)(t-4)
        {"double-root", 2, {1, -2, 1, 0, 0}, -3, 3},                      // (t-1)^2
        {"cubic-tiny-leading", 4, {-1, 0, 0, 1, 1e-13}, -10, 10},
        {"triple-root", 3, {-0.125, 0.75, -1.5, 1, 0}, 0, 1},             // (t-0.5)^3
    };
    for (const Case& c : cases) {
      FuzzBytesWriter w;
      w.Byte(0);
      w.Int(0, 4, c.degree);
      for (double ck : c.c) w.Scaled(30, ck);
      w.Scaled(12, c.lo);
      w.Scaled(12, c.hi);
      Write("fuzz_roots", c.name, w.bytes());
    }
    FuzzBytesWriter w;  // non-finite mode: a NaN coefficient
    w.Byte(1);
    w.Int(0, 4, 3);
    w.AnyScaled(300, 1);
    w.AnyNaN();
    for (int k = 0; k < 3; ++k) w.AnyScaled(300, 2);
    w.AnyScaled(300, -1);
    w.AnyInf(false);
    Write("fuzz_roots", "nan-coefficient", w.bytes());
  }
  auto vec = [](FuzzBytesWriter& w, int max_exp, double x, double y, double z) {
    w.Scaled(max_exp, x);
    w.Scaled(max_exp, y);
    w.Scaled(max_exp, z);
  };
  {  // fuzz_feasibility: a hover-to-point primitive (mode 0) and explicit coefficients (mode 1)
    for (int mode = 0; mode < 2; ++mode) {
      FuzzBytesWriter w;
      w.Byte(static_cast<uint8_t>(mode));
      vec(w, 3, 0, 0, 0);
      vec(w, 3, 1, 0, 0);
      vec(w, 3, 0, 0, 0);
      if (mode == 1) {
        vec(w, 6, 30, 0, -10);
        vec(w, 6, -12, 3, 0);
        vec(w, 6, 1, 0, 2);
        w.Real(0, 60, 1.5);
      } else {
        vec(w, 3, 2, 1, 0.5);
        vec(w, 3, 0, 0, 0);
        vec(w, 3, 0, 0, 0);
        w.Byte(0);
        w.Byte(0);
        w.Real(-12, std::log10(60.0), std::log10(2.0));
      }
      vec(w, 2, 0, 0, -9.81);
      w.Real(0, 20, 5);
      w.Real(1e-3, 40, 25);
      w.Real(1e-3, 40, 20);
      w.Real(1e-4, 0.1, 0.002);
      vec(w, 2, 0, 0, 0);
      for (int i = 0; i < 3; ++i) w.Real(1e-3, 50, 3);
      w.Real(-1, 1, 1);
      for (int i = 0; i < 3; ++i) w.Real(-1, 1, 0);
      w.Real(0, 1, 0.1);
      Write("fuzz_feasibility", mode == 0 ? "primitive" : "explicit", w.bytes());
    }
  }
  {  // fuzz_convex: one seed per shape, on a path through the shape's neighbourhood
    for (int kind = 0; kind < 4; ++kind) {
      FuzzBytesWriter w;
      w.Byte(0);
      vec(w, 1, -2, 0.3, 0);
      vec(w, 1, 2, 0, 0);
      vec(w, 1, 0, 0, 0);
      vec(w, 3, 0, 0, 0);
      vec(w, 2, 0, 0, 0);
      vec(w, 2, 0, 0, 0);
      w.Real(1e-3, 10, 2);
      w.Real(0, 1, 0.1);
      w.Real(1e-4, 0.05, 0.002);
      w.Int(1, 4, kind == 3 ? 2 : 1);
      for (int n = 0; n < (kind == 3 ? 2 : 1); ++n) {
        const int k = n == 0 ? kind : 0;
        w.Int(0, 3, k);
        vec(w, 1, 0, 0, 0);
        switch (k) {
          case 0: w.Real(1e-3, 3, 0.25); break;
          case 1:
            vec(w, 0, 0.9, 0, 0);  // quaternion w, x, y, z (4 values)
            w.Scaled(0, 0.43);
            for (int i = 0; i < 3; ++i) w.Real(1e-3, 3, 0.2);
            break;
          case 2:
            vec(w, 0, 0, 0.3, 1);
            w.Real(1e-3, 3, 0.2);
            w.Real(1e-3, 3, 1);
            break;
          default:
            vec(w, 0, 0, 0, 0);
            vec(w, 0, 0.5, 0, 0);
            vec(w, 0, 0, 0.5, 0);
            vec(w, 0, 0, 0, 0.5);
            break;
        }
        w.Bool(n == 1);  // the second obstacle moves
        if (n == 1) {
          vec(w, 1, 0, 0.5, 0);
          for (int m = 0; m < 4; ++m) vec(w, 1, 0, 0, 0);
        }
      }
      const char* names[4] = {"sphere", "box", "cylinder", "tetrahedron-and-moving-sphere"};
      Write("fuzz_convex", names[kind], w.bytes());
    }
  }
  {  // fuzz_pyramid: 8 x 6 image, wall at 4 m with a near block, two trajectories
    FuzzBytesWriter w;
    w.Byte(0);
    w.Int(1, 16, 8);
    w.Int(1, 16, 6);
    w.Real(0.5, 2, 0.75);   // fx / width
    w.Real(0.5, 2, 0.75);   // fy / height
    w.Real(-1, 8, 3.5);
    w.Real(-1, 6, 2.5);
    w.Real(0.01, 1, 0.1);   // min_range
    w.Real(0.01, 15, 9.9);  // max_range - min_range
    w.Real(0, 3, 1);        // l
    w.Bool(false);
    for (int row = 0; row < 6; ++row) {
      for (int col = 0; col < 8; ++col) {
        if (row == 0 && col == 7) {
          w.Byte(1);  // NaN
          continue;
        }
        w.Byte(4);
        w.Real(0.05, 12, col >= 5 && row >= 3 ? 1.5 : 4.0);
      }
    }
    w.Real(0, 0.5, 0.1);
    w.Int(0, 8, 0);
    w.Real(1e-4, 0.05, 0.002);
    w.Bool(true);
    w.Int(1, 4, 2);
    w.Byte(1);  // to a pixel, at rest
    w.Real(-1, 8, 3.5);
    w.Real(-1, 6, 2.5);
    w.Real(0.05, 12, 2.5);
    vec(w, 1, 0, 0, 1);
    w.Real(0.05, 5, 2);
    w.Byte(0);  // explicit coefficients
    vec(w, 1, 0.2, 0, 1);
    vec(w, 1, 0, 0, 0);
    vec(w, 3, 0, 0, 0);
    vec(w, 2, 0, 0, 0);
    vec(w, 2, 0, 0, 0);
    w.Real(1e-3, 5, 1.5);
    Write("fuzz_pyramid", "wall-and-block", w.bytes());
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: fuzz_make_seeds REPO_ROOT OUT_DIR (e.g. . fuzz/corpus)\n");
    return 2;
  }
  g_out = argv[2];
  PlanRequests();
  CheckRequests();
  Texts(argv[1]);
  DepthFiles(argv[1]);
  Kernels();
  return 0;
}
