// SPDX-License-Identifier: MIT
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <random>

#include "nidmpc/nidmpc.hpp"

namespace {

using nidmpc::RobotProfile;

TEST(StaticSelection, OptimalStaticLMatchesThePaperForTheGritsbot) {
  const double l_star = nidmpc::optimal_static_l(0.99, RobotProfile::gritsbot());
  EXPECT_NEAR(l_star, 0.0778, 5e-5);
}

TEST(StaticSelection, OptimalStaticLMinimisesTheAbstractionCost) {
  const auto robot = RobotProfile::gritsbot_x();
  for (double alpha : {0.5, 0.9, 0.99}) {
    const double l_star = nidmpc::optimal_static_l(alpha, robot);
    const double d_star = nidmpc::abstraction_cost(l_star, alpha, robot);
    EXPECT_LT(d_star, nidmpc::abstraction_cost(l_star * 1.01, alpha, robot));
    EXPECT_LT(d_star, nidmpc::abstraction_cost(l_star * 0.99, alpha, robot));
    EXPECT_DOUBLE_EQ(nidmpc::precision_cost(l_star), l_star);
    EXPECT_NEAR(nidmpc::maneuverability_cost(l_star, robot),
                robot.base_length * robot.max_speed / (robot.wheel_radius * l_star), 1e-12);
  }
}

TEST(Profiles, PresetsCarryThePublishedConstants) {
  const auto g = RobotProfile::gritsbot();
  EXPECT_DOUBLE_EQ(g.wheel_radius, 0.005);
  EXPECT_DOUBLE_EQ(g.base_length, 0.03);
  EXPECT_DOUBLE_EQ(g.max_speed, 0.1);
  const auto x = RobotProfile::gritsbot_x();
  EXPECT_DOUBLE_EQ(x.wheel_radius, 0.016);
  EXPECT_DOUBLE_EQ(x.base_length, 0.105);
  EXPECT_DOUBLE_EQ(x.max_speed, 0.2);
  EXPECT_DOUBLE_EQ(x.wheel_speed_limit, 12.5);
  EXPECT_DOUBLE_EQ(x.period, 0.033);
  const auto t = RobotProfile::gternal();
  EXPECT_DOUBLE_EQ(t.wheel_radius, 0.016);
  EXPECT_DOUBLE_EQ(t.base_length, 0.11);
  EXPECT_DOUBLE_EQ(t.max_speed, 0.2);
  EXPECT_DOUBLE_EQ(t.wheel_speed_limit, 12.5);
}

class RandomSamples : public ::testing::Test {
 protected:
  std::mt19937 rng{12345};
  std::uniform_real_distribution<double> unit{-1.0, 1.0};
};

TEST_F(RandomSamples, WheelDifferenceAndSumObeyPropsTwoAndThree) {
  const auto robot = RobotProfile::gritsbot();
  for (int i = 0; i < 10000; ++i) {
    const Eigen::Vector3d pose(unit(rng), unit(rng), M_PI * unit(rng));
    const double l = 0.01 + 0.5 * (unit(rng) + 1.0);
    Eigen::Vector2d u(unit(rng), unit(rng));
    if (u.norm() > 1.0) u /= u.norm();
    u *= robot.max_speed;  // ||u_si|| <= v̄
    const Eigen::Vector2d wheels =
        nidmpc::unicycle_to_wheels(nidmpc::si_to_unicycle(pose, u, l), robot);
    const double difference = std::abs(wheels(1) - wheels(0));
    const double sum = std::abs(wheels(1) + wheels(0));
    EXPECT_LE(difference, nidmpc::maneuverability_cost(l, robot) * (1 + 1e-12));
    EXPECT_LE(sum, 2.0 * robot.max_speed / robot.wheel_radius * (1 + 1e-12));
  }
}

TEST_F(RandomSamples, EveryMapRoundTrips) {
  const auto robot = RobotProfile::gritsbot_x();
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d pose(unit(rng), unit(rng), M_PI * unit(rng));
    const double l = 0.01 + (unit(rng) + 1.0);
    const Eigen::Vector2d u(unit(rng), unit(rng));
    const Eigen::Vector2d ux = nidmpc::si_to_unicycle(pose, u, l);
    EXPECT_TRUE(nidmpc::unicycle_to_si(pose, ux, l).isApprox(u, 1e-12));
    const Eigen::Vector2d wheels = nidmpc::unicycle_to_wheels(ux, robot);
    EXPECT_TRUE(nidmpc::wheels_to_unicycle(wheels, robot).isApprox(ux, 1e-12));
    const Eigen::Matrix2d r = nidmpc::rotation_l(pose(2), l);
    EXPECT_TRUE(
        (r * nidmpc::rotation_l_inverse(pose(2), l)).isApprox(Eigen::Matrix2d::Identity(), 1e-12));
    // The NID point lies at distance l along the heading (paper Eq. (12)).
    const Eigen::Vector2d xsi = nidmpc::nid_point(pose, l);
    EXPECT_NEAR((xsi - pose.head<2>()).norm(), l, 1e-12);
    EXPECT_NEAR(std::atan2(xsi(1) - pose(1), xsi(0) - pose(0)), std::remainder(pose(2), 2 * M_PI),
                1e-9);
  }
}

TEST(Unicycle, SiToUnicycleMatchesTheInverseOfRl) {
  const Eigen::Vector3d pose(0.1, -0.2, 0.7);
  const Eigen::Vector2d u(0.05, -0.03);
  const Eigen::Vector2d expected = nidmpc::rotation_l(0.7, 0.08).inverse() * u;
  EXPECT_TRUE(nidmpc::si_to_unicycle(pose, u, 0.08).isApprox(expected, 1e-14));
}

TEST(Saturation, ScalingKeepsCurvatureAndMeetsTheLimit) {
  const Eigen::Vector2d wheels(30.0, -10.0);
  const Eigen::Vector2d s = nidmpc::saturate_scaled(wheels, 12.5);
  EXPECT_DOUBLE_EQ(s.cwiseAbs().maxCoeff(), 12.5);
  EXPECT_NEAR(s(0) / s(1), wheels(0) / wheels(1), 1e-12);
  const Eigen::Vector2d inside(3.0, -4.0);
  EXPECT_EQ(nidmpc::saturate_scaled(inside, 12.5), inside);
}

TEST(Saturation, ClippingClipsEachWheelAlone) {
  const Eigen::Vector2d c = nidmpc::saturate_clipped(Eigen::Vector2d(30.0, -10.0), 12.5);
  EXPECT_DOUBLE_EQ(c(0), 12.5);
  EXPECT_DOUBLE_EQ(c(1), -10.0);
}

TEST(Reference, EllipseDerivativesMatchDifferences) {
  nidmpc::EllipseReference e;
  Eigen::Vector2d r0, r1, rd, rdd, rd0, rd1, tmp;
  const double t = 3.7, h = 1e-6;
  e.evaluate(t, tmp, rd, rdd);
  e.evaluate(t + h, r1, rd1, tmp);
  e.evaluate(t - h, r0, rd0, tmp);
  EXPECT_TRUE(((r1 - r0) / (2 * h)).isApprox(rd, 1e-8));
  EXPECT_TRUE(((rd1 - rd0) / (2 * h)).isApprox(rdd, 1e-7));
  e.evaluate(0.0, r0, rd0, tmp);
  EXPECT_TRUE(r0.isApprox(Eigen::Vector2d(0.4, 0.0)));
}

TEST(Reference, LineStartsOnItsAnchorWithItsVelocity) {
  const double omega = 1e-6;
  const Eigen::Vector2d anchor(0.3, -0.7);
  for (const Eigen::Vector2d& velocity :
       {Eigen::Vector2d(0.12, 0.05), Eigen::Vector2d(-0.2, 0.0), Eigen::Vector2d(0.0, -0.15),
        Eigen::Vector2d(-0.01, -0.3)}) {
    const auto e =
        nidmpc::EllipseReference::line(anchor(0), anchor(1), velocity(0), velocity(1), omega);
    const double speed = velocity.norm();
    EXPECT_DOUBLE_EQ(e.a, speed / omega);
    EXPECT_EQ(e.a, e.b);
    Eigen::Vector2d r, rdot, rddot;
    for (const double t : {0.0, 1.0, 5.0}) {
      e.evaluate(t, r, rdot, rddot);
      // A circle of radius speed / omega leaves the line by speed omega t^2 / 2; the centre is
      // a radius away, so the anchor is met to the rounding of the radius (1e-16 * 2e5 m).
      EXPECT_LE((r - anchor - velocity * t).norm(), speed * omega * t * t + 1e-10) << t;
      EXPECT_LE((rdot - velocity).norm(), speed * omega * t + 1e-15) << t;
    }
  }
  const auto point = nidmpc::EllipseReference::line(anchor(0), anchor(1), 0.0, 0.0, omega);
  Eigen::Vector2d r, rdot, rddot;
  point.evaluate(3.0, r, rdot, rddot);
  EXPECT_EQ(r, anchor);
  EXPECT_EQ(rdot, Eigen::Vector2d::Zero());
}

}  // namespace
