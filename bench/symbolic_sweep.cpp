// SPDX-License-Identifier: MIT
// Time per RK4-50 sweep (J and gradient) of the paper's problem: the hand-written
// TrackingProblem against the same problem compiled from CasADi expressions (the shared object
// given as argv[1]), in alternating rounds in one process. Built and run by
// bench/symbolic_problem.py.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <nidmpc/compiled_problem.hpp>
#include <nidmpc/rk4_sweep.hpp>
#include <nidmpc/tracking_problem.hpp>
#include <vector>

namespace {

// Microseconds per evaluate() over `reps` calls (Δt varied so that no call is skipped).
template <class Sweep, class State, class Param>
double time_sweeps(Sweep& sweep, const State& x, const Param& p, int reps, double& sink) {
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < reps; ++i) sink += sweep.evaluate(x, 0.0, p, 1.0 + 1e-9 * i).grad_dt;
  const std::chrono::duration<double, std::micro> elapsed =
      std::chrono::steady_clock::now() - start;
  return elapsed.count() / reps;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: symbolic_sweep PROBLEM.so [ROUNDS] [REPS]\n");
    return 2;
  }
  const int rounds = argc > 2 ? std::atoi(argv[2]) : 200;
  const int reps = argc > 3 ? std::atoi(argv[3]) : 200;
  using nidmpc::Rk4Sweep;
  const nidmpc::TrackingProblem<> hand(nidmpc::RobotProfile::gritsbot(), {});
  const auto loaded = nidmpc::load_compiled_problem(argv[1]);
  const auto fixed = loaded.with_sizes<3, 1>();  // what nidmpc.Solver uses for (3, 1)
  Rk4Sweep<nidmpc::TrackingProblem<>> a(hand, 50);
  Rk4Sweep<nidmpc::CompiledProblem<3, 1>> b(fixed, 50);
  Rk4Sweep<nidmpc::CompiledProblem<>> c(loaded, 50);
  const Eigen::Vector3d x(0.4, 0.0, 1.5707963267948966);  // the paper's state A
  const Eigen::Matrix<double, 1, 1> p(0.078);
  const Eigen::VectorXd xd = x, pd = p;
  const auto ra = a.evaluate(x, 0.0, p, 1.0);
  const auto rb = b.evaluate(x, 0.0, p, 1.0);
  std::printf("J        hand %.17g  symbolic %.17g  (difference %.1e)\n", ra.cost, rb.cost,
              rb.cost - ra.cost);
  std::printf("dJ/dl    hand %.17g  symbolic %.17g  (difference %.1e)\n", ra.grad_p(0),
              rb.grad_p(0), rb.grad_p(0) - ra.grad_p(0));
  std::printf("dJ/ddt   hand %.17g  symbolic %.17g  (difference %.1e)\n", ra.grad_dt, rb.grad_dt,
              rb.grad_dt - ra.grad_dt);
  double sink = 0.0;
  std::vector<double> ta, tb, tc;
  for (int r = 0; r < rounds; ++r) {
    ta.push_back(time_sweeps(a, x, p, reps, sink));
    tb.push_back(time_sweeps(b, x, p, reps, sink));
    tc.push_back(time_sweeps(c, xd, pd, reps, sink));
  }
  const double ma = *std::min_element(ta.begin(), ta.end());
  const double mb = *std::min_element(tb.begin(), tb.end());
  const double mc = *std::min_element(tc.begin(), tc.end());
  std::printf("us per RK4-50 sweep (J and gradient), %d alternating rounds of %d sweeps:\n", rounds,
              reps);
  std::printf("  %-44s min %7.3f  median %7.3f\n", "hand-written TrackingProblem", ma, median(ta));
  std::printf("  %-44s min %7.3f  median %7.3f  ratio %.2f (median %.2f)\n",
              "symbolic, fixed sizes (3, 1) (the Solver's)", mb, median(tb), mb / ma,
              median(tb) / median(ta));
  std::printf("  %-44s min %7.3f  median %7.3f  ratio %.2f (median %.2f)\n",
              "symbolic, dynamic sizes", mc, median(tc), mc / ma, median(tc) / median(ta));
  return sink == 12345.0;  // keeps the sweeps from being optimised away
}
