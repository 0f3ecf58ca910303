add_executable(rapidplan-bench-micro micro_bench.cc)
target_link_libraries(rapidplan-bench-micro PRIVATE rapidplan_scenes benchmark::benchmark)

add_executable(rapidplan-bench-paper paper_bench.cc)
target_link_libraries(rapidplan-bench-paper PRIVATE rapidplan_scenes CLI11::CLI11
                      nlohmann_json::nlohmann_json)

add_executable(rapidplan-bench-batch batch_bench.cc)
target_link_libraries(rapidplan-bench-batch PRIVATE rapidplan_scenes nlohmann_json::nlohmann_json
                      Threads::Threads)

# Measurements of the service through the real server (GoogleTest cases that print, not tests:
# never registered with ctest). Needs what the tests need.
if(RAPIDPLAN_BUILD_TESTS)
  add_executable(rapidplan-bench-service-probes service_probes.cc)
  target_include_directories(rapidplan-bench-service-probes PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(rapidplan-bench-service-probes PRIVATE rapidplan_wire rapidplan_scenes
                        rapidplan_service gRPC::grpc++ ZLIB::ZLIB GTest::gtest GTest::gtest_main)
  target_compile_definitions(rapidplan-bench-service-probes PRIVATE
                             RAPIDPLAN_SERVER_BINARY="$<TARGET_FILE:rapidplan-server>")
  add_dependencies(rapidplan-bench-service-probes rapidplan-server)
endif()
