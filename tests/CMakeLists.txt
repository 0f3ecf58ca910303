include(GoogleTest)

# Every test carries one ctest label (docs/testing-infrastructure.md):
#   unit  in-process, no server or other binary started; `scripts/test --quick` runs these
#   e2e   starts the real server, the client binary or another program
#   slow  in-process like unit, but over ~20 s of cases in all on a 2-core machine
# The target rapidplan_unit_tests builds the unit binaries only (scripts/sanitize builds it).
add_custom_target(rapidplan_unit_tests)

# rapidplan_test(NAME SOURCES... LABEL unit|e2e|slow [LIBS libs...]): one GoogleTest binary, its
# cases discovered by ctest with the label.
function(rapidplan_test name)
  cmake_parse_arguments(ARG "" "LABEL" "LIBS" ${ARGN})
  if(NOT ARG_LABEL MATCHES "^(unit|e2e|slow)$")
    message(FATAL_ERROR "rapidplan_test(${name}): LABEL unit, e2e or slow, not '${ARG_LABEL}'")
  endif()
  add_executable(${name} ${ARG_UNPARSED_ARGUMENTS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${ARG_LABEL})
  if(ARG_LABEL STREQUAL "unit")
    add_dependencies(rapidplan_unit_tests ${name})
  endif()
endfunction()

rapidplan_test(polynomial_roots_test LABEL unit kernels/polynomial_roots_test.cc LIBS rapidplan_kernels)
add_subdirectory(client)
add_subdirectory(server)
add_subdirectory(python)
rapidplan_test(min_jerk_test LABEL unit kernels/min_jerk_test.cc LIBS rapidplan_kernels)
rapidplan_test(feasibility_test LABEL unit kernels/feasibility_test.cc LIBS rapidplan_scenes)
rapidplan_test(convex_obstacle_test LABEL slow kernels/convex_obstacle_test.cc LIBS rapidplan_scenes)
rapidplan_test(polytope_test LABEL unit kernels/polytope_test.cc LIBS rapidplan_kernels)
rapidplan_test(planner_test LABEL unit kernels/planner_test.cc LIBS rapidplan_kernels rapidplan_scenes)
rapidplan_test(server_e2e_test LABEL e2e server/server_e2e_test.cc
               LIBS rapidplan_wire rapidplan_scenes gRPC::grpc++)
target_compile_definitions(server_e2e_test PRIVATE
                           RAPIDPLAN_SERVER_BINARY="$<TARGET_FILE:rapidplan-server>")
add_dependencies(server_e2e_test rapidplan-server)
rapidplan_test(scene_json_test LABEL unit scenes/scene_json_test.cc LIBS rapidplan_scenes)
target_compile_definitions(scene_json_test PRIVATE RAPIDPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
rapidplan_test(obstacle_index_test LABEL unit kernels/obstacle_index_test.cc LIBS rapidplan_kernels rapidplan_scenes)
rapidplan_test(ground_truth_test LABEL unit kernels/ground_truth_test.cc LIBS rapidplan_scenes)
rapidplan_test(obj_mesh_test LABEL unit scenes/obj_mesh_test.cc LIBS rapidplan_scenes)
rapidplan_test(trajectory_json_test LABEL unit scenes/trajectory_json_test.cc LIBS rapidplan_scenes)
rapidplan_test(depth_ground_truth_test LABEL unit kernels/depth_ground_truth_test.cc LIBS rapidplan_kernels)
find_package(PNG REQUIRED)
rapidplan_test(depth_io_test LABEL unit scenes/depth_io_test.cc LIBS rapidplan_scenes PNG::PNG)
rapidplan_test(depth_image_test LABEL unit kernels/depth_image_test.cc LIBS rapidplan_kernels)
rapidplan_test(pyramid_test LABEL unit kernels/pyramid_test.cc LIBS rapidplan_kernels rapidplan_scenes)
rapidplan_test(rappids_soundness_test LABEL unit kernels/rappids_soundness_test.cc LIBS rapidplan_kernels rapidplan_scenes)
rapidplan_test(depth_render_test LABEL unit kernels/depth_render_test.cc LIBS rapidplan_kernels rapidplan_scenes)
rapidplan_test(batch_kernels_test LABEL unit kernels/batch_kernels_test.cc LIBS rapidplan_kernels rapidplan_scenes)
rapidplan_test(batch_planner_test LABEL unit kernels/batch_planner_test.cc LIBS rapidplan_kernels rapidplan_scenes)
rapidplan_test(check_trajectories_test LABEL unit kernels/check_trajectories_test.cc LIBS rapidplan_kernels rapidplan_scenes)
rapidplan_test(plan_diagnostics_test LABEL unit kernels/plan_diagnostics_test.cc LIBS rapidplan_kernels)
rapidplan_test(validate_test LABEL unit kernels/validate_test.cc LIBS rapidplan_kernels rapidplan_scenes)
rapidplan_test(status_test LABEL unit kernels/status_test.cc LIBS rapidplan_core)
