// SPDX-License-Identifier: MIT
// References r(t): the paper's ellipse (Eq. (39)) and a reference from a callable.
#pragma once

#include <Eigen/Core>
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
