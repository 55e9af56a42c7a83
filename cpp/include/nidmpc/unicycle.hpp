// SPDX-License-Identifier: MIT
// The NID map and the kinematics: R_l(θ), unicycle <-> NID point <-> wheels, saturations.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "nidmpc/detail/validate.hpp"
#include "nidmpc/robot.hpp"

namespace nidmpc {

// Poses are [x, y, theta] (m, m, rad); unicycle inputs [v, w] (m/s, rad/s); single-integrator
// velocities [vx, vy] (m/s); wheel speeds [left, right] (rad/s). Functions taking l require l > 0.

/// NID point x_si = Φ(x, l) = x̄ + l R(θ) e1 (paper Eq. (4)).
inline Eigen::Vector2d nid_point(const Eigen::Vector3d& pose, double l) {
  return {pose(0) + l * std::cos(pose(2)), pose(1) + l * std::sin(pose(2))};
}

/// R_l(θ) = [[cos θ, -l sin θ], [sin θ, l cos θ]], so that u_si = R_l(θ) u_x (paper Eq. (6)).
inline Eigen::Matrix2d rotation_l(double theta, double l) {
  const double c = std::cos(theta), s = std::sin(theta);
  Eigen::Matrix2d m;
  m << c, -l * s, s, l * c;
  return m;
}

/// R_l(θ)^{-1} = [[cos θ, sin θ], [-sin θ / l, cos θ / l]] (paper Eq. (9)); l > 0.
inline Eigen::Matrix2d rotation_l_inverse(double theta, double l) {
  detail::require_positive("l", l);
  const double c = std::cos(theta), s = std::sin(theta);
  Eigen::Matrix2d m;
  m << c, s, -s / l, c / l;
  return m;
}

/// u_x = R_l(θ)^{-1} u_si: unicycle [v, w] that moves the NID point with velocity u_si.
inline Eigen::Vector2d si_to_unicycle(const Eigen::Vector3d& pose, const Eigen::Vector2d& u_si,
                                      double l) {
  detail::require_positive("l", l);
  const double c = std::cos(pose(2)), s = std::sin(pose(2));
  return {c * u_si(0) + s * u_si(1), (-s * u_si(0) + c * u_si(1)) / l};
}

/// u_si = R_l(θ) u_x: velocity of the NID point under unicycle input [v, w].
inline Eigen::Vector2d unicycle_to_si(const Eigen::Vector3d& pose, const Eigen::Vector2d& u_x,
                                      double l) {
  return rotation_l(pose(2), l) * u_x;
}

/// Wheel speeds [left, right] from [v, w]: inverse of v = r_w/2 (ω_r + ω_l), w = r_w/l_w (ω_r -
/// ω_l).
inline Eigen::Vector2d unicycle_to_wheels(const Eigen::Vector2d& u_x, const RobotProfile& robot) {
  const double half = 0.5 * robot.base_length * u_x(1);
  return {(u_x(0) - half) / robot.wheel_radius, (u_x(0) + half) / robot.wheel_radius};
}

/// [v, w] from wheel speeds [left, right] (paper Eq. (10)).
inline Eigen::Vector2d wheels_to_unicycle(const Eigen::Vector2d& wheels,
                                          const RobotProfile& robot) {
  return {0.5 * robot.wheel_radius * (wheels(1) + wheels(0)),
          robot.wheel_radius / robot.base_length * (wheels(1) - wheels(0))};
}

/// Direction-preserving saturation: scales both wheels by one factor so that max |ω| <= limit,
/// which keeps the ratio v / w (the path's curvature).
inline Eigen::Vector2d saturate_scaled(const Eigen::Vector2d& wheels, double limit) {
  detail::require_positive("limit", limit);
  const double peak = wheels.cwiseAbs().maxCoeff();
  return peak > limit ? Eigen::Vector2d(wheels * (limit / peak)) : wheels;
}

/// Per-wheel clipping to [-limit, limit], as the Robotarium simulator does (changes curvature).
inline Eigen::Vector2d saturate_clipped(const Eigen::Vector2d& wheels, double limit) {
  detail::require_positive("limit", limit);
  return wheels.cwiseMax(-limit).cwiseMin(limit);
}

}  // namespace nidmpc
