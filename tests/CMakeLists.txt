include(GoogleTest)

# rapidplan_test(NAME SOURCES... [LIBS libs...]): one GoogleTest binary, its cases discovered by ctest.
function(rapidplan_test name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${ARG_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

rapidplan_test(polynomial_roots_test kernels/polynomial_roots_test.cc LIBS rapidplan_kernels)
add_subdirectory(client)
rapidplan_test(min_jerk_test kernels/min_jerk_test.cc LIBS rapidplan_kernels)
rapidplan_test(feasibility_test kernels/feasibility_test.cc LIBS rapidplan_kernels)
rapidplan_test(convex_obstacle_test kernels/convex_obstacle_test.cc LIBS rapidplan_kernels)
rapidplan_test(polytope_test kernels/polytope_test.cc LIBS rapidplan_kernels)
rapidplan_test(planner_test kernels/planner_test.cc LIBS rapidplan_kernels rapidplan_scenes)
rapidplan_test(server_e2e_test server/server_e2e_test.cc
               LIBS rapidplan_wire rapidplan_scenes gRPC::grpc++)
target_compile_definitions(server_e2e_test PRIVATE
                           RAPIDPLAN_SERVER_BINARY="$<TARGET_FILE:rapidplan-server>")
add_dependencies(server_e2e_test rapidplan-server)
rapidplan_test(scene_json_test scenes/scene_json_test.cc LIBS rapidplan_scenes)
target_compile_definitions(scene_json_test PRIVATE RAPIDPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
rapidplan_test(obstacle_index_test kernels/obstacle_index_test.cc LIBS rapidplan_kernels rapidplan_scenes)
rapidplan_test(ground_truth_test kernels/ground_truth_test.cc LIBS rapidplan_kernels)
rapidplan_test(obj_mesh_test scenes/obj_mesh_test.cc LIBS rapidplan_scenes)
rapidplan_test(trajectory_json_test scenes/trajectory_json_test.cc LIBS rapidplan_scenes)
