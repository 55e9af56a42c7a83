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

#include "nidmpc/detail/lane_replay.hpp"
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

struct FleetNoLanes {};

/// Results a robot's replayed call keeps: a call with more sweeps finishes its last ones on the
/// robot's own sweep.
constexpr int kFleetReplayCapacity = 32;
/// A robot's sweep under the fleet's lanes, and one thread's replay loop over them (also what
/// the Python FleetSolver's floor backend runs).
template <class Sweep>
using FleetReplaySweep = ReplaySweep<Sweep, kFleetReplayCapacity>;
template <class Sweep>
using FleetLaneReplay =
    LaneReplay<Solver<FleetReplaySweep<Sweep>>, typename FleetLanesOf<Sweep>::type,
               ReplayCache<Sweep, kFleetReplayCapacity>>;

}  // namespace detail

/// One Solver<Sweep> per robot, ticked together on a fixed pool of threads created once in the
/// constructor: robot i belongs to thread i * threads / robots (contiguous blocks), so a tick
/// creates no thread and allocates nothing. Each robot's solver runs exactly as a Solver of its
/// own would, so results are those of N separate solvers (bit-identical but for the lanes'
/// rounding below), whatever the thread count.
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
/// solvers: bit for bit where NIDMPC_FLOOR_LANES_EXACT is 1 (GCC on x86-64 without FMA, on
/// AArch64, on armhf), within a rounding elsewhere. The robots' solvers are then
/// Solver<detail::ReplaySweep<Sweep, 32>>: solver(i).sweep().scalar() is the robot's own Sweep.
/// kUseLanes = false keeps the per-robot path (one sweep at a time).
template <class Sweep,
          bool kUseLanes = !std::is_void<typename detail::FleetLanesOf<Sweep>::type>::value>
class FleetSolver {
  static constexpr bool kLanes =
      kUseLanes && !std::is_void<typename detail::FleetLanesOf<Sweep>::type>::value;
  using RobotSweep = std::conditional_t<kLanes, detail::FleetReplaySweep<Sweep>, Sweep>;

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
  /// Through the lanes too: a solve replays its 10-16 sweeps' solver logic about 10²/2 times,
  /// and still pays (bench_fleet_lanes, 1000 robots, 1 thread, critical path: 14.5 ms through
  /// the lanes against 39.6 ms on the per-robot path).
  void solve(const State* x0, double t0, const Param& p0, double dt0) {
    tick([&](int i) { solvers_[i]->solve(x0[i], t0, p0, dt0); });
  }

  /// One online tick of every robot (Solver::step), warm-started from its previous solution.
  void step(const State* x0, double t0, int max_iterations = 1) {
    tick([&](int i) { solvers_[i]->step(x0[i], t0, max_iterations); });
  }

 private:
  using Block = std::conditional_t<kLanes, detail::FleetLaneReplay<Sweep>, detail::FleetNoLanes>;

  void make_lanes() {
    if constexpr (kLanes) {
      for (int part = 0; part < threads(); ++part) {
        blocks_.push_back(std::make_unique<Block>(
            detail::FleetLanesOf<Sweep>::make(solvers_[0]->sweep().scalar())));
      }
    }
  }

  template <class Call>
  void tick(const Call& call) {
    auto task = [&](int part) {
      if constexpr (kLanes) {
        lanes_block(part, call);
      } else {
        for_block(part, call);
      }
    };
    pool_.run(task);
  }

  // The block's robots through the lanes (detail::LaneReplay).
  template <class Call>
  void lanes_block(int part, const Call& call) {
    const long n = robots(), t = threads();
    const int begin = static_cast<int>(part * n / t), end = static_cast<int>((part + 1) * n / t);
    std::exception_ptr first;  // the lowest-numbered robot's failure; a throwing call has ended
    int first_robot = end;
    auto run = [&](int i) {
      try {
        call(i);
      } catch (...) {
        if (i < first_robot) {
          first = std::current_exception();
          first_robot = i;
        }
      }
    };
    blocks_[static_cast<std::size_t>(part)]->run(
        end - begin, [&](int j) { return begin + j; },
        [&](int i) -> SolverType& { return *solvers_[static_cast<std::size_t>(i)]; }, run);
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
