// SPDX-License-Identifier: MIT
#include "nidmpc/tracking_floor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <stdexcept>
#include <vector>

#include "nidmpc/nidmpc.hpp"
#include "test_problems.hpp"

namespace {

using nidmpc::Rk4Sweep;
using nidmpc::TrackingFloorSweep;
using nidmpc::testing::kPoseA;
using nidmpc::testing::kPoseB;
using nidmpc::testing::param;
using Paper = nidmpc::TrackingProblem<>;
using State = Paper::State;

// The paper's problem, and one with every setting the closed form uses away from its default:
// gain, horizon weight, β, robot, and an ellipse with phase, centre and its own axes and rate.
Paper paper_problem() { return Paper(nidmpc::RobotProfile::gritsbot(), {}); }
Paper other_problem() {
  nidmpc::EllipseReference ellipse{0.7, 0.3, 0.4, 0.8, 0.1, -0.2};
  return Paper(nidmpc::RobotProfile::gritsbot_x(), nidmpc::TrackingSettings{0.2, 0.5, 2.0},
               ellipse);
}

struct Case {
  State x0;
  double t0, l, dt;
};

std::vector<Case> cases() {
  return {{kPoseA, 0.0, 0.1, 1.0},
          {kPoseB, 0.0, 0.1, 1.0},
          {kPoseA, 3.0, 0.03, 4.0},
          {State(-0.3, 0.25, 2.5), 7.0, 0.4, 0.3},
          {State(1.0, -0.5, -4.0), -2.0, 0.2, 2.5}};
}

// The two sweeps discretise the same continuous J: both converge to one value as the steps grow
// (20000 steps agree to 1e-11 relative, gradients included), and at 50 steps the structural
// sweep's error is of the order of the general sweep's.
void expect_same_limit(const Paper& problem) {
  TrackingFloorSweep floor50(problem, 50), floor_fine(problem, 20000);
  Rk4Sweep<Paper> rk4_50(problem, 50), rk4_fine(problem, 20000);
  for (const Case& c : cases()) {
    const auto fine = floor_fine.evaluate(c.x0, c.t0, param(c.l), c.dt);
    const auto general = rk4_fine.evaluate(c.x0, c.t0, param(c.l), c.dt);
    const double scale = std::abs(fine.cost);
    EXPECT_NEAR(fine.cost, general.cost, 1e-11 * scale);
    EXPECT_NEAR(fine.grad_p(0), general.grad_p(0), 1e-9 * std::abs(general.grad_p(0)) + 1e-10);
    EXPECT_NEAR(fine.grad_dt, general.grad_dt, 1e-9 * std::abs(general.grad_dt) + 1e-10);
    const double floor_error = floor50.evaluate(c.x0, c.t0, param(c.l), c.dt).cost - fine.cost;
    const double rk4_error = rk4_50.evaluate(c.x0, c.t0, param(c.l), c.dt).cost - fine.cost;
    std::printf("  J %.12g: 50-step error, structural %.2e, general %.2e (relative)\n", fine.cost,
                floor_error / scale, rk4_error / scale);
    // Same accuracy class: measured from 1e-11 to 3e-5 relative on the resolved cases (the
    // structural one smaller in all but one, by at most 2.1x), and both about 1 where 50 steps
    // do not resolve the horizon (l = 0.03 m with gain 2 over 4 s).
    EXPECT_LE(std::abs(floor_error), 3.0 * std::abs(rk4_error) + 1e-9 * scale);
  }
}

TEST(TrackingFloorSweep, ConvergesToTheGeneralRk4SweepsLimit) {
  expect_same_limit(paper_problem());
}

TEST(TrackingFloorSweep, ConvergesToTheGeneralLimitWithOtherSettings) {
  expect_same_limit(other_problem());
}

// The gradient is the derivative of its own discrete J: fourth-order central differences.
TEST(TrackingFloorSweep, GradientIsTheDerivativeOfItsOwnValue) {
  for (const Paper& problem : {paper_problem(), other_problem()}) {
    TrackingFloorSweep sweep(problem, 50);
    for (const Case& c : cases()) {
      const auto g = sweep.evaluate(c.x0, c.t0, param(c.l), c.dt);
      auto cost = [&](double l, double dt) {
        return sweep.evaluate_cost(c.x0, c.t0, param(l), dt);
      };
      const double hl = 1e-4 * c.l, ht = 1e-4 * c.dt;
      const double dl = (-cost(c.l + 2 * hl, c.dt) + 8 * cost(c.l + hl, c.dt) -
                         8 * cost(c.l - hl, c.dt) + cost(c.l - 2 * hl, c.dt)) /
                        (12 * hl);
      const double ddt = (-cost(c.l, c.dt + 2 * ht) + 8 * cost(c.l, c.dt + ht) -
                          8 * cost(c.l, c.dt - ht) + cost(c.l, c.dt - 2 * ht)) /
                         (12 * ht);
      EXPECT_NEAR(g.grad_p(0), dl, 1e-7 * (std::abs(dl) + std::abs(g.cost / c.l)));
      EXPECT_NEAR(g.grad_dt, ddt, 1e-7 * (std::abs(ddt) + std::abs(g.cost / c.dt)));
      EXPECT_DOUBLE_EQ(g.cost, cost(c.l, c.dt));
    }
  }
}

// It drives the solver to the same optimum as the general sweep, to their discretisation error.
TEST(TrackingFloorSweep, SolverReachesTheGeneralSweepsOptimum) {
  const Paper problem = paper_problem();
  nidmpc::SolverSettings settings;
  settings.method = nidmpc::SolverMethod::kProjectedBfgs;
  settings.tolerance = 1e-7;
  settings.p_lower = Eigen::VectorXd::Constant(1, 0.01);
  settings.p_upper = Eigen::VectorXd::Constant(1, 0.5);
  settings.dt_lower = 0.05;
  settings.dt_upper = 5.0;
  for (const State& x0 : {State(kPoseA), State(kPoseB)}) {
    nidmpc::Solver<TrackingFloorSweep> floor(settings, problem, 50);
    nidmpc::Solver<Rk4Sweep<Paper>> general(settings, problem, 50);
    const auto a = floor.solve(x0, 0.0, param(0.1), 1.0);
    const auto b = general.solve(x0, 0.0, param(0.1), 1.0);
    ASSERT_EQ(a.status, nidmpc::SolverStatus::kConverged);
    ASSERT_EQ(b.status, nidmpc::SolverStatus::kConverged);
    EXPECT_NEAR(a.cost, b.cost, 1e-6 * b.cost);
    EXPECT_NEAR(a.p(0), b.p(0), 1e-4);
    EXPECT_NEAR(a.dt, b.dt, 1e-2);
  }
}

TEST(TrackingFloorSweep, RejectsBadInputByName) {
  const Paper problem = paper_problem();
  EXPECT_THROW(TrackingFloorSweep(problem, 0), std::invalid_argument);
  TrackingFloorSweep sweep(problem, 50);
  try {
    sweep.evaluate(kPoseA, 0.0, param(-0.1), 1.0);
    FAIL() << "l < 0 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find('l'), std::string::npos);
  }
  EXPECT_THROW(sweep.evaluate(kPoseA, 0.0, param(0.1), 0.0), std::invalid_argument);
  EXPECT_THROW(sweep.evaluate_cost(State(NAN, 0.0, 0.0), 0.0, param(0.1), 1.0),
               std::invalid_argument);
}

// The lanes give each robot what its own TrackingFloorSweep gives: to the bit where
// NIDMPC_FLOOR_LANES_EXACT (GCC: x86-64 without FMA, the default target and the AVX2 copy the
// lanes dispatch to; AArch64 and armhf, whose kernel is compiled without contraction), else
// within a rounding (before contraction was turned off, AArch64 differed by 6.8e-13 relative at
// worst over 6000 values; x86-64 with -march=native by nothing).
#if NIDMPC_FLOOR_LANES_EXACT
constexpr bool kExactLanes = true;
#else
constexpr bool kExactLanes = false;
#endif

bool same(double a, double b) {
  if (kExactLanes) return std::memcmp(&a, &b, sizeof a) == 0;
  return std::abs(a - b) <= 5e-12 * std::max(1.0, std::abs(b));
}

// Random problems (reference, settings, robot) and inputs, a few of them bad, in batches of every
// size from 1 to 4.
TEST(TrackingFloorLanes, EachLaneIsItsRobotsOwnSweep) {
  std::mt19937 gen(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  constexpr int kW = 4;
  nidmpc::TrackingFloorLanes<kW> lanes(50);
  int compared = 0, invalid = 0;
  for (int batch = 0; batch < 400; ++batch) {
    const int count = 1 + batch % kW;
    std::vector<Paper> problems;
    for (int i = 0; i < count; ++i) {
      nidmpc::EllipseReference e{0.4 + 0.3 * u(gen),  0.2 + 0.1 * u(gen),
                                 0.1 + 0.05 * u(gen), u(gen),
                                 0.2 * u(gen),        0.2 * u(gen)};
      problems.emplace_back(
          i % 2 ? nidmpc::RobotProfile::gritsbot() : nidmpc::RobotProfile::gritsbot_x(),
          nidmpc::TrackingSettings{0.01 + 0.005 * u(gen), 1.0 + 0.2 * u(gen), 1.0 + 0.3 * u(gen)},
          e);
    }
    State x[kW];
    const Paper* p[kW];
    const State* xp[kW];
    double t0[kW], l[kW], dt[kW];
    for (int i = 0; i < count; ++i) {
      x[i] = State(u(gen), u(gen), 3.0 * u(gen));
      t0[i] = 5.0 * u(gen);
      l[i] = 0.26 + 0.24 * u(gen);
      dt[i] = 2.5 + 2.4 * u(gen);
      if (batch % 37 == 5 && i == count - 1) x[i](2) = NAN;  // bad input in some lane
      if (batch % 41 == 9 && i == 0) dt[i] = -1.0;
      p[i] = &problems[static_cast<std::size_t>(i)];
      xp[i] = &x[i];
    }
    nidmpc::SweepResult<1> out[kW];
    lanes.try_evaluate(count, p, xp, t0, l, dt, out);
    for (int i = 0; i < count; ++i) {
      TrackingFloorSweep own(*p[i], 50);
      const auto& r = own.try_evaluate(x[i], t0[i], param(l[i]), dt[i]);
      ASSERT_EQ(out[i].status, r.status) << "batch " << batch << " lane " << i;
      if (r.status != nidmpc::SweepStatus::kOk) {
        ++invalid;
        continue;
      }
      EXPECT_TRUE(same(out[i].cost, r.cost)) << out[i].cost << " vs " << r.cost;
      EXPECT_TRUE(same(out[i].grad_p(0), r.grad_p(0))) << out[i].grad_p(0) << " vs " << r.grad_p(0);
      EXPECT_TRUE(same(out[i].grad_dt, r.grad_dt)) << out[i].grad_dt << " vs " << r.grad_dt;
      ++compared;
    }
  }
  EXPECT_GT(compared, 900);
  EXPECT_GE(invalid, 15);
}

// Steps that turn the heading by more than π/4 take the full sin and cos lane by lane; the
// lanes still match their robots (one lane with a long, fast horizon beside ordinary ones).
TEST(TrackingFloorLanes, LargeTurnsInOneLaneOnly) {
  const Paper problem = other_problem();
  nidmpc::TrackingFloorLanes<4> lanes(3);
  State x[4] = {kPoseA, kPoseB, State(0.1, 0.2, 0.3), State(-2.0, 1.5, -3.0)};
  const Paper* p[4] = {&problem, &problem, &problem, &problem};
  const State* xp[4] = {&x[0], &x[1], &x[2], &x[3]};
  double t0[4] = {0.0, 1.0, 2.0, 3.0}, l[4] = {0.1, 0.2, 0.3, 0.011}, dt[4] = {0.1, 0.2, 0.3, 5.0};
  nidmpc::SweepResult<1> out[4];
  lanes.try_evaluate(4, p, xp, t0, l, dt, out);
  for (int i = 0; i < 4; ++i) {
    TrackingFloorSweep own(problem, 3);
    const auto& r = own.evaluate(x[i], t0[i], param(l[i]), dt[i]);
    ASSERT_EQ(out[i].status, nidmpc::SweepStatus::kOk);
    EXPECT_TRUE(same(out[i].cost, r.cost)) << i;
    EXPECT_TRUE(same(out[i].grad_p(0), r.grad_p(0))) << i;
    EXPECT_TRUE(same(out[i].grad_dt, r.grad_dt)) << i;
  }
}

// The copy the lanes dispatch to (AVX2 on x86-64 processors that have it) and the one compiled
// for the build's own target give the same bits: neither fuses a multiply and an add.
TEST(TrackingFloorLanes, DispatchedCopyMatchesTheBaseline) {
  using V = nidmpc::detail::LaneVector<4>::type;
  using L = nidmpc::detail::FloorLanes<V>;
  const Paper problem = other_problem();
  nidmpc::detail::FloorInput<V> in;
  const double weight = nidmpc::detail::floor_wheel_weight(problem);
  const State x[4] = {kPoseA, kPoseB, State(0.1, 0.2, 0.3), State(-2.0, 1.5, -3.0)};
  for (int i = 0; i < 4; ++i) {
    nidmpc::detail::floor_input(problem, weight, x[i], 0.5 * i, 0.05 + 0.1 * i, 0.5 + i, in, i);
  }
  nidmpc::detail::FloorOutput<V> dispatched, baseline;
  nidmpc::detail::floor_lanes_sweep(in, 50, dispatched);
  nidmpc::detail::tracking_floor_sweep<V, true>(in, 50, baseline);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(L::at(dispatched.cost, i), L::at(baseline.cost, i)) << i;
    EXPECT_EQ(L::at(dispatched.grad_l, i), L::at(baseline.grad_l, i)) << i;
    EXPECT_EQ(L::at(dispatched.grad_dt, i), L::at(baseline.grad_dt, i)) << i;
  }
}

TEST(TrackingFloorLanes, RejectsBadSteps) {
  EXPECT_THROW(nidmpc::TrackingFloorLanes<4>(0), std::invalid_argument);
  EXPECT_THROW(nidmpc::TrackingFloorLanes<2>(TrackingFloorSweep::kMaxSteps + 1),
               std::invalid_argument);
}

}  // namespace
