# rapidplan-client. Everything but main() is in a library so tests can link the pieces; CLI11 is
# compiled in main.cc only and nlohmann-json in json_output.cc only (both are slow to compile).
find_package(PNG REQUIRED)
add_library(rapidplan_client STATIC
  check_command.cc
  fly.cc
  fly_report.cc
  fly_world.cc
  histogram.cc
  html_report.cc
  info_command.cc
  json_output.cc
  latency.cc
  load_model.cc
  loadtest.cc
  loadtest_summary.cc
  plan_command.cc
  progress.cc
  rpc.cc
  scenario_file.cc
  verify.cc
)
target_link_libraries(rapidplan_client
  PUBLIC rapidplan_wire rapidplan_scenes gRPC::grpc++ Threads::Threads
  PRIVATE nlohmann_json::nlohmann_json PNG::PNG)

add_executable(rapidplan-client main.cc)
target_link_libraries(rapidplan-client PRIVATE rapidplan_client rapidplan_wire rapidplan_scenes
                      gRPC::grpc++ CLI11::CLI11 nlohmann_json::nlohmann_json)
