// SPDX-License-Identifier: MIT
#include "nidmpc/fleet_solver.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <stdexcept>
#include <vector>

#include "nidmpc/nidmpc.hpp"
#include "test_problems.hpp"

namespace {

using nidmpc::FleetSolver;
using nidmpc::Rk4Sweep;
using nidmpc::Solver;
using nidmpc::testing::param;
using Paper = nidmpc::TrackingProblem<>;
using State = Paper::State;
using Sweep = Rk4Sweep<Paper>;

const Paper kProblem(nidmpc::RobotProfile::gritsbot(), {});

nidmpc::SolverSettings settings() {
  nidmpc::SolverSettings s;
  s.method = nidmpc::SolverMethod::kProjectedBfgs;
  s.tolerance = 1e-6;
  s.p_lower = Eigen::VectorXd::Constant(1, 0.01);
  s.p_upper = Eigen::VectorXd::Constant(1, 0.5);
  s.dt_lower = 0.05;
  s.dt_upper = 5.0;
  return s;
}

// A spread of poses, moved a little each tick as a closed loop would.
std::vector<State> poses(int robots, int tick) {
  std::vector<State> x;
  for (int i = 0; i < robots; ++i) {
    const double a = 0.7 * i + 0.01 * tick;
    x.emplace_back(0.5 * std::cos(a), 0.3 * std::sin(1.3 * a), std::fmod(2.1 * i, 6.0) - 3.0);
  }
  return x;
}

void expect_bit_identical(const Solver<Sweep>::Result& a, const Solver<Sweep>::Result& b) {
  EXPECT_EQ(a.p(0), b.p(0));
  EXPECT_EQ(a.dt, b.dt);
  EXPECT_EQ(a.cost, b.cost);
  EXPECT_EQ(a.grad_p(0), b.grad_p(0));
  EXPECT_EQ(a.grad_dt, b.grad_dt);
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_EQ(a.sweeps, b.sweeps);
  EXPECT_EQ(a.status, b.status);
}

TEST(FleetSolver, BitIdenticalToSeparateSolversForAnyThreadCount) {
  constexpr int kRobots = 7;
  std::vector<std::unique_ptr<Solver<Sweep>>> single;
  for (int i = 0; i < kRobots; ++i)
    single.push_back(std::make_unique<Solver<Sweep>>(settings(), kProblem, 50));
  for (int threads : {1, 2, 3, 7}) {
    FleetSolver<Sweep> fleet(kRobots, threads, settings(), kProblem, 50);
    EXPECT_EQ(fleet.threads(), threads);
    std::vector<State> x = poses(kRobots, 0);
    fleet.solve(x.data(), 0.0, param(0.1), 1.0);
    for (int i = 0; i < kRobots; ++i) {
      expect_bit_identical(fleet.result(i), single[i]->solve(x[i], 0.0, param(0.1), 1.0));
    }
    for (int tick = 1; tick <= 5; ++tick) {
      x = poses(kRobots, tick);
      fleet.step(x.data(), 0.033 * tick, 2);
      for (int i = 0; i < kRobots; ++i) {
        expect_bit_identical(fleet.result(i), single[i]->step(x[i], 0.033 * tick, 2));
      }
    }
  }
}

TEST(FleetSolver, ThreadsDefaultToTheHardwareAndNeverExceedRobots) {
  FleetSolver<Sweep> fleet(1, 0, settings(), kProblem, 50);
  EXPECT_EQ(fleet.threads(), 1);
  FleetSolver<Sweep> more(3, 8, settings(), kProblem, 50);
  EXPECT_EQ(more.threads(), 3);
}

TEST(FleetSolver, RejectsBadSizesByName) {
  try {
    FleetSolver<Sweep> fleet(0, 1, settings(), kProblem, 50);
    FAIL() << "0 robots accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("robots"), std::string::npos);
  }
  EXPECT_THROW(FleetSolver<Sweep>(2, -1, settings(), kProblem, 50), std::invalid_argument);
}

// A robot's failure is that robot's status (the solvers report statuses, not exceptions): the
// others solve as usual, and the failing robot solves again once its input is good.
TEST(FleetSolver, ReportsARobotsErrorAndKeepsWorking) {
  constexpr int kRobots = 4;
  FleetSolver<Sweep> fleet(kRobots, 2, settings(), kProblem, 50);
  std::vector<State> x = poses(kRobots, 0);
  fleet.step(x.data(), 0.0);  // no solution to warm-start from
  for (int i = 0; i < kRobots; ++i) {
    EXPECT_EQ(fleet.result(i).status, nidmpc::SolverStatus::kNoSolution) << "robot " << i;
  }
  x[1](0) = NAN;
  fleet.solve(x.data(), 0.0, param(0.1), 1.0);
  EXPECT_EQ(fleet.result(1).status, nidmpc::SolverStatus::kInvalidInput);
  EXPECT_FALSE(fleet.solver(1).has_solution());
  EXPECT_TRUE(fleet.solver(0).has_solution());
  EXPECT_TRUE(fleet.solver(3).has_solution());
  x = poses(kRobots, 0);
  fleet.solve(x.data(), 0.0, param(0.1), 1.0);
  for (int i = 0; i < kRobots; ++i) {
    EXPECT_EQ(fleet.result(i).status, nidmpc::SolverStatus::kConverged) << "robot " << i;
  }
}

// Any problem size, on either backend: a fleet of a problem with dynamic sizes (n = m = 2, as a
// compiled or Python-defined problem of a size without fixed sizes has) runs as separate solvers.
using DynamicOscillator = nidmpc::AutoDiffProblem<nidmpc::testing::DynamicOscillatorModel>;

template <class DynamicSweep, class... SweepArgs>
void expect_dynamic_fleet_bit_identical(const SweepArgs&... sweep_args) {
  using DynamicSolver = Solver<DynamicSweep>;
  constexpr int kRobots = 5;
  const DynamicOscillator problem;
  nidmpc::SolverSettings s;
  s.tolerance = 1e-6;
  std::vector<std::unique_ptr<DynamicSolver>> single;
  for (int i = 0; i < kRobots; ++i)
    single.push_back(std::make_unique<DynamicSolver>(s, problem, sweep_args...));
  FleetSolver<DynamicSweep> fleet(kRobots, 2, s, problem, sweep_args...);
  auto states = [](int tick) {
    std::vector<Eigen::VectorXd> x;
    for (int i = 0; i < kRobots; ++i) x.push_back(Eigen::Vector2d(0.3 * i - 0.5, 0.01 * tick));
    return x;
  };
  const Eigen::VectorXd p0 = Eigen::Vector2d(1.0, 0.5);
  auto expect_same = [](const typename DynamicSolver::Result& a,
                        const typename DynamicSolver::Result& b, int i) {
    EXPECT_EQ(a.status, b.status) << "robot " << i;
    EXPECT_LT(static_cast<int>(a.status), static_cast<int>(nidmpc::SolverStatus::kNoSolution));
    EXPECT_TRUE((a.p.array() == b.p.array()).all()) << "robot " << i;
    EXPECT_TRUE((a.grad_p.array() == b.grad_p.array()).all()) << "robot " << i;
    EXPECT_EQ(a.dt, b.dt);
    EXPECT_EQ(a.cost, b.cost);
    EXPECT_EQ(a.grad_dt, b.grad_dt);
    EXPECT_EQ(a.sweeps, b.sweeps);
  };
  std::vector<Eigen::VectorXd> x = states(0);
  fleet.solve(x.data(), 0.0, p0, 1.0);
  for (int i = 0; i < kRobots; ++i) {
    EXPECT_EQ(fleet.result(i).p.size(), 2);
    expect_same(fleet.result(i), single[i]->solve(x[i], 0.0, p0, 1.0), i);
  }
  for (int tick = 1; tick <= 3; ++tick) {
    x = states(tick);
    fleet.step(x.data(), 0.033 * tick, 3);
    for (int i = 0; i < kRobots; ++i)
      expect_same(fleet.result(i), single[i]->step(x[i], 0.033 * tick, 3), i);
  }
}

TEST(FleetSolver, DynamicSizesOnRk4RunAsSeparateSolvers) {
  expect_dynamic_fleet_bit_identical<Rk4Sweep<DynamicOscillator>>(50);
}

#if NIDMPC_WITH_CVODES
TEST(FleetSolver, DynamicSizesOnCvodesRunAsSeparateSolvers) {
  expect_dynamic_fleet_bit_identical<nidmpc::CvodesSweep<DynamicOscillator>>(
      nidmpc::CvodesSettings());
}
#endif

}  // namespace
