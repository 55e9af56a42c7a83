# The on-robot controller of docs/embedded.md: the RK4 backend only (Eigen, no SUNDIALS).
# Native:  cmake -S examples/embedded -B build/embedded -DCMAKE_PREFIX_PATH=<nidmpc prefix>
# aarch64: add -DCMAKE_TOOLCHAIN_FILE=<nidmpc>/cmake/toolchains/aarch64-linux-gnu.cmake
#          -Dnidmpc_DIR=<prefix>/lib/cmake/nidmpc -DEigen3_DIR=/usr/share/eigen3/cmake
# Without CMAKE_BUILD_TYPE, nidmpc's package switches the build to Release (with a message).
cmake_minimum_required(VERSION 3.18...3.31)
project(nidmpc_embedded_controller LANGUAGES CXX)
find_package(nidmpc CONFIG REQUIRED COMPONENTS rk4)
add_executable(controller controller.cpp)
target_link_libraries(controller PRIVATE nidmpc::rk4)
