add_executable(rapidplan-bench-micro micro_bench.cc)
target_link_libraries(rapidplan-bench-micro PRIVATE rapidplan_scenes benchmark::benchmark)

add_executable(rapidplan-bench-paper paper_bench.cc)
target_link_libraries(rapidplan-bench-paper PRIVATE rapidplan_scenes CLI11::CLI11
                      nlohmann_json::nlohmann_json)

add_executable(rapidplan-bench-batch batch_bench.cc)
target_link_libraries(rapidplan-bench-batch PRIVATE rapidplan_scenes nlohmann_json::nlohmann_json
                      Threads::Threads)
