// SPDX-License-Identifier: MIT
#include <gtest/gtest.h>

#include <cmath>

#include "nidmpc/nidmpc.hpp"
#include "test_problems.hpp"

namespace {

using nidmpc::CvodesSweep;
using nidmpc::Rk4Sweep;
using nidmpc::Solver;
using nidmpc::SolverMethod;
using nidmpc::SolverStatus;
using nidmpc::TrackingProblem;
using nidmpc::testing::kPoseA;
using nidmpc::testing::kPoseB;
using nidmpc::testing::paper_bounds;
using nidmpc::testing::param;
using Paper = TrackingProblem<>;

const Paper kProblem(nidmpc::RobotProfile::gritsbot(), {});

TEST(ProjectedBfgs, FindsTheBoundedOptimumFromTheFirstPose) {
  auto settings = paper_bounds(SolverMethod::kProjectedBfgs);
  settings.tolerance = 1e-8;
  Solver<CvodesSweep<Paper>> solver(settings, kProblem);
  const auto& r = solver.solve(kPoseA, 0.0, param(0.078), 1.0);
  EXPECT_EQ(r.status, SolverStatus::kConverged);
  EXPECT_DOUBLE_EQ(r.p(0), 0.5);
  EXPECT_EQ(r.active(0), 1);  // upper bound on l is active
  EXPECT_EQ(r.active(1), 0);
  EXPECT_NEAR(r.dt, 4.769, 1e-3);
  EXPECT_NEAR(r.cost, 0.29959, 1e-5);
  EXPECT_LT(r.sweeps, 60);
}

TEST(GradientDescent, AlgorithmOneReachesTheSameOptimumInFarMoreSweeps) {
  auto gd_settings = paper_bounds(SolverMethod::kGradientDescent);
  gd_settings.tolerance = 1e-4;
  gd_settings.max_iterations = 100000;
  Solver<Rk4Sweep<Paper>> gd(gd_settings, kProblem, 50);
  const auto gd_result = gd.solve(kPoseA, 0.0, param(0.078), 1.0);
  auto bfgs_settings = paper_bounds(SolverMethod::kProjectedBfgs);
  bfgs_settings.tolerance = 1e-4;
  Solver<Rk4Sweep<Paper>> bfgs(bfgs_settings, kProblem, 50);
  const auto bfgs_result = bfgs.solve(kPoseA, 0.0, param(0.078), 1.0);
  ASSERT_EQ(gd_result.status, SolverStatus::kConverged);
  ASSERT_EQ(bfgs_result.status, SolverStatus::kConverged);
  EXPECT_NEAR(gd_result.cost, bfgs_result.cost, 1e-6);
  EXPECT_NEAR(gd_result.dt, bfgs_result.dt, 2e-2);
  EXPECT_GT(gd_result.sweeps, 50 * bfgs_result.sweeps);
}

TEST(GradientDescent, TakesExactlyThePapersFixedSteps) {
  auto settings = paper_bounds(SolverMethod::kGradientDescent);
  settings.max_iterations = 1;
  Solver<Rk4Sweep<Paper>> solver(settings, kProblem, 50);
  Rk4Sweep<Paper> sweep(kProblem, 50);
  const auto g = sweep.evaluate(kPoseB, 0.0, param(0.1), 1.0);
  const auto& r = solver.solve(kPoseB, 0.0, param(0.1), 1.0);
  EXPECT_DOUBLE_EQ(r.p(0), 0.1 - 0.001 * g.grad_p(0));
  EXPECT_DOUBLE_EQ(r.dt, 1.0 - 0.01 * g.grad_dt);
  EXPECT_EQ(r.sweeps, 1);
  EXPECT_EQ(r.status, SolverStatus::kMaxIterations);
}

TEST(GradientDescent, ProjectionKeepsFixedStepsInsideTheBounds) {
  auto settings = paper_bounds(SolverMethod::kGradientDescent);
  settings.gamma_p = 1.0;  // a step this large leaves l > 0 without the projection
  settings.gamma_dt = 10.0;
  settings.max_iterations = 20;
  Solver<Rk4Sweep<Paper>> solver(settings, kProblem, 50);
  const auto& r = solver.solve(kPoseB, 0.0, param(0.02), 0.06);
  EXPECT_GE(r.p(0), 0.01);
  EXPECT_LE(r.p(0), 0.5);
  EXPECT_GE(r.dt, 0.05);
  EXPECT_LE(r.dt, 5.0);
}

TEST(OnlineMode, WarmStartTakesAtMostTheGivenStepsPerTick) {
  auto settings = paper_bounds(SolverMethod::kGradientDescent);
  settings.max_iterations = 100000;
  settings.tolerance = 1e-3;
  Solver<Rk4Sweep<Paper>> solver(settings, kProblem, 50);
  EXPECT_THROW(solver.step(kPoseA, 0.0, 1), std::logic_error);
  solver.solve(kPoseA, 0.0, param(0.078), 1.0);
  ASSERT_TRUE(solver.has_solution());
  const double l_before = solver.result().p(0), dt_before = solver.result().dt;
  const Eigen::Vector3d next(0.399, 0.003, M_PI / 2 + 0.01);
  const auto& r = solver.step(next, 0.033, 1);
  EXPECT_LE(r.iterations, 1);
  EXPECT_EQ(r.sweeps, 1);
  EXPECT_NEAR(r.p(0), l_before, 1e-2);
  EXPECT_NEAR(r.dt, dt_before, 1e-1);
}

TEST(OnlineMode, ConvergedWarmStartMatchesAColdSolveOfTheNewState) {
  auto settings = paper_bounds(SolverMethod::kProjectedBfgs);
  settings.tolerance = 1e-8;
  Solver<CvodesSweep<Paper>> online(settings, kProblem);
  Solver<CvodesSweep<Paper>> cold(settings, kProblem);
  online.solve(kPoseB, 0.0, param(0.078), 1.0);
  const Eigen::Vector3d next(0.01, 0.0, 0.02);
  const auto warm = online.step(next, 0.033, 100);
  const auto fresh = cold.solve(next, 0.033, param(0.078), 1.0);
  EXPECT_EQ(warm.status, SolverStatus::kConverged);
  EXPECT_NEAR(warm.cost, fresh.cost, 1e-8);
  EXPECT_LT(warm.sweeps, fresh.sweeps);
}

TEST(ProjectedBfgs, SolvesTheSecondSystemToAStationaryPoint) {
  using Oscillator = nidmpc::AutoDiffProblem<nidmpc::testing::OscillatorModel>;
  const Oscillator problem;
  nidmpc::SolverSettings settings;
  settings.tolerance = 1e-7;
  settings.p_lower = Eigen::Vector2d(0.1, 0.0);
  settings.p_upper = Eigen::Vector2d(20.0, 20.0);
  settings.dt_upper = 10.0;
  Solver<CvodesSweep<Oscillator>> solver(settings, problem);
  const auto& r = solver.solve(Eigen::Vector2d(1.0, 0.0), 0.0, Eigen::Vector2d(1.0, 1.0), 1.0);
  EXPECT_EQ(r.status, SolverStatus::kConverged);
  EXPECT_LE(r.gradient_norm, 1e-7);
  // Perturbing the solution inside the bounds does not lower the cost.
  auto& sweep = solver.sweep();
  for (const Eigen::Vector3d& dz :
       {Eigen::Vector3d(1e-3, 0, 0), Eigen::Vector3d(0, 1e-3, 0), Eigen::Vector3d(0, 0, 1e-3),
        Eigen::Vector3d(-1e-3, 0, 0), Eigen::Vector3d(0, -1e-3, 0), Eigen::Vector3d(0, 0, -1e-3)}) {
    Eigen::Vector2d p = r.p + dz.head<2>();
    p = p.cwiseMax(settings.p_lower).cwiseMin(settings.p_upper);
    EXPECT_GE(sweep.evaluate_cost(Eigen::Vector2d(1.0, 0.0), 0.0, p, r.dt + dz(2)), r.cost - 1e-12);
  }
}

}  // namespace

namespace {

TEST(GradientDescent, ZeroIterationsTakeNoStep) {
  auto settings = paper_bounds(SolverMethod::kGradientDescent);
  settings.max_iterations = 0;
  Solver<Rk4Sweep<Paper>> solver(settings, kProblem, 50);
  const auto& r = solver.solve(kPoseB, 0.0, param(0.1), 1.0);
  EXPECT_EQ(r.iterations, 0);
  EXPECT_DOUBLE_EQ(r.p(0), 0.1);
  EXPECT_DOUBLE_EQ(r.dt, 1.0);
  EXPECT_EQ(r.status, SolverStatus::kMaxIterations);
  const auto& online = solver.step(kPoseA, 0.5, 0);
  EXPECT_DOUBLE_EQ(online.p(0), 0.1);
  EXPECT_DOUBLE_EQ(online.dt, 1.0);
}

TEST(ProjectedBfgs, DoesNotStallWhereTheCostIsConcaveInTheHorizon) {
  // From here ∂J/∂Δt grows more negative with Δt (J concave along Δt) while l sits at its
  // bound: a curvature-only quasi-Newton step crawls at Alg. 1's pace (found in review).
  const Eigen::Vector3d pose(-0.12575617, -0.24548837, 0.9630004);
  Solver<CvodesSweep<Paper>> solver(paper_bounds(SolverMethod::kProjectedBfgs), kProblem);
  const auto& r = solver.solve(pose, 0.0, param(0.078), 1.0);
  EXPECT_EQ(r.status, SolverStatus::kConverged);
  EXPECT_DOUBLE_EQ(r.p(0), 0.5);
  EXPECT_NEAR(r.dt, 4.1354, 2e-3);
  EXPECT_LT(r.sweeps, 100);
}

TEST(Solver, WithoutALowerBoundNeverStepsOutOfTheDomainOfL) {
  nidmpc::SolverSettings settings;  // no lower bound on l: the problem's l >= 1 mm still holds
  settings.p_upper = Eigen::VectorXd::Constant(1, 0.5);
  settings.dt_upper = 5.0;
  for (auto method : {SolverMethod::kProjectedBfgs, SolverMethod::kGradientDescent}) {
    settings.method = method;
    settings.gamma_p = 0.05;  // large enough that unprojected Alg. 1 steps leave l > 0
    settings.max_iterations = 200;
    Solver<Rk4Sweep<Paper>> solver(settings, kProblem, 50);
    for (int i = 0; i < 20; ++i) {
      const Eigen::Vector3d pose(0.05 * i - 0.5, 0.3 * std::sin(i), 0.3 * i);
      const auto& r = solver.solve(pose, 0.0, param(0.02), 0.5);
      EXPECT_GE(r.p(0), Paper::kMinimumL);
      EXPECT_TRUE(std::isfinite(r.cost));
    }
  }
}

TEST(ProjectedBfgs, BacksOffFromTrialPointsThatCannotBeIntegrated) {
  nidmpc::SolverSettings settings;  // unbounded above: long trial horizons make RK4 blow up
  settings.max_iterations = 50;
  Solver<Rk4Sweep<Paper>> solver(settings, kProblem, 20);
  for (int i = 0; i < 10; ++i) {
    const Eigen::Vector3d pose(0.1 * i - 0.5, 0.2 * std::cos(i), 0.6 * i);
    const auto& r = solver.solve(pose, 0.0, param(0.05), 1.0);
    EXPECT_TRUE(std::isfinite(r.cost));
    EXPECT_GE(r.p(0), Paper::kMinimumL);
  }
}

TEST(Solver, MaxSweepsBoundsTheWorkOfOneCall) {
  auto settings = paper_bounds(SolverMethod::kProjectedBfgs);
  settings.max_sweeps = 3;
  settings.tolerance = 1e-12;
  Solver<Rk4Sweep<Paper>> solver(settings, kProblem, 50);
  const auto& r = solver.solve(kPoseB, 0.0, param(0.078), 1.0);
  EXPECT_EQ(r.status, SolverStatus::kSweepLimit);
  EXPECT_LE(r.sweeps, 3 + settings.max_expansions);
}

}  // namespace
