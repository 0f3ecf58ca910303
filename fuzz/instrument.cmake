# Included by the top-level CMakeLists.txt when RAPIDPLAN_FUZZ is on, before any target is
# defined: every library of the project (kernels, scenes, the generated protobuf code, the wire
# layer) is compiled with libFuzzer's coverage instrumentation, AddressSanitizer and
# UndefinedBehaviorSanitizer. UBSan findings abort (no recovery), so libFuzzer stops on them.
# The fuzz targets themselves add -fsanitize=fuzzer at link time (fuzz/CMakeLists.txt).
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "RAPIDPLAN_FUZZ needs clang (libFuzzer); configure with "
                      "-DCMAKE_CXX_COMPILER=clang++-14, as scripts/fuzz does")
endif()
set(RAPIDPLAN_SANITIZERS address,undefined)
add_compile_options(-fsanitize=fuzzer-no-link,${RAPIDPLAN_SANITIZERS} -fno-sanitize-recover=all
                    -fno-omit-frame-pointer -g)
add_link_options(-fsanitize=${RAPIDPLAN_SANITIZERS})
