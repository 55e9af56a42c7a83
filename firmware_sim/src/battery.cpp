// SPDX-License-Identifier: MIT
#include "gritsbot_sim/battery.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

namespace gritsbot_sim {

Battery::Battery(const BatteryParams& params, double soc)
    : params_(params), soc_(std::isfinite(soc) ? std::clamp(soc, 0.0, 1.0) : 1.0) {}

double Battery::open_circuit_voltage(double soc) {
  static constexpr std::array<std::pair<double, double>, 6> kCurve{
      {{0.0, 3.30}, {0.05, 3.50}, {0.2, 3.70}, {0.5, 3.82}, {0.8, 4.00}, {1.0, 4.20}}};
  const double s = std::clamp(soc, 0.0, 1.0);
  for (std::size_t i = 1; i < kCurve.size(); ++i) {
    if (s <= kCurve[i].first) {
      const auto [s0, v0] = kCurve[i - 1];
      const auto [s1, v1] = kCurve[i];
      return v0 + (v1 - v0) * (s - s0) / (s1 - s0);
    }
  }
  return kCurve.back().second;
}

double Battery::load_current_ma(double left, double right) const {
  return params_.idle_current_ma +
         params_.current_per_wheel_speed_ma * (std::fabs(left) + std::fabs(right));
}

void Battery::drain(double left, double right, double dt, bool charging) {
  double net_ma = load_current_ma(left, right);
  if (charging) net_ma -= params_.charge_current_ma;
  const double used_mah = net_ma * dt / 3600.0;
  soc_ = std::clamp(soc_ - used_mah / params_.capacity_mah, 0.0, 1.0);
}

BatteryReading Battery::read(double left, double right) const {
  BatteryReading r;
  r.current_ma = load_current_ma(left, right);
  r.volts = open_circuit_voltage(soc_) - r.current_ma / 1000.0 * params_.internal_resistance;
  r.power_mw = r.volts * r.current_ma;
  return r;
}

}  // namespace gritsbot_sim
