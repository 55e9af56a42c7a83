# Benchmarks (Google Benchmark from Debian's libbenchmark-dev). They print figures; they are not
# tests. bench/run.py configures, builds and runs them.
find_package(benchmark CONFIG REQUIRED)

# The floor: hand-written RK4 forward and discrete adjoint for the paper's problem only.
add_executable(bench_floor_rk4 floor_rk4.cpp floor_rk4.hpp)
target_compile_features(bench_floor_rk4 PRIVATE cxx_std_17)
target_compile_options(bench_floor_rk4 PRIVATE -O3 -Wall -Wextra)
target_include_directories(bench_floor_rk4 PRIVATE ${PROJECT_SOURCE_DIR}/cpp/include)
target_link_libraries(bench_floor_rk4 PRIVATE benchmark::benchmark)

# nidmpc's own benchmarks (the CVODES rows need the CVODES backend).
add_executable(bench_nidmpc bench_nidmpc.cpp)
target_compile_options(bench_nidmpc PRIVATE -O3 -Wall -Wextra)
target_link_libraries(bench_nidmpc PRIVATE nidmpc::nidmpc benchmark::benchmark)
# The structural sweep (closed-form NID point) against Rk4Sweep and the floor.
add_executable(bench_tracking_floor bench_tracking_floor.cpp floor_rk4.hpp)
target_compile_options(bench_tracking_floor PRIVATE -O3 -Wall -Wextra)
target_link_libraries(bench_tracking_floor PRIVATE nidmpc::nidmpc benchmark::benchmark)
# CasADi's generated C of the RK4-50 value and gradient, when bench/run.py has generated it.
set(NIDMPC_BENCH_CASADI_C "" CACHE FILEPATH
    "CasADi-generated rk4_vg.c to time beside nidmpc in bench_nidmpc (bench/run.py sets it)")
if(NIDMPC_BENCH_CASADI_C AND EXISTS "${NIDMPC_BENCH_CASADI_C}")
  enable_language(C)
  add_library(bench_casadi_rk4 STATIC "${NIDMPC_BENCH_CASADI_C}")
  target_compile_options(bench_casadi_rk4 PRIVATE -O3 -w)
  target_link_libraries(bench_nidmpc PRIVATE bench_casadi_rk4 m)
  target_compile_definitions(bench_nidmpc PRIVATE NIDMPC_BENCH_CASADI_RK4)
endif()
# One converged tick of a fleet: lanes against the per-robot path and Rk4Sweep (prints figures).
add_executable(bench_fleet_lanes fleet_lanes.cpp bench_util.hpp)
target_compile_options(bench_fleet_lanes PRIVATE -O3 -Wall -Wextra)
target_link_libraries(bench_fleet_lanes PRIVATE nidmpc::nidmpc)
