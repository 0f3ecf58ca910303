add_library(rapidplan_scenes STATIC scene_json.cc scenarios.cc trajectory_json.cc)
target_link_libraries(rapidplan_scenes PUBLIC rapidplan_kernels PRIVATE nlohmann_json::nlohmann_json)
target_sources(rapidplan_scenes PRIVATE obj_mesh.cc)
