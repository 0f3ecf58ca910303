# Proto <-> kernel conversion and validation; the client links it too.
add_library(rapidplan_wire STATIC wire.cc png_guard.cc parse_cost.cc)
find_package(ZLIB REQUIRED)
target_link_libraries(rapidplan_wire PUBLIC rapidplan_kernels rapidplan_scenes rapidplan_proto
                      PRIVATE ZLIB::ZLIB)

add_library(rapidplan_service STATIC planner_service.cc label_service.cc admission.cc stats.cc metrics_http.cc
            request_budget.cc)
target_link_libraries(rapidplan_service PUBLIC rapidplan_wire Threads::Threads PRIVATE spdlog::spdlog)
target_compile_definitions(rapidplan_service PRIVATE RAPIDPLAN_VERSION="${PROJECT_VERSION}")

add_executable(rapidplan-server main.cc server_options.cc listener_guard.cc capped_listener.cc memory_trim.cc)
target_link_libraries(rapidplan-server PRIVATE rapidplan_service gRPC::grpc++_reflection
                      CLI11::CLI11 spdlog::spdlog)
target_compile_definitions(rapidplan-server PRIVATE RAPIDPLAN_VERSION="${PROJECT_VERSION}")
