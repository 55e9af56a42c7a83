# GoogleTest: the installed package, or (cross builds, where the build machine's libgtest cannot
# be linked) built here from its sources, Debian's libgtest-dev ships them in /usr/src/googletest.
set(NIDMPC_GTEST_SOURCE_DIR "/usr/src/googletest" CACHE PATH
    "GoogleTest sources to build when no GTest package for the target is found")
if(NOT CMAKE_CROSSCOMPILING)
  find_package(GTest CONFIG)
endif()
if(NOT GTest_FOUND)
  if(NOT EXISTS "${NIDMPC_GTEST_SOURCE_DIR}/CMakeLists.txt")
    message(FATAL_ERROR "nidmpc: no GTest package and no GoogleTest sources in "
                        "NIDMPC_GTEST_SOURCE_DIR=${NIDMPC_GTEST_SOURCE_DIR}")
  endif()
  message(STATUS "nidmpc: building GoogleTest from ${NIDMPC_GTEST_SOURCE_DIR}")
  set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
  set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
  add_subdirectory(${NIDMPC_GTEST_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)
  if(NOT TARGET GTest::gtest_main)  # GoogleTest >= 1.11 defines them itself
    add_library(GTest::gtest_main ALIAS gtest_main)
    add_library(GTest::gtest ALIAS gtest)
  endif()
endif()
include(GoogleTest)

# Warnings are errors in test targets.
function(nidmpc_test_options target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Werror -Wno-deprecated-declarations)
endfunction()

add_subdirectory(core)
if(NIDMPC_BUILD_EMULATOR)
  add_subdirectory(firmware_sim)
endif()
if(NIDMPC_INSTALL AND NOT CMAKE_CROSSCOMPILING)
  add_subdirectory(packaging_driver)
endif()
