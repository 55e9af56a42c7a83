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

/// Which firmware the board runs (docs/protocol.md, "Board variants").
enum class Variant {
  kGritsbotX,   ///< GRITSbot X: USB serial, no input clear, brakes on a zero command
  kGritsbotX3,  ///< GRITSbot X3: UART, input cleared per read, INA260 reads, coasts on zero
  kGternal,     ///< GTernal: UART, PID in an ISR, coast deadband, fast_charge, ToF and IMU reads
};

/// The command-line name of a variant ("gritsbot-x", "gritsbot-x3", "gternal").
std::string_view variant_name(Variant variant);
/// The variant of a command-line name, or nullopt.
std::optional<Variant> variant_by_name(std::string_view name);
/// Boot silence of the variant's setup() (s): 2.56 (X, X3), 5.12 (GTernal).
double default_boot_time(Variant variant);
/// The robot profile a variant implies: gritsbot-x for X and X3, gternal for GTernal.
RobotProfile default_profile(Variant variant);
/// The wheel model a variant implies: the lag prefilter for X and X3, the PID for GTernal.
WheelModel default_wheel_model(Variant variant);

/// Appends value as ArduinoJson 5 writes a float on the boards (docs/protocol.md, "Numbers"):
/// `4125` for 4125.0, at most 6 decimals, NaN and Infinity as bare tokens.
void append_arduinojson_float(std::string& out, double value);

struct BoardConfig {
  Variant variant = Variant::kGritsbotX;
  RobotProfile profile = gritsbot_x_profile();
  WheelModel wheel_model = WheelModel::kLag;
  bool extensions = true;  ///< serve nidmpc's `wheels` write and `encoders`/`nidmpc_ext` reads
  bool charging = false;   ///< charge_status reads true and the battery charges
  double battery_soc = 1.0;
  double boot_time = 0.0;  ///< s from t = 0 during which the board serves nothing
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
/// kWatchdogTimeout has passed since the last write entry (recognised or not; and before the
/// first one), unless a parse was open then (the check runs once it returns) or the GTernal is in
/// fast-charge mode (its loop no longer checks).
class Board {
 public:
  static constexpr double kTick = WheelParams::kTick;  ///< wheel loop period (s)
  static constexpr double kWatchdogTimeout = 0.5;      ///< s without a write entry
  static constexpr std::size_t kParsePool = 2048;      ///< StaticJsonBuffer<2048> (bytes)
  static constexpr std::size_t kMaxDepth = 10;         ///< ArduinoJson 5's nesting limit
  static constexpr std::size_t kMaxBootBuffer = 4096;  ///< USB bytes kept while booting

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
  bool booted() const { return now_ >= config_.boot_time; }
  bool fast_charging() const { return fast_charging_; }
  /// Fault: from now on `motor` and `wheels` writes are acknowledged (and feed the watchdog) but
  /// leave the set-points as they are, as a board whose motor driver no longer takes commands.
  void ignore_motion() { ignore_motion_ = true; }
  bool ignoring_motion() const { return ignore_motion_; }
  /// The ArduinoJson 5 pool a parsed message would take (docs/protocol.md, "Parse pool").
  static std::size_t pool_cost(const class JsonValue& value);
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
  void check_watchdog();
  void tick();
  void check_fast_charge();
  bool parse_blocked() const { return framer_.in_message(); }
  void set_motor(double v, double w);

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
  bool idle_ = true;  // the command is the variant's "no motion" (brake on X, coast on X3/GTernal)
  double v_ = 0.0;
  double w_ = 0.0;
  int method_ = -1;  // ArduinoJson firmware's _method: -1 at boot, 0 read, 1 write; kept
  bool fast_charging_ = false;
  bool ignore_motion_ = false;
  double next_charge_check_ = 0.0;
  std::array<double, 30> volt_history_{};  // mV, one sample per second in fast-charge mode
  std::size_t volt_index_ = 0;
  std::string boot_input_;  // USB: bytes that arrived while booting, read once booted
  std::optional<double> last_write_;
};

}  // namespace gritsbot_sim
