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

# No -march=native: Highway's dynamic dispatch picks the instruction set at run time
# (see ../shared/BUILD-NOTES.md), so one binary runs on every x86-64 machine.
add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# libFuzzer targets (fuzz/, run by scripts/fuzz): clang only, every library instrumented with
# ASan + UBSan. Off in the normal build.
option(RAPIDPLAN_FUZZ "Build the libFuzzer targets in fuzz/ (clang; ASan + UBSan everywhere)" OFF)
if(RAPIDPLAN_FUZZ)
  include(fuzz/instrument.cmake)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(spdlog REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)

include(CTest)

add_subdirectory(proto)
add_subdirectory(kernels)
add_subdirectory(scenes)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(bench)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
if(RAPIDPLAN_FUZZ)
  add_subdirectory(fuzz)
endif()
