# Cross-builds for TRIPLE (aarch64-linux-gnu or arm-linux-gnueabihf) with Debian's cross g++ and
# runs under qemu-user: (1) the RK4 core tests (this source tree with the CVODES backend off and
# GoogleTest built from source for the target, the tests in one translation unit, as
# NIDMPC_TEST_UNITY does by default there; ctest runs all but two long ones through qemu), (2) the
# on-robot controller of examples/embedded against the installed package, compared tick by tick
# with the native build's trace NATIVE_TRACE. No SUNDIALS is visible to either build: the cross
# compiler searches only the target's sysroot, where no SUNDIALS is installed.
include(${CMAKE_CURRENT_LIST_DIR}/common.cmake)
string(TIMESTAMP _start "%s")
if(TRIPLE STREQUAL "aarch64-linux-gnu")
  set(_qemu qemu-aarch64)
else()
  set(_qemu qemu-arm)
endif()
find_program(_cxx ${TRIPLE}-g++)
find_program(_qemu_path ${_qemu})
if(NOT _cxx OR NOT _qemu_path)
  # scripts/setup-system.sh installs both; only a machine where they cannot be installed skips.
  message("nidmpc-cross: SKIPPED: ${TRIPLE}-g++ (g++-${TRIPLE}) or ${_qemu} (qemu-user) missing")
  return()
endif()
set(_sysroot /usr/${TRIPLE})
set(_toolchain ${SOURCE_DIR}/cmake/toolchains/${TRIPLE}.cmake)
cache_value(${BUILD_DIR} Eigen3_DIR _eigen_dir)
file(REMOVE_RECURSE ${WORK_DIR})

# (1) The RK4 core tests, built for the target, run by ctest under qemu.
run(${CMAKE_COMMAND} -S ${SOURCE_DIR} -B ${WORK_DIR}/core -G ${GENERATOR}
    -DCMAKE_TOOLCHAIN_FILE=${_toolchain} -DCMAKE_BUILD_TYPE=Release -DEigen3_DIR=${_eigen_dir}
    -DNIDMPC_WITH_CVODES=OFF -DNIDMPC_BUILD_PYTHON=OFF -DNIDMPC_BUILD_EMULATOR=OFF
    -DNIDMPC_BUILD_TESTS=ON)
cache_value(${WORK_DIR}/core NIDMPC_GTEST_SOURCE_DIR _gtest)
run(${CMAKE_COMMAND} --build ${WORK_DIR}/core -j2)
get_filename_component(_bin ${CMAKE_COMMAND} DIRECTORY)
# Two tests run the paper's Alg. 1 for thousands of sweeps (0.3 to 0.4 s natively, 20 to 30 s
# under qemu); what they check is the algorithm's sweep counts, the same on every target, and the
# arithmetic they exercise is that of the other sweep and solver tests, which run here.
string(CONCAT _native_only "^core\\.("
              "GradientDescent\\.AlgorithmOneReachesTheSameOptimumInFarMoreSweeps|"
              "OnlineMode\\.WarmStartTakesAtMostTheGivenStepsPerTick)$")
run(${_bin}/ctest --test-dir ${WORK_DIR}/core --output-on-failure -j2 --no-tests=error
    -E ${_native_only})
string(REGEX MATCH "[0-9]+% tests passed[^\n]*out of [0-9]+" _summary
       "${RUN_OUTPUT}")
message(STATUS "nidmpc-cross ${TRIPLE}: core tests under ${_qemu}: ${_summary}")

# (2) The controller against the installed package (COMPONENTS rk4), compared with native.
install_nidmpc(${WORK_DIR}/prefix)
file(GLOB _config_dir ${WORK_DIR}/prefix/lib*/cmake/nidmpc)
run(${CMAKE_COMMAND} -S ${SOURCE_DIR}/examples/embedded -B ${WORK_DIR}/controller
    -G ${GENERATOR} -DCMAKE_TOOLCHAIN_FILE=${_toolchain} -Dnidmpc_DIR=${_config_dir}
    -DEigen3_DIR=${_eigen_dir})
run(${CMAKE_COMMAND} --build ${WORK_DIR}/controller)
execute_process(COMMAND ${_qemu_path} -L ${_sysroot} ${WORK_DIR}/controller/controller
                RESULT_VARIABLE _rc OUTPUT_FILE ${WORK_DIR}/trace.txt)
file(READ ${WORK_DIR}/trace.txt _trace)
if(NOT _rc EQUAL 0 OR NOT _trace MATCHES "90 ticks, 0 failed, 0 heap allocations")
  message(FATAL_ERROR "the ${TRIPLE} controller failed or allocated in its loop:\n${_trace}")
endif()
find_program(_python NAMES python3 python REQUIRED)
run(${_python} ${CMAKE_CURRENT_LIST_DIR}/compare_traces.py ${NATIVE_TRACE} ${WORK_DIR}/trace.txt
    --triple ${TRIPLE})
string(TIMESTAMP _end "%s")
math(EXPR _seconds "${_end} - ${_start}")
message(STATUS "nidmpc-cross ${TRIPLE}: ${RUN_OUTPUT}(${_seconds} s in all)")
