// SPDX-License-Identifier: MIT
#include <gtest/gtest.h>

#include <limits>
#include <string>

#include "nidmpc/nidmpc.hpp"
#include "test_problems.hpp"

namespace {

#if NIDMPC_WITH_CVODES
using nidmpc::CvodesSweep;
#endif
using nidmpc::Rk4Sweep;
using nidmpc::Solver;
using nidmpc::SolverStatus;
using nidmpc::TrackingProblem;
using nidmpc::testing::kPoseA;
using nidmpc::testing::param;
using Paper = TrackingProblem<>;

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();
const Paper kProblem(nidmpc::RobotProfile::gritsbot(), {});

// Whether text contains every fragment (an EXPECT for each that it lacks).
void expect_fragments(const std::string& text, std::initializer_list<const char*> fragments) {
  for (const char* fragment : fragments) {
    EXPECT_NE(text.find(fragment), std::string::npos)
        << "message '" << text << "' lacks '" << fragment << "'";
  }
}

// Statuses, in both modes (with and without exceptions): what the hot path reports.

TEST(Status, InvalidSweepInputsAreReportedWithTheirNames) {
  Rk4Sweep<Paper> sweep(kProblem, 10);
  const auto status = [&](const Eigen::Vector3d& x0, double t0, double l, double dt) {
    return sweep.try_evaluate(x0, t0, param(l), dt).status;
  };
  EXPECT_EQ(status(kPoseA, 0.0, 0.1, 1.0), nidmpc::SweepStatus::kOk);
  EXPECT_STREQ(sweep.message(), "");
  EXPECT_EQ(status(Eigen::Vector3d(kNaN, 0, 0), 0.0, 0.1, 1.0), nidmpc::SweepStatus::kInvalidInput);
  expect_fragments(sweep.message(), {"x0 = [nan, 0, 0]", "finite entries"});
  EXPECT_EQ(status(kPoseA, kInf, 0.1, 1.0), nidmpc::SweepStatus::kInvalidInput);
  expect_fragments(sweep.message(), {"t0 = inf"});
  EXPECT_EQ(status(kPoseA, 0.0, -0.1, 1.0), nidmpc::SweepStatus::kInvalidInput);
  expect_fragments(sweep.message(), {"l = -0.10000000000000001", "> 0"});
  EXPECT_EQ(status(kPoseA, 0.0, 0.1, 0.0), nidmpc::SweepStatus::kInvalidInput);
  expect_fragments(sweep.message(), {"dt = 0", "> 0"});
  double cost = 0.0;
  EXPECT_EQ(sweep.try_evaluate_cost(kPoseA, 0.0, param(0.1), kNaN, cost),
            nidmpc::SweepStatus::kInvalidInput);
}

TEST(Status, NanPoseToStepIsAStatusAndLeavesTheSolverAsItWas) {
  Solver<Rk4Sweep<Paper>> solver(
      nidmpc::testing::paper_bounds(nidmpc::SolverMethod::kProjectedBfgs), kProblem, 20);
  ASSERT_EQ(solver.solve(kPoseA, 0.0, param(0.1), 1.0).status, SolverStatus::kConverged);
  const double l = solver.result().p(0), dt = solver.result().dt;
  const auto& r = solver.step(Eigen::Vector3d(0.4, kNaN, 1.5), 0.033);
  EXPECT_EQ(r.status, SolverStatus::kInvalidInput);
  EXPECT_EQ(r.sweeps, 0);
  EXPECT_EQ(r.p(0), l);  // the last solution, still usable by a controller
  EXPECT_EQ(r.dt, dt);
  expect_fragments(solver.message(), {"x0", "nan"});
  EXPECT_TRUE(solver.has_solution());
  EXPECT_EQ(solver.step(kPoseA, kNaN).status, SolverStatus::kInvalidInput);
  expect_fragments(solver.message(), {"t0 = nan"});
  EXPECT_EQ(solver.step(kPoseA, 0.033, -1).status, SolverStatus::kInvalidInput);
  expect_fragments(solver.message(), {"max_iterations = -1"});
  EXPECT_EQ(solver.solve(kPoseA, 0.0, param(kNaN), 1.0).status, SolverStatus::kInvalidInput);
  expect_fragments(solver.message(), {"p0"});
  // The next valid tick goes on from the last solution.
  const auto& next = solver.step(kPoseA, 0.033);
  EXPECT_NE(next.status, SolverStatus::kInvalidInput);
  EXPECT_STREQ(solver.message(), "");
  EXPECT_GT(next.sweeps, 0);
}

#if !NIDMPC_HAS_EXCEPTIONS
// Without exceptions, invalid construction is recorded and every call reports it.
TEST(Status, InvalidConstructionIsReportedByEveryCall) {
  nidmpc::clear_validation_error();
  auto settings = nidmpc::testing::paper_bounds(nidmpc::SolverMethod::kProjectedBfgs);
  settings.p_lower(0) = 0.6;
  Solver<Rk4Sweep<Paper>> solver(settings, kProblem, 10);
  ASSERT_NE(nidmpc::last_validation_error(), nullptr);
  expect_fragments(nidmpc::last_validation_error(), {"p_lower", "p_upper"});
  EXPECT_EQ(solver.solve(kPoseA, 0.0, param(0.1), 1.0).status, SolverStatus::kInvalidInput);
  expect_fragments(solver.message(), {"p_lower < p_upper"});
  nidmpc::clear_validation_error();
  Rk4Sweep<Paper> sweep(kProblem, 0);
  expect_fragments(nidmpc::last_validation_error(), {"steps = 0"});
  EXPECT_EQ(sweep.try_evaluate(kPoseA, 0.0, param(0.1), 1.0).status,
            nidmpc::SweepStatus::kInvalidInput);
  expect_fragments(sweep.message(), {"steps = 0"});
  nidmpc::clear_validation_error();
  auto robot = nidmpc::RobotProfile::gritsbot();
  robot.wheel_radius = -1.0;
  const Paper p(robot, {});
  expect_fragments(nidmpc::last_validation_error(), {"wheel_radius"});
  nidmpc::clear_validation_error();
  EXPECT_EQ(nidmpc::last_validation_error(), nullptr);
}
#endif

#if NIDMPC_HAS_EXCEPTIONS
// Exceptions, where they are on: at construction and validation, and from evaluate().

// Runs f, expects std::invalid_argument whose message contains every fragment.
template <class F>
void expect_invalid(F&& f, std::initializer_list<const char*> fragments) {
  try {
    f();
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    for (const char* fragment : fragments) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos)
          << "message '" << e.what() << "' lacks '" << fragment << "'";
    }
  }
}

TEST(BadInput, NonPositiveLengthThrowsNamingL) {
  Rk4Sweep<Paper> sweep(kProblem, 10);
  expect_invalid([&] { sweep.evaluate(kPoseA, 0.0, param(0.0), 1.0); }, {"l", "0", "> 0"});
  expect_invalid([&] { sweep.evaluate(kPoseA, 0.0, param(-0.1), 1.0); }, {"l", "-0.1"});
  expect_invalid([&] { nidmpc::si_to_unicycle(kPoseA, Eigen::Vector2d(1, 0), 0.0); }, {"l"});
}

#if NIDMPC_WITH_CVODES
TEST(BadInput, NonPositiveHorizonThrowsNamingDt) {
  CvodesSweep<Paper> sweep(kProblem);
  expect_invalid([&] { sweep.evaluate(kPoseA, 0.0, param(0.1), 0.0); }, {"dt", "> 0"});
  expect_invalid([&] { sweep.evaluate(kPoseA, 0.0, param(0.1), -1.0); }, {"dt", "-1"});
}
#endif

TEST(BadInput, NanAndInfiniteInputsThrow) {
  Rk4Sweep<Paper> sweep(kProblem, 10);
  expect_invalid([&] { sweep.evaluate(Eigen::Vector3d(kNaN, 0, 0), 0.0, param(0.1), 1.0); },
                 {"x0", "nan"});
  expect_invalid([&] { sweep.evaluate(kPoseA, kInf, param(0.1), 1.0); }, {"t0", "inf"});
  expect_invalid([&] { sweep.evaluate(kPoseA, 0.0, param(kNaN), 1.0); }, {"p"});
  expect_invalid([&] { sweep.evaluate(kPoseA, 0.0, param(0.1), kNaN); }, {"dt"});
}

TEST(BadInput, WrongSizesThrowNamingTheArgument) {
  using Dyn = nidmpc::AutoDiffProblem<nidmpc::testing::DynamicOscillatorModel>;
  const Dyn problem;
  Rk4Sweep<Dyn> sweep(problem, 10);
  expect_invalid(
      [&] { sweep.evaluate(Eigen::VectorXd::Zero(3), 0.0, Eigen::VectorXd::Ones(2), 1.0); },
      {"size of x0", "3", "2"});
  expect_invalid(
      [&] { sweep.evaluate(Eigen::VectorXd::Zero(2), 0.0, Eigen::VectorXd::Ones(1), 1.0); },
      {"size of p"});
  nidmpc::SolverSettings settings;
  settings.p_lower = Eigen::VectorXd::Zero(3);
  expect_invalid([&] { nidmpc::Solver<Rk4Sweep<Dyn>> s(settings, problem, 10); }, {"p_lower"});
}

TEST(BadInput, InvertedBoundsThrow) {
  auto settings = nidmpc::testing::paper_bounds(nidmpc::SolverMethod::kProjectedBfgs);
  settings.p_lower(0) = 0.6;
  expect_invalid([&] { nidmpc::Solver<Rk4Sweep<Paper>> s(settings, kProblem, 10); },
                 {"p_lower", "p_upper"});
  settings = nidmpc::testing::paper_bounds(nidmpc::SolverMethod::kProjectedBfgs);
  settings.dt_upper = 0.01;
  expect_invalid([&] { nidmpc::Solver<Rk4Sweep<Paper>> s(settings, kProblem, 10); }, {"dt_upper"});
  settings.dt_upper = 5.0;
  settings.dt_lower = 0.0;
  expect_invalid([&] { nidmpc::Solver<Rk4Sweep<Paper>> s(settings, kProblem, 10); }, {"dt_lower"});
}

TEST(BadInput, BadProfilesAndWeightsThrow) {
  auto robot = nidmpc::RobotProfile::gritsbot();
  robot.wheel_radius = -1.0;
  expect_invalid([&] { Paper p(robot, {}); }, {"wheel_radius"});
  nidmpc::TrackingSettings weights;
  weights.beta = 1.5;
  expect_invalid([&] { Paper p(nidmpc::RobotProfile::gritsbot(), weights); }, {"beta", "(0, 1)"});
  expect_invalid([&] { nidmpc::optimal_static_l(1.0, nidmpc::RobotProfile::gritsbot()); },
                 {"alpha"});
  expect_invalid([&] { Rk4Sweep<Paper> s(kProblem, 0); }, {"steps"});
#if NIDMPC_WITH_CVODES
  nidmpc::CvodesSettings cvodes;
  cvodes.rtol = 0.0;
  expect_invalid([&] { CvodesSweep<Paper> s(kProblem, cvodes); }, {"rtol"});
#endif
}

#if NIDMPC_WITH_CVODES
TEST(IntegrationFailure, CvodesFailureThrowsIntegrationErrorWithTheFlag) {
  nidmpc::CvodesSettings settings;
  settings.max_steps = 20;  // far too few for a 4 s horizon, enough for 0.1 s
  CvodesSweep<Paper> sweep(kProblem, settings);
  try {
    sweep.evaluate(kPoseA, 0.0, param(0.1), 4.0);
    FAIL() << "no exception";
  } catch (const nidmpc::IntegrationError& e) {
    EXPECT_EQ(e.flag(), CV_TOO_MUCH_WORK);
    EXPECT_NE(std::string(e.what()).find("CV_TOO_MUCH_WORK"), std::string::npos) << e.what();
  }
  // The same sweep stays usable after a failure, for a horizon its step budget covers.
  const auto& r = sweep.evaluate(kPoseA, 0.0, param(0.1), 0.1);
  EXPECT_TRUE(std::isfinite(r.cost));
  EXPECT_TRUE(std::isfinite(r.grad_dt));
  // Without exceptions: the same failure as a status.
  const auto& failed = sweep.try_evaluate(kPoseA, 0.0, param(0.1), 4.0);
  EXPECT_EQ(failed.status, nidmpc::SweepStatus::kIntegrationFailed);
  EXPECT_EQ(failed.flag, CV_TOO_MUCH_WORK);
  expect_fragments(sweep.message(), {"CVodeF", "CV_TOO_MUCH_WORK"});
}
#endif
#endif  // NIDMPC_HAS_EXCEPTIONS

// A problem whose dynamics blow up: the sweeps must fail, never return NaN silently.
struct Explosive {
  static constexpr int kStateDim = 1;
  static constexpr int kParamDim = 1;
  template <class T>
  void evaluate(const Eigen::Matrix<T, 1, 1>& x, const Eigen::Matrix<T, 1, 1>& p, const T&,
                Eigen::Matrix<T, 1, 1>& f, T& cost) const {
    f << p(0) * x(0) * x(0);  // finite-time blow-up
    cost = x(0) * x(0);
  }
  template <class T>
  T horizon_cost(const T& dt) const {
    return 1.0 / dt;
  }
};

TEST(IntegrationFailure, NonFiniteRk4ResultIsAStatusOrIntegrationError) {
  const nidmpc::AutoDiffProblem<Explosive> problem;
  Rk4Sweep<nidmpc::AutoDiffProblem<Explosive>> sweep(problem, 5);
  Eigen::Matrix<double, 1, 1> x0, p;
  x0 << 1e3;
  p << 1e3;
  const auto& r = sweep.try_evaluate(x0, 0.0, p, 10.0);
  EXPECT_EQ(r.status, nidmpc::SweepStatus::kIntegrationFailed);
  EXPECT_EQ(r.flag, nidmpc::IntegrationError::kNonFiniteFlag);
  expect_fragments(sweep.message(), {"RK4 sweep produced a non-finite"});
  double cost = 0.0;
  EXPECT_EQ(sweep.try_evaluate_cost(x0, 0.0, p, 10.0, cost),
            nidmpc::SweepStatus::kIntegrationFailed);
#if NIDMPC_HAS_EXCEPTIONS
  try {
    sweep.evaluate(x0, 0.0, p, 10.0);
    FAIL() << "no exception";
  } catch (const nidmpc::IntegrationError& e) {
    EXPECT_EQ(e.flag(), nidmpc::IntegrationError::kNonFiniteFlag);
  }
#else
  EXPECT_TRUE(std::isnan(sweep.evaluate_cost(x0, 0.0, p, 10.0)));
#endif
}

TEST(IntegrationFailure, ErrorsAreStandardExceptionTypes) {
  static_assert(std::is_base_of_v<std::runtime_error, nidmpc::IntegrationError>);
  SUCCEED();
}

}  // namespace
