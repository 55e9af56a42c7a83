# MODE=cvodes: tests/packaging (COMPONENTS cvodes) against the installed package.
# MODE=readme: the README's CMake consumer and its main.cpp, copied from README.md as they stand,
#   configured without CMAKE_BUILD_TYPE: must build Release (-O3) and run.
# MODE=rk4: examples/embedded (COMPONENTS rk4) with SUNDIALS hidden from CMake; the default
#   components then say rk4 only, and COMPONENTS cvodes fails naming SUNDIALS. The controller's
#   trace is kept for the cross builds.
include(${CMAKE_CURRENT_LIST_DIR}/common.cmake)
file(REMOVE_RECURSE ${WORK_DIR})
set(_prefix ${WORK_DIR}/prefix)
install_nidmpc(${_prefix})

if(MODE STREQUAL "cvodes")
  run(${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/packaging -B ${WORK_DIR}/build -G ${GENERATOR}
      -DCMAKE_PREFIX_PATH=${_prefix} -DCMAKE_BUILD_TYPE=Release)
  run(${CMAKE_COMMAND} --build ${WORK_DIR}/build)
  run(${WORK_DIR}/build/consumer)

elseif(MODE STREQUAL "readme")
  file(READ ${SOURCE_DIR}/README.md _readme)
  string(FIND "${_readme}" "## CMake consumer" _at)
  if(_at LESS 0)
    message(FATAL_ERROR "README.md has no '## CMake consumer' section")
  endif()
  string(SUBSTRING "${_readme}" ${_at} -1 _section)
  foreach(_lang cmake cpp)
    string(FIND "${_section}" "```${_lang}\n" _open)
    if(_open LESS 0)
      message(FATAL_ERROR "README.md's CMake consumer has no ${_lang} block")
    endif()
    string(LENGTH "```${_lang}\n" _fence)
    math(EXPR _open "${_open} + ${_fence}")
    string(SUBSTRING "${_section}" ${_open} -1 _rest)
    string(FIND "${_rest}" "\n```" _close)
    math(EXPR _close "${_close} + 1")
    string(SUBSTRING "${_rest}" 0 ${_close} _${_lang})
  endforeach()
  file(WRITE ${WORK_DIR}/src/CMakeLists.txt "${_cmake}")
  file(WRITE ${WORK_DIR}/src/main.cpp "${_cpp}")
  # No CMAKE_BUILD_TYPE, as a user copying the snippet would configure it.
  run(${CMAKE_COMMAND} -S ${WORK_DIR}/src -B ${WORK_DIR}/build -G ${GENERATOR}
      -DCMAKE_PREFIX_PATH=${_prefix} -DCMAKE_EXPORT_COMPILE_COMMANDS=ON)
  if(NOT RUN_OUTPUT MATCHES "no CMAKE_BUILD_TYPE given; building Release")
    message(FATAL_ERROR "configuring without a build type said nothing about Release")
  endif()
  cache_value(${WORK_DIR}/build CMAKE_BUILD_TYPE _type)
  if(NOT _type STREQUAL "Release")
    message(FATAL_ERROR "CMAKE_BUILD_TYPE = '${_type}': expected Release")
  endif()
  run(${CMAKE_COMMAND} --build ${WORK_DIR}/build)
  file(READ ${WORK_DIR}/build/compile_commands.json _commands)
  if(NOT _commands MATCHES "main\\.cpp" OR NOT _commands MATCHES " -O3 " OR
     _commands MATCHES " -O0 ")
    message(FATAL_ERROR "main.cpp is not compiled at -O3:\n${_commands}")
  endif()
  run(${WORK_DIR}/build/controller)
  message(STATUS "README consumer: ${RUN_OUTPUT}")

elseif(MODE STREQUAL "rk4")
  set(_hide -DCMAKE_DISABLE_FIND_PACKAGE_SUNDIALS=ON)
  run(${CMAKE_COMMAND} -S ${SOURCE_DIR}/examples/embedded -B ${WORK_DIR}/build -G ${GENERATOR}
      -DCMAKE_PREFIX_PATH=${_prefix} ${_hide})
  run(${CMAKE_COMMAND} --build ${WORK_DIR}/build)
  execute_process(COMMAND ${WORK_DIR}/build/controller RESULT_VARIABLE _rc
                  OUTPUT_FILE ${WORK_DIR}/trace.txt)
  file(READ ${WORK_DIR}/trace.txt _trace)
  message(STATUS "controller (exit ${_rc}):\n${_trace}")
  if(NOT _rc EQUAL 0 OR NOT _trace MATCHES "90 ticks, 0 failed, 0 heap allocations")
    message(FATAL_ERROR "the controller failed or allocated in its loop")
  endif()
  # Default components with SUNDIALS hidden: rk4 only, said so; nidmpc::nidmpc is nidmpc::rk4.
  file(WRITE ${WORK_DIR}/default/CMakeLists.txt
       "cmake_minimum_required(VERSION 3.18)\nproject(p LANGUAGES CXX)\n"
       "find_package(nidmpc CONFIG REQUIRED)\n"
       "get_target_property(_l nidmpc::nidmpc INTERFACE_LINK_LIBRARIES)\n"
       "message(STATUS \"nidmpc::nidmpc -> \${_l}\")\n")
  run(${CMAKE_COMMAND} -S ${WORK_DIR}/default -B ${WORK_DIR}/default/build -G ${GENERATOR}
      -DCMAKE_PREFIX_PATH=${_prefix} ${_hide})
  if(NOT RUN_OUTPUT MATCHES "component rk4 only" OR NOT RUN_OUTPUT MATCHES "-> nidmpc::rk4")
    message(FATAL_ERROR "default components without SUNDIALS: expected 'rk4 only'")
  endif()
  # COMPONENTS cvodes without SUNDIALS: a configure error naming SUNDIALS.
  file(WRITE ${WORK_DIR}/cvodes/CMakeLists.txt
       "cmake_minimum_required(VERSION 3.18)\nproject(p LANGUAGES CXX)\n"
       "find_package(nidmpc CONFIG REQUIRED COMPONENTS cvodes)\n")
  execute_process(COMMAND ${CMAKE_COMMAND} -S ${WORK_DIR}/cvodes -B ${WORK_DIR}/cvodes/build
                  -G ${GENERATOR} -DCMAKE_PREFIX_PATH=${_prefix} ${_hide}
                  RESULT_VARIABLE _rc OUTPUT_VARIABLE _out ERROR_VARIABLE _err)
  if(_rc EQUAL 0 OR NOT "${_out}${_err}" MATCHES "component cvodes: it needs SUNDIALS")
    message(FATAL_ERROR "COMPONENTS cvodes without SUNDIALS did not fail clearly:\n${_out}${_err}")
  endif()
  # With SUNDIALS visible, the default finds both and says so.
  run(${CMAKE_COMMAND} -S ${WORK_DIR}/default -B ${WORK_DIR}/default/build-all -G ${GENERATOR}
      -DCMAKE_PREFIX_PATH=${_prefix})
  if(NOT RUN_OUTPUT MATCHES "components rk4 and cvodes" OR
     NOT RUN_OUTPUT MATCHES "-> nidmpc::cvodes")
    message(FATAL_ERROR "default components with SUNDIALS: expected rk4 and cvodes")
  endif()
else()
  message(FATAL_ERROR "MODE = '${MODE}': expected cvodes, readme or rk4")
endif()
