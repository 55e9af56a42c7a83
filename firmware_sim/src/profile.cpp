// SPDX-License-Identifier: MIT
#include "gritsbot_sim/profile.hpp"

namespace gritsbot_sim {

RobotProfile gritsbot_x_profile() { return RobotProfile{}; }

RobotProfile gternal_profile() {
  RobotProfile p;
  p.name = "gternal";
  p.axle_length = 0.11;
  p.counts_per_rev = 28.0 * 100.0;
  return p;
}

RobotProfile gritsbot_profile() {
  RobotProfile p;
  p.name = "gritsbot";
  p.wheel_radius = 0.005;
  p.axle_length = 0.03;
  p.wheel_limit = 20.0;
  return p;
}

std::optional<RobotProfile> profile_by_name(std::string_view name) {
  if (name == "gritsbot-x") return gritsbot_x_profile();
  if (name == "gternal") return gternal_profile();
  if (name == "gritsbot") return gritsbot_profile();
  return std::nullopt;
}

WheelPair unicycle_to_wheels(const RobotProfile& p, double v, double w) {
  const double half = w * p.axle_length / 2.0;
  return WheelPair{(v - half) / p.wheel_radius, (v + half) / p.wheel_radius};
}

Unicycle wheels_to_unicycle(const RobotProfile& p, const WheelPair& wheels) {
  return Unicycle{p.wheel_radius * (wheels.right + wheels.left) / 2.0,
                  p.wheel_radius * (wheels.right - wheels.left) / p.axle_length};
}

}  // namespace gritsbot_sim
