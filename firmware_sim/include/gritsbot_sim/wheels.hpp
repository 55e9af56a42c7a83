// SPDX-License-Identifier: MIT
#pragma once

namespace gritsbot_sim {

enum class WheelModel { kLag, kPi };

/// Parameters of one wheel's speed loop, derived from the wheel limit (docs/protocol.md §7).
struct WheelParams {
  static constexpr double kTick = 0.01;       ///< wheel loop period (s)
  static constexpr double kPwmMax = 255.0;    ///< PWM full scale (counts)
  static constexpr double kPwmSlew = 50.0;    ///< max PWM change per tick (counts), GTernal
  static constexpr double kCoastTau = 0.02;   ///< s, run-down of an undriven geared wheel (model)
  static constexpr double kCoastRest = 0.05;  ///< rad/s below which a coasting wheel is at rest
  double limit = 12.5;                        ///< rad/s
  double lag_tau = 0.05;                      ///< lag model time constant (s)
  double motor_tau = 0.03;                    ///< PI model plant time constant (s)
  double closed_loop_pole = 0.8;              ///< PI model closed-loop pole per tick

  /// Lag model: max change of the speed command per tick (rad/s) = limit * 50/255.
  double slew_per_tick() const { return limit * kPwmSlew / kPwmMax; }
};

/// One wheel: its speed loop (lag or PI) and the wheel's speed. Invariant: |speed()| <= limit.
class WheelController {
 public:
  WheelController() = default;
  WheelController(WheelModel model, const WheelParams& params);

  /// One 10 ms tick toward set_point (rad/s; clipped to the limit).
  void step(double set_point);
  /// Brake: speed, command and controller state to zero at once.
  void brake();
  /// One 10 ms tick with the drive disabled: command and controller state to zero, the wheel
  /// runs down with kCoastTau and is at rest below kCoastRest.
  void coast();

  double speed() const { return speed_; }
  /// Lag model: the slew-limited speed command (rad/s). PI model: the PWM duty (counts).
  double command() const { return command_; }
  WheelModel model() const { return model_; }
  const WheelParams& params() const { return params_; }

 private:
  WheelModel model_ = WheelModel::kLag;
  WheelParams params_{};
  double speed_ = 0.0;
  double command_ = 0.0;
  double prev_error_ = 0.0;
  double lag_alpha_ = 0.0;  // 1 - exp(-tick/lag_tau)
  double plant_a_ = 0.0;    // exp(-tick/motor_tau)
  double kp_ = 0.0;
  double ki_ = 0.0;
};

}  // namespace gritsbot_sim
