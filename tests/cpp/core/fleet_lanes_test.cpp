// SPDX-License-Identifier: MIT
// FleetSolver<TrackingFloorSweep> through its lanes against separate scalar solvers.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "nidmpc/fleet_solver.hpp"
#include "nidmpc/nidmpc.hpp"
#include "nidmpc/tracking_floor.hpp"
#include "test_problems.hpp"

namespace {

using nidmpc::FleetSolver;
using nidmpc::Solver;
using nidmpc::SolverStatus;
using nidmpc::TrackingFloorSweep;
using nidmpc::testing::param;
using Paper = nidmpc::TrackingProblem<>;
using State = Paper::State;
using Single = Solver<TrackingFloorSweep>;
using LanesFleet = FleetSolver<TrackingFloorSweep>;
using ScalarFleet = FleetSolver<TrackingFloorSweep, false>;

static_assert(LanesFleet::kUsesLanes, "TrackingFloorSweep has lanes");
static_assert(!ScalarFleet::kUsesLanes, "lanes off on request");
static_assert(!FleetSolver<nidmpc::Rk4Sweep<Paper>>::kUsesLanes, "Rk4Sweep has none");

constexpr double kTick = 0.033;
constexpr int kSteps = 50;

nidmpc::SolverSettings settings(bool extrapolate) {
  nidmpc::SolverSettings s = nidmpc::testing::paper_bounds(nidmpc::SolverMethod::kProjectedBfgs);
  s.tolerance = 1e-6;
  s.max_iterations = 500;
  s.extrapolate_warm_start = extrapolate;
  return s;
}

// An ellipse of its own per robot, and a random heading.
struct Robots {
  std::vector<std::unique_ptr<Paper>> problems;
  std::vector<const Paper*> pointers;
  std::vector<State> x;

  Robots(int n, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int i = 0; i < n; ++i) {
      nidmpc::EllipseReference e;
      e.a = 0.3 + 0.2 * u(rng);
      e.b = 0.15 + 0.15 * u(rng);
      e.omega = 0.05 + 0.2 * u(rng);
      e.phase = 6.28 * u(rng);
      e.center_x = 0.1 * (u(rng) - 0.5);
      e.center_y = 0.1 * (u(rng) - 0.5);
      problems.push_back(
          std::make_unique<Paper>(nidmpc::RobotProfile::gritsbot(), nidmpc::TrackingSettings{}, e));
      pointers.push_back(problems.back().get());
      const double a = 6.28 * i / n;
      x.emplace_back(e.center_x + e.a * std::cos(a) + 0.05 * (u(rng) - 0.5),
                     e.center_y + e.b * std::sin(a), 6.28 * u(rng) - 3.14);
    }
  }
};

void expect_same(const Single::Result& fleet, const Single::Result& single, int robot, int tick) {
#if NIDMPC_FLOOR_LANES_EXACT
  // The lanes' arithmetic is the scalar sweep's, operation for operation.
  auto same = [](double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); };
#else
  // Elsewhere the compiler may contract or vectorise differently: within a rounding.
  auto same = [](double a, double b) {
    return a == b || (std::isnan(a) && std::isnan(b)) ||
           std::abs(a - b) <= 1e-12 * std::max({1.0, std::abs(a), std::abs(b)});
  };
#endif
  EXPECT_TRUE(same(fleet.p(0), single.p(0))) << "robot " << robot << " tick " << tick;
  EXPECT_TRUE(same(fleet.dt, single.dt)) << "robot " << robot << " tick " << tick;
  EXPECT_TRUE(same(fleet.cost, single.cost)) << "robot " << robot << " tick " << tick;
  EXPECT_TRUE(same(fleet.grad_p(0), single.grad_p(0))) << "robot " << robot << " tick " << tick;
  EXPECT_TRUE(same(fleet.grad_dt, single.grad_dt)) << "robot " << robot << " tick " << tick;
  EXPECT_TRUE(same(fleet.gradient_norm, single.gradient_norm))
      << "robot " << robot << " tick " << tick;
  EXPECT_EQ(fleet.iterations, single.iterations) << "robot " << robot << " tick " << tick;
  EXPECT_EQ(fleet.sweeps, single.sweeps) << "robot " << robot << " tick " << tick;
  EXPECT_EQ(fleet.status, single.status) << "robot " << robot << " tick " << tick;
  EXPECT_EQ(fleet.active(0), single.active(0)) << "robot " << robot << " tick " << tick;
  EXPECT_EQ(fleet.active(1), single.active(1)) << "robot " << robot << " tick " << tick;
}

// A closed loop: each robot moves under its controller from its last solution (Euler over the
// tick); robot 1 gets a NaN pose on some ticks and robot 2 a pose so far off that its sweep's
// cost overflows (kIntegrationFailed) on some.
void expect_closed_loop_matches(int n, int threads, bool extrapolate, int ticks) {
  Robots robots(n, 1234u + static_cast<unsigned>(n));
  LanesFleet fleet(robots.pointers.data(), n, threads, settings(extrapolate), kSteps);
  std::vector<std::unique_ptr<Single>> single;
  for (int i = 0; i < n; ++i) {
    single.push_back(std::make_unique<Single>(settings(extrapolate), *robots.pointers[i], kSteps));
  }
  std::vector<State> x = robots.x;
  fleet.solve(x.data(), 0.0, param(0.1), 1.0);
  int failures = 0, invalid = 0;
  for (int i = 0; i < n; ++i) {
    expect_same(fleet.result(i), single[i]->solve(x[i], 0.0, param(0.1), 1.0), i, 0);
    EXPECT_STREQ(fleet.solver(i).message(), single[i]->message());
  }
  for (int tick = 1; tick <= ticks; ++tick) {
    const double t = kTick * tick;
    for (int i = 0; i < n; ++i) {
      const auto& r = fleet.result(i);
      if (std::isfinite(r.p(0)) && x[i].allFinite() && x[i].norm() < 1e3) {
        const Eigen::Vector2d u = robots.pointers[i]->control(x[i], r.p(0), t - kTick);
        x[i](0) += kTick * u(0) * std::cos(x[i](2));
        x[i](1) += kTick * u(0) * std::sin(x[i](2));
        x[i](2) += kTick * u(1);
      }
    }
    std::vector<State> given = x;
    if (n > 1 && tick % 4 == 1) given[1](0) = std::numeric_limits<double>::quiet_NaN();
    if (n > 2 && tick % 5 == 2) given[2] = State(1e200, -1e200, 0.3);
    fleet.step(given.data(), t, 50);
    for (int i = 0; i < n; ++i) {
      const auto& s = single[i]->step(given[i], t, 50);
      expect_same(fleet.result(i), s, i, tick);
      EXPECT_STREQ(fleet.solver(i).message(), single[i]->message());
      EXPECT_EQ(fleet.solver(i).integration_flag(), single[i]->integration_flag());
      EXPECT_FALSE(fleet.solver(i).deferred());
      failures += s.status == SolverStatus::kIntegrationFailed;
      invalid += s.status == SolverStatus::kInvalidInput;
    }
  }
  if (n > 2 && ticks >= 5) {
    EXPECT_GT(failures, 0) << "the overflowing pose did not fail to integrate";
    EXPECT_GT(invalid, 0);
  }
}

TEST(FleetSolverLanes, ClosedLoopMatchesSeparateSolvers) {
  for (int n : {1, 3, 5, 37}) {
    for (int threads : {1, 2}) {
      for (bool extrapolate : {false, true}) {
        SCOPED_TRACE(::testing::Message() << n << " robots, " << threads << " threads, "
                                          << (extrapolate ? "extrapolated" : "warm") << " starts");
        expect_closed_loop_matches(n, threads, extrapolate, 12);
      }
    }
  }
}

// The same problem for every robot (the fleet's first constructor), one step per tick.
TEST(FleetSolverLanes, SharedProblemOneStepPerTickMatchesScalarFleet) {
  const Paper problem(nidmpc::RobotProfile::gritsbot(), {});
  constexpr int kRobots = 9;
  LanesFleet lanes(kRobots, 2, settings(false), problem, kSteps);
  ScalarFleet scalar(kRobots, 2, settings(false), problem, kSteps);
  std::vector<State> x;
  for (int i = 0; i < kRobots; ++i) x.emplace_back(0.4 * std::cos(i), 0.2 * std::sin(i), 0.7 * i);
  lanes.solve(x.data(), 0.0, param(0.1), 1.0);
  scalar.solve(x.data(), 0.0, param(0.1), 1.0);
  for (int tick = 1; tick <= 20; ++tick) {
    for (auto& xi : x) xi(2) += 0.01;
    lanes.step(x.data(), kTick * tick, 1);
    scalar.step(x.data(), kTick * tick, 1);
    for (int i = 0; i < kRobots; ++i) expect_same(lanes.result(i), scalar.result(i), i, tick);
  }
}

// Statuses that end a call before any sweep pass through as a solver's: step before solve.
TEST(FleetSolverLanes, NoSolutionAndInvalidStartsAreTheSolversStatuses) {
  const Paper problem(nidmpc::RobotProfile::gritsbot(), {});
  LanesFleet fleet(6, 2, settings(true), problem, kSteps);
  std::vector<State> x(6, State(0.4, 0.0, 1.5));
  fleet.step(x.data(), 0.0, 5);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(fleet.result(i).status, SolverStatus::kNoSolution);
  fleet.solve(x.data(), 0.0, param(-1.0), 1.0);  // projected onto the bounds: solves
  for (int i = 0; i < 6; ++i) EXPECT_EQ(fleet.result(i).status, SolverStatus::kConverged);
  fleet.solve(x.data(), 0.0, param(0.1), -1.0);  // dt0 <= 0: invalid, nothing evaluated
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(fleet.result(i).status, SolverStatus::kInvalidInput);
    EXPECT_EQ(fleet.result(i).sweeps, 0);
  }
}

// A call that needs more sweeps than the replay cache holds finishes on the scalar sweep, with
// the same result: gradient descent to an unreachable tolerance takes 200 sweeps.
TEST(FleetSolverLanes, LongCallsBeyondTheCacheMatchSeparateSolvers) {
  nidmpc::SolverSettings s = settings(false);
  s.method = nidmpc::SolverMethod::kGradientDescent;
  s.max_iterations = 200;
  s.gamma_p = 1e-6;  // steps too short to reach the tolerance: every call takes 200
  s.gamma_dt = 1e-6;
  Robots robots(5, 99u);
  LanesFleet fleet(robots.pointers.data(), 5, 1, s, kSteps);
  fleet.solve(robots.x.data(), 0.0, param(0.1), 1.0);
  fleet.step(robots.x.data(), kTick, 200);  // steps always go through the lanes
  for (int i = 0; i < 5; ++i) {
    Single single(s, *robots.pointers[i], kSteps);
    const auto& r = single.solve(robots.x[i], 0.0, param(0.1), 1.0);
    EXPECT_GT(r.sweeps, 40);
    single.step(robots.x[i], kTick, 200);
    EXPECT_GT(single.result().sweeps, 40);
    expect_same(fleet.result(i), single.result(), i, 1);
  }
}

// A sweep that defers stops the solver's call at once, and a checkpoint puts it back.
TEST(FleetSolverLanes, DeferredCallStopsAndRestores) {
  using Replay = nidmpc::detail::ReplaySweep<TrackingFloorSweep, 4>;
  const Paper problem(nidmpc::RobotProfile::gritsbot(), {});
  Solver<Replay> solver(settings(false), problem, kSteps);
  Single reference(settings(false), problem, kSteps);
  const State x0(0.4, 0.0, 1.5);
  Solver<Replay>::Checkpoint c;
  solver.save(c);
  Replay::Cache cache;
  cache.clear();
  solver.sweep().attach(&cache);
  solver.solve(x0, 0.0, param(0.1), 1.0);
  EXPECT_TRUE(solver.deferred());
  EXPECT_TRUE(cache.requested);
  EXPECT_FALSE(solver.has_solution());
  // Answer each request with the scalar sweep until the 4 entries are used; then the call
  // finishes on its own sweep.
  while (solver.deferred()) {
    TrackingFloorSweep scalar(problem, kSteps);
    cache.supply(
        scalar.try_evaluate(cache.request.x0, cache.request.t0, cache.request.p, cache.request.dt),
        false);
    solver.restore(c);
    cache.rewind();
    solver.solve(x0, 0.0, param(0.1), 1.0);
  }
  EXPECT_EQ(cache.size, 4);
  expect_same(solver.result(), reference.solve(x0, 0.0, param(0.1), 1.0), 0, 0);
  EXPECT_EQ(std::string(nidmpc::to_string(nidmpc::SweepStatus::kDeferred)), "deferred");
}

}  // namespace
