// SPDX-License-Identifier: MIT
// What the C++ benchmarks share: the thread's CPU clock, a median, and the robot's motion between
// two ticks of a closed-loop benchmark.
#pragma once

#include <time.h>

#include <algorithm>
#include <cstddef>
#include <vector>

namespace nidmpc_bench {

/// CPU time of the calling thread (s).
inline double thread_seconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/// The median of `v` (the mean of the middle two for an even count).
inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// The robot from t to t + span under the problem's own closed loop with the parameters `p`
/// held: RK4 with `substeps` steps on `problem.dynamics` (the model, without saturation).
template <class Problem>
void advance(const Problem& problem, typename Problem::State& x, const typename Problem::Param& p,
             double t, double span, int substeps = 10) {
  const double h = span / substeps;
  typename Problem::State f1, f2, f3, f4;
  double cost;
  for (int i = 0; i < substeps; ++i) {
    const double ti = t + i * h;
    problem.dynamics(x, p, ti, f1, cost);
    problem.dynamics(x + h / 2 * f1, p, ti + h / 2, f2, cost);
    problem.dynamics(x + h / 2 * f2, p, ti + h / 2, f3, cost);
    problem.dynamics(x + h * f3, p, ti + h, f4, cost);
    x += h / 6 * (f1 + 2 * f2 + 2 * f3 + f4);
  }
}

}  // namespace nidmpc_bench
