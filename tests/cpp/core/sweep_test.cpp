// SPDX-License-Identifier: MIT
#include <gtest/gtest.h>

#include "nidmpc/nidmpc.hpp"
#include "test_problems.hpp"

namespace {

#if NIDMPC_WITH_CVODES
using nidmpc::CvodesSettings;
using nidmpc::CvodesSweep;
#endif
using nidmpc::Rk4Gradient;
using nidmpc::Rk4Sweep;
using nidmpc::TrackingProblem;
using nidmpc::testing::kPoseA;
using nidmpc::testing::kPoseB;
using nidmpc::testing::param;
using Paper = TrackingProblem<>;

using Oscillator = nidmpc::AutoDiffProblem<nidmpc::testing::OscillatorModel>;
using DynamicOscillator = nidmpc::AutoDiffProblem<nidmpc::testing::DynamicOscillatorModel>;

Paper paper_problem() { return Paper(nidmpc::RobotProfile::gritsbot(), {}); }

#if NIDMPC_WITH_CVODES
CvodesSettings tight() {
  CvodesSettings s;
  s.rtol = 1e-11;
  s.atol = 1e-13;
  return s;
}
#endif

// Fourth-order central differences of J in every decision variable z = [p; Δt]:
// (-J(z+2h) + 8 J(z+h) - 8 J(z-h) + J(z-2h)) / 12h, truncation O(h^4).
template <class Sweep, class State, class Param>
Eigen::VectorXd central_differences(Sweep& sweep, const State& x0, double t0, const Param& p,
                                    double dt, double h) {
  const int m = static_cast<int>(p.size());
  auto cost = [&](int j, double delta) {
    Param q = p;
    double horizon = dt;
    (j < m ? q(j) : horizon) += delta;
    return sweep.evaluate_cost(x0, t0, q, horizon);
  };
  Eigen::VectorXd g(m + 1);
  for (int j = 0; j <= m; ++j) {
    g(j) = (-cost(j, 2 * h) + 8 * cost(j, h) - 8 * cost(j, -h) + cost(j, -2 * h)) / (12 * h);
  }
  return g;
}

template <class Result>
Eigen::VectorXd gradient_of(const Result& r) {
  Eigen::VectorXd g(r.grad_p.size() + 1);
  g.head(r.grad_p.size()) = r.grad_p;
  g(r.grad_p.size()) = r.grad_dt;
  return g;
}

double relative_error(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return ((a - b).cwiseAbs().array() / b.cwiseAbs().array().max(1e-3)).maxCoeff();
}

struct Case {
  Eigen::Vector3d x0;
  double l, dt, grad_l, grad_dt;
};

// Golden values from an independent implementation: GRITSbot, β = 0.01, ellipse, t0 = 0.
const Case kGolden[] = {
    {kPoseA, 0.1, 1.0, -0.424798, -0.932008},
    {kPoseA, 0.5, 4.0, -0.147119, -0.028233},
    {kPoseB, 0.1, 1.0, -3.114080, -0.728539},
    {kPoseB, 0.5, 4.0, -0.818730, +0.003460},
};

#if NIDMPC_WITH_CVODES
TEST(CvodesSweep, GradientMatchesGoldenValues) {
  const Paper problem = paper_problem();
  CvodesSweep<Paper> sweep(problem, tight());
  for (const auto& c : kGolden) {
    const auto& r = sweep.evaluate(c.x0, 0.0, param(c.l), c.dt);
    EXPECT_NEAR(r.grad_p(0), c.grad_l, 1e-6) << "l = " << c.l << ", dt = " << c.dt;
    EXPECT_NEAR(r.grad_dt, c.grad_dt, 1e-6) << "l = " << c.l << ", dt = " << c.dt;
  }
}
#endif

TEST(Rk4Sweep, GradientMatchesGoldenValuesWithFineSteps) {
  const Paper problem = paper_problem();
  Rk4Sweep<Paper> sweep(problem, 2000);
  for (const auto& c : kGolden) {
    const auto& r = sweep.evaluate(c.x0, 0.0, param(c.l), c.dt);
    EXPECT_NEAR(r.grad_p(0), c.grad_l, 1e-6);
    EXPECT_NEAR(r.grad_dt, c.grad_dt, 1e-6);
  }
}

#if NIDMPC_WITH_CVODES
TEST(CvodesSweep, GradientMatchesCentralDifferencesOnThePaperProblem) {
  const Paper problem = paper_problem();
  CvodesSweep<Paper> sweep(problem, tight());
  // The adaptive steps make J(z) differ from a smooth function by about rtol |J|, which the
  // differences divide by the spacing: 1e-11 / 1e-4 keeps that noise near 1e-7, while the O(h^4)
  // truncation stays below it (at 1e-5 one case had 1e-5 of noise; from 1e-4 to 1e-3 the largest
  // error over the cases was 9e-8). The bound leaves a factor of 30 for other roundings (FMA,
  // another compiler or SUNDIALS build), which change the adaptive steps.
  for (const auto& c : kGolden) {
    for (double t0 : {0.0, 7.3}) {
      const auto p = param(c.l);
      const Eigen::VectorXd adjoint = gradient_of(sweep.evaluate(c.x0, t0, p, c.dt));
      const Eigen::VectorXd fd = central_differences(sweep, c.x0, t0, p, c.dt, 1e-4);
      EXPECT_LT(relative_error(adjoint, fd), 3e-6)
          << adjoint.transpose() << " vs " << fd.transpose();
    }
  }
}
#endif

constexpr Rk4Gradient kModes[] = {Rk4Gradient::kAdjoint, Rk4Gradient::kTangent};

// Both gradient modes are derivatives of the discrete J (t0 = 3, so the reference's time
// derivatives enter through ∂J/∂Δt).
TEST(Rk4Sweep, BothGradientModesMatchDifferencesOfTheirOwnCost) {
  const Paper problem = paper_problem();
  for (Rk4Gradient mode : kModes) {
    for (int steps : {1, 7, 50}) {
      Rk4Sweep<Paper> sweep(problem, steps, mode);
      for (const auto& c : kGolden) {
        const auto p = param(c.l);
        const Eigen::VectorXd g = gradient_of(sweep.evaluate(c.x0, 3.0, p, c.dt));
        const Eigen::VectorXd fd = central_differences(sweep, c.x0, 3.0, p, c.dt, 1e-5);
        EXPECT_LT(relative_error(g, fd), 1e-8)
            << "mode " << static_cast<int>(mode) << ", steps " << steps;
      }
    }
  }
}

// The adjoint and the tangent differ only in how the same products are summed: to rounding.
template <class Problem, class State, class Param>
void expect_modes_agree(const Problem& problem, int steps, const State& x0, double t0,
                        const Param& p, double dt) {
  Rk4Sweep<Problem> adjoint(problem, steps, Rk4Gradient::kAdjoint);
  Rk4Sweep<Problem> tangent(problem, steps, Rk4Gradient::kTangent);
  ASSERT_EQ(adjoint.gradient(), Rk4Gradient::kAdjoint);
  ASSERT_EQ(tangent.gradient(), Rk4Gradient::kTangent);
  const auto& a = adjoint.evaluate(x0, t0, p, dt);
  const auto& b = tangent.evaluate(x0, t0, p, dt);
  EXPECT_NEAR(b.cost, a.cost, 1e-14 * std::abs(a.cost));
  EXPECT_LT(relative_error(gradient_of(b), gradient_of(a)), 1e-12)
      << gradient_of(b).transpose() << " vs " << gradient_of(a).transpose();
  EXPECT_GT(gradient_of(a).norm(), 1e-3);
}

TEST(Rk4Sweep, TangentAndAdjointGiveTheSameGradient) {
  const Paper paper = paper_problem();
  for (const auto& c : kGolden) expect_modes_agree(paper, 50, c.x0, 7.3, param(c.l), c.dt);
  // Without stage_tangent (full derivatives), two parameters, fixed and dynamic sizes.
  const Oscillator oscillator;
  expect_modes_agree(oscillator, 40, Eigen::Vector2d(1.0, -0.5), 0.4, Eigen::Vector2d(2.0, 0.3),
                     2.5);
  const DynamicOscillator dynamic_oscillator;
  expect_modes_agree(dynamic_oscillator, 40, Eigen::VectorXd(Eigen::Vector2d(1.0, -0.5)), 0.4,
                     Eigen::VectorXd(Eigen::Vector2d(2.0, 0.3)), 2.5);
  // ∂t f and ∂t L from a time-dependent reference, through the full derivatives.
  const nidmpc::AutoDiffProblem<nidmpc::testing::TrackingModel> tracking;
  expect_modes_agree(tracking, 50, kPoseA, 7.3, param(0.1), 1.0);
  const nidmpc::testing::DecayProblem<5, 1> decay;
  expect_modes_agree(decay, 13, Eigen::Matrix<double, 5, 1>::LinSpaced(5, -0.3, 0.5), 0.1,
                     param(0.7), 2.0);
}

TEST(Rk4Sweep, FollowsAReplacedReference) {
  const auto robot = nidmpc::RobotProfile::gritsbot_x();
  const auto line = nidmpc::EllipseReference::line(0.1, 0.2, 0.15, -0.05, 1e-6);
  Paper problem(robot, {0.9, 1.0, 1e-9});
  Rk4Sweep<Paper> sweep(problem, 50);
  const Paper fresh(robot, {0.9, 1.0, 1e-9}, line);
  Rk4Sweep<Paper> expected(fresh, 50);
  const double before = sweep.evaluate(kPoseA, 0.0, param(0.05), 1.5).cost;
  problem.set_reference(line);
  const auto& r = sweep.evaluate(kPoseA, 0.0, param(0.05), 1.5);
  const auto& e = expected.evaluate(kPoseA, 0.0, param(0.05), 1.5);
  EXPECT_NE(r.cost, before);
  EXPECT_EQ(r.cost, e.cost);  // bit for bit: the same problem
  EXPECT_EQ(r.grad_p(0), e.grad_p(0));
  EXPECT_EQ(r.grad_dt, e.grad_dt);
}

TEST(Rk4Sweep, AutoPicksTheTangentForOneParameterWithAStageTangent) {
  EXPECT_EQ(Rk4Sweep<Paper>::kAutoGradient, Rk4Gradient::kTangent);
  EXPECT_EQ(Rk4Sweep<Oscillator>::kAutoGradient, Rk4Gradient::kAdjoint);  // m = 2, no tangent
  using Decay = nidmpc::testing::DecayProblem<5, 1>;
  EXPECT_EQ(Rk4Sweep<Decay>::kAutoGradient,
            Rk4Gradient::kAdjoint);  // no stage_tangent
  const Paper problem = paper_problem();
  EXPECT_EQ(Rk4Sweep<Paper>(problem, 10).gradient(), Rk4Gradient::kTangent);
  EXPECT_EQ(Rk4Sweep<Paper>(problem, 10, Rk4Gradient::kAdjoint).gradient(), Rk4Gradient::kAdjoint);
#if NIDMPC_HAS_EXCEPTIONS
  EXPECT_THROW(Rk4Sweep<Paper>(problem, 10, static_cast<Rk4Gradient>(7)), std::invalid_argument);
#else
  Rk4Sweep<Paper> bad(problem, 10, static_cast<Rk4Gradient>(7));
  EXPECT_EQ(bad.try_evaluate(kPoseA, 0.0, param(0.1), 1.0).status,
            nidmpc::SweepStatus::kInvalidInput);
  EXPECT_NE(std::string(bad.message()).find("gradient"), std::string::npos) << bad.message();
  nidmpc::clear_validation_error();
#endif
}

#if NIDMPC_WITH_CVODES
TEST(Rk4Sweep, CostConvergesToTheCvodesCostAtFourthOrder) {
  const Paper problem = paper_problem();
  CvodesSweep<Paper> reference(problem, tight());
  const double exact = reference.evaluate_cost(kPoseA, 0.0, param(0.1), 1.0);
  Rk4Sweep<Paper> coarse(problem, 20), fine(problem, 40);
  const double e1 = std::abs(coarse.evaluate_cost(kPoseA, 0.0, param(0.1), 1.0) - exact);
  const double e2 = std::abs(fine.evaluate_cost(kPoseA, 0.0, param(0.1), 1.0) - exact);
  EXPECT_GT(e1 / e2, 12.0);  // 2^4 = 16 for a fourth-order method
  EXPECT_LT(e1 / e2, 20.0);
}
#endif

TEST(AutoDiffProblem, DerivativesEqualTheHandWrittenPaperDerivatives) {
  const Paper hand = paper_problem();
  const nidmpc::AutoDiffProblem<nidmpc::testing::TrackingModel> automatic;
  Paper::Derivs a, b;
  // Mixed tolerance: relative where values are large, absolute where they vanish (w = 0).
  const auto near = [](const auto& u, const auto& v) {
    return (u - v).norm() <= 1e-10 * (1.0 + v.norm());
  };
  for (double t : {0.0, 2.5, 40.0}) {
    for (const Eigen::Vector3d& x : {kPoseA, kPoseB, Eigen::Vector3d(0.3, -0.1, 2.0)}) {
      hand.derivatives(x, param(0.07), t, a);
      automatic.derivatives(x, param(0.07), t, b);
      EXPECT_TRUE(near(a.f, b.f));
      EXPECT_NEAR(a.running_cost, b.running_cost, 1e-9 * std::abs(b.running_cost));
      EXPECT_TRUE(near(a.df_dx, b.df_dx));
      EXPECT_TRUE(near(a.df_dp, b.df_dp));
      EXPECT_TRUE(near(a.df_dt, b.df_dt));
      EXPECT_TRUE(near(a.dcost_dx, b.dcost_dx));
      EXPECT_TRUE(near(a.dcost_dp, b.dcost_dp));
      EXPECT_NEAR(a.dcost_dt, b.dcost_dt, 1e-9 * (1 + std::abs(b.dcost_dt)));
    }
  }
  EXPECT_DOUBLE_EQ(automatic.horizon_cost_derivative(2.0), hand.horizon_cost_derivative(2.0));
}

// Fixed sizes run on local work vectors, dynamic ones on members: the same sweep either way,
// also when the two kinds of call alternate on one sweep object.
TEST(Rk4Sweep, FixedAndDynamicSizesGiveTheSameSweep) {
  using Fixed = nidmpc::testing::DecayProblem<5, 1>;
  using Dynamic = nidmpc::testing::DecayProblem<Eigen::Dynamic, Eigen::Dynamic>;
  const Fixed fixed_problem;
  const Dynamic dynamic_problem;
  for (Rk4Gradient mode : kModes) {
    Rk4Sweep<Fixed> fixed(fixed_problem, 13, mode);
    Rk4Sweep<Dynamic> dynamic(dynamic_problem, 13, mode);
    const Eigen::VectorXd x0 = Eigen::VectorXd::LinSpaced(5, -0.3, 0.5);
    for (double l : {0.2, 0.7}) {
      const Eigen::VectorXd p = Eigen::VectorXd::Constant(1, l);
      for (double dt : {0.5, 2.0}) {
        const auto a = fixed.evaluate(Fixed::Types::State(x0), 0.1, Fixed::Types::Param(p), dt);
        const double cost_a =
            fixed.evaluate_cost(Fixed::Types::State(x0), 0.1, Fixed::Types::Param(p), dt);
        const auto b = dynamic.evaluate(x0, 0.1, p, dt);
        const double cost_b = dynamic.evaluate_cost(x0, 0.1, p, dt);
        EXPECT_NEAR(a.cost, b.cost, 1e-14 * std::abs(b.cost));
        EXPECT_NEAR(a.grad_p(0), b.grad_p(0), 1e-13 * std::abs(b.grad_p(0)));
        EXPECT_NEAR(a.grad_dt, b.grad_dt, 1e-13 * std::abs(b.grad_dt));
        EXPECT_NEAR(cost_a, a.cost, 1e-14 * std::abs(a.cost));
        EXPECT_NEAR(cost_b, b.cost, 1e-14 * std::abs(b.cost));
        EXPECT_GT(std::abs(b.grad_p(0)), 1e-3);  // a gradient that can tell them apart
      }
    }
  }
}

#if NIDMPC_WITH_CVODES
TEST(SecondSystem, BothBackendsMatchDifferencesWithTwoStatesAndTwoParameters) {
  const Oscillator problem;
  const Eigen::Vector2d x0(1.0, -0.5);
  const Eigen::Vector2d p(2.0, 0.3);
  CvodesSweep<Oscillator> cvodes(problem, tight());
  const Eigen::VectorXd g_cv = gradient_of(cvodes.evaluate(x0, 0.4, p, 2.5));
  EXPECT_LT(relative_error(g_cv, central_differences(cvodes, x0, 0.4, p, 2.5, 1e-5)), 1e-5);
  Rk4Sweep<Oscillator> rk4(problem, 40);
  const Eigen::VectorXd g_rk = gradient_of(rk4.evaluate(x0, 0.4, p, 2.5));
  EXPECT_LT(relative_error(g_rk, central_differences(rk4, x0, 0.4, p, 2.5, 1e-5)), 1e-8);
  EXPECT_LT(relative_error(g_rk, g_cv), 1e-4);  // RK4-40 is close to the continuous gradient
}
#endif

TEST(SecondSystem, DynamicSizesGiveTheSameGradientAsFixedSizes) {
  const Oscillator fixed;
  const DynamicOscillator dynamic;
  Rk4Sweep<Oscillator> a(fixed, 30);
  Rk4Sweep<DynamicOscillator> b(dynamic, 30);
  const Eigen::VectorXd x0 = Eigen::Vector2d(1.0, -0.5);
  const Eigen::VectorXd p = Eigen::Vector2d(2.0, 0.3);
  const auto& ra = a.evaluate(Eigen::Vector2d(1.0, -0.5), 0.0, Eigen::Vector2d(2.0, 0.3), 1.5);
  const auto& rb = b.evaluate(x0, 0.0, p, 1.5);
  EXPECT_NEAR(ra.cost, rb.cost, 1e-14);
  EXPECT_TRUE(ra.grad_p.isApprox(rb.grad_p, 1e-14));
  EXPECT_NEAR(ra.grad_dt, rb.grad_dt, 1e-14);
}

#if NIDMPC_WITH_CVODES
TEST(CvodesSweep, RepeatedCallsReinitialiseAndGiveIdenticalResults) {
  const Paper problem = paper_problem();
  CvodesSweep<Paper> sweep(problem);
  const auto first = sweep.evaluate(kPoseA, 0.0, param(0.1), 1.0);
  sweep.evaluate(kPoseB, 5.0, param(0.3), 3.0);
  const auto again = sweep.evaluate(kPoseA, 0.0, param(0.1), 1.0);
  EXPECT_DOUBLE_EQ(first.cost, again.cost);
  EXPECT_DOUBLE_EQ(first.grad_p(0), again.grad_p(0));
  EXPECT_DOUBLE_EQ(first.grad_dt, again.grad_dt);
}
#endif

#if NIDMPC_WITH_CVODES
TEST(CvodesSweep, DefaultToleranceGradientIsCloseToTight) {
  const Paper problem = paper_problem();
  CvodesSweep<Paper> sweep(problem);  // rtol 1e-6
  for (const auto& c : kGolden) {
    const auto& r = sweep.evaluate(c.x0, 0.0, param(c.l), c.dt);
    EXPECT_NEAR(r.grad_p(0), c.grad_l, 1e-4 * (1 + std::abs(c.grad_l)));
    EXPECT_NEAR(r.grad_dt, c.grad_dt, 1e-4 * (1 + std::abs(c.grad_dt)));
  }
}
#endif

}  // namespace

namespace {

// At (x, l = 0.06, t): the full derivatives, and the StageData, f and L that dynamics() records.
struct RecordedStage {
  Paper::Derivs d;
  Paper::StageData data;
  Eigen::Vector3d f;
  double cost = 0.0;
};

RecordedStage record_stage(const Paper& problem, const Eigen::Vector3d& x, double t) {
  RecordedStage r;
  problem.derivatives(x, param(0.06), t, r.d);
  Paper::TimeTerms tt;
  problem.time_terms(t, tt);
  problem.dynamics(x, param(0.06), tt, r.f, r.cost, r.data);
  return r;
}

TEST(TrackingProblem, StageAdjointEqualsTheJacobianProducts) {
  const Paper problem(nidmpc::RobotProfile::gritsbot_x(), {0.2, 1.5, 0.8});
  const Eigen::Vector3d bar_f(0.3, -1.2, 0.7);
  const double bar_cost = 0.45;
  for (double t : {0.0, 3.3}) {
    for (const Eigen::Vector3d& x : {kPoseA, kPoseB, Eigen::Vector3d(0.2, -0.1, 2.5)}) {
      const RecordedStage r = record_stage(problem, x, t);
      const Paper::Derivs& d = r.d;
      EXPECT_TRUE(r.f.isApprox(d.f, 1e-14));
      EXPECT_DOUBLE_EQ(r.cost, d.running_cost);
      Eigen::Vector3d bar_x;
      Eigen::Matrix<double, 1, 1> bar_p = param(0.25);  // accumulates onto what is there
      double bar_t = 0.0;
      problem.stage_adjoint(r.data, param(0.06), bar_f, bar_cost, bar_x, bar_p, bar_t);
      const Eigen::Vector3d expected_x = d.df_dx.transpose() * bar_f + bar_cost * d.dcost_dx;
      const double expected_p = 0.25 + d.df_dp.col(0).dot(bar_f) + bar_cost * d.dcost_dp(0);
      EXPECT_TRUE(bar_x.isApprox(expected_x, 1e-12)) << bar_x.transpose();
      EXPECT_NEAR(bar_p(0), expected_p, 1e-12 * std::abs(expected_p));
      EXPECT_NEAR(bar_t, d.df_dt.dot(bar_f) + bar_cost * d.dcost_dt, 1e-12);
    }
  }
}

TEST(TrackingProblem, StageTangentEqualsTheJacobianProducts) {
  const Paper problem(nidmpc::RobotProfile::gritsbot_x(), {0.2, 1.5, 0.8});
  Paper::Tangents dx;
  dx << 0.3, -0.4, -1.2, 0.9, 0.7, 0.25;
  const double dtime = 1.7;
  for (double t : {0.0, 3.3}) {
    for (const Eigen::Vector3d& x : {kPoseA, kPoseB, Eigen::Vector3d(0.2, -0.1, 2.5)}) {
      const RecordedStage r = record_stage(problem, x, t);
      const Paper::Derivs& d = r.d;
      Paper::Tangents df;
      Paper::Decision dcost;
      problem.stage_tangent(r.data, param(0.06), dx, dtime, df, dcost);
      // Column 0: along l (p' = 1, T' = 0); column 1: along Δt (p' = 0, T' = dtime).
      const Eigen::Vector3d expected_l = d.df_dx * dx.col(0) + d.df_dp.col(0);
      const Eigen::Vector3d expected_t = d.df_dx * dx.col(1) + dtime * d.df_dt;
      EXPECT_TRUE(df.col(0).isApprox(expected_l, 1e-12)) << df.col(0).transpose();
      EXPECT_TRUE(df.col(1).isApprox(expected_t, 1e-12)) << df.col(1).transpose();
      const double cost_l = d.dcost_dx.dot(dx.col(0)) + d.dcost_dp(0);
      const double cost_t = d.dcost_dx.dot(dx.col(1)) + dtime * d.dcost_dt;
      EXPECT_NEAR(dcost(0), cost_l, 1e-12 * (1 + std::abs(cost_l)));
      EXPECT_NEAR(dcost(1), cost_t, 1e-12 * (1 + std::abs(cost_t)));
    }
  }
}

}  // namespace
