# Test binaries that use CVODES wrap those parts in #if NIDMPC_WITH_CVODES, so that the RK4 parts
# also run where SUNDIALS is absent (the cross builds).
set(_core_tests models_test.cpp sweep_test.cpp solver_test.cpp errors_test.cpp sin_cos_test.cpp
                tracking_floor_test.cpp fleet_solver_test.cpp)
if(TARGET nidmpc::cvodes)
  list(APPEND _core_tests cvodes_kernels_test.cpp)
endif()
foreach(_src ${_core_tests})
  get_filename_component(_name ${_src} NAME_WE)
  add_executable(core_${_name} ${_src})
  target_link_libraries(core_${_name} PRIVATE nidmpc::nidmpc GTest::gtest_main)
  nidmpc_test_options(core_${_name})
  gtest_discover_tests(core_${_name} TEST_PREFIX "core." DISCOVERY_TIMEOUT 60)
endforeach()

# Counts heap allocations through a replaced global operator new; kept in its own binary.
add_executable(core_allocation_test allocation_test.cpp)
target_link_libraries(core_allocation_test PRIVATE nidmpc::nidmpc GTest::gtest_main)
nidmpc_test_options(core_allocation_test)
# eigen_assert (and with it EIGEN_RUNTIME_NO_MALLOC's check) needs NDEBUG undefined.
target_compile_options(core_allocation_test PRIVATE -UNDEBUG -Wno-mismatched-new-delete)
gtest_discover_tests(core_allocation_test TEST_PREFIX "core." DISCOVERY_TIMEOUT 60)

# The RK4 library and its tests with exceptions switched off (NIDMPC_NO_EXCEPTIONS follows):
# statuses instead of throws. Only the RK4 parts: nidmpc::rk4, without SUNDIALS.
option(NIDMPC_TEST_NO_EXCEPTIONS "Also build the RK4 tests with -fno-exceptions" ON)
if(NIDMPC_TEST_NO_EXCEPTIONS AND NOT CMAKE_CROSSCOMPILING)
  foreach(_src errors_test.cpp solver_test.cpp sweep_test.cpp allocation_test.cpp)
    get_filename_component(_name ${_src} NAME_WE)
    add_executable(core_${_name}_no_exceptions ${_src})
    target_link_libraries(core_${_name}_no_exceptions PRIVATE nidmpc::rk4 GTest::gtest_main)
    nidmpc_test_options(core_${_name}_no_exceptions)
    target_compile_options(core_${_name}_no_exceptions PRIVATE -fno-exceptions)
    if(_name STREQUAL "allocation_test")
      target_compile_options(core_${_name}_no_exceptions PRIVATE -UNDEBUG
                             -Wno-mismatched-new-delete)
    endif()
    gtest_discover_tests(core_${_name}_no_exceptions TEST_PREFIX "core.no_exceptions."
                         DISCOVERY_TIMEOUT 60)
  endforeach()
endif()

# The kernels again, compiled with FMA available, where GCC and Clang would contract a x + b y
# into a fused multiply-add unless the header switches contraction off. Registered only when the
# compiler takes -mfma and this machine's processor has FMA (so the binary can run).
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-mfma NIDMPC_COMPILER_HAS_MFMA)
if(NIDMPC_COMPILER_HAS_MFMA AND NOT CMAKE_CROSSCOMPILING)
  try_run(_fma_run _fma_compile ${CMAKE_CURRENT_BINARY_DIR}/fma_probe
          ${CMAKE_CURRENT_SOURCE_DIR}/fma_probe.cpp RUN_OUTPUT_VARIABLE _fma_out)
  if(_fma_compile AND _fma_run EQUAL 0)
    # The inline sin and cos too: contraction changes their roundings, not their error bound.
    set(_fma_tests sin_cos_test.cpp)
    if(TARGET nidmpc::cvodes)
      list(APPEND _fma_tests cvodes_kernels_test.cpp)
    endif()
    foreach(_src ${_fma_tests})
      get_filename_component(_name ${_src} NAME_WE)
      add_executable(core_${_name}_fma ${_src})
      target_link_libraries(core_${_name}_fma PRIVATE nidmpc::nidmpc GTest::gtest_main)
      nidmpc_test_options(core_${_name}_fma)
      target_compile_options(core_${_name}_fma PRIVATE -mfma)
      gtest_discover_tests(core_${_name}_fma TEST_PREFIX "core.fma." DISCOVERY_TIMEOUT 60)
    endforeach()
  else()
    message(STATUS "nidmpc: this processor has no FMA; the FMA build of the kernel test is skipped")
  endif()
endif()
