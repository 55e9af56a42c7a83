// SPDX-License-Identifier: MIT
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "gritsbot_sim/options.hpp"
#include "gritsbot_sim/robot_sim.hpp"
#include "pty.hpp"
#include "tracker_server.hpp"

namespace gritsbot_sim {

/// The host layer: serves each RobotSim on its own pty, runs the clock with its time scale,
/// publishes the tracker feed and injects faults (docs/protocol.md §10).
class Emulator {
 public:
  static constexpr std::size_t kMaxPendingBytes = 64 * 1024;  ///< per robot, unsent reply bytes
  static constexpr std::size_t kMaxDelayedReplies = 4096;     ///< per robot, under --reply-delay

  explicit Emulator(const Options& options);
  /// Opens ptys and the tracker and prints the ready line. Throws std::runtime_error.
  void start();
  /// Runs until stop_fd becomes readable (a signal) or --duration passes. Returns the exit code.
  int run(int stop_fd);

 private:
  struct Robot {
    RobotSim sim;
    Faults faults;
    Pty pty;
    bool link_closed = false;
    std::optional<double> reopen_at_real;
    std::deque<std::pair<double, std::string>> delayed;  // (release time, reply)
    std::string pending;
    std::mt19937_64 rng;
  };

  double real_now() const;
  double emulated(double real) const { return (real - start_real_) * options_.time_scale; }
  void advance_all(double t);
  void drain_replies(Robot& r, double t);
  void emit(Robot& r, std::string reply);
  void flush(Robot& r);
  void read_link(Robot& r);
  void update_links(double t, double real);
  void publish_tracker(double t);
  double next_deadline(double t) const;
  void print_line(const std::string& line);

  Options options_;
  std::vector<Robot> robots_;
  TrackerServer tracker_;
  std::mt19937_64 noise_rng_;
  double start_real_ = 0.0;
  double next_frame_t_ = 0.0;
  std::uint64_t seq_ = 0;
};

}  // namespace gritsbot_sim
