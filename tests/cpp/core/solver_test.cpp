// SPDX-License-Identifier: MIT
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "nidmpc/nidmpc.hpp"
#include "test_problems.hpp"

namespace {

#if NIDMPC_WITH_CVODES
using nidmpc::CvodesSweep;
#endif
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

#if NIDMPC_WITH_CVODES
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
#endif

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
  EXPECT_EQ(solver.step(kPoseA, 0.0, 1).status, SolverStatus::kNoSolution);
  EXPECT_FALSE(solver.has_solution());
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

#if NIDMPC_WITH_CVODES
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
#endif

#if NIDMPC_WITH_CVODES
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
#endif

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

#if NIDMPC_WITH_CVODES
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
#endif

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

// Poses one 0.033 s tick apart of a robot driven by the NID controller with the l the solver
// picks, starting from `start` (RK4 substeps), and the solver's results on them.
std::vector<Eigen::Vector3d> closed_loop(Solver<Rk4Sweep<Paper>>& solver,
                                         const Eigen::Vector3d& start, int ticks) {
  std::vector<Eigen::Vector3d> poses{start};
  solver.solve(start, 0.0, param(0.078), 1.0);
  Eigen::Vector3d x = start;
  for (int k = 1; k < ticks; ++k) {
    const double l = solver.result().p(0), h = 0.0033;
    for (int i = 0; i < 10; ++i) {
      const double t = (k - 1) * 0.033 + i * h;
      const auto f = [&](const Eigen::Vector3d& y, double ty) {
        const Eigen::Vector2d u = kProblem.control(y, l, ty);
        return Eigen::Vector3d(u(0) * std::cos(y(2)), u(0) * std::sin(y(2)), u(1));
      };
      const Eigen::Vector3d k1 = f(x, t), k2 = f(x + h / 2 * k1, t + h / 2),
                            k3 = f(x + h / 2 * k2, t + h / 2), k4 = f(x + h * k3, t + h);
      x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    poses.push_back(x);
    solver.step(x, k * 0.033, 50);
  }
  return poses;
}

TEST(OnlineMode, ExtrapolatedWarmStartReachesTheSameOptimaInFewerSweeps) {
  auto settings = paper_bounds(SolverMethod::kProjectedBfgs);
  Solver<Rk4Sweep<Paper>> plain(settings, kProblem, 50);
  const auto poses = closed_loop(plain, kPoseB, 60);
  settings.extrapolate_warm_start = true;
  Solver<Rk4Sweep<Paper>> extrapolating(settings, kProblem, 50);
  plain.solve(poses[0], 0.0, param(0.078), 1.0);
  extrapolating.solve(poses[0], 0.0, param(0.078), 1.0);
  int plain_sweeps = 0, extrapolated_sweeps = 0;
  for (std::size_t k = 1; k < poses.size(); ++k) {
    const auto a = plain.step(poses[k], k * 0.033, 50);
    const auto b = extrapolating.step(poses[k], k * 0.033, 50);
    ASSERT_EQ(a.status, SolverStatus::kConverged) << "tick " << k;
    ASSERT_EQ(b.status, SolverStatus::kConverged) << "tick " << k;
    EXPECT_NEAR(a.cost, b.cost, 1e-9) << "tick " << k;
    EXPECT_NEAR(a.dt, b.dt, 1e-3) << "tick " << k;
    plain_sweeps += a.sweeps;
    extrapolated_sweeps += b.sweeps;
  }
  // From the third tick on, the extrapolation lands within the tolerance nearly every time
  // (61 sweeps in 59 ticks; 79 when the kept solutions are not refined by their Newton step).
  EXPECT_LT(extrapolated_sweeps, 0.75 * plain_sweeps);
  EXPECT_LE(extrapolated_sweeps, 1.1 * static_cast<double>(poses.size() - 1));
}

TEST(ProjectedBfgs, APointARoundingErrorInsideABoundCountsAsAtTheBound) {
  // l = 0.5 - 1 ulp is inside the bounds, so without snapping the gradient pushing l outwards
  // counts and every line search along it fails (about 40 sweeps).
  auto settings = paper_bounds(SolverMethod::kProjectedBfgs);
  Solver<Rk4Sweep<Paper>> near(settings, kProblem, 50), at(settings, kProblem, 50);
  // From the optimum's Δt, moving l by that ulp is the only decrease left, far below the
  // rounding of J.
  const double dt = at.solve(kPoseA, 0.0, param(0.5), 4.77).dt;
  const auto& r = near.solve(kPoseA, 0.0, param(std::nextafter(0.5, 0.0)), dt);
  EXPECT_EQ(r.status, SolverStatus::kConverged);
  EXPECT_EQ(r.p(0), 0.5);
  EXPECT_EQ(r.active(0), 1);
  EXPECT_EQ(r.sweeps, 1);
}

TEST(TwoLevelSolve, ReachesTheFineOptimumFromACoarseSolveInAFewFineSweeps) {
  const auto settings = paper_bounds(SolverMethod::kProjectedBfgs);
  for (const auto& pose : {kPoseA, kPoseB}) {
    Solver<Rk4Sweep<Paper>> coarse(settings, kProblem, 10), fine(settings, kProblem, 50),
        direct(settings, kProblem, 50);
    const auto& reference = direct.solve(pose, 0.0, param(0.1), 1.0);
    ASSERT_EQ(coarse.solve(pose, 0.0, param(0.1), 1.0).status, SolverStatus::kConverged);
    const auto& r = fine.solve_from(coarse, pose, 0.0);
    EXPECT_EQ(r.status, SolverStatus::kConverged);
    EXPECT_LE(r.gradient_norm, settings.tolerance);
    EXPECT_NEAR(r.cost, reference.cost, 1e-10);
    EXPECT_NEAR(r.dt, reference.dt, 1e-4);
    EXPECT_EQ(r.p(0), 0.5);
    // The coarse optimum is not the fine one, but close enough for two or three fine sweeps,
    // where the direct solve takes more than ten.
    EXPECT_NE(coarse.result().dt, r.dt);
    EXPECT_LE(r.sweeps, 3);
    EXPECT_GT(reference.sweeps, 10);
    // The result is a fine solution: online steps continue from it.
    EXPECT_EQ(fine.step(pose, 0.0, 50).status, SolverStatus::kConverged);
  }
}

#if NIDMPC_WITH_CVODES
TEST(TwoLevelSolve, WorksAcrossBackendsAndChecksItsCoarseSolver) {
  auto settings = paper_bounds(SolverMethod::kProjectedBfgs);
  nidmpc::CvodesSettings loose, tight;
  loose.rtol = 1e-4;
  loose.atol = 1e-7;
  tight.rtol = 1e-9;
  tight.atol = 1e-12;
  Solver<Rk4Sweep<Paper>> rk4(settings, kProblem, 10);
  Solver<CvodesSweep<Paper>> coarse(settings, kProblem, loose), fine(settings, kProblem, tight);
  EXPECT_EQ(fine.solve_from(coarse, kPoseB, 0.0).status, SolverStatus::kNoSolution);
  coarse.solve(kPoseB, 0.0, param(0.1), 1.0);
  const auto& r = fine.solve_from(coarse, kPoseB, 0.0);
  EXPECT_EQ(r.status, SolverStatus::kConverged);
  EXPECT_NEAR(r.dt, 3.896, 1e-3);
  rk4.solve(kPoseB, 0.0, param(0.1), 1.0);
  EXPECT_EQ(fine.solve_from(rk4, kPoseB, 0.0).status, SolverStatus::kConverged);
}
#endif

// A sweep with a known answer: J = (a/2) (Δt - d(t0))² + (b/2) (p - 0.3)², whose optimum moves
// along d(t) = 2 + 0.1 t + 0.01 t². Quadratic in time, so extrapolation through three exact
// optima is exact and through two is not.
struct DriftingOptimum {
  static constexpr int kStateDim = 1;
  static constexpr int kParamDim = 1;
  int state_dim() const { return 1; }
  int param_dim() const { return 1; }
};

class DriftingSweep {
 public:
  using ProblemType = DriftingOptimum;
  static double optimum(double t) { return 2.0 + 0.1 * t + 0.01 * t * t; }
  const DriftingOptimum& problem() const { return problem_; }
  /// Horizons above this cannot be "integrated" (kIntegrationFailed), as a too long horizon
  /// can't.
  double fail_above = 1e9;
  const nidmpc::SweepResult<1>& try_evaluate(const Eigen::Matrix<double, 1, 1>&, double t0,
                                             const Eigen::Matrix<double, 1, 1>& p, double dt) {
    result_.status =
        dt > fail_above ? nidmpc::SweepStatus::kIntegrationFailed : nidmpc::SweepStatus::kOk;
    result_.flag = dt > fail_above ? -1 : 0;
    const double e = dt - optimum(t0), f = p(0) - 0.3;
    result_.cost = 0.5 * kA * e * e + 0.5 * kB * f * f;
    result_.grad_dt = kA * e;
    result_.grad_p(0) = kB * f;
    return result_;
  }
  const char* message() const { return result_.flag ? "too long" : ""; }

 private:
  static constexpr double kA = 2.0, kB = 5.0;
  DriftingOptimum problem_;
  nidmpc::SweepResult<1> result_;
};

// Extrapolated warm starts on DriftingSweep: a tight tolerance and room for dt to drift.
nidmpc::SolverSettings extrapolating_settings() {
  nidmpc::SolverSettings settings;
  settings.tolerance = 1e-10;
  settings.dt_upper = 10.0;
  settings.extrapolate_warm_start = true;
  return settings;
}

TEST(OnlineMode, ExtrapolatesThroughTheLastConvergedSolutionsInTime) {
  Solver<DriftingSweep> solver(extrapolating_settings());
  const Eigen::Matrix<double, 1, 1> x{0.0};
  const auto start_at = [&](double t) { return solver.step(x, t, 0).dt; };  // no iteration
  ASSERT_EQ(solver.solve(x, 0.0, param(0.1), 1.0).status, SolverStatus::kConverged);
  ASSERT_EQ(solver.step(x, 1.0, 50).status, SolverStatus::kConverged);
  // Two solutions: linear through d(0) and d(1), so off by the curvature of d.
  const double linear = start_at(2.0);
  EXPECT_NEAR(linear, 2.0 * DriftingSweep::optimum(1.0) - DriftingSweep::optimum(0.0), 1e-9);
  // That call took no iteration and did not converge: nothing is extrapolated through it, and
  // the next call starts where it ended, as without extrapolation.
  EXPECT_NE(solver.result().status, SolverStatus::kConverged);
  EXPECT_DOUBLE_EQ(start_at(2.5), linear);
  ASSERT_EQ(solver.solve(x, 0.0, param(0.1), 1.0).status, SolverStatus::kConverged);
  ASSERT_EQ(solver.step(x, 1.0, 50).status, SolverStatus::kConverged);
  ASSERT_EQ(solver.step(x, 2.0, 50).status, SolverStatus::kConverged);
  // Three solutions at 0, 1, 2: quadratic, exact for this d, so one sweep meets the tolerance.
  const auto& r = solver.step(x, 3.0, 50);
  EXPECT_EQ(r.status, SolverStatus::kConverged);
  EXPECT_EQ(r.sweeps, 1);
  EXPECT_NEAR(r.dt, DriftingSweep::optimum(3.0), 1e-9);
  // The same time again: no extrapolation, the last solution is the start.
  EXPECT_NEAR(start_at(3.0), DriftingSweep::optimum(3.0), 1e-9);
  // A new solve() forgets the older solutions: one is not enough.
  ASSERT_EQ(solver.solve(x, 0.0, param(0.1), 1.0).status, SolverStatus::kConverged);
  EXPECT_NEAR(start_at(1.0), DriftingSweep::optimum(0.0), 1e-9);
}

TEST(OnlineMode, ExtrapolationStaysNearTheKeptSolutions) {
  Solver<DriftingSweep> solver(extrapolating_settings());
  const Eigen::Matrix<double, 1, 1> x{0.0};
  const auto start_at = [&](double t) { return solver.step(x, t, 0).dt; };
  const auto history = [&](std::initializer_list<double> times) {
    auto it = times.begin();
    ASSERT_EQ(solver.solve(x, *it, param(0.1), 1.0).status, SolverStatus::kConverged);
    for (++it; it != times.end(); ++it) {
      ASSERT_EQ(solver.step(x, *it, 50).status, SolverStatus::kConverged);
    }
  };
  const auto d = DriftingSweep::optimum;
  // More than two intervals ahead of three solutions at 0, 1, 2: the last solution.
  history({0.0, 1.0, 2.0});
  EXPECT_NEAR(start_at(5.0), d(2.0), 1e-9);
  // Unevenly spaced (0, 1e-4, 1): the quadratic would weight the oldest by about 2e4; linear
  // through the last two instead.
  history({0.0, 1e-4, 1.0});
  EXPECT_NEAR(start_at(2.0), d(1.0) + (d(1.0) - d(1e-4)) / (1.0 - 1e-4), 1e-9);
  // An extrapolated start that cannot be integrated: the tick starts again from the last
  // solution (and stops where the horizon can still be integrated), without throwing.
  history({0.0, 1.0, 2.0});
  solver.sweep().fail_above = 0.5 * (d(2.0) + d(3.0));
  const auto& r = solver.step(x, 3.0, 50);
  EXPECT_LE(r.dt, solver.sweep().fail_above);
  EXPECT_GE(r.sweeps, 2);
  // A solve() that fails forgets the solutions before it, and says why.
  solver.sweep().fail_above = 1e9;
  history({0.0, 1.0, 2.0});
  solver.sweep().fail_above = 3.0;
  const auto& failed = solver.solve(x, 2.5, param(0.1), 4.0);
  EXPECT_EQ(failed.status, SolverStatus::kIntegrationFailed);
  EXPECT_EQ(failed.dt, 4.0);
  EXPECT_TRUE(std::isnan(failed.cost));
  EXPECT_STREQ(solver.message(), "too long");
  EXPECT_EQ(solver.integration_flag(), -1);
  solver.sweep().fail_above = 1e9;
  EXPECT_NEAR(start_at(3.0), 4.0, 1e-12);  // where that solve started, as without extrapolation
}

}  // namespace
