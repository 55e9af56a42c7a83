find_package(GTest CONFIG REQUIRED)
include(GoogleTest)

# Warnings are errors in test targets.
function(nidmpc_test_options target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Werror -Wno-deprecated-declarations)
endfunction()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/core/CMakeLists.txt)
  add_subdirectory(core)
endif()
if(NIDMPC_BUILD_EMULATOR AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/firmware_sim/CMakeLists.txt)
  add_subdirectory(firmware_sim)
endif()
if(EXISTS ${CMAKE_SOURCE_DIR}/tests/packaging/CMakeLists.txt)
  add_subdirectory(packaging_driver)
endif()
