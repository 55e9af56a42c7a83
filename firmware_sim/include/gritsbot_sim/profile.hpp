// SPDX-License-Identifier: MIT
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace gritsbot_sim {

/// Geometry and limits of one robot (docs/protocol.md §5, §7).
struct RobotProfile {
  std::string name = "gritsbot-x";
  double wheel_radius = 0.016;            ///< r_w (m)
  double axle_length = 0.105;             ///< l_w (m)
  double wheel_limit = 12.5;              ///< |wheel speed| limit (rad/s)
  double counts_per_rev = 28.0 * 100.37;  ///< encoder counts per wheel revolution
};

/// GRITSbot X (gritsbot_2 / gritsbot_3 firmware).
RobotProfile gritsbot_x_profile();
/// GTernal (the current Robotarium robot): r_w 0.016 m, l_w 0.11 m, 12.5 rad/s, 28 x 100 counts.
RobotProfile gternal_profile();
/// The paper's original GRITSbot: r_w 0.005 m, l_w 0.03 m, 20 rad/s.
RobotProfile gritsbot_profile();
/// Profile by its command-line name ("gritsbot-x", "gternal", "gritsbot"), or nullopt.
std::optional<RobotProfile> profile_by_name(std::string_view name);

/// Wheel set-points for a unicycle command: left = (v - w l_w/2)/r_w, right = (v + w l_w/2)/r_w.
struct WheelPair {
  double left = 0.0;   ///< rad/s
  double right = 0.0;  ///< rad/s
};
WheelPair unicycle_to_wheels(const RobotProfile& p, double v, double w);

/// Unicycle velocity of wheel speeds: v = r_w (wr + wl)/2 (m/s), w = r_w (wr - wl)/l_w (rad/s).
struct Unicycle {
  double v = 0.0;
  double w = 0.0;
};
Unicycle wheels_to_unicycle(const RobotProfile& p, const WheelPair& wheels);

}  // namespace gritsbot_sim
