# Installs this build into a scratch prefix, then configures, builds and runs tests/packaging
# against it: proves that find_package(nidmpc) and nidmpc::nidmpc work for a C++ user.
add_test(NAME packaging.ConsumerBuildsAgainstTheInstalledTarget
  COMMAND ${CMAKE_COMMAND}
    -DBUILD_DIR=${CMAKE_BINARY_DIR}
    -DCONSUMER_SOURCE=${CMAKE_SOURCE_DIR}/tests/packaging
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/work
    -DGENERATOR=${CMAKE_GENERATOR}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/run_consumer.cmake)
set_tests_properties(packaging.ConsumerBuildsAgainstTheInstalledTarget PROPERTIES TIMEOUT 300)
