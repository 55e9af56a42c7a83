// SPDX-License-Identifier: MIT
// RobotProfile: wheel radius, base length, speed limits and period of a differential drive.
#pragma once

#include "nidmpc/detail/validate.hpp"

namespace nidmpc {

/// Physical profile of a differential-drive robot (paper Sec. II, Eq. of the differential drive).
/// Invariant after validate(): every field is finite and > 0.
struct RobotProfile {
  double wheel_radius = 0.005;      ///< r_w (m)
  double base_length = 0.03;        ///< l_w, distance between the wheels (m)
  double max_speed = 0.1;           ///< v̄, bound on ||u_si|| used by Props. 2-4 (m/s)
  double wheel_speed_limit = 20.0;  ///< per-wheel speed limit (rad/s)
  double period = 0.033;            ///< control period (s)

  /// The paper's GRITSbot: r_w = 0.005 m, l_w = 0.03 m, v̄ = 0.1 m/s, wheel limit v̄ / r_w = 20
  /// rad/s.
  static RobotProfile gritsbot() { return {0.005, 0.03, 0.1, 20.0, 0.033}; }

  /// The GRITSbot X of today's Robotarium: r_w = 0.016 m, l_w = 0.105 m, 0.2 m/s, 12.5 rad/s.
  static RobotProfile gritsbot_x() { return {0.016, 0.105, 0.2, 12.5, 0.033}; }

  /// The GTernal, the current Robotarium robot: r_w = 0.016 m, l_w = 0.11 m, 0.2 m/s, 12.5 rad/s.
  static RobotProfile gternal() { return {0.016, 0.11, 0.2, 12.5, 0.033}; }

  /// Throws std::invalid_argument naming the first field that is not finite and positive.
  void validate() const {
    detail::require_positive("wheel_radius", wheel_radius);
    detail::require_positive("base_length", base_length);
    detail::require_positive("max_speed", max_speed);
    detail::require_positive("wheel_speed_limit", wheel_speed_limit);
    detail::require_positive("period", period);
  }
};

}  // namespace nidmpc
