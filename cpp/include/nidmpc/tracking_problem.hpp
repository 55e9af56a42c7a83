// SPDX-License-Identifier: MIT
// The paper's PMPC problem (Sec. V): the NID point tracks r(t), p = [l].
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <utility>

#include "nidmpc/detail/inline.hpp"
#include "nidmpc/detail/sin_cos.hpp"
#include "nidmpc/detail/validate.hpp"
#include "nidmpc/problem.hpp"
#include "nidmpc/reference.hpp"
#include "nidmpc/robot.hpp"

namespace nidmpc {

/// Weights of the paper's PMPC program (Sec. V, with the typo (β - 1) read as (1 - β)).
struct TrackingSettings {
  double beta = 0.01;           ///< β in (0, 1): weight of precision l² against (ω_r - ω_l)²
  double horizon_weight = 1.0;  ///< c in C(Δt) = c / Δt (the paper: 1)
  double gain = 1.0;            ///< k in u_si = k (r - x_si) + ṙ (the paper: 1)
};

/// The paper's problem (Sec. V): a unicycle whose NID point tracks r(t) with
/// u_si = k (r - x_si) + ṙ, parameter p = [l], running cost
/// L = (1 - β) ((l_w / r_w) w)² + β l² and horizon cost C(Δt) = c / Δt, where
/// [v, w] = R_l(θ)^{-1} u_si. f and L depend on l through R_l^{-1} and through x_si.
/// State [x, y, θ] (m, m, rad). Models the Problem concept with n = 3, m = 1.
template <class Reference = EllipseReference>
class TrackingProblem {
 public:
  static constexpr int kStateDim = 3;
  static constexpr int kParamDim = 1;
  using Types = ProblemTypes<3, 1>;
  using State = Types::State;
  using Param = Types::Param;
  using Derivs = Types::Derivs;
  using Decision = Types::Decision;
  using Tangents = Types::Tangents;

  TrackingProblem(const RobotProfile& robot, const TrackingSettings& settings,
                  Reference reference = Reference())
      : robot_(robot), settings_(settings), reference_(std::move(reference)) {
    robot_.validate();
    detail::require_in_open_unit("beta", settings_.beta);
    detail::require_positive("horizon_weight", settings_.horizon_weight);
    detail::require_positive("gain", settings_.gain);
    const double k = robot_.base_length / robot_.wheel_radius;
    wheel_weight_ = (1.0 - settings_.beta) * k * k;
  }

  int state_dim() const { return 3; }
  int param_dim() const { return 1; }
  const RobotProfile& robot() const { return robot_; }
  const TrackingSettings& settings() const { return settings_; }
  const Reference& reference() const { return reference_; }
  /// Replaces the reference (robot and weights stay): a sweep over this problem follows the new
  /// one from its next evaluation. Not while a sweep over it runs.
  void set_reference(const Reference& reference) { reference_ = reference; }

  /// Shortest l the solver may step to (m): the domain is l > 0, and below 1 mm the NID point
  /// sits on the wheel axis for any physical robot.
  static constexpr double kMinimumL = 1e-3;

  void check_parameters(const Param& p) const { detail::require_positive("l", p(0)); }

  /// The solver intersects its bounds on l with [kMinimumL, ∞).
  Param parameter_lower_bound() const { return Param::Constant(kMinimumL); }

  /// Unicycle input [v, w] (m/s, rad/s) of the NID tracking controller at pose x, time t.
  Eigen::Vector2d control(const State& x, double l, double t) const {
    TimeTerms tt;
    time_terms(t, tt);
    StageData q;
    terms(x, l, tt, q);
    return {q.v, q.w};
  }

  /// The part of f and L that depends on time only: the reference r(t), ṙ(t), r̈(t). A sweep
  /// that evaluates several states at one time (RK4's two middle stages, and the end of one step
  /// and the start of the next) computes it once per time.
  struct TimeTerms {
    Eigen::Vector2d r, rdot, rddot;
  };

  /// What the vector-Jacobian product needs of one evaluation (see stage_adjoint).
  struct StageData {
    double c, s, rho, sigma, rho_t, sigma_t, v, w, l, inv_l;
  };

  NIDMPC_ALWAYS_INLINE void time_terms(double t, TimeTerms& tt) const {
    reference_.evaluate(t, tt.r, tt.rdot, tt.rddot);
  }

  void dynamics(const State& x, const Param& p, double t, State& f, double& cost) const {
    TimeTerms tt;
    time_terms(t, tt);
    dynamics(x, p, tt, f, cost);
  }

  void derivatives(const State& x, const Param& p, double t, Derivs& d) const {
    TimeTerms tt;
    time_terms(t, tt);
    derivatives(x, p, tt, d);
  }

  NIDMPC_ALWAYS_INLINE void dynamics(const State& x, const Param& p, const TimeTerms& tt, State& f,
                                     double& cost) const {
    StageData q;
    dynamics(x, p, tt, f, cost, q);
  }

  NIDMPC_ALWAYS_INLINE void dynamics(const State& x, const Param& p, const TimeTerms& tt, State& f,
                                     double& cost, StageData& q) const {
    terms(x, p(0), tt, q);
    f << q.v * q.c, q.v * q.s, q.w;
    cost = wheel_weight_ * q.w * q.w + settings_.beta * p(0) * p(0);
  }

  /// bar_x = ∂x fᵀ bar_f + ∂x Lᵀ bar_cost, bar_p += ∂p fᵀ bar_f + ∂p Lᵀ bar_cost and
  /// bar_t = ∂t f · bar_f + ∂t L bar_cost at the point recorded in q (the same terms as
  /// derivatives(), contracted without forming the Jacobians).
  NIDMPC_ALWAYS_INLINE void stage_adjoint(const StageData& q, const Param& /*p*/,
                                          const State& bar_f, double bar_cost, State& bar_x,
                                          Param& bar_p, double& bar_t) const {
    const double k = settings_.gain, l = q.l;
    const double bar_v = q.c * bar_f(0) + q.s * bar_f(1);
    const double bar_w = bar_f(2) + 2.0 * wheel_weight_ * q.w * bar_cost;
    const double bar_w_l = bar_w * q.inv_l;
    bar_x << -k * q.c * bar_v + k * q.s * bar_w_l,  //
        -k * q.s * bar_v - k * q.c * bar_w_l,       //
        q.sigma * bar_v - q.rho * bar_w_l + q.v * (q.c * bar_f(1) - q.s * bar_f(0));
    bar_p(0) += -k * bar_v - q.w * bar_w_l + 2.0 * settings_.beta * l * bar_cost;
    bar_t = q.rho_t * bar_v + q.sigma_t * bar_w_l;
  }

  /// Forward-mode products at the point recorded in q (the same terms as derivatives()), along
  /// z = [l, Δt]: column 0 has l' = 1, column 1 the time derivative dtime (see problem.hpp).
  NIDMPC_ALWAYS_INLINE void stage_tangent(const StageData& q, const Param& /*p*/,
                                          const Tangents& dx, double dtime, Tangents& df,
                                          Decision& dcost) const {
    // Both directions at once: each state's row of dx is one SIMD register.
    using Pair = Eigen::Array2d;
    const double k = settings_.gain;
    const Pair dx0 = dx.row(0).transpose(), dx1 = dx.row(1).transpose();
    const Pair dth = dx.row(2).transpose();
    // ė = -k ẋ + e_t ṫ, rotated into the robot's frame; v = ρ - k l and w = σ / l.
    const Pair along = q.c * dx0 + q.s * dx1, across = q.c * dx1 - q.s * dx0;
    const Pair dv = (q.sigma * dth - k * along) + Pair(-k, q.rho_t * dtime);
    const Pair dw = ((Pair(-q.w, q.sigma_t * dtime) - q.rho * dth) - k * across) * q.inv_l;
    df.row(0) = (q.c * dv - (q.v * q.s) * dth).transpose();
    df.row(1) = (q.s * dv + (q.v * q.c) * dth).transpose();
    df.row(2) = dw.transpose();
    dcost = ((2.0 * wheel_weight_ * q.w) * dw + Pair(2.0 * settings_.beta * q.l, 0.0)).matrix();
  }

  NIDMPC_ALWAYS_INLINE void derivatives(const State& x, const Param& p, const TimeTerms& tt,
                                        Derivs& d) const {
    const double l = p(0), k = settings_.gain;
    StageData q;
    terms(x, l, tt, q);
    const double c = q.c, s = q.s, v = q.v, w = q.w;
    d.f << v * c, v * s, w;
    d.running_cost = wheel_weight_ * w * w + settings_.beta * l * l;
    // v = ρ - k l and w = σ / l with ρ = c e1 + s e2, σ = -s e1 + c e2, e = k (r - x̄) + ṙ.
    const double dv_dx1 = -k * c, dv_dx2 = -k * s, dv_dth = q.sigma;
    const double dw_dx1 = k * s / l, dw_dx2 = -k * c / l, dw_dth = -q.rho / l;
    const double dw_dl = -q.sigma / (l * l);
    d.df_dx << dv_dx1 * c, dv_dx2 * c, dv_dth * c - v * s,  //
        dv_dx1 * s, dv_dx2 * s, dv_dth * s + v * c,         //
        dw_dx1, dw_dx2, dw_dth;
    d.df_dp << -k * c, -k * s, dw_dl;
    d.df_dt << q.rho_t * c, q.rho_t * s, q.sigma_t / l;
    const double g = 2.0 * wheel_weight_ * w;
    d.dcost_dx << g * dw_dx1, g * dw_dx2, g * dw_dth;
    d.dcost_dp << g * dw_dl + 2.0 * settings_.beta * l;
    d.dcost_dt = g * q.sigma_t / l;
  }

  double horizon_cost(double dt) const { return settings_.horizon_weight / dt; }
  double horizon_cost_derivative(double dt) const { return -settings_.horizon_weight / (dt * dt); }

 private:
  NIDMPC_ALWAYS_INLINE void terms(const State& x, double l, const TimeTerms& tt,
                                  StageData& q) const {
    const Eigen::Vector2d &r = tt.r, &rdot = tt.rdot, &rddot = tt.rddot;
    const double k = settings_.gain;
    // Inline (detail/sin_cos.hpp): θ is on the chain of dependent operations between stages.
    detail::sin_cos(x(2), q.s, q.c);
    const double e1 = k * (r(0) - x(0)) + rdot(0), e2 = k * (r(1) - x(1)) + rdot(1);
    const double e1_t = k * rdot(0) + rddot(0), e2_t = k * rdot(1) + rddot(1);
    q.rho = q.c * e1 + q.s * e2;
    q.sigma = -q.s * e1 + q.c * e2;
    q.rho_t = q.c * e1_t + q.s * e2_t;
    q.sigma_t = -q.s * e1_t + q.c * e2_t;
    // 1 / l does not depend on the state, so it stays off the chain of dependent operations from
    // one RK4 stage to the next (a division on that chain costs about three multiplications).
    q.inv_l = 1.0 / l;
    q.v = q.rho - k * l;
    // w = σ / l, with e / l formed beside cos θ and sin θ rather than after them: one
    // multiplication fewer on the chain from θ to the next stage's θ.
    q.w = q.c * (e2 * q.inv_l) - q.s * (e1 * q.inv_l);
    q.l = l;
  }

  RobotProfile robot_;
  TrackingSettings settings_;
  Reference reference_;
  double wheel_weight_ = 0.0;
};

}  // namespace nidmpc
