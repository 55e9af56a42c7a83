// SPDX-License-Identifier: MIT
// Many robots' solver calls through one lanes kernel, by replay: the loop FleetSolver (and the
// Python FleetSolver) run on each thread.
#pragma once

#include <memory>

#include "nidmpc/detail/replay_sweep.hpp"
#include "nidmpc/sweep.hpp"

namespace nidmpc::detail {

/// One thread's lanes kernel and the state of the robots it is filling it from (one per lane).
/// SolverType is a Solver over ReplaySweep<Sweep, Capacity> (its sweep() has attach(), problem()
/// and deferred()); Lanes a kernel with kLanes, ProblemType, State, Result and
/// try_evaluate(count, problems, x0, t0, l, dt, out), whose lane i gives what Sweep's
/// try_evaluate gives for the same input (see TrackingFloorLanes).
///
/// A solver call is a chain of sweeps, each depending on the last, so the lanes are filled by
/// replay: a robot's ReplaySweep answers the inputs it has results for and defers the first it
/// has not (SweepStatus::kDeferred, which stops the call); run() evaluates the deferred requests
/// of up to kLanes robots in one kernel call, puts the results in each robot's cache, and runs
/// each call again from a checkpoint taken before it (Solver::save, restore) until it ends
/// without a deferral. Replay repeats the solver's logic, not its sweeps; a robot's result is
/// that of its own Solver whenever the kernel's lanes are the scalar sweep's arithmetic.
template <class SolverType, class Lanes, class Cache>
class LaneReplay {
 public:
  static constexpr int kLanes = Lanes::kLanes;

  explicit LaneReplay(std::unique_ptr<Lanes> lanes) : lanes_(std::move(lanes)) {
    for (auto& o : out_) o.grad_p.setZero();  // a failed lane's are copied, never read
  }

  /// Runs call(robot(j)) to its end for j in [0, count), kLanes robots at a time. solver(i) is
  /// robot i's SolverType; call(i) makes robot i's call (solve or step) and must not throw (it
  /// catches what it must report). Nothing allocates.
  template <class RobotAt, class SolverOf, class Call>
  void run(int count, const RobotAt& robot, const SolverOf& solver, const Call& call) {
    int next = 0;
    // Starts the next robots in `slot` until one defers; false when none is left.
    auto start = [&](int slot) {
      while (next < count) {
        const int i = robot(next++);
        SolverType& s = solver(i);
        s.save(checkpoint_[slot]);
        cache_[slot].clear();
        s.sweep().attach(&cache_[slot]);
        call(i);
        if (s.deferred()) {
          robot_[slot] = i;
          return true;
        }
        s.sweep().attach(nullptr);
      }
      return false;
    };
    int active = 0;
#if defined(__cpp_exceptions)
    try {
#endif
      fill(active, start, solver, call);
#if defined(__cpp_exceptions)
    } catch (...) {
      // Should anything here throw all the same, no robot is left mid-call: each active one
      // goes back to its checkpoint, detached, as if this call had not reached it.
      for (int k = 0; k < active; ++k) {
        SolverType& s = solver(robot_[order_[k]]);
        s.restore(checkpoint_[order_[k]]);
        s.sweep().attach(nullptr);
      }
      throw;
    }
#endif
  }

 private:
  template <class Start, class SolverOf, class Call>
  void fill(int& active, const Start& start, const SolverOf& solver, const Call& call) {
    for (int slot = 0; slot < kLanes && start(slot); ++slot) order_[active++] = slot;
    while (active > 0) {
      for (int k = 0; k < active; ++k) {
        const int slot = order_[k];
        const auto& request = cache_[slot].request;
        problems_[k] = &solver(robot_[slot]).sweep().problem();
        x0_[k] = &request.x0;
        t0_[k] = request.t0;
        l_[k] = request.p(0);
        dt_[k] = request.dt;
      }
      lanes_->try_evaluate(active, problems_, x0_, t0_, l_, dt_, out_);
      for (int k = 0; k < active; ++k) {
        cache_[order_[k]].supply(out_[k], out_[k].status != SweepStatus::kOk);
      }
      for (int k = 0; k < active;) {
        const int slot = order_[k];
        SolverType& s = solver(robot_[slot]);
        s.restore(checkpoint_[slot]);
        cache_[slot].rewind();
        call(robot_[slot]);
        if (s.deferred()) {
          ++k;
          continue;
        }
        s.sweep().attach(nullptr);
        if (start(slot)) {
          ++k;
          continue;
        }
        // No robot left for this slot: the last active one takes its place in the order.
        order_[k] = order_[--active];
        order_[active] = slot;
      }
    }
  }

  std::unique_ptr<Lanes> lanes_;
  int robot_[kLanes];  // the robot of each slot
  int order_[kLanes];  // the active slots first
  typename SolverType::Checkpoint checkpoint_[kLanes];
  Cache cache_[kLanes];
  const typename Lanes::ProblemType* problems_[kLanes];
  const typename Lanes::State* x0_[kLanes];
  double t0_[kLanes], l_[kLanes], dt_[kLanes];
  typename Lanes::Result out_[kLanes];
};

}  // namespace nidmpc::detail
