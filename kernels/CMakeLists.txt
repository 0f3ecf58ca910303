# The math of rapidplan, as two libraries (no gRPC or protobuf in either):
#   rapidplan_core (rapidplan::core): the primitive, feasibility, the convex and depth (pyramid)
#     checkers, the planner, validation, the batched SIMD kernels. Eigen, Highway, threads.
#   rapidplan_reference (rapidplan::reference): the exact Embree ground truths, depth rendering,
#     obstacle meshes and batch labelling (CheckTrajectories, OpenMP). Needs core.
#   rapidplan_kernels (rapidplan::kernels): both.
add_library(rapidplan_core STATIC
  polynomial_roots.cc
  min_jerk.cc
  feasibility.cc
  convex_obstacle.cc
  polytope.cc
  obstacle_index.cc
  planner.cc
  plan_diagnostics.cc
  validate.cc
  text.cc
  # Depth images and pyramids (chapter 6, Algorithm 2).
  depth_image.cc
  pyramid.cc
  # Batched SIMD kernels (kernels/batch/).
  batch/batch_kernels.cc
  batch/pyramid_lanes.cc
)
target_include_directories(rapidplan_core PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                               $<INSTALL_INTERFACE:include/rapidplan>)
set_target_properties(rapidplan_core PROPERTIES EXPORT_NAME core)
# No fused multiply-add contraction in any kernel (GCC's ISO mode already does none, Clang's
# default fuses within expressions): the batched lanes must round like the scalar kernels, and
# every label must be the same whichever compiler built it.
target_compile_options(rapidplan_core PRIVATE -ffp-contract=off)
target_link_libraries(rapidplan_core PUBLIC Eigen3::Eigen Threads::Threads)
# Highway dynamic dispatch over every attainable x86 target, no -march flags.
find_package(hwy REQUIRED)
set_source_files_properties(batch/batch_kernels.cc batch/pyramid_lanes.cc PROPERTIES
  COMPILE_DEFINITIONS "HWY_COMPILE_ALL_ATTAINABLE")
target_link_libraries(rapidplan_core PUBLIC hwy::hwy)

add_library(rapidplan_reference STATIC
  ground_truth.cc
  depth_ground_truth.cc
  conservative_advancement.cc
  embree_device.cc
  embree_closest_point.cc
  # Depth rendering of 3-D worlds (depth_render.h) and the obstacle meshes it shares with the
  # ground truth.
  depth_render.cc
  obstacle_mesh.cc
  check_trajectories.cc
)
set_target_properties(rapidplan_reference PROPERTIES EXPORT_NAME reference)
target_compile_options(rapidplan_reference PRIVATE -ffp-contract=off)
# Embree 3 as Debian packages it (target `embree`).
find_package(embree 3 REQUIRED)
target_link_libraries(rapidplan_reference PUBLIC rapidplan_core embree)
# OpenMP (GCC's libgomp) for batch labelling across items (check_trajectories.cc, the only OpenMP
# source: the flag is set on it alone, and the runtime library travels with the library).
find_package(OpenMP REQUIRED COMPONENTS CXX)
set_property(SOURCE check_trajectories.cc APPEND PROPERTY COMPILE_OPTIONS ${OpenMP_CXX_FLAGS})
target_link_libraries(rapidplan_reference PUBLIC $<BUILD_INTERFACE:${OpenMP_CXX_LIBRARIES}>
                                                $<INSTALL_INTERFACE:OpenMP::OpenMP_CXX>)

add_library(rapidplan_kernels INTERFACE)
set_target_properties(rapidplan_kernels PROPERTIES EXPORT_NAME kernels)
target_link_libraries(rapidplan_kernels INTERFACE rapidplan_core rapidplan_reference)
