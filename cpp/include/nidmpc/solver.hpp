// SPDX-License-Identifier: MIT
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "nidmpc/detail/validate.hpp"
#include "nidmpc/errors.hpp"
#include "nidmpc/problem.hpp"
#include "nidmpc/sweep.hpp"

namespace nidmpc {

/// How the solver moves (p, Δt).
enum class SolverMethod {
  kGradientDescent,  ///< the paper's Alg. 1: fixed steps γ1, γ2, projected onto the bounds
  kProjectedBfgs,    ///< projected quasi-Newton with Armijo backtracking on the same gradients
};

/// Why the solver stopped.
enum class SolverStatus {
  kConverged,         ///< projected gradient norm ||∂pJ|| + |∂ΔtJ| <= tolerance
  kMaxIterations,     ///< iteration limit reached first
  kLineSearchFailed,  ///< no decrease along a fresh steepest-descent direction (BFGS only)
  kSweepLimit,        ///< settings.max_sweeps sweeps were spent first
  /// step() before any solve(), or solve_from() a coarse solver without a solution: there is
  /// no solution to start from. Nothing was evaluated.
  kNoSolution,
  /// An argument was invalid (a non-finite pose, a negative max_iterations, ...; message() says
  /// which), or the solver was constructed from invalid settings under NIDMPC_NO_EXCEPTIONS.
  /// Nothing was evaluated; p and Δt are those of the previous result.
  kInvalidInput,
  /// The sweep at the starting point failed (CVODES's flag or a non-finite J; message() says
  /// which): p and Δt are that point, cost and gradients NaN. A failing trial point of the line
  /// search is only rejected.
  kIntegrationFailed,
};

inline const char* to_string(SolverStatus s) {
  switch (s) {
    case SolverStatus::kConverged:
      return "converged";
    case SolverStatus::kMaxIterations:
      return "max_iterations";
    case SolverStatus::kLineSearchFailed:
      return "line_search_failed";
    case SolverStatus::kSweepLimit:
      return "sweep_limit";
    case SolverStatus::kNoSolution:
      return "no_solution";
    case SolverStatus::kInvalidInput:
      return "invalid_input";
    case SolverStatus::kIntegrationFailed:
      return "integration_failed";
  }
  return "unknown";
}

inline const char* to_string(SolverMethod m) {
  return m == SolverMethod::kGradientDescent ? "gradient_descent" : "projected_bfgs";
}

/// Settings of the PMPC solver. Bounds: p_lower/p_upper empty means unbounded; Δt is always
/// bounded below by dt_lower > 0.
struct SolverSettings {
  SolverMethod method = SolverMethod::kProjectedBfgs;
  double gamma_p = 1e-3;     ///< γ1, Alg. 1 step on p; also BFGS's initial inverse curvature
  double gamma_dt = 1e-2;    ///< γ2, Alg. 1 step on Δt; also BFGS's initial inverse curvature
  double tolerance = 1e-6;   ///< ε of Alg. 1 on ||∂pJ|| + |∂ΔtJ| (projected at active bounds)
  int max_iterations = 500;  ///< steps per solve()
  Eigen::VectorXd p_lower;   ///< lower bounds on p, shape (m) or empty
  Eigen::VectorXd p_upper;   ///< upper bounds on p, shape (m) or empty
  double dt_lower = 1e-3;    ///< lower bound on Δt (s), > 0
  double dt_upper = std::numeric_limits<double>::infinity();  ///< upper bound on Δt (s)
  double armijo = 1e-4;     ///< sufficient-decrease constant of the line search
  double backtrack = 0.5;   ///< step shrink factor of the line search
  int max_expansions = 8;   ///< step doublings where J is not convex along the step (BFGS)
  int max_sweeps = 0;       ///< sweeps per solve()/step(); 0: bounded by the iterations only
  int max_backtracks = 20;  ///< line-search trials per iteration
  /// step() starts from the extrapolation in time (quadratic through the last three solutions,
  /// linear through two) of the solutions of the previous calls that converged, when the new
  /// time is at most two intervals ahead, projected onto the bounds, instead of from the last
  /// solution. The optimum drifts smoothly along a closed loop, so the first sweep often already
  /// meets the tolerance. With BFGS, each kept solution is first moved by its quasi-Newton step.
  bool extrapolate_warm_start = false;

  /// Throws std::invalid_argument naming the first bad field; m is the parameter count. Under
  /// NIDMPC_NO_EXCEPTIONS records it (nidmpc::last_validation_error()) and returns false.
  bool validate(int m) const {
    using detail::invalid_int;
    using detail::report_invalid;
    if (!detail::require_positive("gamma_p", gamma_p) ||
        !detail::require_positive("gamma_dt", gamma_dt) ||
        !detail::require_positive("tolerance", tolerance))
      return false;
    if (max_iterations < 0) return invalid_int("max_iterations", max_iterations, ">= 0");
    char value[detail::Message::kCapacity], expected[96];
    for (const auto* b : {&p_lower, &p_upper}) {
      const char* name = b == &p_lower ? "p_lower" : "p_upper";
      if (b->size() != 0 && b->size() != m) {
        char what[32];
        detail::format_cut(what, sizeof what, "size of %s", name);
        detail::format_cut(expected, sizeof expected, "0 (unbounded) or %d", m);
        return invalid_int(what, b->size(), expected);
      }
      if (b->hasNaN()) {
        detail::format_into(value, sizeof value, *b);
        return report_invalid(name, value, "no NaN");
      }
    }
    if (p_lower.size() && p_upper.size()) {
      for (int i = 0; i < m; ++i) {
        if (!(p_lower(i) < p_upper(i))) {
          const std::size_t half = sizeof value / 2;
          detail::format_into(value, half - 2, p_lower);
          std::strcat(value, ", ");
          detail::format_into(value + std::strlen(value), half, p_upper);
          return report_invalid("p_lower, p_upper", value, "p_lower < p_upper in every entry");
        }
      }
    }
    if (!detail::require_positive("dt_lower", dt_lower)) return false;
    if (std::isnan(dt_upper) || !(dt_lower < dt_upper)) {
      char lower[32];
      detail::format_into(lower, sizeof lower, dt_lower);
      detail::format_cut(expected, sizeof expected, "greater than dt_lower = %s", lower);
      return detail::invalid_value("dt_upper", dt_upper, expected);
    }
    if (!(armijo > 0 && armijo < 1)) return detail::invalid_value("armijo", armijo, "in (0, 1)");
    if (!(backtrack > 0 && backtrack < 1))
      return detail::invalid_value("backtrack", backtrack, "in (0, 1)");
    if (max_backtracks < 1) return invalid_int("max_backtracks", max_backtracks, ">= 1");
    if (max_expansions < 0) return invalid_int("max_expansions", max_expansions, ">= 0");
    if (max_sweeps < 0) return invalid_int("max_sweeps", max_sweeps, ">= 0");
    return true;
  }
};

/// Result of solve() or step(). Invariant: lower <= [p; Δt] <= upper. cost and gradients are at
/// the last point the solver evaluated: (p, Δt) itself for BFGS and whenever converged; for
/// gradient descent stopped by its iteration limit, the point before the last step (so one
/// online Alg. 1 step costs one sweep; one BFGS step costs at least two).
template <int M>
struct SolveResult {
  static constexpr int kDecisionDim = M == Eigen::Dynamic ? Eigen::Dynamic : M + 1;
  Eigen::Matrix<double, M, 1> p;       ///< parameters, shape (m)
  double dt = 0.0;                     ///< horizon Δt (s)
  double cost = 0.0;                   ///< J at the last evaluated point
  Eigen::Matrix<double, M, 1> grad_p;  ///< ∂J/∂p at the last evaluated point
  double grad_dt = 0.0;                ///< ∂J/∂Δt at the last evaluated point
  double gradient_norm = 0.0;          ///< projected ||∂pJ|| + |∂ΔtJ| there
  int iterations = 0;                  ///< steps taken
  int sweeps = 0;                      ///< forward+backward sweeps (each gives J and gradient)
  Eigen::Matrix<int, kDecisionDim, 1> active;  ///< per [p; Δt]: -1 at lower bound, +1 upper, 0 free
  SolverStatus status = SolverStatus::kMaxIterations;
};

namespace detail {

template <class P, class = void>
struct HasParameterLowerBound : std::false_type {};
template <class P>
struct HasParameterLowerBound<
    P, std::void_t<decltype(std::declval<const P&>().parameter_lower_bound())>> : std::true_type {};

}  // namespace detail

/// The PMPC solver (paper Sec. III, Alg. 1) over any sweep backend (Rk4Sweep, CvodesSweep).
/// A problem may declare parameter_lower_bound() (the edge of its domain, e.g. l > 0); the solver
/// never steps below it, whatever the settings' bounds.
/// Owns its sweep; holds no allocation-requiring state on the hot path when dimensions are fixed.
template <class Sweep>
class Solver {
 private:
  // The solution of one solve() or step(), kept for extrapolate_warm_start; valid when that call
  // converged.
  struct Kept {
    typename ProblemTypesOf<typename Sweep::ProblemType>::Decision z;
    double t = 0.0;
    bool valid = false;
  };
  static constexpr int kKept = 3;

 public:
  using Problem = typename Sweep::ProblemType;
  using Types = ProblemTypesOf<Problem>;
  using State = typename Types::State;
  using Param = typename Types::Param;
  using Decision = typename Types::Decision;
  using Result = SolveResult<Types::kParamDim>;
  using InverseHessian = Eigen::Matrix<double, Types::kDecisionDim, Types::kDecisionDim>;

  /// sweep_args are forwarded to the Sweep constructor, e.g. (problem, steps) for Rk4Sweep.
  template <class... SweepArgs>
  explicit Solver(const SolverSettings& settings, SweepArgs&&... sweep_args)
      : sweep_(std::forward<SweepArgs>(sweep_args)...), settings_(settings) {
    m_ = sweep_.problem().param_dim();
    // Throws std::invalid_argument; under NIDMPC_NO_EXCEPTIONS every call reports kInvalidInput
    // with the text instead (and the bounds are dropped, so that nothing reads out of range).
    if (!settings_.validate(m_)) {
      construction_error_.set(detail::validation_failure().message.c_str());
      settings_ = SolverSettings{};
    }
    const int nz = m_ + 1;
    const double inf = std::numeric_limits<double>::infinity();
    lower_.resize(nz);
    upper_.resize(nz);
    for (int i = 0; i < m_; ++i) {
      lower_(i) = settings_.p_lower.size() ? settings_.p_lower(i) : -inf;
      upper_(i) = settings_.p_upper.size() ? settings_.p_upper(i) : inf;
    }
    if constexpr (detail::HasParameterLowerBound<Problem>::value) {
      const Param domain = sweep_.problem().parameter_lower_bound();
      for (int i = 0; i < m_; ++i) {
        lower_(i) = std::max(lower_(i), domain(i));
        if (!(lower_(i) < upper_(i))) {
          char value[detail::Message::kCapacity], expected[detail::Message::kCapacity];
          char bound[detail::Message::kCapacity - 40];
          detail::format_into(value, sizeof value, settings_.p_upper);
          detail::format_into(bound, sizeof bound, domain);
          detail::format_cut(expected, sizeof expected, "above the problem's lower bound %s",
                             bound);
          detail::report_invalid("p_upper", value, expected);
          construction_error_.set_invalid("p_upper", value, expected);
          upper_(i) = inf;
        }
      }
    }
    lower_(m_) = settings_.dt_lower;
    upper_(m_) = settings_.dt_upper;
    z_.resize(nz);
    g_.resize(nz);
    z_trial_.resize(nz);
    g_trial_.resize(nz);
    d_.resize(nz);
    s_.resize(nz);
    y_.resize(nz);
    hy_.resize(nz);
    step_scale_.resize(nz);
    step_scale_.head(m_).setConstant(settings_.gamma_p);
    step_scale_(m_) = settings_.gamma_dt;
    h_.resize(nz, nz);
    for (auto& k : kept_) k.z.resize(nz);
    p_work_.resize(m_);
    result_.p.resize(m_);
    result_.grad_p.resize(m_);
    result_.active.resize(nz);
  }

  Solver(const Solver&) = delete;
  Solver& operator=(const Solver&) = delete;

  Sweep& sweep() { return sweep_; }
  const Sweep& sweep() const { return sweep_; }
  const SolverSettings& settings() const { return settings_; }
  bool has_solution() const { return has_solution_; }
  const Result& result() const { return result_; }
  /// Why the last call ended with kInvalidInput or kIntegrationFailed (else empty).
  const char* message() const { return message_.c_str(); }
  /// With kIntegrationFailed: the sweep's flag (a CVODES return flag, or
  /// IntegrationError::kNonFiniteFlag).
  int integration_flag() const { return sweep_flag_; }
  /// Whether the last call stopped at a sweep that answered SweepStatus::kDeferred (only a
  /// replaying sweep does, under FleetSolver's lanes): that call's result and state are not
  /// meaningful; restore() the checkpoint saved before it and call again once the sweep can
  /// answer. Always false for a sweep that never defers.
  bool deferred() const { return deferred_; }

  /// Solves from the initial guess (p0, Δt0), projected onto the bounds, for pose/state x0 at
  /// time t0, taking at most settings.max_iterations steps. solve(), solve_from() and step()
  /// never throw for what they are given (statuses kInvalidInput, kIntegrationFailed), only
  /// for a problem's own error (a Python callback's exception).
  const Result& solve(const State& x0, double t0, const Param& p0, double dt0) {
    if (!begin(x0, t0) || !detail::check_size(message_, "p0", p0, m_) ||
        !detail::check_finite(message_, "p0", p0) ||
        !detail::check_positive(message_, "dt0", dt0)) {
      return invalid();
    }
    z_.head(m_) = p0;
    z_(m_) = dt0;
    project(z_);
    reset_curvature();
    forget_kept();  // also when this solve fails
    run(x0, t0, settings_.max_iterations);
    if (!deferred_) remember(t0);
    return result_;
  }

  /// The second level of a two-level cold solve: starts from the solution and the curvature
  /// estimate of `coarse`, a solver of the same problem that has just solved for the same x0 and
  /// t0 on a cheaper sweep (an Rk4Sweep with a few steps, or CVODES at loose tolerances), and
  /// converges on this solver's sweep to this solver's tolerance, taking at most
  /// settings.max_iterations steps. The answer is this solver's own; the coarse solve only
  /// brings it close, where the last steps are nearly Newton steps.
  template <class CoarseSweep>
  const Result& solve_from(const Solver<CoarseSweep>& coarse, const State& x0, double t0) {
    if (!begin(x0, t0)) return invalid();
    if (!coarse.has_solution_) {
      message_.set("Solver::solve_from: the coarse solver has no solution; solve first");
      return invalid(SolverStatus::kNoSolution);
    }
    if (coarse.m_ != m_) {
      char value[16], expected[16];
      detail::format_cut(value, sizeof value, "%d", coarse.m_);
      detail::format_cut(expected, sizeof expected, "%d", m_);
      message_.set_invalid("parameter count of the coarse solver", value, expected);
      return invalid();
    }
    z_ = coarse.z_;
    project(z_);
    h_ = coarse.h_;
    curvature_scaled_ = coarse.curvature_scaled_;
    forget_kept();
    run(x0, t0, settings_.max_iterations);
    if (!deferred_) remember(t0);
    return result_;
  }

  /// Online mode: at most max_iterations steps from the previous solution (warm start) for the
  /// new state x0 and time t0. Requires an earlier solve() (else kNoSolution). An invalid x0
  /// or t0 (NaN, wrong size) gives kInvalidInput and leaves the solver as it was.
  const Result& step(const State& x0, double t0, int max_iterations = 1) {
    if (!begin(x0, t0)) return invalid();
    if (!has_solution_) {
      message_.set("Solver::step: no previous solution to warm-start from; call solve()");
      return invalid(SolverStatus::kNoSolution);
    }
    if (max_iterations < 0) {
      char value[16];
      detail::format_cut(value, sizeof value, "%d", max_iterations);
      message_.set_invalid("max_iterations", value, ">= 0");
      return invalid();
    }
    if (!settings_.extrapolate_warm_start) return run(x0, t0, max_iterations);
    if (kept_[0].valid) z_ = kept_[0].z;  // the last solution, refined
    if (!extrapolate(t0)) {
      run(x0, t0, max_iterations);
    } else if (run(x0, t0, max_iterations).status == SolverStatus::kIntegrationFailed &&
               !deferred_) {
      // The extrapolated start could not be integrated: start from the last solution.
      const int spent = result_.sweeps;
      z_ = kept_[0].z;
      run(x0, t0, max_iterations);
      result_.sweeps += spent;
    }
    if (deferred_) return result_;
    remember(t0);
    return result_;
  }

  /// Forgets the warm start.
  void reset() {
    has_solution_ = false;
    forget_kept();
  }

  /// What a call reads of the calls before it: enough to run a call again from the same start
  /// (FleetSolver replays deferred calls). Fixed-size when the problem's dimensions are fixed.
  struct Checkpoint {
    bool has_solution = false;
    bool curvature_scaled = false;
    double last_norm = 0.0;
    Decision z, g;
    InverseHessian h;
    Kept kept[kKept];
    Result result;
    int sweep_flag = 0;
  };

  /// Copies that state into `c` (no allocation when dimensions are fixed, or after the first
  /// save into `c`).
  void save(Checkpoint& c) const {
    c.has_solution = has_solution_;
    c.curvature_scaled = curvature_scaled_;
    c.last_norm = last_norm_;
    c.z = z_;
    c.g = g_;
    c.h = h_;
    for (int i = 0; i < kKept; ++i) c.kept[i] = kept_[i];
    c.result = result_;
    c.sweep_flag = sweep_flag_;
  }

  /// Puts the solver back to the state saved in `c`: what the next call reads is then as if the
  /// calls after that save had not happened (not message() nor the sweep's own state, which a
  /// call sets before it reads them). For running a call again, as FleetSolver's replay does.
  void restore(const Checkpoint& c) {
    has_solution_ = c.has_solution;
    curvature_scaled_ = c.curvature_scaled;
    last_norm_ = c.last_norm;
    z_ = c.z;
    g_ = c.g;
    h_ = c.h;
    for (int i = 0; i < kKept; ++i) kept_[i] = c.kept[i];
    result_ = c.result;
    sweep_flag_ = c.sweep_flag;
    deferred_ = false;
  }

 private:
  // One sweep at z: J into cost and the gradient into g; false when the sweep failed (its
  // status in sweep_status_, its text in message_).
  bool evaluate(const State& x0, double t0, const Decision& z, Decision& g, double& cost) {
    p_work_ = z.head(m_);
    const auto& r = sweep_.try_evaluate(x0, t0, p_work_, z(m_));
    ++result_.sweeps;
    if (r.status != SweepStatus::kOk) {
      if (r.status == SweepStatus::kDeferred) {
        deferred_ = true;  // every caller stops the call at once
        return false;
      }
      sweep_status_ = r.status;
      sweep_flag_ = r.flag;
      message_.set(sweep_.message());
      return false;
    }
    g.head(m_) = r.grad_p;
    g(m_) = r.grad_dt;
    cost = r.cost;
    return true;
  }

  // The checks every call starts with; false (and the text in message_) when x0 or t0 is
  // invalid or the solver was constructed from invalid settings.
  bool begin(const State& x0, double t0) {
    deferred_ = false;
    if (construction_error_.text[0] != '\0') {
      message_.set(construction_error_.c_str());
      return false;
    }
    message_.clear();
    return detail::check_size(message_, "x0", x0, sweep_.problem().state_dim()) &&
           detail::check_finite(message_, "x0", x0) && detail::check_finite(message_, "t0", t0);
  }

  // kInvalidInput: the previous result with this status (nothing evaluated).
  const Result& invalid(SolverStatus status = SolverStatus::kInvalidInput) {
    result_.iterations = 0;
    result_.sweeps = 0;
    result_.status = status;
    return result_;
  }

  // The sweep at the starting point z_ failed.
  const Result& failed() {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    result_.p = z_.head(m_);
    result_.dt = z_(m_);
    result_.cost = result_.grad_dt = result_.gradient_norm = nan;
    result_.grad_p.setConstant(nan);
    for (int i = 0; i <= m_; ++i) {
      result_.active(i) = at_lower(z_, i) ? -1 : (at_upper(z_, i) ? 1 : 0);
    }
    result_.status = sweep_status_ == SweepStatus::kInvalidInput ? SolverStatus::kInvalidInput
                                                                 : SolverStatus::kIntegrationFailed;
    return result_;
  }

  // Clamps z to the bounds, and puts a value within rounding of a bound (16 ulp of max(1,
  // |bound|)) on it: from a point a rounding error inside, the step onto the bound decreases J by
  // less than J's own rounding, so line searches along it would fail.
  void project(Decision& z) const {
    constexpr double kSnap = 16.0 * std::numeric_limits<double>::epsilon();
    z = z.cwiseMax(lower_).cwiseMin(upper_);
    for (int i = 0; i <= m_; ++i) {
      const double lo = lower_(i), up = upper_(i);
      if (std::isfinite(lo) && z(i) - lo <= kSnap * std::max(1.0, std::abs(lo))) z(i) = lo;
      if (std::isfinite(up) && up - z(i) <= kSnap * std::max(1.0, std::abs(up))) z(i) = up;
    }
  }

  void forget_kept() {
    for (auto& k : kept_) k.valid = false;
  }

  // With extrapolate_warm_start, keeps the solution as kept_[0] (the older ones shift down; a
  // call at the same time as the last replaces it), moved by the quasi-Newton step -H g that the
  // solver did not need to take: a solution that met the tolerance at its first sweep is only
  // that close to the optimum, and extrapolation would amplify its error. The result is not
  // changed.
  void remember(double t0) {
    if (!settings_.extrapolate_warm_start) return;
    if (!(kept_[0].valid && kept_[0].t == t0)) {
      for (int i = kKept - 1; i > 0; --i) std::swap(kept_[i], kept_[i - 1]);
    }
    Kept& last = kept_[0];
    last.z = z_;
    last.t = t0;
    last.valid = result_.status == SolverStatus::kConverged;
    if (last.valid && settings_.method == SolverMethod::kProjectedBfgs) {
      direction();
      if (d_.dot(g_) < 0.0) {
        last.z += d_;
        project(last.z);
      }
    }
  }

  // z_ becomes the value at t0 of the polynomial through the kept solutions (the last three, or
  // two when only two are valid or the three are unevenly spaced: quadratic or linear
  // extrapolation in time), projected onto the bounds, when t0 is ahead of the last by at most
  // two of their intervals; else it stays. Returns whether it moved.
  bool extrapolate(double t0) {
    int count = 0;
    while (count < kKept && kept_[count].valid) ++count;
    if (count < 2) return false;
    const double ahead = t0 - kept_[0].t, interval = kept_[0].t - kept_[1].t;
    if (!(interval > 0.0) || !(ahead > 0.0) || ahead > 2.0 * interval) return false;
    if (count == 3) {
      // Uneven spacing g = t1 - t2 against h = t0 - t1 weights the oldest by about 2 h / g.
      const double older = kept_[1].t - kept_[2].t;
      if (!(older >= 0.5 * interval && older <= 2.0 * interval)) count = 2;
    }
    // As increments from the last solution (the weights sum to 1), so that a variable that kept
    // one value, such as l held at its bound, keeps it exactly.
    z_ = kept_[0].z;
    for (int i = 1; i < count; ++i) {
      double w = 1.0;
      for (int j = 0; j < count; ++j) {
        if (j != i) w *= (t0 - kept_[j].t) / (kept_[i].t - kept_[j].t);
      }
      z_ += w * (kept_[i].z - kept_[0].z);
    }
    project(z_);
    return true;
  }

  bool at_lower(const Decision& z, int i) const { return z(i) <= lower_(i); }
  bool at_upper(const Decision& z, int i) const { return z(i) >= upper_(i); }

  // A variable is held when it sits at a bound and the gradient pushes it outwards.
  bool held(const Decision& z, const Decision& g, int i) const {
    return (at_lower(z, i) && g(i) > 0) || (at_upper(z, i) && g(i) < 0);
  }

  double projected_norm(const Decision& z, const Decision& g) const {
    double np = 0.0;
    for (int i = 0; i < m_; ++i) {
      if (!held(z, g, i)) np += g(i) * g(i);
    }
    return std::sqrt(np) + (held(z, g, m_) ? 0.0 : std::abs(g(m_)));
  }

  void reset_curvature() {
    h_.setZero();
    h_.diagonal() = step_scale_;
    curvature_scaled_ = false;
  }

  void finish(double cost, SolverStatus status) {
    result_.p = z_.head(m_);
    result_.dt = z_(m_);
    result_.cost = cost;
    result_.grad_p = g_.head(m_);
    result_.grad_dt = g_(m_);
    result_.gradient_norm = last_norm_;
    for (int i = 0; i <= m_; ++i) {
      result_.active(i) = at_lower(z_, i) ? -1 : (at_upper(z_, i) ? 1 : 0);
    }
    result_.status = status;
    has_solution_ = true;
  }

  const Result& run(const State& x0, double t0, int max_iterations) {
    result_.iterations = 0;
    result_.sweeps = 0;
    if (settings_.method == SolverMethod::kGradientDescent)
      return run_gradient_descent(x0, t0, max_iterations);
    return run_bfgs(x0, t0, max_iterations);
  }

  bool out_of_sweeps() const {
    return settings_.max_sweeps > 0 && result_.sweeps >= settings_.max_sweeps;
  }

  // Alg. 1: p -= γ1 ∂pJ, Δt -= γ2 ∂ΔtJ, projected onto the bounds, while the norm exceeds ε.
  const Result& run_gradient_descent(const State& x0, double t0, int max_iterations) {
    while (true) {
      double cost = 0.0;
      if (!evaluate(x0, t0, z_, g_, cost)) return deferred_ ? result_ : failed();
      last_norm_ = projected_norm(z_, g_);
      if (last_norm_ <= settings_.tolerance) {
        finish(cost, SolverStatus::kConverged);
        return result_;
      }
      if (result_.iterations >= max_iterations || out_of_sweeps()) {
        finish(cost, result_.iterations >= max_iterations ? SolverStatus::kMaxIterations
                                                          : SolverStatus::kSweepLimit);
        return result_;
      }
      z_ -= step_scale_.cwiseProduct(g_);
      project(z_);
      ++result_.iterations;
      if (result_.iterations >= max_iterations) {
        // The step is taken; its point is not evaluated (one sweep per online step).
        finish(cost, SolverStatus::kMaxIterations);
        return result_;
      }
    }
  }

  // Projected BFGS: direction -H g on the free variables, projected Armijo backtracking (and
  // doubling where J is not convex along the step), BFGS update of H on the free variables with
  // a per-variable secant scaling of the first H.
  const Result& run_bfgs(const State& x0, double t0, int max_iterations) {
    double cost = 0.0;
    if (!evaluate(x0, t0, z_, g_, cost)) return deferred_ ? result_ : failed();
    while (true) {
      last_norm_ = projected_norm(z_, g_);
      if (last_norm_ <= settings_.tolerance) {
        finish(cost, SolverStatus::kConverged);
        return result_;
      }
      if (result_.iterations >= max_iterations) {
        finish(cost, SolverStatus::kMaxIterations);
        return result_;
      }
      if (out_of_sweeps()) {
        finish(cost, SolverStatus::kSweepLimit);
        return result_;
      }
      double trial_cost = 0.0;
      bool accepted = line_search(x0, t0, cost, trial_cost);
      if (!accepted && !deferred_ && curvature_scaled_) {
        reset_curvature();  // retry once along the scaled steepest descent
        accepted = line_search(x0, t0, cost, trial_cost);
      }
      if (deferred_) return result_;
      if (!accepted) {
        finish(cost, out_of_sweeps() ? SolverStatus::kSweepLimit : SolverStatus::kLineSearchFailed);
        return result_;
      }
      s_ = z_trial_ - z_;
      y_ = g_trial_ - g_;
      z_ = z_trial_;
      g_ = g_trial_;
      cost = trial_cost;
      update_curvature();
      ++result_.iterations;
    }
  }

  // Armijo backtracking from α = 1 along P(z + α d); when the accepted full step shows J not
  // convex along it (sᵀy <= 0), doubles α while J keeps falling. Leaves the point in z_trial_.
  bool line_search(const State& x0, double t0, double cost, double& trial_cost) {
    direction();
    if (d_.dot(g_) >= 0.0) {
      reset_curvature();
      direction();
    }
    double alpha = 1.0;
    for (int k = 0; k < settings_.max_backtracks && !out_of_sweeps();
         ++k, alpha *= settings_.backtrack) {
      z_trial_ = z_ + alpha * d_;
      project(z_trial_);
      const double decrease = g_.dot(z_trial_ - z_);
      if (!(decrease < 0.0)) return false;  // the projected step no longer descends
      if (!evaluate_trial(x0, t0, z_trial_, g_trial_, trial_cost)) {
        if (deferred_) return false;
        continue;
      }
      if (trial_cost > cost + settings_.armijo * decrease) continue;
      if (k == 0) expand(x0, t0, alpha, trial_cost);
      return true;
    }
    return false;
  }

  // A trial point whose integration fails (a horizon or parameter too large to integrate) is a
  // rejected trial, not an error: the line search backs off from it.
  bool evaluate_trial(const State& x0, double t0, const Decision& z, Decision& g, double& cost) {
    return evaluate(x0, t0, z, g, cost);
  }

  void expand(const State& x0, double t0, double alpha, double& trial_cost) {
    for (int e = 0; e < settings_.max_expansions && !out_of_sweeps(); ++e) {
      if ((z_trial_ - z_).dot(g_trial_ - g_) > 0.0) return;  // convex along the step
      alpha *= 2.0;
      s_ = z_ + alpha * d_;
      project(s_);
      if (s_ == z_trial_) return;  // the bounds stop the step
      double cost = 0.0;
      if (!evaluate_trial(x0, t0, s_, y_, cost) || !(cost < trial_cost)) return;
      z_trial_ = s_;
      g_trial_ = y_;
      trial_cost = cost;
    }
  }

  void direction() {
    // d_F = -H_FF g_F on the free set F; held variables do not move.
    for (int i = 0; i <= m_; ++i) s_(i) = held(z_, g_, i) ? 0.0 : g_(i);
    d_.noalias() = -h_ * s_;
    for (int i = 0; i <= m_; ++i) {
      if (held(z_, g_, i)) d_(i) = 0.0;
    }
  }

  // BFGS update from s = z+ - z, y = g+ - g (z_, g_ already hold z+, g+), restricted to the
  // variables free at z+; skipped when sᵀy <= 0 so that H stays positive definite.
  void update_curvature() {
    for (int i = 0; i <= m_; ++i) {
      if (held(z_, g_, i)) s_(i) = y_(i) = 0.0;
    }
    const double sy = s_.dot(y_);
    if (!(sy > 1e-12 * s_.norm() * y_.norm())) return;
    if (!curvature_scaled_) {
      // Per-variable secant estimates where they are positive; the paper's γ elsewhere.
      h_.setZero();
      for (int i = 0; i <= m_; ++i) {
        const double si_yi = s_(i) * y_(i);
        h_(i, i) = si_yi > 0.0 ? si_yi / (y_(i) * y_(i)) : step_scale_(i);
      }
      curvature_scaled_ = true;
    }
    // H+ = (I - ρ s yᵀ) H (I - ρ y sᵀ) + ρ s sᵀ, written without temporaries of size n×n.
    const double rho = 1.0 / sy;
    hy_.noalias() = h_ * y_;
    const double yhy = y_.dot(hy_);
    h_.noalias() -= rho * (hy_ * s_.transpose() + s_ * hy_.transpose());
    h_.noalias() += (rho * rho * yhy + rho) * (s_ * s_.transpose());
  }

  template <class>
  friend class Solver;  // solve_from() reads the coarse solver's point and curvature

  Sweep sweep_;
  SolverSettings settings_;
  int m_ = 0;
  bool has_solution_ = false;
  bool curvature_scaled_ = false;
  bool deferred_ = false;  // the last call stopped at a kDeferred sweep
  double last_norm_ = 0.0;
  Decision lower_, upper_, z_, g_, z_trial_, g_trial_, d_, s_, y_, hy_, step_scale_;
  InverseHessian h_;
  Param p_work_;
  Kept kept_[kKept];  // newest first
  Result result_;
  SweepStatus sweep_status_ = SweepStatus::kOk;
  int sweep_flag_ = 0;
  detail::Message message_, construction_error_;
};

}  // namespace nidmpc
