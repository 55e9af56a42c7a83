// SPDX-License-Identifier: MIT
// The structural sweep for the paper's problem (nidmpc/tracking_floor.hpp: closed-form NID point,
// scalar heading) timed beside the general Rk4Sweep and the hand-written three-state floor
// (floor_rk4.hpp), RK4-50 value and gradient at l = 0.1, Δt = 1, in one process with interleaved
// repetitions. Independent calls and chained ones (each call's l depends on the previous
// gradient, as in a solver); and the structural sweep of 2, 4 and 8 robots at once in SIMD
// lanes (TrackingFloorLanes), per robot.
//
// `bench_tracking_floor --count N {structural|general|floor}` instead runs N value-and-gradient
// calls of one sweep and nothing else, for instruction counts that do not depend on the
// machine's load: run it under `valgrind --tool=callgrind` for two N and divide the difference
// of the totals by the difference of N.

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <nidmpc/nidmpc.hpp>
#include <string>
#include <vector>

#include "floor_rk4.hpp"

namespace {

using Problem = nidmpc::TrackingProblem<>;
using State = Problem::State;
using Param = Problem::Param;

constexpr int kSteps = 50;
constexpr double kL = 0.1;
constexpr double kDt = 1.0;

const Problem& problem() {
  static const Problem p(nidmpc::RobotProfile::gritsbot(), nidmpc::TrackingSettings{0.01});
  return p;
}

State start(int which) {
  return which == 0 ? State(0.4, 0.0, 1.5707963267948966) : State(0.0, 0.0, 0.0);
}

// One value and gradient of sweep `Sweep` (nidmpc's interface); returns ∂J/∂Δt.
template <class Sweep>
double call(Sweep& sweep, const State& x, double l) {
  return sweep.evaluate(x, 0.0, Param::Constant(l), kDt).grad_dt;
}
double call(nidmpc_bench::FloorRk4& floor, const State& x, double l) {
  const double x0[3] = {x(0), x(1), x(2)};
  return floor.evaluate_tangent(x0, 0.0, l, kDt).d_dt;
}

template <class Sweep>
void time_sweep(benchmark::State& st, Sweep& sweep) {
  const State x = start(static_cast<int>(st.range(0)));
  const bool chained = st.range(1) != 0;
  double l = kL;
  for (auto _ : st) {
    if (!chained) benchmark::DoNotOptimize(l);
    const double g = call(sweep, x, l);
    if (chained) {
      l = kL + 0.0 * g;
    } else {
      benchmark::DoNotOptimize(g);
    }
  }
  benchmark::DoNotOptimize(l);
}

void BM_StructuralSweep(benchmark::State& st) {
  nidmpc::TrackingFloorSweep sweep(problem(), kSteps);
  time_sweep(st, sweep);
}
void BM_Rk4Sweep(benchmark::State& st) {
  nidmpc::Rk4Sweep<Problem> sweep(problem(), kSteps);
  time_sweep(st, sweep);
}
void BM_FloorRk4Tangent(benchmark::State& st) {
  nidmpc_bench::FloorRk4 floor(kSteps);
  time_sweep(st, floor);
}
void args(benchmark::internal::Benchmark* b) {
  b->ArgNames({"x0", "chained"})->Args({0, 0})->Args({0, 1})->Args({1, 0})->Args({1, 1});
}
BENCHMARK(BM_StructuralSweep)->Apply(args);
BENCHMARK(BM_Rk4Sweep)->Apply(args);
BENCHMARK(BM_FloorRk4Tangent)->Apply(args);

// The structural sweep of W robots at once in SIMD lanes (TrackingFloorLanes<W>), chained as
// above (each call's l depends on the last call's gradients); the time per robot is the
// figure's per_robot counter (time / W).
template <int W>
void BM_StructuralLanes(benchmark::State& st) {
  nidmpc::TrackingFloorLanes<W> lanes(kSteps);
  const Problem* problems[W];
  State x[W];
  const State* x0[W];
  double t0[W], l[W], dt[W];
  nidmpc::SweepResult<1> out[W];
  for (int i = 0; i < W; ++i) {
    problems[i] = &problem();
    x[i] = start(i % 2);
    x[i](2) += 0.01 * i;  // distinct robots
    x0[i] = &x[i];
    t0[i] = 0.0;
    l[i] = kL;
    dt[i] = kDt;
  }
  for (auto _ : st) {
    lanes.try_evaluate(W, problems, x0, t0, l, dt, out);
    for (int i = 0; i < W; ++i) l[i] = kL + 0.0 * out[i].grad_dt;
  }
  benchmark::DoNotOptimize(l[0]);
  st.counters["per_robot"] =
      benchmark::Counter(static_cast<double>(st.iterations()) * W,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_StructuralLanes<2>);
BENCHMARK(BM_StructuralLanes<4>);
BENCHMARK(BM_StructuralLanes<8>);

// One online tick (Solver::step, up to 3 iterations) of 100 robots in nidmpc::FleetSolver on 1 or
// 2 threads of its fixed pool (time per tick of the whole fleet). The machine is shared, so read
// the 2-thread figure against the 1-thread one of the same run.
void BM_FleetStep(benchmark::State& st) {
  constexpr int kRobots = 100;
  nidmpc::SolverSettings settings;
  settings.method = nidmpc::SolverMethod::kProjectedBfgs;
  settings.tolerance = 1e-6;
  settings.p_lower = Eigen::VectorXd::Constant(1, 0.01);
  settings.p_upper = Eigen::VectorXd::Constant(1, 0.5);
  settings.dt_lower = 0.05;
  settings.dt_upper = 5.0;
  nidmpc::FleetSolver<nidmpc::Rk4Sweep<Problem>> fleet(kRobots, static_cast<int>(st.range(0)),
                                                       settings, problem(), kSteps);
  std::vector<State> x(kRobots);
  for (int i = 0; i < kRobots; ++i)
    x[i] = State(0.4 * std::cos(0.3 * i), 0.2 * std::sin(0.3 * i), 0.1 * i);
  fleet.solve(x.data(), 0.0, Param::Constant(kL), kDt);
  double t = 0.0;
  for (auto _ : st) {
    t += 0.033;
    fleet.step(x.data(), t, 3);
    benchmark::DoNotOptimize(fleet.result(0).cost);
  }
}
BENCHMARK(BM_FleetStep)->ArgNames({"threads"})->Arg(1)->Arg(2)->UseRealTime();

template <class Sweep>
double run_calls(Sweep& sweep, long count) {
  const State x = start(0);
  double l = kL;
  for (long i = 0; i < count; ++i) l = kL + 0.0 * call(sweep, x, l);
  return l;
}

int count_mode(long count, const std::string& which) {
  double l = 0.0;
  if (which == "structural") {
    nidmpc::TrackingFloorSweep sweep(problem(), kSteps);
    l = run_calls(sweep, count);
  } else if (which == "general") {
    nidmpc::Rk4Sweep<Problem> sweep(problem(), kSteps);
    l = run_calls(sweep, count);
  } else if (which == "floor") {
    nidmpc_bench::FloorRk4 floor(kSteps);
    l = run_calls(floor, count);
  } else {
    std::fprintf(stderr, "unknown sweep '%s': expected structural, general or floor\n",
                 which.c_str());
    return 2;
  }
  std::printf("%ld calls of %s, l = %g\n", count, which.c_str(), l);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 4 && std::string(argv[1]) == "--count") {
    char* end = nullptr;
    const long count = std::strtol(argv[2], &end, 10);
    if (*end != '\0' || count < 0) {
      std::fprintf(stderr, "--count takes a non-negative integer, got '%s'\n", argv[2]);
      return 2;
    }
    return count_mode(count, argv[3]);
  }
  // The structural sweep's figures against the others' at the benchmark's point.
  nidmpc::TrackingFloorSweep structural(problem(), kSteps);
  nidmpc::Rk4Sweep<Problem> general(problem(), kSteps);
  for (int which = 0; which < 2; ++which) {
    const auto a = structural.evaluate(start(which), 0.0, Param::Constant(kL), kDt);
    const auto b = general.evaluate(start(which), 0.0, Param::Constant(kL), kDt);
    std::fprintf(stderr,
                 "x0=%c l=%.1f dt=%.1f: structural J=%.12f dJ/dl=%.9f dJ/ddt=%.9f | "
                 "rk4-50 J=%.12f dJ/dl=%.9f dJ/ddt=%.9f\n",
                 which == 0 ? 'A' : 'B', kL, kDt, a.cost, a.grad_p(0), a.grad_dt, b.cost,
                 b.grad_p(0), b.grad_dt);
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
