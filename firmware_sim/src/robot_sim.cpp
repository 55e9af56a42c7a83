// SPDX-License-Identifier: MIT
#include "gritsbot_sim/robot_sim.hpp"

#include <algorithm>
#include <cmath>

namespace gritsbot_sim {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

double wrap_angle(double theta) {
  if (!std::isfinite(theta)) return 0.0;
  double a = std::fmod(theta + kPi, 2.0 * kPi);
  if (a <= 0.0) a += 2.0 * kPi;
  return a - kPi;
}

Pose integrate_unicycle(const Pose& pose, double v, double w, double dt) {
  Pose out = pose;
  const double dtheta = w * dt;
  if (std::fabs(dtheta) < 1e-9) {
    // Second-order expansion of the arc; exact to rounding for tiny turns.
    const double mid = pose.theta + 0.5 * dtheta;
    out.x += v * dt * std::cos(mid);
    out.y += v * dt * std::sin(mid);
  } else {
    const double radius = v / w;
    out.x += radius * (std::sin(pose.theta + dtheta) - std::sin(pose.theta));
    out.y += radius * (std::cos(pose.theta) - std::cos(pose.theta + dtheta));
  }
  out.theta = pose.theta + dtheta;
  return out;
}

RobotSim::RobotSim(const BoardConfig& config, const Pose& initial, double history_seconds)
    : board_(config),
      pose_(initial),
      history_seconds_(std::isfinite(history_seconds) ? std::clamp(history_seconds, 0.0, 60.0)
                                                      : 0.0) {
  record();
}

void RobotSim::record() {
  if (history_seconds_ <= 0.0) return;
  const double t = board_.now();
  if (!history_.empty() && history_.back().t >= t) {
    history_.back().pose = pose_;
  } else {
    history_.push_back({t, pose_});
  }
  // Keep one sample older than the window so pose_at can interpolate at its edge.
  while (history_.size() > 2 && history_[1].t < t - history_seconds_) history_.pop_front();
}

void RobotSim::advance_to(double t) {
  if (!std::isfinite(t)) return;
  const RobotProfile& p = board_.config().profile;
  while (board_.now() < t) {
    const double te = std::min(board_.next_event_time(), t);
    const Unicycle u = wheels_to_unicycle(p, board_.wheel_speeds());
    pose_ = integrate_unicycle(pose_, u.v, u.w, te - board_.now());
    pose_.theta = wrap_angle(pose_.theta);
    const double before = board_.now();
    board_.advance_to(te);
    record();
    if (!(board_.now() > before)) break;  // cannot happen; guards against a stuck loop
  }
}

Pose RobotSim::pose() const { return pose_; }

Pose RobotSim::pose_at(double t) const {
  if (t >= board_.now() || history_.empty()) return pose();
  if (t <= history_.front().t) return history_.front().pose;
  const auto it = std::lower_bound(history_.begin(), history_.end(), t,
                                   [](const Sample& s, double value) { return s.t < value; });
  if (it == history_.end()) return pose();
  if (it == history_.begin() || it->t == t) return it->pose;
  const Sample& b = *it;
  const Sample& a = *(it - 1);
  const double f = (t - a.t) / (b.t - a.t);
  Pose out;
  out.x = a.pose.x + f * (b.pose.x - a.pose.x);
  out.y = a.pose.y + f * (b.pose.y - a.pose.y);
  out.theta = wrap_angle(a.pose.theta + f * wrap_angle(b.pose.theta - a.pose.theta));
  return out;
}

}  // namespace gritsbot_sim
