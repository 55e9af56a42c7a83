// SPDX-License-Identifier: MIT
#pragma once

namespace gritsbot_sim {

/// One Li-ion cell with an internal resistance (docs/protocol.md §8).
struct BatteryParams {
  double capacity_mah = 2000.0;
  double internal_resistance = 0.12;  ///< ohm
  double idle_current_ma = 150.0;
  double current_per_wheel_speed_ma = 20.0;  ///< mA per rad/s of each wheel
  double charge_current_ma = 500.0;
};

/// What the INA260 and the ADC read at one instant.
struct BatteryReading {
  double volts = 0.0;       ///< terminal voltage (V)
  double current_ma = 0.0;  ///< load current (mA)
  double power_mw = 0.0;    ///< volts * current_ma (mW)
};

/// Invariant: 0 <= soc() <= 1.
class Battery {
 public:
  explicit Battery(const BatteryParams& params = {}, double soc = 1.0);

  /// Load current (mA) for wheel speeds (rad/s).
  double load_current_ma(double left, double right) const;
  /// Drains (or, when charging, charges) for dt s at the load of those wheel speeds.
  void drain(double left, double right, double dt, bool charging);
  BatteryReading read(double left, double right) const;
  /// Open-circuit voltage (V) at state of charge soc in [0, 1].
  static double open_circuit_voltage(double soc);
  double soc() const { return soc_; }

 private:
  BatteryParams params_;
  double soc_;
};

}  // namespace gritsbot_sim
