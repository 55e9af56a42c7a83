// SPDX-License-Identifier: MIT
// SweepResult (J and its gradient) and the input and output checks shared by both backends.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <string>

#include "nidmpc/detail/validate.hpp"
#include "nidmpc/errors.hpp"
#include "nidmpc/problem.hpp"

namespace nidmpc {

/// How a sweep ended (SweepResult::status).
enum class SweepStatus {
  kOk,                 ///< cost and gradient are valid
  kInvalidInput,       ///< an argument was invalid (message() says which); nothing was integrated
  kIntegrationFailed,  ///< CVODES failed, or the cost or gradient was not finite (flag says which)
  /// The result is not available yet: a replaying sweep (FleetSolver's lanes) has recorded the
  /// request to evaluate it later. Solver stops the call at once (Solver::deferred()); the
  /// fleet evaluates the request and calls again. Never reaches a user of FleetSolver.
  kDeferred,
};

inline const char* to_string(SweepStatus s) {
  switch (s) {
    case SweepStatus::kOk:
      return "ok";
    case SweepStatus::kInvalidInput:
      return "invalid_input";
    case SweepStatus::kIntegrationFailed:
      return "integration_failed";
    case SweepStatus::kDeferred:
      return "deferred";
  }
  return "unknown";
}

/// J(p, Δt) and its gradient (paper Prop. 1) from one forward and one backward sweep.
template <int M>
struct SweepResult {
  double cost = 0.0;                   ///< J = ∫ L ds + C(Δt)
  Eigen::Matrix<double, M, 1> grad_p;  ///< ∂J/∂p = ξ(t0), shape (m)
  double grad_dt = 0.0;                ///< ∂J/∂Δt = L(x(t0 + Δt)) + C'(Δt)
  SweepStatus status = SweepStatus::kOk;
  /// With kIntegrationFailed: the CVODES return flag, or IntegrationError::kNonFiniteFlag.
  int flag = 0;
};

namespace detail {

/// Checks the arguments shared by every sweep without throwing; the text goes to `why`.
template <class Problem, class State, class Param>
bool sweep_inputs_valid(Message& why, const Problem& problem, const State& x0, double t0,
                        const Param& p, double dt) {
  return check_size(why, "x0", x0, problem.state_dim()) && check_finite(why, "x0", x0) &&
         check_finite(why, "t0", t0) && check_size(why, "p", p, problem.param_dim()) &&
         check_finite(why, "p", p) && check_parameters(why, problem, p) &&
         check_positive(why, "dt", dt);
}

/// Whether a sweep's cost and gradient are finite; if not, the text goes to `why`.
template <int M>
bool sweep_output_finite(Message& why, const SweepResult<M>& r, const char* backend) {
  if (std::isfinite(r.cost) && r.grad_p.allFinite() && std::isfinite(r.grad_dt)) return true;
  char cost[32], grad_dt[32];
  format_into(cost, sizeof cost, r.cost);
  format_into(grad_dt, sizeof grad_dt, r.grad_dt);
  detail::format_cut(why.text, Message::kCapacity,
                     "%s sweep produced a non-finite cost or gradient (cost = %s, grad_dt = %s)",
                     backend, cost, grad_dt);
  return false;
}

/// evaluate() of the sweeps: the status of try_evaluate() as the exception it stands for
/// (std::invalid_argument or IntegrationError). Under NIDMPC_NO_EXCEPTIONS the result is
/// returned with its status.
template <class Result>
const Result& raise_on_failure(const Result& r, const Message& why) {
#if NIDMPC_HAS_EXCEPTIONS
  if (r.status == SweepStatus::kInvalidInput) throw std::invalid_argument(why.c_str());
  if (r.status == SweepStatus::kIntegrationFailed) throw IntegrationError(why.c_str(), r.flag);
#else
  (void)why;
#endif
  return r;
}

/// evaluate_cost() of the sweeps: `status` from their try_evaluate_cost() into `r` (with the
/// non-finite flag for a failure that set no flag of its own), raised as evaluate() raises, and
/// `cost`, or NaN for a failure under NIDMPC_NO_EXCEPTIONS.
template <class Result>
double cost_or_raise(SweepStatus status, double cost, Result& r, const Message& why) {
  r.status = status;
  if (status != SweepStatus::kIntegrationFailed) {
    r.flag = 0;
  } else if (r.flag == 0) {
    r.flag = IntegrationError::kNonFiniteFlag;
  }
  raise_on_failure(r, why);
  return status == SweepStatus::kOk ? cost : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace detail
}  // namespace nidmpc
