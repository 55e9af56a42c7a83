# A tiny consumer of the installed nidmpc package: find_package + nidmpc::nidmpc, nothing else.
cmake_minimum_required(VERSION 3.18...3.31)
project(nidmpc_consumer LANGUAGES CXX)
find_package(nidmpc CONFIG REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE nidmpc::nidmpc)
