// SPDX-License-Identifier: MIT
// SweepResult (J and its gradient) and the input and output checks shared by both backends.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <string>

#include "nidmpc/detail/validate.hpp"
#include "nidmpc/errors.hpp"
#include "nidmpc/problem.hpp"

namespace nidmpc {

/// J(p, Δt) and its gradient (paper Prop. 1) from one forward and one backward sweep.
template <int M>
struct SweepResult {
  double cost = 0.0;                   ///< J = ∫ L ds + C(Δt)
  Eigen::Matrix<double, M, 1> grad_p;  ///< ∂J/∂p = ξ(t0), shape (m)
  double grad_dt = 0.0;                ///< ∂J/∂Δt = L(x(t0 + Δt)) + C'(Δt)
};

namespace detail {

/// Validates the arguments shared by every sweep; throws std::invalid_argument.
template <class Problem, class State, class Param>
void check_sweep_inputs(const Problem& problem, const State& x0, double t0, const Param& p,
                        double dt) {
  require_size("x0", x0, problem.state_dim());
  require_finite("x0", x0);
  require_finite("t0", t0);
  require_size("p", p, problem.param_dim());
  require_finite("p", p);
  problem.check_parameters(p);
  require_positive("dt", dt);
}

/// Throws IntegrationError when a sweep produced a non-finite cost or gradient.
template <int M>
void check_sweep_output(const SweepResult<M>& r, const char* backend) {
  if (!std::isfinite(r.cost) || !r.grad_p.allFinite() || !std::isfinite(r.grad_dt)) {
    throw IntegrationError(
        std::string(backend) + " sweep produced a non-finite cost or gradient (cost = " +
            format_value(r.cost) + ", grad_dt = " + format_value(r.grad_dt) + ")",
        IntegrationError::kNonFiniteFlag);
  }
}

}  // namespace detail
}  // namespace nidmpc
