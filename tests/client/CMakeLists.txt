# client tests (owned by the client work)
rapidplan_test(latency_test LABEL unit latency_test.cc LIBS rapidplan_client)
rapidplan_test(loadtest_test LABEL unit loadtest_test.cc LIBS rapidplan_client)
rapidplan_test(plan_command_test LABEL unit plan_command_test.cc LIBS rapidplan_client)

# The real binaries, started as processes.
rapidplan_test(client_e2e_test LABEL e2e client_e2e_test.cc LIBS nlohmann_json::nlohmann_json)
target_include_directories(client_e2e_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(client_e2e_test PRIVATE
  RAPIDPLAN_SERVER_BINARY="$<TARGET_FILE:rapidplan-server>"
  RAPIDPLAN_CLIENT_BINARY="$<TARGET_FILE:rapidplan-client>"
  RAPIDPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(client_e2e_test rapidplan-server rapidplan-client)

rapidplan_test(histogram_test LABEL unit histogram_test.cc LIBS rapidplan_client)
rapidplan_test(load_model_test LABEL unit load_model_test.cc LIBS rapidplan_client)
rapidplan_test(verify_test LABEL unit verify_test.cc LIBS rapidplan_client rapidplan_scenes)

# Two real servers and the real client; the HTML report rendered by headless chromium.
find_package(PNG REQUIRED)
rapidplan_test(loadtest_e2e_test LABEL e2e loadtest_e2e_test.cc LIBS nlohmann_json::nlohmann_json PNG::PNG)
target_include_directories(loadtest_e2e_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(loadtest_e2e_test PRIVATE
  RAPIDPLAN_SERVER_BINARY="$<TARGET_FILE:rapidplan-server>"
  RAPIDPLAN_CLIENT_BINARY="$<TARGET_FILE:rapidplan-client>"
  RAPIDPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(loadtest_e2e_test rapidplan-server rapidplan-client)
rapidplan_test(scenario_file_test LABEL unit scenario_file_test.cc LIBS rapidplan_client rapidplan_scenes)

# Client TLS / token flags against a TLS gRPC server started in the test (certificates by openssl).
rapidplan_test(client_tls_test LABEL e2e client_tls_test.cc LIBS rapidplan_client)
target_compile_definitions(client_tls_test PRIVATE
  RAPIDPLAN_CLIENT_BINARY="$<TARGET_FILE:rapidplan-client>")
add_dependencies(client_tls_test rapidplan-client)

# `check` with binary trajectory files: the real client and server (LabelStream).
rapidplan_test(check_rows_e2e_test LABEL e2e check_rows_e2e_test.cc
               LIBS rapidplan_scenes rapidplan_proto gRPC::grpc++ nlohmann_json::nlohmann_json)
target_include_directories(check_rows_e2e_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(check_rows_e2e_test PRIVATE
  RAPIDPLAN_SERVER_BINARY="$<TARGET_FILE:rapidplan-server>"
  RAPIDPLAN_CLIENT_BINARY="$<TARGET_FILE:rapidplan-client>"
  RAPIDPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(check_rows_e2e_test rapidplan-server rapidplan-client)

# `fly`: a short seeded closed-loop flight, the real client and server; the HTML report in chromium.
rapidplan_test(fly_e2e_test LABEL e2e fly_e2e_test.cc LIBS nlohmann_json::nlohmann_json PNG::PNG)
target_include_directories(fly_e2e_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(fly_e2e_test PRIVATE
  RAPIDPLAN_SERVER_BINARY="$<TARGET_FILE:rapidplan-server>"
  RAPIDPLAN_CLIENT_BINARY="$<TARGET_FILE:rapidplan-client>")
add_dependencies(fly_e2e_test rapidplan-server rapidplan-client)
