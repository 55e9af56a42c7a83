// SPDX-License-Identifier: MIT
// One converged tick of a fleet on the paper's closed loop (bench/python_bindings.py's fleet
// scenario from C++): the default ellipse, poses spread around it with random headings, projected
// BFGS with l in [0.01, 0.5] m, Δt in [0.05, 5] s, extrapolate_warm_start, each tick
// FleetSolver::step with max_iterations 50 (enough to converge), the robots moved between ticks
// under their controllers. Three fleets: FleetSolver<TrackingFloorSweep> through its lanes, the
// same without lanes (FleetSolver<TrackingFloorSweep, false>, one sweep at a time), and
// FleetSolver<Rk4Sweep> (RK4-50 on [x, y, θ]). Prints, per robot count and thread count, the
// tick's wall time (median, p99) and the critical path (the larger of the calling thread's CPU
// time and the other threads', per tick, then the median: the wall time on a machine with a core
// free per thread), sweeps per robot and per-robot µs, against the targets (1000 robots <= 4 ms,
// 10 000 robots <= 33 ms), and the cold solve() of each fleet (critical path, median of rounds).
//
//   bench_fleet_lanes [--robots N]... [--ticks K] [--threads T]...

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <nidmpc/fleet_solver.hpp>
#include <nidmpc/rk4_sweep.hpp>
#include <nidmpc/tracking_floor.hpp>
#include <nidmpc/tracking_problem.hpp>
#include <random>
#include <vector>

#include "bench_util.hpp"

namespace {

using Problem = nidmpc::TrackingProblem<>;
using State = Problem::State;
using Param = Problem::Param;
using nidmpc_bench::median;
using nidmpc_bench::thread_seconds;

constexpr double kTick = 0.033;

double process_seconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

nidmpc::SolverSettings settings() {
  nidmpc::SolverSettings s;
  s.method = nidmpc::SolverMethod::kProjectedBfgs;
  s.tolerance = 1e-6;
  s.max_iterations = 500;
  s.p_lower = Eigen::VectorXd::Constant(1, 0.01);
  s.p_upper = Eigen::VectorXd::Constant(1, 0.5);
  s.dt_lower = 0.05;
  s.dt_upper = 5.0;
  s.extrapolate_warm_start = true;
  return s;
}

// N poses spread around the reference ellipse (as bench/python_bindings.py), random headings.
std::vector<State> poses(int n) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> heading(-M_PI, M_PI);
  std::vector<State> x;
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * M_PI * i / n;
    x.emplace_back(0.4 * std::cos(a) + 0.05, 0.2 * std::sin(a), heading(rng));
  }
  return x;
}

struct Figures {
  double wall_median_ms, wall_p99_ms, critical_median_ms, sweeps_per_robot, converged;
  double solve_critical_ms, solve_sweeps_per_robot;
};

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const std::size_t k = static_cast<std::size_t>(std::ceil(q * v.size())) - 1;
  return v[std::min(k, v.size() - 1)];
}

template <class Fleet>
Figures run(const Problem& problem, int n, int threads, int ticks, int solve_rounds) {
  Fleet fleet(n, threads, settings(), problem, 50);
  std::vector<State> x = poses(n);
  Figures f{};
  fleet.solve(x.data(), 0.0, Param::Constant(0.1), 1.0);
  std::vector<double> walls, critical;
  double sweeps = 0.0, converged = 0.0;
  for (int k = 1; k <= ticks; ++k) {
    for (int i = 0; i < n; ++i) {
      nidmpc_bench::advance(problem, x[i], fleet.result(i).p, (k - 1) * kTick, kTick, 2);
    }
    const double c0 = thread_seconds(), p0 = process_seconds(), t0 = wall_seconds();
    fleet.step(x.data(), k * kTick, 50);
    const double wall = wall_seconds() - t0, caller = thread_seconds() - c0;
    const double process = process_seconds() - p0;
    walls.push_back(1e3 * wall);
    critical.push_back(1e3 * std::max(caller, process - caller));
    for (int i = 0; i < n; ++i) {
      sweeps += fleet.result(i).sweeps;
      converged += fleet.result(i).status == nidmpc::SolverStatus::kConverged;
    }
  }
  f.wall_median_ms = median(walls);
  f.wall_p99_ms = percentile(walls, 0.99);
  f.critical_median_ms = median(critical);
  f.sweeps_per_robot = sweeps / (static_cast<double>(n) * ticks);
  f.converged = converged / (static_cast<double>(n) * ticks);
  // Cold solves from the last poses: the median of the critical path over solve_rounds.
  std::vector<double> solves;
  for (int r = 0; r < solve_rounds; ++r) {
    const double c0 = thread_seconds(), p0 = process_seconds();
    fleet.solve(x.data(), ticks * kTick, Param::Constant(0.1), 1.0);
    const double caller = thread_seconds() - c0, process = process_seconds() - p0;
    solves.push_back(1e3 * std::max(caller, process - caller));
  }
  f.solve_critical_ms = median(solves);
  for (int i = 0; i < n; ++i) f.solve_sweeps_per_robot += fleet.result(i).sweeps;
  f.solve_sweeps_per_robot /= n;
  return f;
}

void print(const char* name, int n, int threads, const Figures& f, double target_ms) {
  const double ratio = f.critical_median_ms / target_ms;
  std::printf(
      "%-24s N=%-6d threads=%d  tick: critical %7.2f ms, wall median %7.2f p99 %7.2f ms; "
      "%.2f sweeps/robot, %.3f us/robot (critical x threads / N), %.1f %% converged; "
      "target <= %g ms: %s %.2fx; cold solve: critical %.1f ms, %.1f sweeps/robot\n",
      name, n, threads, f.critical_median_ms, f.wall_median_ms, f.wall_p99_ms, f.sweeps_per_robot,
      1e3 * f.critical_median_ms * threads / n, 100.0 * f.converged, target_ms,
      ratio <= 1.0 ? "met," : "missed,", ratio, f.solve_critical_ms, f.solve_sweeps_per_robot);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> robots, thread_counts;
  int ticks = 0;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--robots")) robots.push_back(std::atoi(argv[i + 1]));
    if (!std::strcmp(argv[i], "--ticks")) ticks = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--threads")) thread_counts.push_back(std::atoi(argv[i + 1]));
  }
  for (int v : robots) {
    if (v < 1) return std::fprintf(stderr, "--robots: expected an integer >= 1\n"), 2;
  }
  for (int v : thread_counts) {
    if (v < 1) return std::fprintf(stderr, "--threads: expected an integer >= 1\n"), 2;
  }
  if (ticks < 0) return std::fprintf(stderr, "--ticks: expected an integer >= 1\n"), 2;
  if (robots.empty()) robots = {1000, 10000};
  if (thread_counts.empty()) thread_counts = {1, 2};
  const Problem problem(nidmpc::RobotProfile::gritsbot(), {});
  for (int n : robots) {
    const double target_ms = n <= 1000 ? 4.0 * n / 1000.0 : 33.0 * n / 10000.0;
    const int k = ticks > 0 ? ticks : std::max(10, 100000 / n);
    const int rounds = std::max(3, 20000 / n);
    for (int threads : thread_counts) {
      print("lanes TrackingFloor", n, threads,
            run<nidmpc::FleetSolver<nidmpc::TrackingFloorSweep>>(problem, n, threads, k, rounds),
            target_ms);
      print("scalar TrackingFloor", n, threads,
            run<nidmpc::FleetSolver<nidmpc::TrackingFloorSweep, false>>(problem, n, threads, k,
                                                                        rounds),
            target_ms);
      print("Rk4Sweep RK4-50", n, threads,
            run<nidmpc::FleetSolver<nidmpc::Rk4Sweep<Problem>>>(problem, n, threads, k, rounds),
            target_ms);
    }
  }
  return 0;
}
