// SPDX-License-Identifier: MIT
#include "gritsbot_sim/wheels.hpp"

#include <algorithm>
#include <cmath>

namespace gritsbot_sim {

WheelController::WheelController(WheelModel model, const WheelParams& params)
    : model_(model), params_(params) {
  lag_alpha_ = 1.0 - std::exp(-WheelParams::kTick / params_.lag_tau);
  plant_a_ = std::exp(-WheelParams::kTick / params_.motor_tau);
  // Velocity-form PI whose zero cancels the plant pole: kp/(kp+ki) = a, and whose closed-loop
  // pole is 1 - (kp+ki) b with b = (1-a) * limit/255.
  const double b = (1.0 - plant_a_) * params_.limit / WheelParams::kPwmMax;
  const double gain = (1.0 - params_.closed_loop_pole) / b;
  kp_ = plant_a_ * gain;
  ki_ = (1.0 - plant_a_) * gain;
}

void WheelController::step(double set_point) {
  const double limit = params_.limit;
  const double sp = std::clamp(set_point, -limit, limit);
  if (model_ == WheelModel::kLag) {
    // Speed first, then command: keeps |speed change per tick| <= slew_per_tick().
    speed_ += (command_ - speed_) * lag_alpha_;
    const double slew = params_.slew_per_tick();
    command_ += std::clamp(sp - command_, -slew, slew);
  } else {
    const double error = sp - speed_;
    double delta = kp_ * (error - prev_error_) + ki_ * error;
    delta = std::clamp(delta, -WheelParams::kPwmSlew, WheelParams::kPwmSlew);
    command_ = std::clamp(command_ + delta, -WheelParams::kPwmMax, WheelParams::kPwmMax);
    prev_error_ = error;
    speed_ = plant_a_ * speed_ + (1.0 - plant_a_) * (command_ / WheelParams::kPwmMax) * limit;
  }
  speed_ = std::clamp(speed_, -limit, limit);
}

void WheelController::coast() {
  command_ = 0.0;
  prev_error_ = 0.0;
  speed_ *= std::exp(-WheelParams::kTick / WheelParams::kCoastTau);
  if (std::abs(speed_) < WheelParams::kCoastRest) speed_ = 0.0;
}

void WheelController::brake() {
  speed_ = 0.0;
  command_ = 0.0;
  prev_error_ = 0.0;
}

}  // namespace gritsbot_sim
