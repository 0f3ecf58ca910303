# A project that uses an installed rapidplan: cmake -S examples/consumer -B build-consumer
# -DCMAKE_PREFIX_PATH=<prefix>. Built and run in CI by scripts/check-install.
cmake_minimum_required(VERSION 3.25)
project(rapidplan_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(rapidplan 0.1 REQUIRED)
# The planner alone: rapidplan::core (no Embree, no OpenMP, no file formats).
add_executable(plan_around_sphere plan_around_sphere.cc)
target_link_libraries(plan_around_sphere PRIVATE rapidplan::core)
# A real depth frame read with rapidplan::scenes, planned on with rapidplan::core.
add_executable(plan_on_frame plan_on_frame.cc)
target_link_libraries(plan_on_frame PRIVATE rapidplan::core rapidplan::scenes)
