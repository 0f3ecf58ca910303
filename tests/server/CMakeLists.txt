# Server tests beyond server_e2e_test (registered in ../CMakeLists.txt).
rapidplan_test(server_units_test LABEL unit server_units_test.cc LIBS rapidplan_service)
# The wire conversion and the kernels refuse alike (no server).
rapidplan_test(validation_parity_test LABEL unit validation_parity_test.cc LIBS rapidplan_wire rapidplan_scenes)

# End to end: each starts the real rapidplan-server binary on a loopback port.
foreach(name server_hardening_test server_stream_test server_tls_test server_simd_test
             server_threads_test server_depth_real_test server_label_test
             server_limits_test server_memory_test)
  rapidplan_test(${name} LABEL e2e ${name}.cc LIBS rapidplan_wire rapidplan_scenes gRPC::grpc++)
  target_compile_definitions(${name} PRIVATE
                             RAPIDPLAN_SERVER_BINARY="$<TARGET_FILE:rapidplan-server>"
                             RAPIDPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(${name} rapidplan-server)
endforeach()
# The disconnecting client of Faults.DisconnectedClientFreesItsSlot is the real client.
target_compile_definitions(server_hardening_test PRIVATE
                           RAPIDPLAN_CLIENT_BINARY="$<TARGET_FILE:rapidplan-client>")
add_dependencies(server_hardening_test rapidplan-client)
find_package(PNG REQUIRED)
target_link_libraries(server_limits_test PRIVATE rapidplan_service PNG::PNG ZLIB::ZLIB)
target_link_libraries(server_memory_test PRIVATE rapidplan_service ZLIB::ZLIB)

# The soak's hostile client (scripts/soak --hostile, and HostileMix below); not a test itself.
add_executable(soak_hostile soak_hostile.cc)
target_link_libraries(soak_hostile PRIVATE rapidplan_wire rapidplan_scenes gRPC::grpc++ ZLIB::ZLIB)
# The hostile mix under RLIMIT_AS 1 GiB (HostileMix in server_memory_test).
target_compile_definitions(server_memory_test PRIVATE
                           RAPIDPLAN_HOSTILE_BINARY="$<TARGET_FILE:soak_hostile>")
add_dependencies(server_memory_test soak_hostile)

# server/wire.h on its own: conversion round trips and the validation rules, no server.
rapidplan_test(wire_test LABEL unit wire_test.cc LIBS rapidplan_wire rapidplan_scenes)
