# Installs this build into scratch prefixes, then configures, builds and runs consumers against
# them: find_package(nidmpc) with its components, the README's snippet as it stands, the
# on-robot controller of examples/embedded without SUNDIALS, and that controller and the RK4
# core tests cross-built for aarch64 and armhf and run under qemu.
set(_driver ${CMAKE_CURRENT_SOURCE_DIR})
set(_common -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
            -DGENERATOR=${CMAKE_GENERATOR})

add_test(NAME packaging.ConsumerBuildsAgainstTheInstalledTarget
  COMMAND ${CMAKE_COMMAND} ${_common} -DMODE=cvodes
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/cvodes -P ${_driver}/run_consumer.cmake)
add_test(NAME packaging.ReadmeConsumerBuildsOptimised
  COMMAND ${CMAKE_COMMAND} ${_common} -DMODE=readme
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/readme -P ${_driver}/run_consumer.cmake)
add_test(NAME packaging.Rk4ConsumerBuildsWithoutSundials
  COMMAND ${CMAKE_COMMAND} ${_common} -DMODE=rk4
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/rk4 -P ${_driver}/run_consumer.cmake)
set_tests_properties(packaging.ConsumerBuildsAgainstTheInstalledTarget
  packaging.ReadmeConsumerBuildsOptimised packaging.Rk4ConsumerBuildsWithoutSundials
  PROPERTIES TIMEOUT 600)
# The native controller's trace is what the cross builds are compared with.
set_tests_properties(packaging.Rk4ConsumerBuildsWithoutSundials PROPERTIES
  FIXTURES_SETUP nidmpc_native_controller)

option(NIDMPC_TEST_CROSS "Cross-build the RK4 core tests and the controller, run them under qemu" ON)
if(NIDMPC_TEST_CROSS)
  foreach(_triple aarch64-linux-gnu arm-linux-gnueabihf)
    add_test(NAME packaging.Cross.${_triple}
      COMMAND ${CMAKE_COMMAND} ${_common} -DTRIPLE=${_triple}
        -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/cross-${_triple}
        -DNATIVE_TRACE=${CMAKE_CURRENT_BINARY_DIR}/rk4/trace.txt -P ${_driver}/run_cross.cmake)
    set_tests_properties(packaging.Cross.${_triple} PROPERTIES TIMEOUT 1800
      FIXTURES_REQUIRED nidmpc_native_controller
      SKIP_REGULAR_EXPRESSION "nidmpc-cross: SKIPPED")
  endforeach()
endif()
