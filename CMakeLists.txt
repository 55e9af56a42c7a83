cmake_minimum_required(VERSION 3.18...3.31)

# One version, in pyproject.toml: scikit-build-core passes it; plain CMake builds read it.
if(DEFINED SKBUILD_PROJECT_VERSION)
  set(_nidmpc_version "${SKBUILD_PROJECT_VERSION}")
else()
  file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/pyproject.toml" _nidmpc_version_line
       REGEX "^version = \"[0-9.]+\"")
  string(REGEX REPLACE "^version = \"([0-9.]+)\"" "\\1" _nidmpc_version "${_nidmpc_version_line}")
endif()

project(nidmpc VERSION ${_nidmpc_version} LANGUAGES CXX)

if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(_nidmpc_default_python OFF)
set(_nidmpc_default_tests OFF)
if(DEFINED SKBUILD)
  set(_nidmpc_default_python ON)
elseif(PROJECT_IS_TOP_LEVEL)
  set(_nidmpc_default_tests ON)
endif()
option(NIDMPC_BUILD_PYTHON "Build the pybind11 module nidmpc._core" ${_nidmpc_default_python})
option(NIDMPC_BUILD_TESTS "Build the GoogleTest suites and register them with ctest" ${_nidmpc_default_tests})
option(NIDMPC_BUILD_EMULATOR "Build the GRITSbot emulator gritsbot-sim" ON)
option(NIDMPC_BUILD_BENCH "Build the C++ benchmarks (Google Benchmark)" OFF)
option(NIDMPC_INSTALL "Install the header-only library and its CMake package" ${PROJECT_IS_TOP_LEVEL})

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.4 CONFIG REQUIRED)
find_package(SUNDIALS 6.4 CONFIG REQUIRED COMPONENTS cvodes nvecserial sunnonlinsolfixedpoint)

# The header-only library.
add_library(nidmpc INTERFACE)
add_library(nidmpc::nidmpc ALIAS nidmpc)
target_compile_features(nidmpc INTERFACE cxx_std_17)
target_include_directories(nidmpc INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(nidmpc INTERFACE
  Eigen3::Eigen SUNDIALS::cvodes_shared SUNDIALS::nvecserial_shared
  SUNDIALS::sunnonlinsolfixedpoint_shared)

if(NIDMPC_INSTALL AND NOT DEFINED SKBUILD)
  install(DIRECTORY cpp/include/nidmpc DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT dev)
  install(TARGETS nidmpc EXPORT nidmpcTargets)
  install(EXPORT nidmpcTargets NAMESPACE nidmpc:: FILE nidmpcTargets.cmake
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/nidmpc COMPONENT dev)
  configure_package_config_file(cmake/nidmpcConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/nidmpcConfig.cmake
    INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/nidmpc)
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/nidmpcConfigVersion.cmake
    COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/nidmpcConfig.cmake
                ${CMAKE_CURRENT_BINARY_DIR}/nidmpcConfigVersion.cmake
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/nidmpc COMPONENT dev)
endif()

if(NIDMPC_BUILD_PYTHON)
  add_subdirectory(cpp/src)
endif()

if(NIDMPC_BUILD_EMULATOR AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/firmware_sim/CMakeLists.txt)
  add_subdirectory(firmware_sim)
endif()

if(NIDMPC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

if(NIDMPC_BUILD_BENCH AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
