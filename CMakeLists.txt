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
  message(STATUS "nidmpc: no CMAKE_BUILD_TYPE given; building Release (at -O0 a solver step is "
                 "hundreds of times slower)")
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

# The CVODES backend needs SUNDIALS; the RK4 backend and everything else only Eigen.
# AUTO: with CVODES when SUNDIALS is found (always for the Python module, which needs it).
set(NIDMPC_WITH_CVODES AUTO CACHE STRING "Build the CVODES backend (needs SUNDIALS): ON, OFF, AUTO")
set_property(CACHE NIDMPC_WITH_CVODES PROPERTY STRINGS ON OFF AUTO)

find_package(Eigen3 3.4 CONFIG REQUIRED)
set(_nidmpc_sundials_components cvodes nvecserial sunnonlinsolfixedpoint)
if(NIDMPC_WITH_CVODES STREQUAL "AUTO" AND NOT NIDMPC_BUILD_PYTHON)
  find_package(SUNDIALS 6.4 CONFIG COMPONENTS ${_nidmpc_sundials_components})
elseif(NIDMPC_WITH_CVODES OR NIDMPC_BUILD_PYTHON)
  find_package(SUNDIALS 6.4 CONFIG REQUIRED COMPONENTS ${_nidmpc_sundials_components})
endif()
if(SUNDIALS_FOUND)
  set(_nidmpc_cvodes ON)
  message(STATUS "nidmpc: backends RK4 and CVODES (SUNDIALS ${SUNDIALS_VERSION})")
else()
  set(_nidmpc_cvodes OFF)
  message(STATUS "nidmpc: backend RK4 only (NIDMPC_WITH_CVODES=${NIDMPC_WITH_CVODES}, no SUNDIALS)")
endif()

# The header-only library, as three targets: nidmpc::rk4 (Eigen only; NIDMPC_WITH_CVODES=0),
# nidmpc::cvodes (adds SUNDIALS; NIDMPC_WITH_CVODES=1) and nidmpc::nidmpc (what was built).
add_library(nidmpc_rk4 INTERFACE)
add_library(nidmpc::rk4 ALIAS nidmpc_rk4)
set_target_properties(nidmpc_rk4 PROPERTIES EXPORT_NAME rk4)
target_compile_features(nidmpc_rk4 INTERFACE cxx_std_17)
target_include_directories(nidmpc_rk4 INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(nidmpc_rk4 INTERFACE Eigen3::Eigen)

add_library(nidmpc INTERFACE)
add_library(nidmpc::nidmpc ALIAS nidmpc)
if(_nidmpc_cvodes)
  add_library(nidmpc_cvodes INTERFACE)
  add_library(nidmpc::cvodes ALIAS nidmpc_cvodes)
  set_target_properties(nidmpc_cvodes PROPERTIES EXPORT_NAME cvodes)
  target_compile_definitions(nidmpc_cvodes INTERFACE NIDMPC_WITH_CVODES=1)
  # nidmpc_rk4's include directories and Eigen without its NIDMPC_WITH_CVODES=0.
  target_include_directories(nidmpc_cvodes INTERFACE
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_features(nidmpc_cvodes INTERFACE cxx_std_17)
  target_link_libraries(nidmpc_cvodes INTERFACE
    Eigen3::Eigen SUNDIALS::cvodes_shared SUNDIALS::nvecserial_shared
    SUNDIALS::sunnonlinsolfixedpoint_shared)
  target_link_libraries(nidmpc INTERFACE nidmpc_cvodes)
else()
  target_link_libraries(nidmpc INTERFACE nidmpc_rk4)
endif()
target_compile_definitions(nidmpc_rk4 INTERFACE NIDMPC_WITH_CVODES=0)

if(NIDMPC_INSTALL AND NOT DEFINED SKBUILD)
  install(DIRECTORY cpp/include/nidmpc DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT dev)
  install(TARGETS nidmpc_rk4 EXPORT nidmpcTargets)
  install(EXPORT nidmpcTargets NAMESPACE nidmpc:: FILE nidmpcTargets.cmake
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/nidmpc COMPONENT dev)
  if(_nidmpc_cvodes)
    # Loaded by nidmpcConfig.cmake only where SUNDIALS is found, so that nidmpc::rk4 needs none.
    install(TARGETS nidmpc_cvodes EXPORT nidmpcCvodesTargets)
    install(EXPORT nidmpcCvodesTargets NAMESPACE nidmpc:: FILE nidmpcCvodesTargets.cmake
            DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/nidmpc COMPONENT dev)
  endif()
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

if(NIDMPC_BUILD_EMULATOR)
  add_subdirectory(firmware_sim)
endif()

if(NIDMPC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

if(NIDMPC_BUILD_BENCH)
  add_subdirectory(bench)
endif()
