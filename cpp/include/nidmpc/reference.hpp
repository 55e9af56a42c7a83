// SPDX-License-Identifier: MIT
// References r(t): the paper's ellipse (Eq. (39)) and a reference from a callable.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <functional>
#include <utility>

#include "nidmpc/detail/inline.hpp"
#include "nidmpc/detail/sin_cos.hpp"

namespace nidmpc {

/// The paper's ellipse (Eq. (39)), generalised: r(t) = c + [a cos(ω t + φ), b sin(ω t + φ)] (m).
/// Defaults give r(t) = [0.4 cos(t/10), 0.2 sin(t/10)].
struct EllipseReference {
  double a = 0.4;         ///< semi-axis along x (m)
  double b = 0.2;         ///< semi-axis along y (m)
  double omega = 0.1;     ///< angular rate (rad/s)
  double phase = 0.0;     ///< φ (rad)
  double center_x = 0.0;  ///< c_x (m)
  double center_y = 0.0;  ///< c_y (m)

  /// r(t), ṙ(t), r̈(t) (m, m/s, m/s²).
  NIDMPC_ALWAYS_INLINE void evaluate(double t, Eigen::Vector2d& r, Eigen::Vector2d& rdot,
                                     Eigen::Vector2d& rddot) const {
    const double angle = omega * t + phase;
    double s, c;
    detail::sin_cos(angle, s, c);
    r << center_x + a * c, center_y + b * s;
    rdot << -a * omega * s, b * omega * c;
    rddot << -a * omega * omega * c, -b * omega * omega * s;
  }

  /// The circle that stands in for a straight line: r(0) = anchor (m) and ṙ(0) = velocity (m/s)
  /// exactly, radius |velocity| / omega run at omega (rad/s), so that over a horizon T its
  /// velocity turns by omega T. A zero velocity gives the point anchor. The values are those of
  /// the formulas below evaluated one rounded operation at a time (hypot, atan2, cos, sin of the
  /// C library), as the same formulas in Python give them. A velocity so large that the radius
  /// overflows gives non-finite fields: callers check.
  static EllipseReference line(double anchor_x, double anchor_y, double velocity_x,
                               double velocity_y, double omega) {
    const double speed = std::hypot(velocity_x, velocity_y);
    if (speed == 0.0) return {0.0, 0.0, omega, 0.0, anchor_x, anchor_y};
    // ṙ(0) = radius omega [-sin(phase), cos(phase)] = velocity.
    const double phase = std::atan2(-velocity_x, velocity_y);
    const double radius = speed / omega;
    // Each product rounded on its own (volatile: never fused into the subtraction that follows,
    // on targets with FMA), so that the centre is the same double everywhere.
    const volatile double along = radius * std::cos(phase);
    const volatile double across = radius * std::sin(phase);
    return {radius, radius, omega, phase, anchor_x - along, anchor_y - across};
  }
};

/// Any reference given as a function t -> (r, ṙ, r̈); used for references written in Python.
class FunctionReference {
 public:
  using Function =
      std::function<void(double, Eigen::Vector2d&, Eigen::Vector2d&, Eigen::Vector2d&)>;

  explicit FunctionReference(Function function) : function_(std::move(function)) {}

  void evaluate(double t, Eigen::Vector2d& r, Eigen::Vector2d& rdot, Eigen::Vector2d& rddot) const {
    function_(t, r, rdot, rddot);
  }

 private:
  Function function_;
};

}  // namespace nidmpc
