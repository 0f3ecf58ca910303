# The math of rapidplan (rapidplan::kernels when installed). No gRPC or protobuf here.
add_library(rapidplan_kernels STATIC
  polynomial_roots.cc
  min_jerk.cc
  feasibility.cc
  convex_obstacle.cc
  polytope.cc
  obstacle_index.cc
  check_trajectories.cc
  planner.cc
  plan_diagnostics.cc
  validate.cc
  text.cc
)
target_include_directories(rapidplan_kernels PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                                  $<INSTALL_INTERFACE:include/rapidplan>)
set_target_properties(rapidplan_kernels PROPERTIES EXPORT_NAME kernels)
# No fused multiply-add contraction in any kernel (GCC's ISO mode already does none, Clang's
# default fuses within expressions): the batched lanes must round like the scalar kernels, and
# every label must be the same whichever compiler built it.
target_compile_options(rapidplan_kernels PRIVATE -ffp-contract=off)
target_link_libraries(rapidplan_kernels PUBLIC Eigen3::Eigen)
# The Embree ground truth (ground_truth.h); Embree 3 as Debian packages it (target `embree`).
find_package(embree 3 REQUIRED)
target_sources(rapidplan_kernels PRIVATE ground_truth.cc)
target_link_libraries(rapidplan_kernels PUBLIC embree)
target_sources(rapidplan_kernels PRIVATE depth_ground_truth.cc)
# Depth images and pyramids (chapter 6, Algorithm 2).
target_sources(rapidplan_kernels PRIVATE depth_image.cc pyramid.cc)
target_sources(rapidplan_kernels PRIVATE conservative_advancement.cc embree_device.cc embree_closest_point.cc)
# Depth rendering of 3-D worlds (depth_render.h) and the obstacle meshes it shares with the
# ground truth.
target_sources(rapidplan_kernels PRIVATE depth_render.cc obstacle_mesh.cc)
# Batched SIMD kernels (kernels/batch/): Highway dynamic dispatch over every attainable x86 target,
# no -march flags. No fused multiply-add contraction there: the lanes must round like the scalar
# kernels.
find_package(hwy REQUIRED)
target_sources(rapidplan_kernels PRIVATE batch/batch_kernels.cc batch/pyramid_lanes.cc)
set_source_files_properties(batch/batch_kernels.cc batch/pyramid_lanes.cc PROPERTIES
  COMPILE_OPTIONS "-ffp-contract=off"
  COMPILE_DEFINITIONS "HWY_COMPILE_ALL_ATTAINABLE")
target_link_libraries(rapidplan_kernels PUBLIC hwy::hwy)
target_link_libraries(rapidplan_kernels PUBLIC Threads::Threads)
# OpenMP (GCC's libgomp) for batch labelling across items (check_trajectories.cc, the only OpenMP
# source: the flag is set on it alone, and the runtime library travels with the kernels).
find_package(OpenMP REQUIRED COMPONENTS CXX)
set_property(SOURCE check_trajectories.cc APPEND PROPERTY COMPILE_OPTIONS ${OpenMP_CXX_FLAGS})
target_link_libraries(rapidplan_kernels PUBLIC $<BUILD_INTERFACE:${OpenMP_CXX_LIBRARIES}>
                                             $<INSTALL_INTERFACE:OpenMP::OpenMP_CXX>)
