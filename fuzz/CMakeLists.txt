# libFuzzer targets (see docs/testing.md, "Fuzzing"). Built only with -DRAPIDPLAN_FUZZ=ON and
# clang (scripts/fuzz configures build-fuzz/ that way); fuzz/instrument.cmake has instrumented
# every library they link.
set(RAPIDPLAN_FUZZ_TARGETS
  fuzz_plan_request       # PlanRequest bytes -> validation -> conversion -> tiny Plan -> reply
  fuzz_check_request      # CheckRequest bytes -> validation -> conversion -> tiny Check -> reply
  fuzz_label_request      # LabelRequest bytes -> validation -> Label's labels = Check's -> columns
  fuzz_request_walk       # request bytes -> server/parse_cost.h's bound vs protobuf's parse
  fuzz_scene_json         # scenes/scene_json.h, with a write / re-read round trip
  fuzz_trajectory_json    # scenes/trajectory_json.h
  fuzz_depth_png          # scenes/depth_io.h: PNG16 decoding (+ encode round trip)
  fuzz_depth_float        # scenes/depth_io.h: RPDEPTH1 decoding (+ encode round trip)
  fuzz_roots              # kernels/polynomial_roots.h
  fuzz_feasibility        # kernels/feasibility.h (+ the min-jerk primitive, StaysInBox)
  fuzz_convex             # kernels/convex_obstacle.h: Algorithm 1
  fuzz_pyramid            # kernels/pyramid.h: Algorithm 2 on a small image from the bytes
)
foreach(target IN LISTS RAPIDPLAN_FUZZ_TARGETS)
  add_executable(${target} ${target}.cc)
  target_link_libraries(${target} PRIVATE rapidplan_wire rapidplan_scenes rapidplan_kernels)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
add_custom_target(fuzz_targets DEPENDS ${RAPIDPLAN_FUZZ_TARGETS})

# Writes the hand-made seed corpus (fuzz/corpus/<target>/); not a fuzzer. Run by hand after
# changing a seed: build-fuzz/fuzz/fuzz_make_seeds fuzz/corpus
add_executable(fuzz_make_seeds make_seeds.cc)
target_link_libraries(fuzz_make_seeds PRIVATE rapidplan_wire rapidplan_scenes rapidplan_kernels)
