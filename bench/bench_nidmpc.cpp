// SPDX-License-Identifier: MIT
// nidmpc's own benchmarks on the paper's problem (Sec. V, corrected forms): one value-and-gradient
// sweep per backend, cold solves to the optimum, online ticks, and how the cost grows with the
// horizon, the state dimension (general interface) and the fleet size. Before benchmarking it
// prints (stderr) what each solve reaches against the reference optimum, so the figures can be
// read against the accuracy they buy.

#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <nidmpc/nidmpc.hpp>
#include <random>
#include <string>
#include <vector>

#include "bench_util.hpp"
#include "floor_rk4.hpp"

#ifdef NIDMPC_BENCH_CASADI_RK4
// CasADi's generated C of the RK4-50 value and gradient (bench/casadi_peers.py writes it;
// bench/run.py passes it to CMake), compiled -O3 into this binary so that it is timed in the
// same process as nidmpc and the floor, interleaved with them.
extern "C" {
int rk4_vg(const double** arg, double** res, long long int* iw, double* w, int mem);
int rk4_vg_work(long long int* sz_arg, long long int* sz_res, long long int* sz_iw,
                long long int* sz_w);
}
#endif

namespace {

using Problem = nidmpc::TrackingProblem<>;
using State = Problem::State;
using Param = Problem::Param;
using Rk4 = nidmpc::Rk4Sweep<Problem>;
using Cvodes = nidmpc::CvodesSweep<Problem>;
using Rk4Solver = nidmpc::Solver<Rk4>;
using CvodesSolver = nidmpc::Solver<Cvodes>;

constexpr double kHalfPi = 1.5707963267948966;
constexpr double kTick = 0.033;
constexpr int kRk4Steps = 50;
constexpr double kRtol = 1e-6;
constexpr double kAtol = 1e-9;
// Continuous optimum over l in [0.01, 0.5], dt in [0.05, 5] at t0 = 0 (l = 0.5 active), from
// bench/casadi_peers.py: CasADi CVODES at rtol 1e-11 and ipopt at tol 1e-12 without bound
// relaxation (A: dt = 4.768932, B: dt = 3.896011). State A agrees with the independent reference
// (dt ~ 4.769, J ~ 0.29959).
constexpr double kOptimumA = 0.2995887993;
constexpr double kOptimumB = 0.5168410903;
constexpr double kColdL = 0.1;
constexpr double kColdDt = 1.0;
constexpr int kCoarseSteps = 10;  // RK4 steps of the first level of a two-level cold solve

const Problem& problem() {
  static const Problem p(nidmpc::RobotProfile::gritsbot(), nidmpc::TrackingSettings{0.01});
  return p;
}

State state_a() { return State(0.4, 0.0, kHalfPi); }
State state_b() { return State(0.0, 0.0, 0.0); }
State state_of(int which) { return which == 0 ? state_a() : state_b(); }
double optimum_of(int which) { return which == 0 ? kOptimumA : kOptimumB; }
Param param(double l) { return Param::Constant(l); }

nidmpc::CvodesSettings cvodes_settings(double rtol = kRtol, double atol = kAtol) {
  nidmpc::CvodesSettings s;
  s.rtol = rtol;
  s.atol = atol;
  return s;
}

// Bounds of the issue; tolerance on the projected gradient norm. Near the optimum the cost error
// is about g^2 / (2 d2J/ddt2) with d2J/ddt2 ~ 0.02, so 1e-6 keeps it far below 1e-7 relative.
nidmpc::SolverSettings solver_settings(double tolerance = 1e-6) {
  nidmpc::SolverSettings s;
  s.method = nidmpc::SolverMethod::kProjectedBfgs;
  s.tolerance = tolerance;
  s.max_iterations = 500;
  s.p_lower = Eigen::VectorXd::Constant(1, 0.01);
  s.p_upper = Eigen::VectorXd::Constant(1, 0.5);
  s.dt_lower = 0.05;
  s.dt_upper = 5.0;
  return s;
}

// J at (l, dt) by CVODES at tight tolerances: the cost a solve reached, free of its own
// discretisation error.
double accurate_cost(const State& x0, double t0, double l, double dt) {
  static Cvodes tight(problem(), cvodes_settings(1e-11, 1e-14));
  return tight.evaluate_cost(x0, t0, param(l), dt);
}

// Closed-loop poses one tick apart: the robot follows the NID controller with the l the online
// solver picks (held over each tick, integrated by RK4 substeps). Replaying them reproduces the
// sequence of warm starts of a real run.
template <class SolverT>
std::vector<State> closed_loop(SolverT& solver, int which, int ticks, int max_iterations) {
  std::vector<State> poses;
  State x = state_of(which);
  solver.solve(x, 0.0, param(kColdL), kColdDt);
  poses.push_back(x);
  for (int k = 1; k < ticks; ++k) {
    nidmpc_bench::advance(problem(), x, param(solver.result().p(0)), (k - 1) * kTick, kTick);
    poses.push_back(x);
    solver.step(x, k * kTick, max_iterations);
  }
  return poses;
}

template <class SolverT>
void report_solve(const char* name, SolverT& solver, int which) {
  const State x0 = state_of(which);
  const auto& r = solver.solve(x0, 0.0, param(kColdL), kColdDt);
  const double j = accurate_cost(x0, 0.0, r.p(0), r.dt);
  std::fprintf(stderr,
               "nidmpc %-22s x0=%c cold: %s in %3d iterations, %3d sweeps: l=%.9f dt=%.9f "
               "J(own)=%.10f J(accurate)=%.10f rel err vs optimum %.1e\n",
               name, which == 0 ? 'A' : 'B', nidmpc::to_string(r.status), r.iterations, r.sweeps,
               r.p(0), r.dt, r.cost, j, std::abs(j - optimum_of(which)) / optimum_of(which));
}

// The two-level cold solve (RK4-10, then RK4-50 by solve_from) against the one-level one on 300
// random cold starts (pose, l0, dt0; fixed seed): how often each converges, whether they end at
// the same cost (the problem has several local minima), and their mean times.
void report_two_level_on_random_starts() {
  constexpr int kStarts = 300;
  Rk4Solver coarse(solver_settings(), problem(), kCoarseSteps),
      fine(solver_settings(), problem(), kRk4Steps),
      direct(solver_settings(), problem(), kRk4Steps);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> position(-0.7, 0.7), heading(-3.14, 3.14), l0(0.01, 0.5),
      dt0(0.05, 5.0);
  int same = 0, lower = 0, higher = 0, direct_failed = 0, two_level_failed = 0;
  double direct_us = 0.0, two_level_us = 0.0;
  for (int i = 0; i < kStarts; ++i) {
    const double x = position(rng), y = position(rng), th = heading(rng);
    const State pose(x, y, th);
    const Param p0 = param(l0(rng));
    const double d0 = dt0(rng);
    const auto t0 = std::chrono::steady_clock::now();
    const auto a = direct.solve(pose, 0.0, p0, d0);
    const auto t1 = std::chrono::steady_clock::now();
    coarse.solve(pose, 0.0, p0, d0);
    const auto b = fine.solve_from(coarse, pose, 0.0);
    const auto t2 = std::chrono::steady_clock::now();
    direct_us += std::chrono::duration<double, std::micro>(t1 - t0).count();
    two_level_us += std::chrono::duration<double, std::micro>(t2 - t1).count();
    direct_failed += a.status != nidmpc::SolverStatus::kConverged;
    two_level_failed += b.status != nidmpc::SolverStatus::kConverged;
    if (b.cost < a.cost * (1 - 1e-7)) {
      ++lower;
    } else if (b.cost > a.cost * (1 + 1e-7)) {
      ++higher;
    } else {
      ++same;
    }
  }
  std::fprintf(stderr,
               "nidmpc two-level (rk4-10 then rk4-50) against one level on %d random cold starts:"
               " same cost %d, lower %d, higher %d (1e-7 relative); not converged: two-level %d,"
               " one level %d; mean wall time %.1f us against %.1f us\n",
               kStarts, same, lower, higher, two_level_failed, direct_failed,
               two_level_us / kStarts, direct_us / kStarts);
}

void verify() {
  {
    Rk4 rk4(problem(), kRk4Steps);
    Cvodes cv(problem(), cvodes_settings());
    for (int which = 0; which < 2; ++which) {
      for (double dt : {1.0, 4.0}) {
        const double l = dt == 1.0 ? 0.1 : 0.5;
        const auto a = rk4.evaluate(state_of(which), 0.0, param(l), dt);
        const auto b = cv.evaluate(state_of(which), 0.0, param(l), dt);
        std::fprintf(stderr,
                     "nidmpc sweeps x0=%c l=%.1f dt=%.1f: rk4-50 J=%.9f dJ/dl=%.9f dJ/ddt=%.9f | "
                     "cvodes J=%.9f dJ/dl=%.9f dJ/ddt=%.9f\n",
                     which == 0 ? 'A' : 'B', l, dt, a.cost, a.grad_p(0), a.grad_dt, b.cost,
                     b.grad_p(0), b.grad_dt);
      }
    }
  }
  for (int which = 0; which < 2; ++which) {
    for (int steps : {kRk4Steps, 100}) {
      Rk4Solver s(solver_settings(), problem(), steps);
      report_solve(("rk4-" + std::to_string(steps)).c_str(), s, which);
    }
    for (double rtol : {1e-6, 1e-8}) {
      CvodesSolver s(solver_settings(), problem(), cvodes_settings(rtol, rtol * 1e-3));
      char name[32];
      std::snprintf(name, sizeof name, "cvodes-rtol%.0e", rtol);
      report_solve(name, s, which);
    }
  }
  report_two_level_on_random_starts();
}

// ---- value and gradient -------------------------------------------------------------------

// The *Chained benchmarks make each call's l depend on the previous call's gradient (l = 0.1 +
// 0 * dJ/ddt, so the value stays 0.1), as in a solver, where every sweep waits for the one
// before. Back-to-back independent calls let the processor start the next sweep's forward pass
// while the previous backward pass is still running, which flatters code with long dependency
// chains and differs between implementations; a solver never sees that overlap.
constexpr double kChainL = 0.1;

// One Rk4Sweep value and gradient per iteration from state x0 (l = 0.1, dt = 1).
void time_rk4_sweep(benchmark::State& st, int steps, int x0, nidmpc::Rk4Gradient gradient,
                    bool chained) {
  Rk4 sweep(problem(), steps, gradient);
  const State x = state_of(x0);
  Param p = param(kChainL);
  for (auto _ : st) {
    const auto& r = sweep.evaluate(x, 0.0, p, 1.0);
    if (chained) {
      p(0) = kChainL + 0.0 * r.grad_dt;
    } else {
      benchmark::DoNotOptimize(r.cost);
    }
  }
  benchmark::DoNotOptimize(p);
}

void BM_Rk4Sweep(benchmark::State& st) {
  time_rk4_sweep(st, static_cast<int>(st.range(0)), static_cast<int>(st.range(1)),
                 nidmpc::Rk4Gradient::kAuto, false);
}
BENCHMARK(BM_Rk4Sweep)->ArgNames({"steps", "x0"})->Args({kRk4Steps, 0})->Args({kRk4Steps, 1});

// J alone (evaluate_cost): the forward pass with nothing recorded for the adjoint, a bound on
// what any RK4-50 value and gradient built on this forward pass can cost.
void BM_Rk4SweepValue(benchmark::State& st) {
  Rk4 sweep(problem(), kRk4Steps);
  const State x0 = state_of(static_cast<int>(st.range(0)));
  const Param p = param(0.1);
  for (auto _ : st) benchmark::DoNotOptimize(sweep.evaluate_cost(x0, 0.0, p, 1.0));
}
BENCHMARK(BM_Rk4SweepValue)->ArgNames({"x0"})->Arg(0);

void BM_Rk4SweepChained(benchmark::State& st) {
  time_rk4_sweep(st, kRk4Steps, static_cast<int>(st.range(0)), nidmpc::Rk4Gradient::kAuto, true);
}
BENCHMARK(BM_Rk4SweepChained)->ArgNames({"x0"})->Arg(0)->Arg(1);

// Rk4Sweep with the gradient by the discrete adjoint (Rk4Gradient::kAdjoint; the paper's problem
// gets the forward mode by default), against the floor's adjoint.
void BM_Rk4SweepAdjoint(benchmark::State& st) {
  time_rk4_sweep(st, kRk4Steps, static_cast<int>(st.range(0)), nidmpc::Rk4Gradient::kAdjoint,
                 st.range(1) != 0);
}
BENCHMARK(BM_Rk4SweepAdjoint)->ArgNames({"x0", "chained"})->Args({0, 0})->Args({0, 1});

// One value-and-gradient sweep from state x0 (l = 0.1, dt = 1), with the given settings.
void time_cvodes_sweep(benchmark::State& st, const nidmpc::CvodesSettings& settings) {
  Cvodes sweep(problem(), settings);
  const State x0 = state_of(static_cast<int>(st.range(0)));
  const Param p = param(0.1);
  for (auto _ : st) {
    const auto& r = sweep.evaluate(x0, 0.0, p, 1.0);
    benchmark::DoNotOptimize(r.cost);
  }
  st.counters["forward_steps"] = static_cast<double>(sweep.last_forward_steps());
}

void BM_CvodesSweep(benchmark::State& st) { time_cvodes_sweep(st, cvodes_settings()); }
BENCHMARK(BM_CvodesSweep)->ArgNames({"x0"})->Arg(0)->Arg(1);

// The same without the quadratures (J and ξ) in the error test, CasADi's default (its
// quad_err_con option is false): fewer steps for less accurate gradients (from state A, dJ/dl
// to 4e-6 relative instead of 7e-8 against a sweep at rtol 1e-12).
void BM_CvodesSweepQuadErrConOff(benchmark::State& st) {
  nidmpc::CvodesSettings settings = cvodes_settings();
  settings.quadrature_error_control = false;
  time_cvodes_sweep(st, settings);
}
BENCHMARK(BM_CvodesSweepQuadErrConOff)->ArgNames({"x0"})->Arg(0)->Arg(1);

// The hand-written floor (floor_rk4.hpp), timed here too so that the ratio to it is taken in
// the same process with interleaved repetitions: its adjoint (evaluate) or its forward mode
// (evaluate_tangent), for independent or dependent calls.
using FloorEvaluate = nidmpc_bench::Gradient (nidmpc_bench::FloorRk4::*)(const double*, double,
                                                                         double, double);
void time_floor(benchmark::State& st, FloorEvaluate evaluate, bool chained) {
  nidmpc_bench::FloorRk4 floor(kRk4Steps);
  const State x = state_of(static_cast<int>(st.range(0)));
  const double x0[3] = {x(0), x(1), x(2)};
  double l = kChainL;
  for (auto _ : st) {
    if (!chained) benchmark::DoNotOptimize(l);
    const auto g = (floor.*evaluate)(x0, 0.0, l, 1.0);
    if (chained) {
      l = kChainL + 0.0 * g.d_dt;
    } else {
      benchmark::DoNotOptimize(g);
    }
  }
  benchmark::DoNotOptimize(l);
}
void BM_FloorRk4(benchmark::State& st) { time_floor(st, &nidmpc_bench::FloorRk4::evaluate, false); }
BENCHMARK(BM_FloorRk4)->ArgNames({"x0"})->Arg(0)->Arg(1);
void BM_FloorRk4Chained(benchmark::State& st) {
  time_floor(st, &nidmpc_bench::FloorRk4::evaluate, true);
}
BENCHMARK(BM_FloorRk4Chained)->ArgNames({"x0"})->Arg(0)->Arg(1);
void BM_FloorRk4Tangent(benchmark::State& st) {
  time_floor(st, &nidmpc_bench::FloorRk4::evaluate_tangent, false);
}
BENCHMARK(BM_FloorRk4Tangent)->ArgNames({"x0"})->Arg(0);
void BM_FloorRk4TangentChained(benchmark::State& st) {
  time_floor(st, &nidmpc_bench::FloorRk4::evaluate_tangent, true);
}
BENCHMARK(BM_FloorRk4TangentChained)->ArgNames({"x0"})->Arg(0);

#ifdef NIDMPC_BENCH_CASADI_RK4
// CasADi's generated C for value and gradient; chained: each call's l depends on the previous
// call's gradient (see the *Chained note above).
void casadi_generated_rk4(benchmark::State& st, bool chained) {
  long long int sz_arg, sz_res, sz_iw, sz_w;
  rk4_vg_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  std::vector<const double*> arg(static_cast<std::size_t>(sz_arg) + 4, nullptr);
  std::vector<double*> res(static_cast<std::size_t>(sz_res) + 2, nullptr);
  std::vector<long long int> iw(static_cast<std::size_t>(sz_iw) + 1);
  std::vector<double> w(static_cast<std::size_t>(sz_w) + 1);
  const State x = state_of(static_cast<int>(st.range(0)));
  const double x0[3] = {x(0), x(1), x(2)}, t0 = 0.0, dt = 1.0;
  double l = kChainL, j = 0.0, g[2] = {0.0, 0.0};
  arg[0] = x0;
  arg[1] = &t0;
  arg[2] = &l;
  arg[3] = &dt;
  res[0] = &j;
  res[1] = g;
  for (auto _ : st) {
    if (!chained) benchmark::DoNotOptimize(l);
    rk4_vg(arg.data(), res.data(), iw.data(), w.data(), 0);
    if (chained) {
      l = kChainL + 0.0 * g[1];
    } else {
      benchmark::DoNotOptimize(j);
      benchmark::DoNotOptimize(g);
    }
  }
  benchmark::DoNotOptimize(l);
  st.counters["J"] = j;
}

void BM_CasadiGeneratedRk4(benchmark::State& st) { casadi_generated_rk4(st, false); }
BENCHMARK(BM_CasadiGeneratedRk4)->ArgNames({"x0"})->Arg(0)->Arg(1);

void BM_CasadiGeneratedRk4Chained(benchmark::State& st) { casadi_generated_rk4(st, true); }
BENCHMARK(BM_CasadiGeneratedRk4Chained)->ArgNames({"x0"})->Arg(0)->Arg(1);
#endif

// Cost growth against the horizon dt (ms in the argument): value and gradient at l = 0.1.
void BM_Rk4SweepVsDt(benchmark::State& st) {
  Rk4 sweep(problem(), kRk4Steps);
  const double dt = st.range(0) * 1e-3;
  for (auto _ : st) benchmark::DoNotOptimize(sweep.evaluate(state_a(), 0.0, param(0.1), dt).cost);
}
void BM_CvodesSweepVsDt(benchmark::State& st) {
  Cvodes sweep(problem(), cvodes_settings());
  const double dt = st.range(0) * 1e-3;
  for (auto _ : st) benchmark::DoNotOptimize(sweep.evaluate(state_a(), 0.0, param(0.1), dt).cost);
}
void horizons(benchmark::internal::Benchmark* b) {
  b->ArgNames({"dt_ms"});
  for (int ms : {100, 200, 500, 1000, 2000, 5000, 10000}) b->Arg(ms);
}
BENCHMARK(BM_Rk4SweepVsDt)->Apply(horizons);
BENCHMARK(BM_CvodesSweepVsDt)->Apply(horizons);

// ---- solves ---------------------------------------------------------------------------------

template <class SolverT>
void cold_solve(benchmark::State& st, SolverT& solver) {
  const int which = static_cast<int>(st.range(0));
  const State x0 = state_of(which);
  const Param p0 = param(kColdL);
  for (auto _ : st) benchmark::DoNotOptimize(solver.solve(x0, 0.0, p0, kColdDt).cost);
  const auto& r = solver.result();
  st.counters["solver_iterations"] = r.iterations;
  st.counters["sweeps"] = r.sweeps;
  st.counters["rel_err"] =
      std::abs(accurate_cost(x0, 0.0, r.p(0), r.dt) - optimum_of(which)) / optimum_of(which);
}

void BM_ColdSolveRk4(benchmark::State& st) {
  Rk4Solver solver(solver_settings(), problem(), static_cast<int>(st.range(1)));
  cold_solve(st, solver);
}
BENCHMARK(BM_ColdSolveRk4)
    ->ArgNames({"x0", "steps"})
    ->Args({0, kRk4Steps})
    ->Args({1, kRk4Steps})
    ->Args({0, 100})
    ->Args({1, 100});

// Two-level cold solve: RK4 with a fifth of the steps from the cold start, then RK4-50 from its
// solution and curvature (Solver::solve_from), converged on RK4-50 to the same tolerance.
void BM_ColdSolveRk4TwoLevel(benchmark::State& st) {
  Rk4Solver coarse(solver_settings(), problem(), kCoarseSteps);
  Rk4Solver fine(solver_settings(), problem(), kRk4Steps);
  const int which = static_cast<int>(st.range(0));
  const State x0 = state_of(which);
  const Param p0 = param(kColdL);
  for (auto _ : st) {
    coarse.solve(x0, 0.0, p0, kColdDt);
    benchmark::DoNotOptimize(fine.solve_from(coarse, x0, 0.0).cost);
  }
  const auto& r = fine.result();
  st.counters["coarse_sweeps"] = coarse.result().sweeps;
  st.counters["sweeps"] = r.sweeps;
  st.counters["converged"] = r.status == nidmpc::SolverStatus::kConverged;
  st.counters["rel_err"] =
      std::abs(accurate_cost(x0, 0.0, r.p(0), r.dt) - optimum_of(which)) / optimum_of(which);
}
BENCHMARK(BM_ColdSolveRk4TwoLevel)->ArgNames({"x0"})->Arg(0)->Arg(1);

void BM_ColdSolveCvodes(benchmark::State& st) {
  CvodesSolver solver(solver_settings(), problem(), cvodes_settings());
  cold_solve(st, solver);
}
BENCHMARK(BM_ColdSolveCvodes)->ArgNames({"x0"})->Arg(0)->Arg(1);

// One online tick: warm-started steps until converged, replaying a recorded closed loop.
template <class SolverT>
void online_tick(benchmark::State& st, SolverT& solver, int max_iterations) {
  const int which = static_cast<int>(st.range(0));
  constexpr int kTicks = 300;
  const std::vector<State> poses = closed_loop(solver, which, kTicks, max_iterations);
  int k = 0;
  long iterations = 0, sweeps = 0, ticks = 0, converged = 0;
  solver.solve(poses[0], 0.0, param(kColdL), kColdDt);
  for (auto _ : st) {
    if (++k == kTicks) {
      st.PauseTiming();
      solver.solve(poses[0], 0.0, param(kColdL), kColdDt);
      k = 1;
      st.ResumeTiming();
    }
    const auto& r = solver.step(poses[k], k * kTick, max_iterations);
    benchmark::DoNotOptimize(r.cost);
    iterations += r.iterations;
    sweeps += r.sweeps;
    converged += r.status == nidmpc::SolverStatus::kConverged;
    ++ticks;
  }
  st.counters["solver_iterations"] = static_cast<double>(iterations) / ticks;
  st.counters["sweeps"] = static_cast<double>(sweeps) / ticks;
  st.counters["converged"] = static_cast<double>(converged) / ticks;
}

void BM_OnlineTickRk4(benchmark::State& st) {
  Rk4Solver solver(solver_settings(), problem(), kRk4Steps);
  online_tick(st, solver, 50);
}
BENCHMARK(BM_OnlineTickRk4)->ArgNames({"x0"})->Arg(0)->Arg(1);

// The same ticks, warm-started from the extrapolation of the last converged solutions
// (SolverSettings::extrapolate_warm_start) instead of from the last solution.
void BM_OnlineTickRk4Extrapolated(benchmark::State& st) {
  auto settings = solver_settings();
  settings.extrapolate_warm_start = true;
  Rk4Solver solver(settings, problem(), kRk4Steps);
  online_tick(st, solver, 50);
}
BENCHMARK(BM_OnlineTickRk4Extrapolated)->ArgNames({"x0"})->Arg(0)->Arg(1);

void BM_OnlineTickCvodes(benchmark::State& st) {
  CvodesSolver solver(solver_settings(), problem(), cvodes_settings());
  online_tick(st, solver, 50);
}
BENCHMARK(BM_OnlineTickCvodes)->ArgNames({"x0"})->Arg(0)->Arg(1);

// The paper's online mode: one fixed-step iteration (one sweep) per tick.
void BM_OnlineTickRk4OneStep(benchmark::State& st) {
  Rk4Solver solver(solver_settings(), problem(), kRk4Steps);
  online_tick(st, solver, 1);
}
BENCHMARK(BM_OnlineTickRk4OneStep)->ArgNames({"x0"})->Arg(0);

// ---- fleet ----------------------------------------------------------------------------------

// N robots, each with its own sweep (its own SUNDIALS memory for CVODES), one value-and-gradient
// sweep each per iteration. Every robot starts at state A, so that the per-robot time shows what
// N costs (memory, caches) and not how the work varies with the pose.
template <class Sweep, class... Args>
void fleet(benchmark::State& st, Args&&... args) {
  const int n = static_cast<int>(st.range(0));
  std::vector<std::unique_ptr<Sweep>> sweeps;
  std::vector<State> poses;
  for (int i = 0; i < n; ++i) {
    sweeps.push_back(std::make_unique<Sweep>(problem(), args...));
    poses.push_back(state_a());
  }
  const Param p = param(0.1);
  for (auto _ : st) {
    for (int i = 0; i < n; ++i)
      benchmark::DoNotOptimize(sweeps[i]->evaluate(poses[i], 0.0, p, 1.0));
  }
  st.counters["per_robot"] =
      benchmark::Counter(static_cast<double>(n) * st.iterations(),
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
void BM_FleetRk4(benchmark::State& st) { fleet<Rk4>(st, kRk4Steps); }
void BM_FleetCvodes(benchmark::State& st) { fleet<Cvodes>(st, cvodes_settings()); }
BENCHMARK(BM_FleetRk4)->ArgNames({"robots"})->RangeMultiplier(10)->Range(1, 10000);
BENCHMARK(BM_FleetCvodes)->ArgNames({"robots"})->RangeMultiplier(10)->Range(1, 1000);

// ---- state dimension, general interface -----------------------------------------------------

// A chain of n = 3k states: x' = A x + B p with A = -I + 0.5 (shift), B = 1/sqrt(n) ones, running
// cost |x|^2 / n + |p|^2, one parameter; dynamic sizes through the Problem concept.
class LinearChain {
 public:
  static constexpr int kStateDim = Eigen::Dynamic;
  static constexpr int kParamDim = 1;
  using Types = nidmpc::ProblemTypes<Eigen::Dynamic, 1>;
  using State = Types::State;
  using Param = Types::Param;
  using Derivs = Types::Derivs;

  explicit LinearChain(int n) : n_(n), a_(Eigen::MatrixXd::Zero(n, n)), b_(n) {
    a_.diagonal().setConstant(-1.0);
    for (int i = 0; i + 1 < n; ++i) a_(i + 1, i) = 0.5;
    b_.setConstant(1.0 / std::sqrt(n));
  }
  int state_dim() const { return n_; }
  int param_dim() const { return 1; }
  void check_parameters(const Param&) const {}
  void dynamics(const State& x, const Param& p, double t, State& f, double& cost) const {
    f.noalias() = a_ * x;
    f += b_ * (p(0) * std::cos(t));
    cost = x.squaredNorm() / n_ + p(0) * p(0);
  }
  void derivatives(const State& x, const Param& p, double t, Derivs& d) const {
    dynamics(x, p, t, d.f, d.running_cost);
    d.df_dx = a_;
    d.df_dp = b_ * std::cos(t);
    d.df_dt = b_ * (-p(0) * std::sin(t));
    d.dcost_dx = (2.0 / n_) * x;
    d.dcost_dp(0) = 2 * p(0);
    d.dcost_dt = 0.0;
  }
  double horizon_cost(double dt) const { return 1.0 / dt; }
  double horizon_cost_derivative(double dt) const { return -1.0 / (dt * dt); }

 private:
  int n_;
  Eigen::MatrixXd a_;
  Eigen::VectorXd b_;
};

template <class Sweep, class... Args>
void state_dim(benchmark::State& st, Args&&... args) {
  const int n = static_cast<int>(st.range(0));
  const LinearChain chain(n);
  Sweep sweep(chain, args...);
  const Eigen::VectorXd x0 = Eigen::VectorXd::Ones(n);
  const Eigen::Matrix<double, 1, 1> p = Eigen::Matrix<double, 1, 1>::Constant(0.3);
  for (auto _ : st) benchmark::DoNotOptimize(sweep.evaluate(x0, 0.0, p, 1.0).cost);
}
void BM_StateDimRk4(benchmark::State& st) {
  state_dim<nidmpc::Rk4Sweep<LinearChain>>(st, kRk4Steps);
}
void BM_StateDimCvodes(benchmark::State& st) {
  state_dim<nidmpc::CvodesSweep<LinearChain>>(st, cvodes_settings());
}
void dims(benchmark::internal::Benchmark* b) {
  b->ArgNames({"n"});
  for (int n : {3, 10, 30, 100}) b->Arg(n);
}
BENCHMARK(BM_StateDimRk4)->Apply(dims);
BENCHMARK(BM_StateDimCvodes)->Apply(dims);

}  // namespace

// --no-verify skips the accuracy report printed before benchmarking (bench/run.py passes it to
// repeated runs of the same binary, whose report would be the same).
int main(int argc, char** argv) {
  bool report = true;
  int kept = 1;
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) == "--no-verify") {
      report = false;
    } else {
      argv[kept++] = argv[i];
    }
  }
  argc = kept;
  argv[argc] = nullptr;
  if (report) verify();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
