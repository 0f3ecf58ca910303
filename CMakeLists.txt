cmake_minimum_required(VERSION 3.25)
project(rapidplan VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

# No -march=native: Highway's dynamic dispatch picks the instruction set at run time (and
# Highway 1.0.3 fails to compile with it on AVX-512 machines), so one binary runs on every x86-64
# machine.
add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# Sanitizers for every target (scripts/sanitize builds the unit tests with
# -DRAPIDPLAN_SANITIZE=address,undefined into build-asan/). Any finding aborts the process, so a
# test with a finding fails. Empty (off) in the normal build.
set(RAPIDPLAN_SANITIZE "" CACHE STRING "Comma-separated -fsanitize= list, e.g. address,undefined")
if(RAPIDPLAN_SANITIZE)
  add_compile_options(-fsanitize=${RAPIDPLAN_SANITIZE} -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=${RAPIDPLAN_SANITIZE})
endif()

# libFuzzer targets (fuzz/, run by scripts/fuzz): clang only, every library instrumented with
# ASan + UBSan. Off in the normal build.
option(RAPIDPLAN_FUZZ "Build the libFuzzer targets in fuzz/ (clang; ASan + UBSan everywhere)" OFF)
if(RAPIDPLAN_FUZZ)
  include(fuzz/instrument.cmake)
endif()

# What to build. The kernels and scenes (the libraries rapidplan::kernels and rapidplan::scenes)
# need only Eigen, Embree, Highway, OpenMP, libpng and nlohmann-json; gRPC and protobuf are
# needed for the server and the client (and the tests, which run both), GoogleTest for the tests,
# Google Benchmark and CLI11 for the benches.
option(RAPIDPLAN_BUILD_SERVER "Build rapidplan-server (needs gRPC, protobuf, CLI11, spdlog)" ON)
option(RAPIDPLAN_BUILD_CLIENT "Build rapidplan-client (needs gRPC, protobuf, CLI11)" ON)
option(RAPIDPLAN_BUILD_BENCH "Build the benches in bench/ (needs Google Benchmark, CLI11)" ON)
option(RAPIDPLAN_BUILD_TESTS "Build the tests (needs the server, the client and GoogleTest)" ON)
if(RAPIDPLAN_BUILD_TESTS AND NOT (RAPIDPLAN_BUILD_SERVER AND RAPIDPLAN_BUILD_CLIENT))
  message(FATAL_ERROR "RAPIDPLAN_BUILD_TESTS needs RAPIDPLAN_BUILD_SERVER and RAPIDPLAN_BUILD_CLIENT")
endif()
set(RAPIDPLAN_NEEDS_WIRE OFF)
if(RAPIDPLAN_BUILD_SERVER OR RAPIDPLAN_BUILD_CLIENT OR RAPIDPLAN_FUZZ)
  set(RAPIDPLAN_NEEDS_WIRE ON)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
if(RAPIDPLAN_NEEDS_WIRE)
  find_package(Protobuf REQUIRED)
  find_package(gRPC CONFIG REQUIRED)
endif()
if(RAPIDPLAN_BUILD_SERVER OR RAPIDPLAN_BUILD_CLIENT OR RAPIDPLAN_BUILD_BENCH)
  find_package(CLI11 CONFIG REQUIRED)
endif()
if(RAPIDPLAN_BUILD_SERVER)
  find_package(spdlog REQUIRED)
endif()
if(RAPIDPLAN_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(RAPIDPLAN_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

if(RAPIDPLAN_BUILD_TESTS)
  include(CTest)
endif()

add_subdirectory(kernels)
add_subdirectory(scenes)
if(RAPIDPLAN_NEEDS_WIRE)
  add_subdirectory(proto)
  add_subdirectory(server)
endif()
if(RAPIDPLAN_BUILD_CLIENT)
  add_subdirectory(client)
endif()
if(RAPIDPLAN_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(RAPIDPLAN_BUILD_TESTS AND BUILD_TESTING)
  add_subdirectory(tests)
endif()
if(RAPIDPLAN_FUZZ)
  add_subdirectory(fuzz)
endif()

# The installed library: headers under include/rapidplan (kernels/..., scenes/...), the static
# libraries, and a CMake package: find_package(rapidplan) gives rapidplan::core (planning and the
# fast checkers), rapidplan::reference (the Embree ground truths, rendering, batch labelling),
# rapidplan::kernels (both) and rapidplan::scenes (examples/consumer builds against it in CI,
# scripts/check-install).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS rapidplan_core rapidplan_reference rapidplan_kernels rapidplan_scenes
        EXPORT rapidplanTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY kernels scenes DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/rapidplan
        FILES_MATCHING PATTERN "*.h")
install(EXPORT rapidplanTargets NAMESPACE rapidplan::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rapidplan)
configure_package_config_file(cmake/rapidplanConfig.cmake.in
                              ${CMAKE_CURRENT_BINARY_DIR}/rapidplanConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rapidplan)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/rapidplanConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/rapidplanConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/rapidplanConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rapidplan)
