# Benchmarks (Google Benchmark from Debian's libbenchmark-dev). They print figures; they are not
# tests. bench/run.py configures, builds and runs them.
find_package(benchmark CONFIG REQUIRED)

# The floor: hand-written RK4 forward and discrete adjoint for the paper's problem only.
add_executable(bench_floor_rk4 floor_rk4.cpp)
target_compile_features(bench_floor_rk4 PRIVATE cxx_std_17)
target_compile_options(bench_floor_rk4 PRIVATE -O3 -Wall -Wextra)
target_link_libraries(bench_floor_rk4 PRIVATE benchmark::benchmark)

# nidmpc's own benchmarks, once the C++ core is there.
if(EXISTS ${PROJECT_SOURCE_DIR}/cpp/include/nidmpc/nidmpc.hpp)
  add_executable(bench_nidmpc bench_nidmpc.cpp)
  target_compile_options(bench_nidmpc PRIVATE -O3 -Wall -Wextra)
  target_link_libraries(bench_nidmpc PRIVATE nidmpc::nidmpc benchmark::benchmark)
endif()
