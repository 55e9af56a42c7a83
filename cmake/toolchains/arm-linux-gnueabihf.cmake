# Cross toolchain for arm-linux-gnueabihf with Debian's g++-arm-linux-gnueabihf (apt: g++-arm-linux-gnueabihf); programs
# built with it run here under qemu-user (apt: qemu-user), as ctest does through
# CMAKE_CROSSCOMPILING_EMULATOR. Header-only dependencies of the build machine (Eigen) are
# found by giving their directory, e.g. -DEigen3_DIR=/usr/share/eigen3/cmake; libraries
# (SUNDIALS, GoogleTest) only in the target's sysroot, so that none for the wrong machine links.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(CMAKE_C_COMPILER arm-linux-gnueabihf-gcc)
set(CMAKE_CXX_COMPILER arm-linux-gnueabihf-g++)
set(NIDMPC_TARGET_SYSROOT /usr/arm-linux-gnueabihf CACHE PATH "The target's libraries (qemu -L)")
set(CMAKE_FIND_ROOT_PATH ${NIDMPC_TARGET_SYSROOT})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
find_program(NIDMPC_QEMU qemu-arm)
if(NIDMPC_QEMU)
  set(CMAKE_CROSSCOMPILING_EMULATOR ${NIDMPC_QEMU} -L ${NIDMPC_TARGET_SYSROOT})
endif()
