// SPDX-License-Identifier: MIT
// The RK4 backend: J on fixed steps and the exact derivative of the discrete J, allocation-free.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdio>
#include <limits>
#include <utility>
#include <vector>

#include "nidmpc/detail/inline.hpp"
#include "nidmpc/detail/validate.hpp"
#include "nidmpc/problem.hpp"
#include "nidmpc/sweep.hpp"

namespace nidmpc {

/// How Rk4Sweep::evaluate computes the gradient. Both give the derivative of the same discrete J,
/// to rounding.
enum class Rk4Gradient {
  /// kTangent when the problem declares stage_tangent and has at most one parameter (the paper's
  /// problem: l, and Δt), else kAdjoint.
  kAuto,
  /// Reverse mode: the forward pass stores each stage, the backward pass runs the discrete
  /// adjoint. One vector-Jacobian product per stage whatever m is.
  kAdjoint,
  /// Forward mode: m + 1 tangents (∂x/∂p_j and ∂x/∂Δt) carried beside the forward pass, with
  /// nothing stored. Uses the problem's stage_tangent if declared, else its full derivatives.
  kTangent,
};

/// Fixed-step RK4 over [t0, t0 + Δt] with the exact derivative of that scheme: the gradient is the
/// derivative of the discrete J (the RK4 quadrature of L plus C(Δt)), to rounding, by the
/// discrete adjoint or in forward mode (Rk4Gradient). Δt enters through h = Δt / steps and the
/// stage times t0 + (k + c_i) h, so ∂t f and ∂t L are used. All storage is sized in the
/// constructor; evaluate() and evaluate_cost() never allocate.
/// The problem is held by reference and must outlive the sweep.
template <class Problem>
class Rk4Sweep {
 public:
  using ProblemType = Problem;
  using Types = ProblemTypesOf<Problem>;
  using State = typename Types::State;
  using Param = typename Types::Param;
  using Derivs = typename Types::Derivs;
  using Result = SweepResult<Types::kParamDim>;
  /// What the backward pass keeps of one stage: the problem's StageData (with f and L) when it
  /// has a stage adjoint, else every derivative.
  struct ProductStage {
    State f;
    double running_cost = 0.0;
    typename detail::StageDataOf<Problem>::type data;
    void resize(int n, int m) {
      f.resize(n);
      if constexpr (detail::HasResize<decltype(data)>::value) data.resize(n, m);
    }
  };
  using Stage = std::conditional_t<HasStageAdjoint<Problem>::value, ProductStage, Derivs>;

  /// Most steps a sweep may take (with kAdjoint its stage storage grows linearly with them).
  static constexpr int kMaxSteps = 1000000;

  /// What kAuto resolves to for this problem type: kTangent with stage_tangent and at most one
  /// parameter (fixed at compile time), else kAdjoint.
  static constexpr Rk4Gradient kAutoGradient =
      HasStageTangent<Problem>::value && Types::kParamDim != Eigen::Dynamic && Types::kParamDim <= 1
          ? Rk4Gradient::kTangent
          : Rk4Gradient::kAdjoint;
  /// What kAuto resolves to for a problem instance: kAutoGradient, or kTangent for a problem
  /// with value_tangent and at most one parameter (decided at run time for Eigen::Dynamic).
  static Rk4Gradient auto_gradient(const Problem& problem) {
    if constexpr (HasValueTangent<Problem>::value) {
      return problem.param_dim() <= 1 ? Rk4Gradient::kTangent : Rk4Gradient::kAdjoint;
    } else {
      return kAutoGradient;
    }
  }

  /// steps >= 1: number of RK4 steps over the horizon.
  Rk4Sweep(const Problem& problem, int steps, Rk4Gradient gradient = Rk4Gradient::kAuto)
      : problem_(problem),
        steps_(steps),
        gradient_(gradient == Rk4Gradient::kAuto ? auto_gradient(problem) : gradient) {
    // Throws std::invalid_argument; under NIDMPC_NO_EXCEPTIONS every evaluation reports
    // kInvalidInput with this text instead.
    char expected[64];
    detail::format_cut(expected, sizeof expected, "an integer in [1, %d]", kMaxSteps);
    if (steps < 1 || steps > kMaxSteps) {
      detail::invalid_int("steps", steps, expected);
      construction_error(steps, "steps", expected);
      steps_ = 1;
    }
    if (gradient_ != Rk4Gradient::kAdjoint && gradient_ != Rk4Gradient::kTangent) {
      detail::invalid_int("gradient", static_cast<int>(gradient),
                          "Rk4Gradient::kAuto, kAdjoint or kTangent");
      gradient_ = Rk4Gradient::kAdjoint;
      construction_error(static_cast<int>(gradient), "gradient",
                         "Rk4Gradient::kAuto, kAdjoint or kTangent");
    }
    const int n = problem.state_dim(), m = problem.param_dim();
    if (gradient_ == Rk4Gradient::kAdjoint) {
      stages_.resize(4 * static_cast<std::size_t>(steps_));
      for (auto& d : stages_) d.resize(n, m);
    } else {
      for (Tangents* t : {&tangents_, &stage_tangents_}) t->setZero(n, m + 1);
      for (auto& t : tangent_slopes_) t.setZero(n, m + 1);
      cost_tangent_.setZero(m + 1);
      sum_cost_tangent_.setZero(m + 1);
      derivs_.resize(n, m);
    }
    for (State* v : {&x_, &stage_x_, &lambda_, &bar_x_, &bar_k_, &sum_f_}) v->setZero(n);
    for (auto& k : slopes_) k.setZero(n);
    result_.grad_p.setZero(m);
  }

  Rk4Sweep(const Rk4Sweep&) = delete;
  Rk4Sweep& operator=(const Rk4Sweep&) = delete;

  const Problem& problem() const { return problem_; }
  int steps() const { return steps_; }
  /// kAdjoint or kTangent: how evaluate() computes the gradient.
  Rk4Gradient gradient() const { return gradient_; }

  /// J only (no derivatives): one forward sweep. x0 shape (n), p shape (m), Δt > 0 (s).
  /// Throws as evaluate() does; under NIDMPC_NO_EXCEPTIONS returns NaN on failure.
  double evaluate_cost(const State& x0, double t0, const Param& p, double dt) {
    double j = 0.0;
    const SweepStatus status = try_evaluate_cost(x0, t0, p, dt, j);  // sets j first
    return detail::cost_or_raise(status, j, result_, message_);
  }

  /// J only, never throwing: the status, and J in `cost` when it is kOk.
  SweepStatus try_evaluate_cost(const State& x0, double t0, const Param& p, double dt,
                                double& cost_out) {
    if (!inputs_valid(x0, t0, p, dt)) return SweepStatus::kInvalidInput;
    const double h = dt / steps_;
    double q = 0.0, cost = 0.0;
    Work<State> x(x_), stage_x(stage_x_);
    WorkSlopes f(slopes_);  // the stages' slopes k_i
    x = x0;
    for (int k = 0; k < steps_; ++k) {
      begin_step(t0, h, k);
      stage_x = x;
      NIDMPC_UNROLL_STAGES
      for (int i = 0; i < 4; ++i) {
        problem_.dynamics(stage_x, p, times_[kStageTime[i]], f[i], cost);
        q += kB[i] * cost;
        if (i < 3) stage_x = x + (kC[i + 1] * h) * f[i];
      }
      x += (h / 6.0) * (f[0] + 2.0 * f[1] + 2.0 * f[2] + f[3]);
    }
    cost_out = (h / 6.0) * q + problem_.horizon_cost(dt);
    if (!std::isfinite(cost_out)) {
      message_.set("RK4 sweep produced a non-finite cost");
      return SweepStatus::kIntegrationFailed;
    }
    return SweepStatus::kOk;
  }

  /// J, ∂J/∂p and ∂J/∂Δt: with kAdjoint, a forward sweep storing what each stage's adjoint
  /// needs, then the discrete adjoint; with kTangent, one forward sweep carrying the tangents.
  /// Throws std::invalid_argument for an invalid argument and IntegrationError for a
  /// non-finite result; under NIDMPC_NO_EXCEPTIONS returns them as the result's status.
  const Result& evaluate(const State& x0, double t0, const Param& p, double dt) {
    return detail::raise_on_failure(try_evaluate(x0, t0, p, dt), message_);
  }

  /// evaluate() without exceptions: the result's status says whether it is valid (kOk), and
  /// message() why not. Allocates nothing, also when it fails.
  const Result& try_evaluate(const State& x0, double t0, const Param& p, double dt) {
    result_.flag = 0;
    if (!inputs_valid(x0, t0, p, dt)) {
      result_.status = SweepStatus::kInvalidInput;
      return result_;
    }
    if (gradient_ == Rk4Gradient::kTangent) {
      evaluate_tangent(x0, t0, p, dt);
    } else {
      evaluate_adjoint(x0, t0, p, dt);
    }
    if (detail::sweep_output_finite(message_, result_, "RK4")) {
      result_.status = SweepStatus::kOk;
    } else {
      result_.status = SweepStatus::kIntegrationFailed;
      result_.flag = IntegrationError::kNonFiniteFlag;
    }
    return result_;
  }

  /// Why the last evaluation failed (empty after a success).
  const char* message() const { return message_.c_str(); }

 private:
  using Time = typename TimeOf<Problem>::type;

  void construction_error(int value, const char* name, const char* expected) {
    char v[24];
    detail::format_cut(v, sizeof v, "%d", value);
    construction_error_.set_invalid(name, v, expected);
  }

  bool inputs_valid(const State& x0, double t0, const Param& p, double dt) {
    if (construction_error_.text[0] != '\0') {
      message_.set(construction_error_.c_str());
      return false;
    }
    message_.clear();
    return detail::sweep_inputs_valid(message_, problem_, x0, t0, p, dt);
  }
  using Decision = typename Types::Decision;
  using Tangents = typename Types::Tangents;

  void evaluate_adjoint(const State& x0, double t0, const Param& p, double dt) {
    const double h = dt / steps_;
    // Forward: stage i of step k is evaluated at X_i = x_k + c_i h k_{i-1}, T_i = t_k + c_i h.
    double q = 0.0;
    Work<State> x(x_), stage_x(stage_x_);
    x = x0;
    for (int k = 0; k < steps_; ++k) {
      begin_step(t0, h, k);
      stage_x = x;
      Stage* d = &stages_[4 * static_cast<std::size_t>(k)];
      NIDMPC_UNROLL_STAGES
      for (int i = 0; i < 4; ++i) {
        record(stage_x, p, times_[kStageTime[i]], d[i]);
        q += kB[i] * d[i].running_cost;
        if (i < 3) stage_x = x + (kC[i + 1] * h) * d[i].f;
      }
      x += (h / 6.0) * (d[0].f + 2.0 * d[1].f + 2.0 * d[2].f + d[3].f);
    }
    result_.cost = (h / 6.0) * q + problem_.horizon_cost(dt);

    // Backward: λ_k = ∂J/∂x_k, accumulating ∂J/∂p and ∂J/∂h.
    Work<State> lambda(lambda_), bar_x(bar_x_), bar_k(bar_k_);
    WorkSlopes bar_stage(slopes_);  // k̄_i
    Work<Param> grad_p(result_.grad_p);
    lambda.setZero();
    grad_p.setZero();
    double bar_h = 0.0;
    for (int k = steps_ - 1; k >= 0; --k) {
      const Stage* d = &stages_[4 * static_cast<std::size_t>(k)];
      // x_{k+1} = x_k + h/6 Σ b_i k_i and J += h/6 Σ b_i L_i.
      for (int i = 0; i < 4; ++i) {
        bar_stage[i] = (h / 6.0 * kB[i]) * lambda;
        bar_h += kB[i] / 6.0 * (lambda.dot(d[i].f) + d[i].running_cost);
      }
      bar_x = lambda;
      for (int i = 3; i >= 0; --i) {
        const double bar_l = h / 6.0 * kB[i];
        // X̄_i from k_i = f(X_i, p, T_i) and L_i = L(X_i, p, T_i).
        double bar_t = 0.0;
        stage_adjoint(d[i], p, bar_stage[i], bar_l, bar_k, grad_p, bar_t);
        bar_h += bar_t * (k + kC[i]);
        bar_x += bar_k;
        if (i > 0) {
          // X_i = x_k + c_i h k_{i-1}.
          bar_stage[i - 1] += (kC[i] * h) * bar_k;
          bar_h += kC[i] * d[i - 1].f.dot(bar_k);
        }
      }
      lambda = bar_x;
    }
    result_.grad_p = grad_p;
    result_.grad_dt = bar_h / steps_ + problem_.horizon_cost_derivative(dt);
  }

  // Forward mode. With z = [p; Δt], h = Δt / N and T_i = t0 + (k + c_i) h: X'_i = S_k +
  // c_i (h k'_{i-1} + h' k_{i-1}), k'_i = ∂x f X'_i + ∂p f p' + ∂t f T'_i, and S_{k+1} = S_k +
  // h/6 Σ b_i k'_i + h'/6 Σ b_i k_i, where ' is ∂/∂z_j: p' = e_j and h' = T'_i = 0 for j < m,
  // p' = 0, h' = 1/N and T'_i = (k + c_i)/N for Δt. The same for J = h/6 Σ b_i L_i + C(Δt).
  // The forward values are computed as in evaluate_adjoint, so J is the same to rounding.
  void evaluate_tangent(const State& x0, double t0, const Param& p, double dt) {
    const int m = problem_.param_dim();
    const double h = dt / steps_, dh = 1.0 / steps_;
    double q = 0.0, cost = 0.0;
    Work<State> x(x_), stage_x(stage_x_), sum_f(sum_f_);
    WorkSlopes f(slopes_);
    Work<Tangents> s(tangents_), stage_s(stage_tangents_);
    WorkTangentSlopes df(tangent_slopes_);
    Work<Decision> dcost(cost_tangent_), sum_dcost(sum_cost_tangent_);
    x = x0;
    s.setZero();
    sum_dcost.setZero();
    for (int k = 0; k < steps_; ++k) {
      begin_step(t0, h, k);
      stage_x = x;
      stage_s = s;
      NIDMPC_UNROLL_STAGES
      for (int i = 0; i < 4; ++i) {
        stage_tangent(stage_x, p, times_[kStageTime[i]], (k + kC[i]) * dh, stage_s, f[i], cost,
                      df[i], dcost);
        q += kB[i] * cost;
        sum_dcost += kB[i] * dcost;
        if (i < 3) {
          stage_x = x + (kC[i + 1] * h) * f[i];
          stage_s = s + (kC[i + 1] * h) * df[i];
          stage_s.col(m) += (kC[i + 1] * dh) * f[i];
        }
      }
      sum_f = f[0] + 2.0 * f[1] + 2.0 * f[2] + f[3];
      x += (h / 6.0) * sum_f;
      s += (h / 6.0) * (df[0] + 2.0 * df[1] + 2.0 * df[2] + df[3]);
      s.col(m) += (dh / 6.0) * sum_f;
    }
    result_.cost = (h / 6.0) * q + problem_.horizon_cost(dt);
    result_.grad_p = (h / 6.0) * sum_dcost.head(m);
    result_.grad_dt =
        dh / 6.0 * q + (h / 6.0) * sum_dcost(m) + problem_.horizon_cost_derivative(dt);
  }

  // f and L at (x, p, time) and their tangents along z (see HasStageTangent), from X' = dx.
  void stage_tangent(const State& x, const Param& p, const Time& time, double dtime,
                     const Tangents& dx, State& f, double& cost, Tangents& df, Decision& dcost) {
    if constexpr (HasValueTangent<Problem>::value) {
      problem_.value_tangent(x, p, time, dtime, dx, f, cost, df, dcost);
    } else if constexpr (HasStageTangent<Problem>::value) {
      typename Problem::StageData data;
      problem_.dynamics(x, p, time, f, cost, data);
      problem_.stage_tangent(data, p, dx, dtime, df, dcost);
    } else if constexpr (kFixedDerivs) {
      Derivs d;
      tangent_from_derivatives(x, p, time, dtime, dx, f, cost, df, dcost, d);
    } else {
      tangent_from_derivatives(x, p, time, dtime, dx, f, cost, df, dcost, derivs_);
    }
  }

  // The same from the problem's full derivatives (into d). The products are coefficient-wise
  // (lazyProduct): Eigen's blocked product would take a heap workspace for large n and m.
  void tangent_from_derivatives(const State& x, const Param& p, const Time& time, double dtime,
                                const Tangents& dx, State& f, double& cost, Tangents& df,
                                Decision& dcost, Derivs& d) const {
    const int m = problem_.param_dim();
    problem_.derivatives(x, p, time, d);
    f = d.f;
    cost = d.running_cost;
    df.noalias() = d.df_dx.lazyProduct(dx);
    df.leftCols(m) += d.df_dp;
    df.col(m) += dtime * d.df_dt;
    dcost.noalias() = dx.transpose().lazyProduct(d.dcost_dx);
    dcost.head(m) += d.dcost_dp;
    dcost(m) += dtime * d.dcost_dt;
  }

  static constexpr double kC[4] = {0.0, 0.5, 0.5, 1.0};
  static constexpr double kB[4] = {1.0, 2.0, 2.0, 1.0};
  static constexpr int kStageTime[4] = {0, 1, 1, 2};  // stage i is at times_[kStageTime[i]]

  // Work vectors. For fixed sizes, locals (initialised from the members), which the compiler can
  // keep in registers instead of storing them through `this` and loading them back on the chain
  // of dependent operations from stage to stage; for dynamic sizes, references to the members
  // sized in the constructor, so that nothing allocates.
  template <class T>
  using Work = std::conditional_t<T::SizeAtCompileTime != Eigen::Dynamic, T, T&>;
  using Slopes = std::array<State, 4>;
  using WorkSlopes =
      std::conditional_t<State::SizeAtCompileTime != Eigen::Dynamic, Slopes, Slopes&>;
  using TangentSlopes = std::array<Tangents, 4>;
  using WorkTangentSlopes = std::conditional_t<Tangents::SizeAtCompileTime != Eigen::Dynamic,
                                               TangentSlopes, TangentSlopes&>;
  static constexpr bool kFixedDerivs =
      Types::kStateDim != Eigen::Dynamic && Types::kParamDim != Eigen::Dynamic;

  void record(const State& x, const Param& p, const Time& time, Stage& stage) const {
    if constexpr (HasStageAdjoint<Problem>::value) {
      problem_.dynamics(x, p, time, stage.f, stage.running_cost, stage.data);
    } else {
      problem_.derivatives(x, p, time, stage);
    }
  }

  // bar_x (X̄ of the stage) and bar_t from (bar_f, bar_cost); accumulates ∂J/∂p in grad_p.
  void stage_adjoint(const Stage& stage, const Param& p, const State& bar_f, double bar_cost,
                     State& bar_x, Param& grad_p, double& bar_t) const {
    if constexpr (HasStageAdjoint<Problem>::value) {
      problem_.stage_adjoint(stage.data, p, bar_f, bar_cost, bar_x, grad_p, bar_t);
    } else {
      bar_x.noalias() = stage.df_dx.transpose() * bar_f;
      bar_x += bar_cost * stage.dcost_dx;
      grad_p.noalias() += stage.df_dp.transpose() * bar_f;
      grad_p += bar_cost * stage.dcost_dp;
      bar_t = stage.df_dt.dot(bar_f) + bar_cost * stage.dcost_dt;
    }
  }

  void set_time(double t, double& slot) const { slot = t; }
  template <class T>
  void set_time(double t, T& slot) const {
    problem_.time_terms(t, slot);
  }

  // times_ = {t_k, t_k + h/2, t_k + h}, with t_k = t0 + k h; the end of step k is reused as the
  // start of step k + 1.
  void begin_step(double t0, double h, int k) {
    if (k == 0) {
      set_time(t0, times_[0]);
    } else {
      std::swap(times_[0], times_[2]);
    }
    set_time(t0 + (k + 0.5) * h, times_[1]);
    set_time(t0 + (k + 1) * h, times_[2]);
  }

  const Problem& problem_;
  int steps_;
  Rk4Gradient gradient_;
  std::vector<Stage> stages_;  // kAdjoint only
  State x_, stage_x_, lambda_, bar_x_, bar_k_;
  Slopes slopes_;  // k_i in evaluate_cost and evaluate_tangent, k̄_i in evaluate_adjoint
  // kTangent only: S_k, X'_i, the stages' k'_i, L'_i, Σ b_i L'_i, Σ b_i k_i, and the derivatives
  // of a problem without stage_tangent.
  Tangents tangents_, stage_tangents_;
  TangentSlopes tangent_slopes_;
  Decision cost_tangent_, sum_cost_tangent_;
  State sum_f_;
  Derivs derivs_;
  Time times_[3]{};
  Result result_;
  detail::Message message_, construction_error_;
};

}  // namespace nidmpc
