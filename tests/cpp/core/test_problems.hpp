// SPDX-License-Identifier: MIT
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "nidmpc/nidmpc.hpp"

namespace nidmpc::testing {

/// The paper's tracking problem written once generically, so AutoDiffProblem can differentiate
/// it: an independent check of TrackingProblem's hand-written derivatives.
struct TrackingModel {
  static constexpr int kStateDim = 3;
  static constexpr int kParamDim = 1;
  double wheel_radius = 0.005, base_length = 0.03, beta = 0.01;

  template <class T>
  void evaluate(const Eigen::Matrix<T, 3, 1>& x, const Eigen::Matrix<T, 1, 1>& p, const T& t,
                Eigen::Matrix<T, 3, 1>& f, T& cost) const {
    using std::cos;
    using std::sin;
    const T l = p(0);
    const T r1 = 0.4 * cos(t / 10.0), r2 = 0.2 * sin(t / 10.0);
    const T rd1 = -0.04 * sin(t / 10.0), rd2 = 0.02 * cos(t / 10.0);
    const T c = cos(x(2)), s = sin(x(2));
    const T u1 = r1 - (x(0) + l * c) + rd1, u2 = r2 - (x(1) + l * s) + rd2;
    const T v = c * u1 + s * u2, w = (-s * u1 + c * u2) / l;
    f << v * c, v * s, w;
    const double k = base_length / wheel_radius;
    cost = (1.0 - beta) * k * k * w * w + beta * l * l;
  }

  template <class T>
  T horizon_cost(const T& dt) const {
    return 1.0 / dt;
  }

  void check_parameters(const Eigen::Matrix<double, 1, 1>& p) const {
    nidmpc::detail::require_positive("l", p(0));
  }
};

/// A second system with n = 2, m = 2: a forced, damped oscillator with stiffness and damping as
/// parameters, tracking zero with an effort penalty; C(Δt) = 0.5 / Δt + 0.1 Δt.
struct OscillatorModel {
  static constexpr int kStateDim = 2;
  static constexpr int kParamDim = 2;

  template <class T>
  void evaluate(const Eigen::Matrix<T, 2, 1>& x, const Eigen::Matrix<T, 2, 1>& p, const T& t,
                Eigen::Matrix<T, 2, 1>& f, T& cost) const {
    using std::sin;
    f << x(1), -p(0) * x(0) - p(1) * x(1) + sin(2.0 * t);
    cost = x(0) * x(0) + 0.1 * x(1) * x(1) + 0.01 * (p(0) * p(0) + p(1) * p(1));
  }

  template <class T>
  T horizon_cost(const T& dt) const {
    return 0.5 / dt + 0.1 * dt;
  }
};

/// The same oscillator with dynamic sizes (Eigen::Dynamic), as a Python-defined problem has.
struct DynamicOscillatorModel {
  static constexpr int kStateDim = Eigen::Dynamic;
  static constexpr int kParamDim = Eigen::Dynamic;
  int state_dim() const { return 2; }
  int param_dim() const { return 2; }

  template <class T>
  void evaluate(const Eigen::Matrix<T, Eigen::Dynamic, 1>& x,
                const Eigen::Matrix<T, Eigen::Dynamic, 1>& p, const T& t,
                Eigen::Matrix<T, Eigen::Dynamic, 1>& f, T& cost) const {
    using std::sin;
    f.resize(2);
    f << x(1), -p(0) * x(0) - p(1) * x(1) + sin(2.0 * t);
    cost = x(0) * x(0) + 0.1 * x(1) * x(1) + 0.01 * (p(0) * p(0) + p(1) * p(1));
  }

  template <class T>
  T horizon_cost(const T& dt) const {
    return 0.5 / dt + 0.1 * dt;
  }
};

/// f = -p0 x, L = x.x + p0^2 on 5 states and 1 parameter, written by hand without allocating,
/// with fixed (N = 5, M = 1) or dynamic (Eigen::Dynamic) sizes: the sweeps keep fixed-size work
/// vectors in locals and dynamic ones in preallocated members, which must agree.
template <int N, int M>
struct DecayProblem {
  static constexpr int kStateDim = N;
  static constexpr int kParamDim = M;
  using Types = ProblemTypes<N, M>;
  int state_dim() const { return 5; }
  int param_dim() const { return 1; }
  void check_parameters(const typename Types::Param&) const {}
  void dynamics(const typename Types::State& x, const typename Types::Param& p, double,
                typename Types::State& f, double& cost) const {
    f.noalias() = -p(0) * x;
    cost = x.squaredNorm() + p(0) * p(0);
  }
  void derivatives(const typename Types::State& x, const typename Types::Param& p, double t,
                   typename Types::Derivs& d) const {
    dynamics(x, p, t, d.f, d.running_cost);
    d.df_dx.setZero();
    d.df_dx.diagonal().setConstant(-p(0));
    d.df_dp.col(0) = -x;
    d.df_dt.setZero();
    d.dcost_dx = 2.0 * x;
    d.dcost_dp(0) = 2.0 * p(0);
    d.dcost_dt = 0.0;
  }
  double horizon_cost(double dt) const { return 1.0 / dt; }
  double horizon_cost_derivative(double dt) const { return -1.0 / (dt * dt); }
};

inline const Eigen::Vector3d kPoseA{0.4, 0.0, M_PI / 2};
inline const Eigen::Vector3d kPoseB{0.0, 0.0, 0.0};

inline Eigen::Matrix<double, 1, 1> param(double l) {
  Eigen::Matrix<double, 1, 1> p;
  p << l;
  return p;
}

/// Settings with the bounds used throughout the tests: l in [0.01, 0.5], Δt in [0.05, 5].
inline SolverSettings paper_bounds(SolverMethod method) {
  SolverSettings s;
  s.method = method;
  s.p_lower = Eigen::VectorXd::Constant(1, 0.01);
  s.p_upper = Eigen::VectorXd::Constant(1, 0.5);
  s.dt_lower = 0.05;
  s.dt_upper = 5.0;
  return s;
}

}  // namespace nidmpc::testing
