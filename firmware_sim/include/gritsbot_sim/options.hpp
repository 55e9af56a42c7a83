// SPDX-License-Identifier: MIT
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "gritsbot_sim/robot_sim.hpp"
#include "gritsbot_sim/wheels.hpp"

namespace gritsbot_sim {

/// Fault injection for one robot (docs/protocol.md §10).
struct Faults {
  double drop_rate = 0.0;                      ///< probability per reply byte
  double corrupt_rate = 0.0;                   ///< probability per reply byte of one flipped bit
  double reply_delay = 0.0;                    ///< emulated s
  std::optional<double> stop_answering_after;  ///< emulated s
  std::optional<double> close_link_after;      ///< emulated s
  std::optional<double> ignore_motion_after;   ///< emulated s
  std::optional<double> dtr_low_after;         ///< emulated s; the USB board (GRITSbot X) only
  double reopen_after = 0.5;                   ///< real s; negative: never reopen
};

/// The emulator's command line (docs/protocol.md §10).
struct Options {
  std::size_t robots = 1;
  double time_scale = 1.0;
  std::vector<Pose> poses;  ///< one per robot after parse_options
  Variant board = Variant::kGritsbotX;
  std::string profile = "gritsbot-x";         ///< --profile, else the board's
  WheelModel wheel_model = WheelModel::kLag;  ///< --wheel-model, else the board's
  double boot_time = 2.56;                    ///< --boot-time, else the board's
  std::uint64_t seed = 1;
  double tracker_rate = 100.0;
  double tracker_noise_xy = 0.0;
  double tracker_noise_theta = 0.0;
  double tracker_latency = 0.0;
  int tracker_port = 0;
  bool extensions = false;  ///< nidmpc's extensions (--extensions); a real board has none
  bool charging = false;
  double battery_soc = 1.0;
  std::optional<double> duration;
  bool exit_with_parent = false;  ///< exit 0 once the parent process is gone
  std::vector<Faults> faults;     ///< one per robot after parse_options
  bool help = false;
};

/// Thrown for a bad command line; what() names the flag, the value and what was expected.
class UsageError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Parses argv[1..argc-1]. Throws UsageError.
Options parse_options(const std::vector<std::string>& args);
/// The --help text.
std::string usage_text();

}  // namespace gritsbot_sim
