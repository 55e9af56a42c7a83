# SPDX-License-Identifier: MIT
add_executable(firmware_sim_tests
  test_board.cpp
  test_executable.cpp
  test_fuzz.cpp
  test_json.cpp
  test_options.cpp
  test_vectors.cpp
  vectors.cpp)
target_link_libraries(firmware_sim_tests PRIVATE gritsbot_sim_firmware GTest::gtest_main)
nidmpc_test_options(firmware_sim_tests)
target_compile_definitions(firmware_sim_tests PRIVATE
  NIDMPC_PROTOCOL_VECTORS="${PROJECT_SOURCE_DIR}/tests/data/protocol_vectors.json"
  GRITSBOT_SIM_EXE="$<TARGET_FILE:gritsbot-sim>")
add_dependencies(firmware_sim_tests gritsbot-sim)
gtest_discover_tests(firmware_sim_tests
  TEST_PREFIX "firmware_sim."
  DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 120)
