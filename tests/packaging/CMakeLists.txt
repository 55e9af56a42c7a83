# A tiny consumer of the installed nidmpc package with the CVODES backend: find_package with
# COMPONENTS cvodes, and nidmpc::cvodes.
cmake_minimum_required(VERSION 3.18...3.31)
project(nidmpc_consumer LANGUAGES CXX)
find_package(nidmpc CONFIG REQUIRED COMPONENTS cvodes)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE nidmpc::cvodes)
