# The wire contract, compiled once into a library both the server and the client link.
add_library(rapidplan_proto STATIC rapidplan/v1/planner.proto)
target_link_libraries(rapidplan_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_include_directories(rapidplan_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
# protoc does not create its output directory.
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/rapidplan/v1)
protobuf_generate(TARGET rapidplan_proto LANGUAGE cpp
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
protobuf_generate(TARGET rapidplan_proto LANGUAGE grpc
  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
  PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>"
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
