add_library(rapidplan_scenes STATIC scene_json.cc scenarios.cc trajectory_json.cc trajectory_rows.cc)
target_link_libraries(rapidplan_scenes PUBLIC rapidplan_kernels PRIVATE nlohmann_json::nlohmann_json)
set_target_properties(rapidplan_scenes PROPERTIES EXPORT_NAME scenes)
target_sources(rapidplan_scenes PRIVATE obj_mesh.cc)
# Depth-image files (depth_io.h): 16-bit PNG through libpng.
find_package(PNG REQUIRED)
target_sources(rapidplan_scenes PRIVATE depth_io.cc real_frames.cc)
target_link_libraries(rapidplan_scenes PRIVATE PNG::PNG)
target_sources(rapidplan_scenes PRIVATE depth_scenarios.cc)
