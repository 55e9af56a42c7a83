// SPDX-License-Identifier: MIT
#pragma once

#include <algorithm>
#include <exception>
#include <memory>
#include <string>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

#include "nidmpc/detail/replay_sweep.hpp"
#include "nidmpc/detail/thread_pool.hpp"
#include "nidmpc/detail/validate.hpp"
#include "nidmpc/solver.hpp"
#include "nidmpc/tracking_floor.hpp"

namespace nidmpc {

namespace detail {

/// The lanes kernel that evaluates several robots' sweeps of type Sweep at once (type), and its
/// construction from one robot's sweep (make); void where there is none.
template <class Sweep>
struct FleetLanesOf {
  using type = void;
};
template <>
struct FleetLanesOf<TrackingFloorSweep> {
  using type = TrackingFloorLanes<4>;
  static std::unique_ptr<type> make(const TrackingFloorSweep& sweep) {
    return std::make_unique<type>(sweep.steps());
  }
};

/// One thread's lanes and the state of the robots it is filling them from (one per lane).
template <class SolverType, class Lanes, class Cache>
struct FleetLaneBlock {
  static constexpr int kLanes = Lanes::kLanes;
  std::unique_ptr<Lanes> lanes;
  int robot[kLanes];  // the robot of each slot
  int order[kLanes];  // the active slots first
  typename SolverType::Checkpoint checkpoint[kLanes];
  Cache cache[kLanes];
  const typename Lanes::ProblemType* problems[kLanes];
  const typename Lanes::State* x0[kLanes];
  double t0[kLanes], l[kLanes], dt[kLanes];
  typename Lanes::Result out[kLanes];
};
struct FleetNoLanes {};

}  // namespace detail

/// One Solver<Sweep> per robot, ticked together on a fixed pool of threads created once in the
/// constructor: robot i belongs to thread i * threads / robots (contiguous blocks), so a tick
/// creates no thread and allocates nothing. Each robot's solver runs exactly as a Solver of its
/// own would, so results are bit-identical to N separate solvers, whatever the thread count.
/// A robot whose input is bad or whose integration fails reports it in its result's status, as
/// its Solver does; the others are not affected. Should a sweep throw all the same, solve() and
/// step() rethrow the lowest-numbered robot's exception after every robot has run. The problems
/// must outlive the fleet.
///
/// Lanes: for a Sweep with a lanes kernel (TrackingFloorSweep: TrackingFloorLanes<4>), each
/// thread evaluates the sweeps of several of its robots at once. A solver call is a chain of
/// sweeps, each depending on the last, so the lanes are filled by replay: each robot's sweep is
/// a detail::ReplaySweep, which answers the inputs it has results for and defers the first it
/// has not (SweepStatus::kDeferred, which stops the call); the thread evaluates the deferred
/// requests of up to kLanes robots in one kernel call, puts the results in each robot's cache,
/// and runs each call again from a checkpoint taken before it (Solver::save, restore), until it
/// ends without a deferral. Replay repeats the solver's own logic, not its sweeps, and since
/// the kernel's arithmetic per lane is that of the scalar sweep, results stay those of separate
/// solvers. kUseLanes = false keeps the per-robot path (one sweep at a time).
template <class Sweep,
          bool kUseLanes = !std::is_void<typename detail::FleetLanesOf<Sweep>::type>::value>
class FleetSolver {
  using Lanes = typename detail::FleetLanesOf<Sweep>::type;
  static constexpr bool kLanes = kUseLanes && !std::is_void<Lanes>::value;
  // Results kept per call: a call with more sweeps finishes its last ones on the scalar sweep.
  static constexpr int kCacheCapacity = 32;
  using RobotSweep = std::conditional_t<kLanes, detail::ReplaySweep<Sweep, kCacheCapacity>, Sweep>;

 public:
  using SolverType = Solver<RobotSweep>;
  using Problem = typename Sweep::ProblemType;
  using State = typename SolverType::State;
  using Param = typename SolverType::Param;
  using Result = typename SolverType::Result;
  /// Whether this fleet ticks its robots through a lanes kernel.
  static constexpr bool kUsesLanes = kLanes;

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
    make_lanes();
  }

  /// One problem per robot: robot i's Sweep is made from (*problems[i], sweep_args...), e.g.
  /// sweep_args = (steps) for a reference of its own per robot.
  template <class... SweepArgs>
  FleetSolver(const Problem* const* problems, int robots, int threads,
              const SolverSettings& settings, const SweepArgs&... sweep_args)
      : pool_(pool_size(robots, threads)) {
    solvers_.reserve(static_cast<std::size_t>(robots));
    for (int i = 0; i < robots; ++i) {
      solvers_.push_back(std::make_unique<SolverType>(settings, *problems[i], sweep_args...));
    }
    make_lanes();
  }

  int robots() const { return static_cast<int>(solvers_.size()); }
  int threads() const { return pool_.threads(); }
  SolverType& solver(int i) { return *solvers_.at(static_cast<std::size_t>(i)); }
  const Result& result(int i) const { return solvers_.at(static_cast<std::size_t>(i))->result(); }

  /// Cold solve of every robot from (p0, Δt0): x0 points at robots() states, all at time t0.
  void solve(const State* x0, double t0, const Param& p0, double dt0) {
    tick<kReplaySolve>([&](int i) { solvers_[i]->solve(x0[i], t0, p0, dt0); });
  }

  /// One online tick of every robot (Solver::step), warm-started from its previous solution.
  void step(const State* x0, double t0, int max_iterations = 1) {
    tick<true>([&](int i) { solvers_[i]->step(x0[i], t0, max_iterations); });
  }

 private:
  using Cache = detail::ReplayCache<Sweep, kCacheCapacity>;
  using Block = std::conditional_t<kLanes, detail::FleetLaneBlock<SolverType, Lanes, Cache>,
                                   detail::FleetNoLanes>;

  void make_lanes() {
    if constexpr (kLanes) {
      for (int part = 0; part < threads(); ++part) {
        blocks_.push_back(std::make_unique<Block>());
        blocks_.back()->lanes = detail::FleetLanesOf<Sweep>::make(solvers_[0]->sweep().scalar());
      }
    }
  }

  // Whether cold solves go through the lanes too: a solve replays its ~14 sweeps' solver logic
  // about 14²/2 times. Measured (bench_fleet_lanes, 1000 robots, 1 thread) with the stand-in
  // kernel, whose lanes are scalar sweeps: 59.6 ms replayed against 55.4 ms scalar, so replay
  // pays once the kernel saves more than about 8 % of a sweep.
  static constexpr bool kReplaySolve = true;

  template <bool kThroughLanes, class Call>
  void tick(const Call& call) {
    auto task = [&](int part) {
      if constexpr (kLanes && kThroughLanes) {
        lanes_block(part, call);
      } else {
        for_block(part, call);
      }
    };
    pool_.run(task);
  }

  // The block's robots through the lanes (see the class comment): each lane slot holds one
  // robot's call until it ends; a slot whose call ended takes the next robot of the block.
  template <class Call>
  void lanes_block(int part, const Call& call) {
    Block& b = *blocks_[static_cast<std::size_t>(part)];
    constexpr int kW = Block::kLanes;
    const long n = robots(), t = threads();
    const int end = static_cast<int>((part + 1) * n / t);
    int next = static_cast<int>(part * n / t);
    std::exception_ptr first;  // the lowest-numbered robot's failure
    int first_robot = end;
    // Runs robot i's call (again); whether it was deferred. A throwing call has ended.
    auto run = [&](int i) {
      try {
        call(i);
      } catch (...) {
        if (i < first_robot) {
          first = std::current_exception();
          first_robot = i;
        }
        return false;
      }
      return solvers_[i]->deferred();
    };
    // Starts the block's next robots in `slot` until one defers; false when none is left.
    auto start = [&](int slot) {
      while (next < end) {
        const int i = next++;
        SolverType& s = *solvers_[i];
        s.save(b.checkpoint[slot]);
        b.cache[slot].clear();
        s.sweep().attach(&b.cache[slot]);
        if (run(i)) {
          b.robot[slot] = i;
          return true;
        }
        s.sweep().attach(nullptr);
      }
      return false;
    };
    int active = 0;
    for (int slot = 0; slot < kW && start(slot); ++slot) b.order[active++] = slot;
    while (active > 0) {
      for (int k = 0; k < active; ++k) {
        const int slot = b.order[k];
        const auto& request = b.cache[slot].request;
        b.problems[k] = &solvers_[b.robot[slot]]->sweep().problem();
        b.x0[k] = &request.x0;
        b.t0[k] = request.t0;
        b.l[k] = request.p(0);
        b.dt[k] = request.dt;
      }
      b.lanes->try_evaluate(active, b.problems, b.x0, b.t0, b.l, b.dt, b.out);
      for (int k = 0; k < active; ++k) {
        b.cache[b.order[k]].supply(b.out[k], b.out[k].status != SweepStatus::kOk);
      }
      for (int k = 0; k < active;) {
        const int slot = b.order[k];
        SolverType& s = *solvers_[b.robot[slot]];
        s.restore(b.checkpoint[slot]);
        b.cache[slot].rewind();
        if (run(b.robot[slot])) {
          ++k;
          continue;
        }
        s.sweep().attach(nullptr);
        if (start(slot)) {
          ++k;
          continue;
        }
        // No robot left for this slot: the last active one takes its place in the order.
        b.order[k] = b.order[--active];
        b.order[active] = slot;
      }
    }
    if (first) std::rethrow_exception(first);
  }

  static int pool_size(int robots, int threads) {
    return detail::ThreadPool::size_for(robots, threads);
  }

  template <class F>
  void for_block(int part, const F& f) {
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
  std::vector<std::unique_ptr<Block>> blocks_;  // one per thread, with lanes only
};

}  // namespace nidmpc
