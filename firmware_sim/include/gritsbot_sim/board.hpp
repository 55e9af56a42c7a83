// SPDX-License-Identifier: MIT
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "gritsbot_sim/battery.hpp"
#include "gritsbot_sim/framer.hpp"
#include "gritsbot_sim/profile.hpp"
#include "gritsbot_sim/wheels.hpp"

namespace gritsbot_sim {

struct BoardConfig {
  RobotProfile profile = gritsbot_x_profile();
  WheelModel wheel_model = WheelModel::kLag;
  bool extensions = true;  ///< serve the `wheels` write and the `encoders` read
  bool charging = false;   ///< charge_status reads true and the battery charges
  double battery_soc = 1.0;
  BatteryParams battery{};
};

struct Rgb {
  int r = 0;
  int g = 0;
  int b = 0;
};

/// The firmware of one GRITSbot X class motor board, advanced by explicit emulated time: framer,
/// request handling, watchdog, 100 Hz wheel loop, battery and encoders (docs/protocol.md).
/// No OS calls. Invariants: time never goes back; the wheels are at rest from the moment
/// kWatchdogTimeout has passed since the last served write (and before the first one).
class Board {
 public:
  static constexpr double kTick = WheelParams::kTick;  ///< wheel loop period (s)
  static constexpr double kWatchdogTimeout = 0.5;      ///< s without a served write

  explicit Board(const BoardConfig& config = {});

  /// Bytes that arrived at now(); every request they complete is answered into the outbox.
  void receive(std::string_view bytes);
  /// Runs the board up to emulated time t (s); earlier or non-finite t is ignored.
  void advance_to(double t);
  /// The next time at which the board's state changes by itself (tick, watchdog, idle timeout).
  double next_event_time() const;

  /// Takes the oldest unsent reply; false if there is none.
  bool pop_reply(std::string& reply);
  std::size_t pending_replies() const { return outbox_.size(); }

  double now() const { return now_; }
  WheelPair set_points() const { return set_points_; }
  WheelPair wheel_speeds() const { return {left_.speed(), right_.speed()}; }
  /// Lag model: slew-limited speed commands (rad/s); PI model: PWM duties (counts).
  WheelPair wheel_commands() const { return {left_.command(), right_.command()}; }
  WheelPair wheel_angles() const { return angles_; }
  /// Cumulative counts [left, right], positive when the wheel drives forward.
  std::array<std::int64_t, 2> encoder_counts() const;
  BatteryReading battery_reading() const;
  const Battery& battery() const { return battery_; }
  Rgb left_led() const { return left_led_; }
  Rgb right_led() const { return right_led_; }
  bool braked() const { return braked_; }
  std::optional<double> last_write_time() const { return last_write_; }
  std::uint64_t ticks() const { return ticks_; }
  const Framer& framer() const { return framer_; }
  const BoardConfig& config() const { return config_; }

 private:
  std::string handle_message(std::string_view text);
  std::optional<std::string> read_iface(const std::string& iface) const;
  bool write_iface(const std::string& iface, const class JsonValue& body);
  void integrate(double dt);
  void brake();
  void process_frames();

  BoardConfig config_;
  Framer framer_;
  std::vector<Framer::Frame> frames_;
  std::deque<std::string> outbox_;
  WheelController left_;
  WheelController right_;
  WheelPair set_points_;
  WheelPair angles_;
  Battery battery_;
  Rgb left_led_;
  Rgb right_led_;
  double now_ = 0.0;
  std::uint64_t ticks_ = 0;
  bool braked_ = true;
  std::optional<double> last_write_;
};

}  // namespace gritsbot_sim
