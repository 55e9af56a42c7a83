// SPDX-License-Identifier: MIT
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <string>

#include "nidmpc/detail/inline.hpp"
#include "nidmpc/detail/sin_cos.hpp"
#include "nidmpc/detail/validate.hpp"
#include "nidmpc/errors.hpp"
#include "nidmpc/reference.hpp"
#include "nidmpc/sweep.hpp"
#include "nidmpc/tracking_problem.hpp"

namespace nidmpc {

/// J(l, Δt) and its gradient for the paper's problem (TrackingProblem with the ellipse), from its
/// structure: under u_si = k (r - x_si) + ṙ the NID point x_si = [x, y] + l [cos θ, sin θ]
/// obeys d/dt (x_si - r) = -k (x_si - r), so
///   x_si(t) = r(t) + e^{-k (t - t0)} d0,  d0 = x_si(t0) - r(t0),
///   u_si(t) = ṙ(t) - k e^{-k (t - t0)} d0
/// are known in closed form, and only the heading θ' = w = [-sin θ, cos θ] · u_si(t) / l is
/// integrated: RK4 with `steps` steps on this scalar ODE, with the running cost
/// L = (1 - β) ((l_w / r_w) w)² + β l² by the same stages (the β l² term integrates exactly to
/// β l² Δt) and C(Δt) = c / Δt. The gradient is the exact derivative of this discrete J (forward
/// mode: ∂θ/∂l and ∂θ/∂Δt carried beside θ), where l enters through 1 / l in w and through d0,
/// and Δt through h = Δt / steps and the stage times.
///
/// This is a different discretisation of the same continuous J than Rk4Sweep's (which integrates
/// [x, y, θ] and so does not reproduce the exponential exactly): both are fourth order and agree
/// to their discretisation error, not to rounding. Measured
/// (tests/cpp/core/tracking_floor_test.cpp): at 20000 steps the two agree to 1e-11 relative in J
/// and 1e-9 in the gradient; at 50 steps their errors against that are of one order (1e-11 to 3e-5
/// relative over the test's cases, the structural one the smaller in all but one, by at most 2.1x).
/// The model has no saturation, as TrackingProblem. Models the sweep interface of Rk4Sweep
/// (ProblemType, evaluate, evaluate_cost), so it can drive a Solver. The problem is held by
/// reference and must outlive the sweep; nothing allocates.
class TrackingFloorSweep {
 public:
  using ProblemType = TrackingProblem<EllipseReference>;
  using State = ProblemType::State;
  using Param = ProblemType::Param;
  using Result = SweepResult<1>;

  /// Most steps a sweep may take (as Rk4Sweep).
  static constexpr int kMaxSteps = 1000000;

  /// steps >= 1: number of RK4 steps over the horizon.
  TrackingFloorSweep(const ProblemType& problem, int steps) : problem_(problem), steps_(steps) {
    if (steps < 1 || steps > kMaxSteps) {
      detail::throw_invalid("steps", std::to_string(steps),
                            "an integer in [1, " + std::to_string(kMaxSteps) + "]");
    }
    const double ratio = problem.robot().base_length / problem.robot().wheel_radius;
    wheel_weight_ = (1.0 - problem.settings().beta) * ratio * ratio;
    result_.grad_p.setZero();
  }

  TrackingFloorSweep(const TrackingFloorSweep&) = delete;
  TrackingFloorSweep& operator=(const TrackingFloorSweep&) = delete;

  const ProblemType& problem() const { return problem_; }
  int steps() const { return steps_; }

  /// J only. x0 = [x, y, θ] (m, m, rad), p = [l] (m, > 0), Δt > 0 (s). Throws as evaluate();
  /// under NIDMPC_NO_EXCEPTIONS returns NaN on failure.
  double evaluate_cost(const State& x0, double t0, const Param& p, double dt) {
    double j = 0.0;
    const SweepStatus status = try_evaluate_cost(x0, t0, p, dt, j);  // sets j first
    return detail::cost_or_raise(status, j, result_, message_);
  }

  /// J only, never throwing: the status, and J in `cost_out` when it is kOk.
  SweepStatus try_evaluate_cost(const State& x0, double t0, const Param& p, double dt,
                                double& cost_out) {
    if (!detail::sweep_inputs_valid(message_, problem_, x0, t0, p, dt)) {
      return SweepStatus::kInvalidInput;
    }
    Result r;
    sweep<false>(x0, t0, p(0), dt, r);
    cost_out = r.cost;
    if (!std::isfinite(r.cost)) {
      message_.set("tracking floor sweep produced a non-finite cost");
      return SweepStatus::kIntegrationFailed;
    }
    return SweepStatus::kOk;
  }

  /// J, ∂J/∂l and ∂J/∂Δt in one forward sweep. Throws std::invalid_argument for an invalid
  /// argument and IntegrationError for a non-finite result.
  const Result& evaluate(const State& x0, double t0, const Param& p, double dt) {
    return detail::raise_on_failure(try_evaluate(x0, t0, p, dt), message_);
  }

  /// evaluate() without exceptions: the result's status says whether it is valid, message() why
  /// not (the interface Solver drives).
  const Result& try_evaluate(const State& x0, double t0, const Param& p, double dt) {
    result_.flag = 0;
    if (!detail::sweep_inputs_valid(message_, problem_, x0, t0, p, dt)) {
      result_.status = SweepStatus::kInvalidInput;
      return result_;
    }
    sweep<true>(x0, t0, p(0), dt, result_);
    if (detail::sweep_output_finite(message_, result_, "tracking floor")) {
      result_.status = SweepStatus::kOk;
    } else {
      result_.status = SweepStatus::kIntegrationFailed;
      result_.flag = IntegrationError::kNonFiniteFlag;
    }
    return result_;
  }

  /// Why the last evaluation failed.
  const char* message() const { return message_.c_str(); }

 private:
  // Both tangent directions, l and Δt, side by side in one SIMD register.
  using Pair = Eigen::Array2d;

  // u_si / l at one time, and its tangents along l and Δt (also divided by l) per component.
  struct Input {
    double u1, u2;
    Pair du1, du2;
  };

  // The time-only terms advance by recurrences over half steps (off the chain of dependent
  // operations through θ): the ellipse's angle by a rotation, e^{-k τ} by a product. Their
  // rounding grows by about an ulp per half step, far below the scheme's error.
  struct Clock {
    Pair phi;  // [cos φ, sin φ] of the ellipse's angle φ = ω t + phase
    double decay;
  };

  // sin and cos of θ + δ from those of θ by the angle-addition formulas, with δ's by the polynomial
  // kernel alone when |δ| <= π/4 (every stage and step of a resolved horizon): the argument
  // reduction and its quadrant selection stay off the chain of dependent operations through θ.
  // Larger δ take the full sin_cos of θ + δ. The rounding of the carried pair grows by about an
  // ulp per step, far below the scheme's error.
  NIDMPC_ALWAYS_INLINE static void rotate(double theta, double sin_theta, double cos_theta,
                                          double delta, double& s, double& c) {
    constexpr double kQuarterPi = 0.78539816339744830962;
    if (std::fabs(delta) <= kQuarterPi) {
      double sd, cd;
      detail::sin_cos_kernel(delta, sd, cd);
      const double s_new = sin_theta * cd + cos_theta * sd;
      c = cos_theta * cd - sin_theta * sd;
      s = s_new;
    } else {
      detail::sin_cos(theta + delta, s, c);
    }
  }

  template <bool kGradient>
  NIDMPC_ALWAYS_INLINE void sweep(const State& x0, double t0, double l, double dt,
                                  Result& out) const {
    const EllipseReference& ref = problem_.reference();
    const TrackingSettings& set = problem_.settings();
    const double k = set.gain, beta = set.beta, weight = wheel_weight_;
    const int n = steps_;
    const double h = dt / n, dh = 1.0 / n, inv_l = 1.0 / l;

    double s0, c0;
    detail::sin_cos(x0(2), s0, c0);
    Clock clock;
    double cos_phi0, sin_phi0;
    detail::sin_cos(ref.omega * t0 + ref.phase, sin_phi0, cos_phi0);
    clock.phi = Pair(cos_phi0, sin_phi0);
    clock.decay = 1.0;
    // d0 = x_si(t0) - r(t0) and its derivative in l, [cos θ0, sin θ0]; pre-multiplied by -k / l
    // (what u_si / l takes of them) and by k² / l (what its time derivative takes). The
    // reference's ṙ / l = [-a ω sin φ, b ω cos φ] / l and r̈ / l = -ω² [a cos φ, b sin φ] / l.
    const Pair d0(x0(0) + l * c0 - (ref.center_x + ref.a * cos_phi0),
                  x0(1) + l * s0 - (ref.center_y + ref.b * sin_phi0));
    const double kl = k * inv_l;
    const Pair g = -kl * d0, g_l = -kl * Pair(c0, s0), g_t = (k * kl) * d0;
    const Pair rdot = Pair(-ref.a, ref.b) * (ref.omega * inv_l);
    const Pair rddot = Pair(ref.a, ref.b) * (-ref.omega * ref.omega * inv_l);
    double rot_s, rot_c;
    detail::sin_cos(0.5 * ref.omega * h, rot_s, rot_c);
    const double half_decay = std::exp(-0.5 * k * h);

    // Inputs at half step j (time t0 + j h / 2, which moves by j / (2 n) per unit of Δt).
    auto input = [&](const Clock& ck, int j, Input& in) {
      const Pair u = ck.decay * g + rdot * ck.phi.reverse();
      in.u1 = u(0);
      in.u2 = u(1);
      if (kGradient) {
        // ∂(u_si / l)/∂l = (∂u_si/∂l) / l - (u_si / l) / l, with ∂u_si/∂l = -k e^{-kτ} ∂d0/∂l;
        // d/dτ (u_si / l) = (k² e^{-kτ} d0 + r̈) / l, times ∂τ/∂Δt = j / (2 n).
        const Pair u_l = ck.decay * g_l - inv_l * u;
        const Pair u_t = (0.5 * j * dh) * (ck.decay * g_t + rddot * ck.phi);
        in.du1 = Pair(u_l(0), u_t(0));
        in.du2 = Pair(u_l(1), u_t(1));
      }
    };
    auto advance = [&](Clock& ck) {
      ck.phi = rot_c * ck.phi + rot_s * Pair(-ck.phi(1), ck.phi(0));
      ck.decay *= half_decay;
    };

    Input at[3];  // start, middle, end of the step; the end is the next step's start
    input(clock, 0, at[0]);
    // θ and its tangents θ_z = [∂θ/∂l, ∂θ/∂Δt]; Σ b w² and Σ b w w_z (J's quadrature).
    // sin θ_k, cos θ_k are carried from step to step (see rotate).
    double theta = x0(2), q = 0.0, sin_k = s0, cos_k = c0;
    Pair theta_z = Pair::Zero(), q_z = Pair::Zero();
    constexpr double kC[4] = {0.0, 0.5, 0.5, 1.0};
    constexpr double kB[4] = {1.0, 2.0, 2.0, 1.0};
    constexpr int kAt[4] = {0, 1, 1, 2};
    for (int step = 0; step < n; ++step) {
      advance(clock);
      input(clock, 2 * step + 1, at[1]);
      advance(clock);
      input(clock, 2 * step + 2, at[2]);
      double sum = 0.0, s = sin_k, c = cos_k;
      Pair stage_z = theta_z, sum_z = Pair::Zero();
      NIDMPC_UNROLL_STAGES
      for (int i = 0; i < 4; ++i) {
        const Input& in = at[kAt[i]];
        // w = [-sin θ, cos θ] · u_si / l; ∂w/∂θ = -[cos θ, sin θ] · u_si / l.
        const double w = c * in.u2 - s * in.u1;
        q += kB[i] * (w * w);
        sum += kB[i] * w;
        if (kGradient) {
          const double rho = c * in.u1 + s * in.u2;
          const Pair w_z = (c * in.du2 - s * in.du1) - rho * stage_z;
          q_z += (kB[i] * w) * w_z;
          sum_z += kB[i] * w_z;
          // X'_i = θ'_k + c_i (h w'_{i-1} + h' w_{i-1}), with h' = 1/N along Δt only.
          if (i < 3) stage_z = theta_z + (kC[i + 1] * h) * w_z + Pair(0.0, kC[i + 1] * dh * w);
        }
        if (i < 3) rotate(theta, sin_k, cos_k, (kC[i + 1] * h) * w, s, c);
      }
      const double increment = (h / 6.0) * sum;
      rotate(theta, sin_k, cos_k, increment, sin_k, cos_k);
      theta += increment;
      if (kGradient) theta_z += (h / 6.0) * sum_z + Pair(0.0, (dh / 6.0) * sum);
      at[0] = at[2];
    }
    const double c_h = set.horizon_weight;
    out.cost = weight * (h / 6.0) * q + beta * l * l * dt + c_h / dt;
    if (kGradient) {
      out.grad_p(0) = 2.0 * weight * (h / 6.0) * q_z(0) + 2.0 * beta * l * dt;
      out.grad_dt =
          weight * ((dh / 6.0) * q + 2.0 * (h / 6.0) * q_z(1)) + beta * l * l - c_h / (dt * dt);
    }
  }

  const ProblemType& problem_;
  int steps_;
  double wheel_weight_ = 0.0;
  detail::Message message_;
  Result result_;
};

/// Stand-in for the lanes kernel (to be replaced by the SIMD one with this interface): W robots'
/// TrackingFloorSweep evaluations per call. Here each lane is a TrackingFloorSweep built on the
/// spot (no allocation), so results are those of the scalar sweep by construction.
template <int W>
class TrackingFloorLanes {
 public:
  static constexpr int kLanes = W;
  using ProblemType = TrackingProblem<EllipseReference>;
  using State = ProblemType::State;
  using Result = SweepResult<1>;

  explicit TrackingFloorLanes(int steps) : steps_(steps) {
    if (steps < 1 || steps > TrackingFloorSweep::kMaxSteps) {
      detail::throw_invalid(
          "steps", std::to_string(steps),
          "an integer in [1, " + std::to_string(TrackingFloorSweep::kMaxSteps) + "]");
    }
  }
  int steps() const { return steps_; }

  /// Lanes i < count (1 <= count <= W): J and gradient of *problems[i] at (*x0[i], t0[i], l[i],
  /// dt[i]) with the arithmetic of TrackingFloorSweep(*problems[i], steps).try_evaluate. out[i]
  /// has its status (kOk, kInvalidInput or kIntegrationFailed) but no message: for a lane that
  /// is not kOk, the robot's own sweep gives it. Nothing allocates.
  void try_evaluate(int count, const ProblemType* const* problems, const State* const* x0,
                    const double* t0, const double* l, const double* dt, Result* out) {
    for (int i = 0; i < count; ++i) {
      TrackingFloorSweep sweep(*problems[i], steps_);
      out[i] = sweep.try_evaluate(*x0[i], t0[i], TrackingFloorSweep::Param::Constant(l[i]), dt[i]);
    }
  }

 private:
  int steps_;
};

}  // namespace nidmpc
