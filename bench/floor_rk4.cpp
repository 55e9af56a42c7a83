// SPDX-License-Identifier: MIT
// Checks the hand-written RK4 floor (floor_rk4.hpp) against central differences of its own
// discrete J and against the reference values, and its forward-mode gradient against its
// adjoint (stderr), then benchmarks it.

#include "floor_rk4.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>

namespace {

using nidmpc_bench::FloorRk4;
using nidmpc_bench::Gradient;
constexpr double kHalfPi = 1.5707963267948966;

constexpr double kStateA[3] = {0.4, 0.0, kHalfPi};
constexpr double kStateB[3] = {0.0, 0.0, 0.0};

struct Reference {
  const double* x0;
  const char* name;
  double l, dt, cost, d_l, d_dt;
};

constexpr Reference kReference[] = {
    {kStateA, "A", 0.1, 1.0, 1.0232867, -0.424798, -0.932008},
    {kStateA, "A", 0.5, 4.0, 0.3098807, -0.147119, -0.028233},
    {kStateB, "B", 0.1, 1.0, 1.4171961, -3.114080, -0.728539},
    {kStateB, "B", 0.5, 4.0, 0.5170232, -0.818730, +0.003460},
};

// Prints the checks to stderr (stdout stays clean for --benchmark_format=json); false on failure.
bool verify() {
  FloorRk4 floor(50);
  bool ok = true;
  for (const Reference& ref : kReference) {
    const Gradient g = floor.evaluate(ref.x0, 0.0, ref.l, ref.dt);
    const double hl = 1e-5 * ref.l, hd = 1e-5 * ref.dt;
    const double fd_l = (floor.cost(ref.x0, 0.0, ref.l + hl, ref.dt) -
                         floor.cost(ref.x0, 0.0, ref.l - hl, ref.dt)) /
                        (2 * hl);
    const double fd_dt = (floor.cost(ref.x0, 0.0, ref.l, ref.dt + hd) -
                          floor.cost(ref.x0, 0.0, ref.l, ref.dt - hd)) /
                         (2 * hd);
    const double rel_l = std::abs(g.d_l - fd_l) / std::abs(fd_l);
    const double rel_dt = std::abs(g.d_dt - fd_dt) / std::abs(fd_dt);
    const double ref_err =
        std::fmax(std::abs(g.cost - ref.cost),
                  std::fmax(std::abs(g.d_l - ref.d_l), std::abs(g.d_dt - ref.d_dt)));
    const bool fd_ok = rel_l < 1e-8 && rel_dt < 1e-8;
    const bool ref_ok = ref_err < 1e-5;
    const Gradient t = floor.evaluate_tangent(ref.x0, 0.0, ref.l, ref.dt);
    const double tan_err = std::fmax(std::abs(t.cost - g.cost) / std::abs(g.cost),
                                     std::fmax(std::abs(t.d_l - g.d_l) / std::abs(g.d_l),
                                               std::abs(t.d_dt - g.d_dt) / std::abs(g.d_dt)));
    const bool tan_ok = tan_err < 1e-12;
    ok = ok && fd_ok && ref_ok && tan_ok;
    std::fprintf(stderr,
                 "floor rk4-50 x0=%s l=%.1f dt=%.1f: J=%.9f dJ/dl=%.9f dJ/ddt=%.9f | central "
                 "differences rel err %.1e, %.1e %s | reference max abs err %.1e %s | "
                 "tangent against adjoint max rel err %.1e %s\n",
                 ref.name, ref.l, ref.dt, g.cost, g.d_l, g.d_dt, rel_l, rel_dt,
                 fd_ok ? "OK" : "FAIL", ref_err, ref_ok ? "OK" : "FAIL", tan_err,
                 tan_ok ? "OK" : "FAIL");
  }
  return ok;
}

using Evaluate = Gradient (FloorRk4::*)(const double*, double, double, double);

// Value and gradient by the adjoint (evaluate) or forward mode (evaluate_tangent). Chained: each
// call's l depends on the previous call's gradient (l = 0.1 + 0 * dJ/ddt), as in a solver, so
// one call's work cannot overlap the next call's.
void time_value_grad(benchmark::State& state, const double* x0, Evaluate evaluate, bool chained) {
  FloorRk4 floor(static_cast<int>(state.range(0)));
  double l = 0.1;
  for (auto _ : state) {
    if (!chained) benchmark::DoNotOptimize(l);
    const Gradient g = (floor.*evaluate)(x0, 0.0, l, 1.0);
    if (chained) {
      l = 0.1 + 0.0 * g.d_dt;
    } else {
      benchmark::DoNotOptimize(g);
    }
  }
  benchmark::DoNotOptimize(l);
}
void BM_FloorRk4ValueGrad(benchmark::State& state, const double* x0) {
  time_value_grad(state, x0, &FloorRk4::evaluate, false);
}
void BM_FloorRk4ValueGradChained(benchmark::State& state, const double* x0) {
  time_value_grad(state, x0, &FloorRk4::evaluate, true);
}
void BM_FloorRk4TangentValueGrad(benchmark::State& state, const double* x0) {
  time_value_grad(state, x0, &FloorRk4::evaluate_tangent, false);
}
void BM_FloorRk4TangentValueGradChained(benchmark::State& state, const double* x0) {
  time_value_grad(state, x0, &FloorRk4::evaluate_tangent, true);
}

void BM_FloorRk4Value(benchmark::State& state, const double* x0) {
  FloorRk4 floor(static_cast<int>(state.range(0)));
  double l = 0.1;
  for (auto _ : state) {
    benchmark::DoNotOptimize(l);
    double j = floor.cost(x0, 0.0, l, 1.0);
    benchmark::DoNotOptimize(j);
  }
}

BENCHMARK_CAPTURE(BM_FloorRk4ValueGrad, A, kStateA)->Arg(50);
BENCHMARK_CAPTURE(BM_FloorRk4ValueGrad, B, kStateB)->Arg(50);
BENCHMARK_CAPTURE(BM_FloorRk4ValueGradChained, A, kStateA)->Arg(50);
BENCHMARK_CAPTURE(BM_FloorRk4ValueGradChained, B, kStateB)->Arg(50);
BENCHMARK_CAPTURE(BM_FloorRk4TangentValueGrad, A, kStateA)->Arg(50);
BENCHMARK_CAPTURE(BM_FloorRk4TangentValueGradChained, A, kStateA)->Arg(50);
BENCHMARK_CAPTURE(BM_FloorRk4Value, A, kStateA)->Arg(50);

}  // namespace

int main(int argc, char** argv) {
  const bool ok = verify();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return ok ? 0 : 2;
}
