# SPDX-License-Identifier: MIT
# The GRITSbot emulator: firmware logic (no OS calls) in gritsbot_sim_firmware, host layer in
# gritsbot-sim. See docs/protocol.md.

option(NIDMPC_BUILD_FUZZERS "Build the libFuzzer target for the emulator's parser (clang only)" OFF)

add_library(gritsbot_sim_firmware STATIC
  src/battery.cpp
  src/board.cpp
  src/framer.cpp
  src/json.cpp
  src/options.cpp
  src/profile.cpp
  src/robot_sim.cpp
  src/wheels.cpp)
add_library(nidmpc::gritsbot_sim_firmware ALIAS gritsbot_sim_firmware)
target_include_directories(gritsbot_sim_firmware PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(gritsbot_sim_firmware PUBLIC cxx_std_17)
set_target_properties(gritsbot_sim_firmware PROPERTIES CXX_EXTENSIONS OFF
                                                       POSITION_INDEPENDENT_CODE ON)
target_compile_options(gritsbot_sim_firmware PRIVATE -Wall -Wextra -Wpedantic)

add_executable(gritsbot-sim
  host/emulator.cpp
  host/main.cpp
  host/pty.cpp
  host/tracker_server.cpp)
target_link_libraries(gritsbot-sim PRIVATE gritsbot_sim_firmware)
target_compile_options(gritsbot-sim PRIVATE -Wall -Wextra)

if(DEFINED SKBUILD)
  install(TARGETS gritsbot-sim RUNTIME DESTINATION ${SKBUILD_SCRIPTS_DIR} COMPONENT python)
endif()

if(NIDMPC_BUILD_FUZZERS)
  include(CheckCXXSourceCompiles)
  set(CMAKE_REQUIRED_FLAGS "-fsanitize=fuzzer")
  check_cxx_source_compiles(
    "#include <cstddef>\n#include <cstdint>\nextern \"C\" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }"
    NIDMPC_HAVE_LIBFUZZER)
  unset(CMAKE_REQUIRED_FLAGS)
  if(CMAKE_CXX_COMPILER_ID MATCHES "Clang" AND NIDMPC_HAVE_LIBFUZZER)
    add_executable(gritsbot_sim_parser_fuzzer fuzz/parser_fuzzer.cpp
      src/board.cpp src/battery.cpp src/framer.cpp src/json.cpp src/profile.cpp src/wheels.cpp)
    target_include_directories(gritsbot_sim_parser_fuzzer PRIVATE include)
    target_compile_features(gritsbot_sim_parser_fuzzer PRIVATE cxx_std_17)
    target_compile_options(gritsbot_sim_parser_fuzzer PRIVATE -fsanitize=fuzzer,address,undefined)
    target_link_options(gritsbot_sim_parser_fuzzer PRIVATE -fsanitize=fuzzer,address,undefined)
  else()
    message(STATUS "NIDMPC_BUILD_FUZZERS: needs clang with -fsanitize=fuzzer; fuzzer not built")
  endif()
endif()
