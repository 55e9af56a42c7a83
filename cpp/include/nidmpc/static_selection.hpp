// SPDX-License-Identifier: MIT
// The static choice of l: precision and maneuverability costs, l* (paper Eqs. (20)-(28)).
#pragma once

#include <cmath>

#include "nidmpc/detail/validate.hpp"
#include "nidmpc/robot.hpp"

namespace nidmpc {

/// Precision cost D1(l) = l: the averaged distance between the robot and its NID point
/// (paper Eq. (20)); l in m.
inline double precision_cost(double l) {
  detail::require_positive("l", l);
  return l;
}

/// Maneuverability cost D2(l) = l_w v̄ / (r_w l) (paper Eq. (27)), the bound of Prop. 2 on
/// |ω_r - ω_l| (rad/s), with the typo λ read as l.
inline double maneuverability_cost(double l, const RobotProfile& robot) {
  detail::require_positive("l", l);
  return robot.base_length * robot.max_speed / (robot.wheel_radius * l);
}

/// D(l) = α D1(l) + (1 - α) D2(l) (paper Eq. (28)); α in (0, 1).
inline double abstraction_cost(double l, double alpha, const RobotProfile& robot) {
  detail::require_in_open_unit("alpha", alpha);
  return alpha * precision_cost(l) + (1.0 - alpha) * maneuverability_cost(l, robot);
}

/// l* = sqrt((1 - α)/α · l_w v̄ / r_w), the minimiser of D (paper Prop. 4, Eq. (30)).
inline double optimal_static_l(double alpha, const RobotProfile& robot) {
  detail::require_in_open_unit("alpha", alpha);
  robot.validate();
  return std::sqrt((1.0 - alpha) / alpha * robot.base_length * robot.max_speed /
                   robot.wheel_radius);
}

}  // namespace nidmpc
