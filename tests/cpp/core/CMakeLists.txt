set(_core_tests
  models_test.cpp
  sweep_test.cpp
  solver_test.cpp
  errors_test.cpp
  cvodes_kernels_test.cpp)
foreach(_src ${_core_tests})
  get_filename_component(_name ${_src} NAME_WE)
  add_executable(core_${_name} ${_src})
  target_link_libraries(core_${_name} PRIVATE nidmpc::nidmpc GTest::gtest_main)
  nidmpc_test_options(core_${_name})
  gtest_discover_tests(core_${_name} TEST_PREFIX "core." DISCOVERY_TIMEOUT 30)
endforeach()

# Counts heap allocations through a replaced global operator new; kept in its own binary.
add_executable(core_allocation_test allocation_test.cpp)
target_link_libraries(core_allocation_test PRIVATE nidmpc::nidmpc GTest::gtest_main)
nidmpc_test_options(core_allocation_test)
# eigen_assert (and with it EIGEN_RUNTIME_NO_MALLOC's check) needs NDEBUG undefined.
target_compile_options(core_allocation_test PRIVATE -UNDEBUG -Wno-mismatched-new-delete)
gtest_discover_tests(core_allocation_test TEST_PREFIX "core." DISCOVERY_TIMEOUT 30)
