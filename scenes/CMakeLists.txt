add_library(rapidplan_scenes STATIC scene_json.cc scenarios.cc)
target_link_libraries(rapidplan_scenes PUBLIC rapidplan_kernels PRIVATE nlohmann_json::nlohmann_json)
