// SPDX-License-Identifier: MIT
#include <gtest/gtest.h>

#include <limits>
#include <string>

#include "nidmpc/nidmpc.hpp"
#include "test_problems.hpp"

namespace {

using nidmpc::CvodesSweep;
using nidmpc::Rk4Sweep;
using nidmpc::TrackingProblem;
using nidmpc::testing::kPoseA;
using nidmpc::testing::param;
using Paper = TrackingProblem<>;

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();
const Paper kProblem(nidmpc::RobotProfile::gritsbot(), {});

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

TEST(BadInput, NonPositiveHorizonThrowsNamingDt) {
  CvodesSweep<Paper> sweep(kProblem);
  expect_invalid([&] { sweep.evaluate(kPoseA, 0.0, param(0.1), 0.0); }, {"dt", "> 0"});
  expect_invalid([&] { sweep.evaluate(kPoseA, 0.0, param(0.1), -1.0); }, {"dt", "-1"});
}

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
  nidmpc::CvodesSettings cvodes;
  cvodes.rtol = 0.0;
  expect_invalid([&] { CvodesSweep<Paper> s(kProblem, cvodes); }, {"rtol"});
}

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
}

// A problem whose dynamics blow up: the sweeps must throw, never return NaN silently.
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

TEST(IntegrationFailure, NonFiniteRk4ResultThrowsIntegrationError) {
  const nidmpc::AutoDiffProblem<Explosive> problem;
  Rk4Sweep<nidmpc::AutoDiffProblem<Explosive>> sweep(problem, 5);
  Eigen::Matrix<double, 1, 1> x0, p;
  x0 << 1e3;
  p << 1e3;
  try {
    sweep.evaluate(x0, 0.0, p, 10.0);
    FAIL() << "no exception";
  } catch (const nidmpc::IntegrationError& e) {
    EXPECT_EQ(e.flag(), nidmpc::IntegrationError::kNonFiniteFlag);
  }
}

TEST(IntegrationFailure, ErrorsAreStandardExceptionTypes) {
  static_assert(std::is_base_of_v<std::runtime_error, nidmpc::IntegrationError>);
  SUCCEED();
}

}  // namespace
