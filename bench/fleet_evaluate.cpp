// SPDX-License-Identifier: MIT
// Value and gradient of the paper's problem for a batch of robots, one Rk4Sweep per robot on one
// thread (the path of FleetSolver's per-robot sweeps, as bench_nidmpc's BM_FleetRk4), on the
// poses bench/jax_peer.py gives JAX: pose i = (0.5 sin(0.7 i), 0.5 cos(1.3 i), wrap(0.37 i)),
// l = 0.1, Δt = 1, t0 = 0. bench/jax_peer.py runs it between its own rounds so that both sides
// are timed in the same run. Prints one JSON object: for each batch size the median over rounds
// of the batch's thread CPU time and wall time, and sums of J and of the gradient to compare;
// also the CPU time of the same batch by the structural sweep (TrackingFloorSweep: another
// discretisation of the same J, so its sums differ at the discretisation error), one robot at a
// time and four at a time in SIMD lanes (TrackingFloorLanes<4>, whose sums equal the scalar
// structural sweep's where the lanes are exact).
//
//   fleet_evaluate [--robots N]... [--steps S] [--rounds R]

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <nidmpc/rk4_sweep.hpp>
#include <nidmpc/tracking_floor.hpp>
#include <nidmpc/tracking_problem.hpp>
#include <vector>

#include "bench_util.hpp"

namespace {

using Problem = nidmpc::TrackingProblem<>;
using State = Problem::State;
using Param = Problem::Param;
using Rk4 = nidmpc::Rk4Sweep<Problem>;

using nidmpc_bench::median;
using nidmpc_bench::thread_seconds;

State pose(int i) {
  const double pi = 3.141592653589793;
  const double th = std::fmod(0.37 * i + pi, 2.0 * pi) - pi;
  return State(0.5 * std::sin(0.7 * i), 0.5 * std::cos(1.3 * i), th);
}

struct Timing {
  double cpu, wall, sum_j, sum_gl, sum_gdt;
};

// Medians over rounds of the time of batch(t), which evaluates the n robots once and sums J and
// the gradient into t; about 20 ms of work per round, at least one batch.
template <class Batch>
Timing time_rounds(int n, int rounds, const Batch& batch) {
  const int calls = std::max(1, 4000 / n);
  std::vector<double> cpu, wall;
  Timing t{};
  for (int r = 0; r < rounds; ++r) {
    const auto w0 = std::chrono::steady_clock::now();
    const double c0 = thread_seconds();
    for (int c = 0; c < calls; ++c) {
      t.sum_j = t.sum_gl = t.sum_gdt = 0.0;
      batch(t);
    }
    cpu.push_back((thread_seconds() - c0) / calls);
    wall.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count() /
                   calls);
  }
  t.cpu = median(cpu);
  t.wall = median(wall);
  return t;
}

void add(Timing& t, const nidmpc::SweepResult<1>& r) {
  t.sum_j += r.cost;
  t.sum_gl += r.grad_p(0);
  t.sum_gdt += r.grad_dt;
}

// One batch's value and gradient, every robot by its own sweep.
template <class Sweep>
Timing time_batch(const Problem& problem, int n, int steps, int rounds) {
  std::vector<std::unique_ptr<Sweep>> sweeps;
  std::vector<State> poses;
  for (int i = 0; i < n; ++i) {
    sweeps.push_back(std::make_unique<Sweep>(problem, steps));
    poses.push_back(pose(i));
  }
  const Param p = Param::Constant(0.1);
  return time_rounds(n, rounds, [&](Timing& t) {
    for (int i = 0; i < n; ++i) add(t, sweeps[i]->evaluate(poses[i], 0.0, p, 1.0));
  });
}

// The same batch by the structural sweep in lanes, four robots per call.
Timing time_lanes(const Problem& problem, int n, int steps, int rounds) {
  constexpr int kW = 4;
  nidmpc::TrackingFloorLanes<kW> lanes(steps);
  std::vector<State> poses;
  for (int i = 0; i < n; ++i) poses.push_back(pose(i));
  const Problem* problems[kW] = {&problem, &problem, &problem, &problem};
  const State* x0[kW];
  double t0[kW] = {0.0, 0.0, 0.0, 0.0}, l[kW] = {0.1, 0.1, 0.1, 0.1}, dt[kW] = {1.0, 1.0, 1.0, 1.0};
  nidmpc::SweepResult<1> out[kW];
  return time_rounds(n, rounds, [&](Timing& t) {
    for (int i = 0; i < n; i += kW) {
      const int count = std::min(kW, n - i);
      for (int k = 0; k < count; ++k) x0[k] = &poses[static_cast<std::size_t>(i + k)];
      lanes.try_evaluate(count, problems, x0, t0, l, dt, out);
      for (int k = 0; k < count; ++k) add(t, out[k]);
    }
  });
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> batches;
  int steps = 50, rounds = 11;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--robots") && i + 1 < argc) {
      batches.push_back(std::atoi(argv[++i]));
    } else if (!std::strcmp(argv[i], "--steps") && i + 1 < argc) {
      steps = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--rounds") && i + 1 < argc) {
      rounds = std::atoi(argv[++i]);
    } else {
      std::fprintf(stderr, "usage: %s [--robots N]... [--steps S] [--rounds R]\n", argv[0]);
      return 2;
    }
  }
  if (batches.empty()) batches = {1, 1000, 10000};
  const Problem problem(nidmpc::RobotProfile::gritsbot(), nidmpc::TrackingSettings{0.01});
  std::printf("{\"steps\": %d, \"batches\": [", steps);
  for (std::size_t b = 0; b < batches.size(); ++b) {
    const int n = batches[b];
    const Timing rk4 = time_batch<Rk4>(problem, n, steps, rounds);
    const Timing structural = time_batch<nidmpc::TrackingFloorSweep>(problem, n, steps, rounds);
    const Timing lanes = time_lanes(problem, n, steps, rounds);
    std::printf(
        "%s{\"robots\": %d, \"cpu_s\": %.6g, \"wall_s\": %.6g, \"sum_J\": %.15g, "
        "\"sum_dJ_dl\": %.15g, \"sum_dJ_ddt\": %.15g, \"structural_cpu_s\": %.6g, "
        "\"structural_sum_J\": %.15g, \"lanes_cpu_s\": %.6g, \"lanes_sum_J\": %.15g}",
        b ? ", " : "", n, rk4.cpu, rk4.wall, rk4.sum_j, rk4.sum_gl, rk4.sum_gdt, structural.cpu,
        structural.sum_j, lanes.cpu, lanes.sum_j);
  }
  std::printf("]}\n");
  return 0;
}
