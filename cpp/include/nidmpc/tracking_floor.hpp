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

  /// J only. x0 = [x, y, θ] (m, m, rad), p = [l] (m, > 0), Δt > 0 (s).
  double evaluate_cost(const State& x0, double t0, const Param& p, double dt) {
    detail::check_sweep_inputs(problem_, x0, t0, p, dt);
    Result r;
    sweep<false>(x0, t0, p(0), dt, r);
    if (!std::isfinite(r.cost)) {
      throw IntegrationError("tracking floor sweep produced a non-finite cost",
                             IntegrationError::kNonFiniteFlag);
    }
    return r.cost;
  }

  /// J, ∂J/∂l and ∂J/∂Δt in one forward sweep.
  const Result& evaluate(const State& x0, double t0, const Param& p, double dt) {
    detail::check_sweep_inputs(problem_, x0, t0, p, dt);
    sweep<true>(x0, t0, p(0), dt, result_);
    detail::check_sweep_output(result_, "tracking floor");
    return result_;
  }

 private:
  // u_si / l at one time, with its tangents along l and Δt (also divided by l).
  struct Input {
    double u1, u2, ul1, ul2, ut1, ut2;
  };

  // The time-only terms advance by recurrences over half steps (off the chain of dependent
  // operations through θ): the ellipse's angle by a rotation, e^{-k τ} by a product. Their
  // rounding grows by about an ulp per half step, far below the scheme's error.
  struct Clock {
    double cos_phi, sin_phi, decay;
  };

  template <bool kGradient>
  NIDMPC_ALWAYS_INLINE void sweep(const State& x0, double t0, double l, double dt,
                                  Result& out) const {
    const EllipseReference& ref = problem_.reference();
    const TrackingSettings& set = problem_.settings();
    const double k = set.gain, beta = set.beta, weight = wheel_weight_;
    const int n = steps_;
    const double h = dt / n, dh = 1.0 / n, inv_l = 1.0 / l;
    const double aw = ref.a * ref.omega, bw = ref.b * ref.omega;
    const double aww = aw * ref.omega, bww = bw * ref.omega;

    double s0, c0;
    detail::sin_cos(x0(2), s0, c0);
    Clock clock;
    detail::sin_cos(ref.omega * t0 + ref.phase, clock.sin_phi, clock.cos_phi);
    clock.decay = 1.0;
    // d0 = x_si(t0) - r(t0) and its derivative in l, [cos θ0, sin θ0]; pre-multiplied by -k / l
    // (what u_si / l takes of them) and by k² / l (what its time derivative takes).
    const double d1 = x0(0) + l * c0 - (ref.center_x + ref.a * clock.cos_phi);
    const double d2 = x0(1) + l * s0 - (ref.center_y + ref.b * clock.sin_phi);
    const double kl = k * inv_l;
    const double g1 = -kl * d1, g2 = -kl * d2, gl1 = -kl * c0, gl2 = -kl * s0;
    const double q1 = k * kl * d1, q2 = k * kl * d2;
    double rot_s, rot_c;
    detail::sin_cos(0.5 * ref.omega * h, rot_s, rot_c);
    const double half_decay = std::exp(-0.5 * k * h);

    // Inputs at half step j (time t0 + j h / 2, which moves by j / (2 n) per unit of Δt).
    auto input = [&](const Clock& ck, int j, Input& in) {
      const double rd1 = -aw * ck.sin_phi, rd2 = bw * ck.cos_phi;
      in.u1 = ck.decay * g1 + rd1 * inv_l;
      in.u2 = ck.decay * g2 + rd2 * inv_l;
      if (kGradient) {
        // ∂(u_si / l)/∂l = (∂u_si/∂l) / l - (u_si / l) / l, with ∂u_si/∂l = -k e^{-kτ} ∂d0/∂l.
        in.ul1 = ck.decay * gl1 - in.u1 * inv_l;
        in.ul2 = ck.decay * gl2 - in.u2 * inv_l;
        // d/dτ (u_si / l) = (k² e^{-kτ} d0 + r̈) / l, times ∂τ/∂Δt = j / (2 n).
        const double tau_dt = 0.5 * j * dh;
        in.ut1 = tau_dt * (ck.decay * q1 - aww * ck.cos_phi * inv_l);
        in.ut2 = tau_dt * (ck.decay * q2 - bww * ck.sin_phi * inv_l);
      }
    };
    auto advance = [&](Clock& ck) {
      const double c = ck.cos_phi * rot_c - ck.sin_phi * rot_s;
      ck.sin_phi = ck.sin_phi * rot_c + ck.cos_phi * rot_s;
      ck.cos_phi = c;
      ck.decay *= half_decay;
    };

    Input at[3];  // start, middle, end of the step; the end is the next step's start
    input(clock, 0, at[0]);
    double theta = x0(2), theta_l = 0.0, theta_t = 0.0;
    double q = 0.0, ql = 0.0, qt = 0.0;
    constexpr double kC[4] = {0.0, 0.5, 0.5, 1.0};
    constexpr double kB[4] = {1.0, 2.0, 2.0, 1.0};
    constexpr int kAt[4] = {0, 1, 1, 2};
    for (int step = 0; step < n; ++step) {
      advance(clock);
      input(clock, 2 * step + 1, at[1]);
      advance(clock);
      input(clock, 2 * step + 2, at[2]);
      double stage = theta, stage_l = theta_l, stage_t = theta_t;
      double sum = 0.0, sum_l = 0.0, sum_t = 0.0;
      NIDMPC_UNROLL_STAGES
      for (int i = 0; i < 4; ++i) {
        const Input& in = at[kAt[i]];
        double s, c;
        detail::sin_cos(stage, s, c);
        // w = [-sin θ, cos θ] · u_si / l; ∂w/∂θ = -[cos θ, sin θ] · u_si / l.
        const double w = c * in.u2 - s * in.u1;
        q += kB[i] * (w * w);
        sum += kB[i] * w;
        if (kGradient) {
          const double rho = c * in.u1 + s * in.u2;
          const double w_l = (c * in.ul2 - s * in.ul1) - rho * stage_l;
          const double w_t = (c * in.ut2 - s * in.ut1) - rho * stage_t;
          ql += kB[i] * (w * w_l);
          qt += kB[i] * (w * w_t);
          sum_l += kB[i] * w_l;
          sum_t += kB[i] * w_t;
          if (i < 3) {
            stage_l = theta_l + (kC[i + 1] * h) * w_l;
            stage_t = theta_t + (kC[i + 1] * h) * w_t + (kC[i + 1] * dh) * w;
          }
        }
        if (i < 3) stage = theta + (kC[i + 1] * h) * w;
      }
      theta += (h / 6.0) * sum;
      if (kGradient) {
        theta_l += (h / 6.0) * sum_l;
        theta_t += (h / 6.0) * sum_t + (dh / 6.0) * sum;
      }
      at[0] = at[2];
    }
    const double c_h = set.horizon_weight;
    out.cost = weight * (h / 6.0) * q + beta * l * l * dt + c_h / dt;
    if (kGradient) {
      out.grad_p(0) = 2.0 * weight * (h / 6.0) * ql + 2.0 * beta * l * dt;
      out.grad_dt =
          weight * ((dh / 6.0) * q + 2.0 * (h / 6.0) * qt) + beta * l * l - c_h / (dt * dt);
    }
  }

  const ProblemType& problem_;
  int steps_;
  double wheel_weight_ = 0.0;
  Result result_;
};

}  // namespace nidmpc
