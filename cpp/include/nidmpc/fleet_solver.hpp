// SPDX-License-Identifier: MIT
#pragma once

#include <algorithm>
#include <exception>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "nidmpc/detail/thread_pool.hpp"
#include "nidmpc/detail/validate.hpp"
#include "nidmpc/solver.hpp"

namespace nidmpc {

/// One Solver<Sweep> per robot, ticked together on a fixed pool of threads created once in the
/// constructor: robot i belongs to thread i * threads / robots (contiguous blocks), so a tick
/// creates no thread and allocates nothing. Each robot's solver runs exactly as a Solver of its
/// own would, so results are bit-identical to N separate solvers, whatever the thread count.
/// A robot whose input is bad or whose integration fails reports it in its result's status, as
/// its Solver does; the others are not affected. Should a sweep throw all the same, solve() and
/// step() rethrow the lowest-numbered robot's exception after every robot has run. The problem
/// must outlive the fleet.
template <class Sweep>
class FleetSolver {
 public:
  using SolverType = Solver<Sweep>;
  using State = typename SolverType::State;
  using Param = typename SolverType::Param;
  using Result = typename SolverType::Result;

  /// threads = 0: std::thread::hardware_concurrency() (at least 1); never more than robots.
  /// sweep_args are forwarded to every robot's Sweep constructor, e.g. (problem, steps).
  template <class... SweepArgs>
  FleetSolver(int robots, int threads, const SolverSettings& settings,
              const SweepArgs&... sweep_args)
      : pool_(pool_size(robots, threads)) {
    solvers_.reserve(static_cast<std::size_t>(robots));
    for (int i = 0; i < robots; ++i) {
      solvers_.push_back(std::make_unique<SolverType>(settings, sweep_args...));
    }
  }

  int robots() const { return static_cast<int>(solvers_.size()); }
  int threads() const { return pool_.threads(); }
  SolverType& solver(int i) { return *solvers_.at(static_cast<std::size_t>(i)); }
  const Result& result(int i) const { return solvers_.at(static_cast<std::size_t>(i))->result(); }

  /// Cold solve of every robot from (p0, Δt0): x0 points at robots() states, all at time t0.
  void solve(const State* x0, double t0, const Param& p0, double dt0) {
    auto task = [&](int part) {
      for_block(part, [&](int i) { solvers_[i]->solve(x0[i], t0, p0, dt0); });
    };
    pool_.run(task);
  }

  /// One online tick of every robot (Solver::step), warm-started from its previous solution.
  void step(const State* x0, double t0, int max_iterations = 1) {
    auto task = [&](int part) {
      for_block(part, [&](int i) { solvers_[i]->step(x0[i], t0, max_iterations); });
    };
    pool_.run(task);
  }

 private:
  static int pool_size(int robots, int threads) {
    return detail::ThreadPool::size_for(robots, threads);
  }

  template <class F>
  void for_block(int part, F&& f) {
    const long n = robots(), t = threads();
    const int begin = static_cast<int>(part * n / t), end = static_cast<int>((part + 1) * n / t);
    std::exception_ptr first;  // the block's first failure; the block's other robots still run
    for (int i = begin; i < end; ++i) {
      try {
        f(i);
      } catch (...) {
        if (!first) first = std::current_exception();
      }
    }
    if (first) std::rethrow_exception(first);
  }

  detail::ThreadPool pool_;
  std::vector<std::unique_ptr<SolverType>> solvers_;
};

}  // namespace nidmpc
