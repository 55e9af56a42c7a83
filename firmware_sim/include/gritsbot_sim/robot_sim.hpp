// SPDX-License-Identifier: MIT
#pragma once

#include <cstddef>
#include <deque>

#include "gritsbot_sim/board.hpp"

namespace gritsbot_sim {

/// A planar pose [x, y, theta] (m, m, rad).
struct Pose {
  double x = 0.0;
  double y = 0.0;
  double theta = 0.0;
};

/// Exact unicycle motion for dt s at constant v (m/s) and w (rad/s): a circular arc, or a straight
/// line when w is zero. theta is not wrapped.
Pose integrate_unicycle(const Pose& pose, double v, double w, double dt);
/// theta wrapped into (-pi, pi].
double wrap_angle(double theta);

/// One emulated robot: its Board plus the true pose, integrated exactly from the wheel speeds
/// (constant between the board's events). Keeps the pose history of the last history_seconds for a
/// tracker with latency. No OS calls.
class RobotSim {
 public:
  RobotSim(const BoardConfig& config, const Pose& initial, double history_seconds = 0.0);

  /// Runs board and pose up to emulated time t (s).
  void advance_to(double t);
  Board& board() { return board_; }
  const Board& board() const { return board_; }
  /// The true pose now (theta wrapped).
  Pose pose() const;
  /// The true pose at time t <= now, from the history (linear between samples, held at the
  /// oldest sample before that); pose() if t >= now.
  Pose pose_at(double t) const;
  std::size_t history_size() const { return history_.size(); }

 private:
  struct Sample {
    double t;
    Pose pose;
  };
  void record();

  Board board_;
  Pose pose_;
  double history_seconds_;
  std::deque<Sample> history_;
};

}  // namespace gritsbot_sim
