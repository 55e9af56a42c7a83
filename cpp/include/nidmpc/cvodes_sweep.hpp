// SPDX-License-Identifier: MIT
// The CVODES backend: J and its adjoint gradient (paper Prop. 1) by SUNDIALS CVODES.
#pragma once

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <memory>
#include <string>
#include <utility>

#include "nidmpc/detail/nvector_kernels.hpp"
#include "nidmpc/detail/validate.hpp"
#include "nidmpc/errors.hpp"
#include "nidmpc/problem.hpp"
#include "nidmpc/sweep.hpp"

namespace nidmpc {

/// Linear multistep family used by CVODES for the forward and the backward problem.
enum class CvodesMethod { kAdams, kBdf };

/// Tolerances and limits of the CVODES backend.
struct CvodesSettings {
  double rtol = 1e-6;                          ///< relative tolerance, forward and backward
  double atol = 1e-9;                          ///< absolute tolerance on x, λ and the quadratures
  CvodesMethod method = CvodesMethod::kAdams;  ///< non-stiff problems: Adams with fixed point
  long max_steps = 20000;                      ///< per sweep direction
  int checkpoint_steps = 200;                  ///< steps between checkpoints (CVodeAdjInit Nd)
  bool quadrature_error_control = true;        ///< include ∫ L and ξ in the error test

  void validate() const {
    detail::require_positive("rtol", rtol);
    detail::require_positive("atol", atol);
    if (max_steps < 1) detail::throw_invalid("max_steps", std::to_string(max_steps), ">= 1");
    if (checkpoint_steps < 1)
      detail::throw_invalid("checkpoint_steps", std::to_string(checkpoint_steps), ">= 1");
  }
};

namespace detail {

struct ContextDeleter {
  void operator()(SUNContext ctx) const { SUNContext_Free(&ctx); }
};
struct VectorDeleter {
  void operator()(N_Vector v) const { N_VDestroy(v); }
};
struct CvodeDeleter {
  void operator()(void* mem) const { CVodeFree(&mem); }
};
struct NonlinearSolverDeleter {
  void operator()(SUNNonlinearSolver s) const { SUNNonlinSolFree(s); }
};

using ContextPtr = std::unique_ptr<std::remove_pointer_t<SUNContext>, ContextDeleter>;
using VectorPtr = std::unique_ptr<std::remove_pointer_t<N_Vector>, VectorDeleter>;
using CvodePtr = std::unique_ptr<void, CvodeDeleter>;
using NonlinearSolverPtr =
    std::unique_ptr<std::remove_pointer_t<SUNNonlinearSolver>, NonlinearSolverDeleter>;

}  // namespace detail

/// Forward and adjoint sweeps by SUNDIALS CVODES (paper Prop. 1): CVodeF integrates x with
/// ∫ L as a quadrature and stores checkpoints; CVodeB integrates λ̇ = -∂x L^T - ∂x f^T λ from
/// λ(t0 + Δt) = 0 back to t0 with ξ̇ = -∂p L^T - ∂p f^T λ as a backward quadrature, so that
/// ∂J/∂p = ξ(t0) and ∂J/∂Δt = L(x(t0 + Δt)) + C'(Δt). Every SUNDIALS object is created in the
/// constructor and re-initialised per call. Not copyable or movable (CVODES keeps `this`).
/// The problem is held by reference and must outlive the sweep.
template <class Problem>
class CvodesSweep {
 public:
  using ProblemType = Problem;
  using Types = ProblemTypesOf<Problem>;
  using State = typename Types::State;
  using Param = typename Types::Param;
  using Derivs = typename Types::Derivs;
  using Result = SweepResult<Types::kParamDim>;

  explicit CvodesSweep(const Problem& problem, const CvodesSettings& settings = {})
      : problem_(problem), settings_(settings) {
    settings_.validate();
    n_ = problem.state_dim();
    m_ = problem.param_dim();
    SUNContext ctx = nullptr;
    check(SUNContext_Create(nullptr, &ctx), "SUNContext_Create");
    context_.reset(ctx);
    y_.reset(new_vector(n_));
    q_.reset(new_vector(1));
    yb_.reset(new_vector(n_));
    qb_.reset(new_vector(m_));
    x_.resize(n_);
    f_.resize(n_);
    lambda_.resize(n_);
    p_.resize(m_);
    derivs_.resize(n_, m_);
    result_.grad_p.resize(m_);

    const int lmm = settings_.method == CvodesMethod::kAdams ? CV_ADAMS : CV_BDF;
    mem_.reset(CVodeCreate(lmm, context_.get()));
    if (!mem_) throw IntegrationError("CVodeCreate failed", CV_MEM_NULL);
    check(CVodeSetErrHandlerFn(mem_.get(), &CvodesSweep::record_error, this),
          "CVodeSetErrHandlerFn");
    N_VConst(0.0, y_.get());
    check(CVodeInit(mem_.get(), &CvodesSweep::rhs, 0.0, y_.get()), "CVodeInit");
    check(CVodeSStolerances(mem_.get(), settings_.rtol, settings_.atol), "CVodeSStolerances");
    check(CVodeSetUserData(mem_.get(), this), "CVodeSetUserData");
    check(CVodeSetMaxNumSteps(mem_.get(), settings_.max_steps), "CVodeSetMaxNumSteps");
    nls_.reset(SUNNonlinSol_FixedPoint(y_.get(), 0, context_.get()));
    if (!nls_) throw IntegrationError("SUNNonlinSol_FixedPoint failed", CV_MEM_FAIL);
    check(CVodeSetNonlinearSolver(mem_.get(), nls_.get()), "CVodeSetNonlinearSolver");
    N_VConst(0.0, q_.get());
    check(CVodeQuadInit(mem_.get(), &CvodesSweep::quad_rhs, q_.get()), "CVodeQuadInit");
    check(CVodeQuadSStolerances(mem_.get(), settings_.rtol, settings_.atol),
          "CVodeQuadSStolerances");
    check(CVodeSetQuadErrCon(mem_.get(), settings_.quadrature_error_control ? SUNTRUE : SUNFALSE),
          "CVodeSetQuadErrCon");
    check(CVodeAdjInit(mem_.get(), settings_.checkpoint_steps, CV_HERMITE), "CVodeAdjInit");
    check(CVodeCreateB(mem_.get(), lmm, &which_), "CVodeCreateB");
    nls_b_.reset(SUNNonlinSol_FixedPoint(yb_.get(), 0, context_.get()));
    if (!nls_b_) throw IntegrationError("SUNNonlinSol_FixedPoint failed", CV_MEM_FAIL);
  }

  CvodesSweep(const CvodesSweep&) = delete;
  CvodesSweep& operator=(const CvodesSweep&) = delete;

  const Problem& problem() const { return problem_; }
  const CvodesSettings& settings() const { return settings_; }

  /// J only: the forward sweep with ∫ L as a quadrature. x0 shape (n), p shape (m), Δt > 0 (s).
  double evaluate_cost(const State& x0, double t0, const Param& p, double dt) {
    forward(x0, t0, p, dt, /*store_checkpoints=*/false);
    const double j = N_VGetArrayPointer(q_.get())[0] + problem_.horizon_cost(dt);
    if (!std::isfinite(j)) {
      throw IntegrationError("CVODES sweep produced a non-finite cost",
                             IntegrationError::kNonFiniteFlag);
    }
    return j;
  }

  /// J, ∂J/∂p and ∂J/∂Δt by the forward sweep and the adjoint sweep.
  const Result& evaluate(const State& x0, double t0, const Param& p, double dt) {
    forward(x0, t0, p, dt, /*store_checkpoints=*/true);
    const double t1 = t0 + dt;
    result_.cost = N_VGetArrayPointer(q_.get())[0] + problem_.horizon_cost(dt);
    // ∂J/∂Δt = L(x(t0 + Δt), p, t0 + Δt) + C'(Δt) (Prop. 1).
    copy_state(y_.get());
    double final_cost = 0.0;
    problem_.dynamics(x_, p_, t1, f_, final_cost);
    result_.grad_dt = final_cost + problem_.horizon_cost_derivative(dt);

    N_VConst(0.0, yb_.get());
    N_VConst(0.0, qb_.get());
    if (!backward_initialised_) {
      check(CVodeInitB(mem_.get(), which_, &CvodesSweep::rhs_b, t1, yb_.get()), "CVodeInitB");
      check(CVodeSStolerancesB(mem_.get(), which_, settings_.rtol, settings_.atol),
            "CVodeSStolerancesB");
      check(CVodeSetUserDataB(mem_.get(), which_, this), "CVodeSetUserDataB");
      check(CVodeSetMaxNumStepsB(mem_.get(), which_, settings_.max_steps), "CVodeSetMaxNumStepsB");
      check(CVodeSetNonlinearSolverB(mem_.get(), which_, nls_b_.get()), "CVodeSetNonlinearSolverB");
      check(CVodeQuadInitB(mem_.get(), which_, &CvodesSweep::quad_rhs_b, qb_.get()),
            "CVodeQuadInitB");
      check(CVodeQuadSStolerancesB(mem_.get(), which_, settings_.rtol, settings_.atol),
            "CVodeQuadSStolerancesB");
      check(CVodeSetQuadErrConB(mem_.get(), which_,
                                settings_.quadrature_error_control ? SUNTRUE : SUNFALSE),
            "CVodeSetQuadErrConB");
      void* mem_b = CVodeGetAdjCVodeBmem(mem_.get(), which_);
      if (mem_b) {
        check(CVodeSetErrHandlerFn(mem_b, &CvodesSweep::record_error, this),
              "CVodeSetErrHandlerFn(backward)");
      }
      backward_initialised_ = true;
    } else {
      check(CVodeReInitB(mem_.get(), which_, t1, yb_.get()), "CVodeReInitB");
      check(CVodeQuadReInitB(mem_.get(), which_, qb_.get()), "CVodeQuadReInitB");
    }
    cache_valid_ = false;
    check(CVodeB(mem_.get(), t0, CV_NORMAL), "CVodeB");
    double t_ret = 0.0;
    check(CVodeGetQuadB(mem_.get(), which_, &t_ret, qb_.get()), "CVodeGetQuadB");
    const double* xi = N_VGetArrayPointer(qb_.get());
    for (int i = 0; i < m_; ++i) result_.grad_p(i) = xi[i];
    detail::check_sweep_output(result_, "CVODES");
    return result_;
  }

  /// Steps taken by the last forward sweep (counted before the adjoint sweep re-integrates
  /// between checkpoints).
  long last_forward_steps() const { return forward_steps_; }

 private:
  N_Vector new_vector(int size) {
    N_Vector v = N_VNew_Serial(size, context_.get());
    if (!v) throw IntegrationError("N_VNew_Serial failed", CV_MEM_FAIL);
    // Kernels for small lengths, bit for bit the serial module's: see detail/nvector_kernels.hpp.
    detail::SmallVectorKernels::install(v);
    return v;
  }

  void check(int flag, const char* function) {
    if (pending_) {
      // An exception thrown inside a callback (for example by a Python-defined problem) was
      // held back from the C frames of CVODES; it is the real error.
      std::exception_ptr e = std::exchange(pending_, nullptr);
      last_error_.clear();
      std::rethrow_exception(e);
    }
    if (flag < 0) {
      // SUNDIALS 6 returns the flag's name in memory the caller frees.
      const std::unique_ptr<char, decltype(&std::free)> name(CVodeGetReturnFlagName(flag),
                                                             &std::free);
      std::string message = std::string(function) + " failed with CVODES flag " +
                            std::to_string(flag) + " (" + (name ? name.get() : "?") + ")";
      if (!last_error_.empty()) message += ": " + last_error_;
      last_error_.clear();
      throw IntegrationError(message, flag);
    }
  }

  void forward(const State& x0, double t0, const Param& p, double dt, bool store_checkpoints) {
    detail::check_sweep_inputs(problem_, x0, t0, p, dt);
    last_error_.clear();
    p_ = p;
    double* y = N_VGetArrayPointer(y_.get());
    for (int i = 0; i < n_; ++i) y[i] = x0(i);
    N_VConst(0.0, q_.get());
    check(CVodeReInit(mem_.get(), t0, y_.get()), "CVodeReInit");
    check(CVodeQuadReInit(mem_.get(), q_.get()), "CVodeQuadReInit");
    const double t1 = t0 + dt;
    check(CVodeSetStopTime(mem_.get(), t1), "CVodeSetStopTime");
    double t_ret = t0;
    if (store_checkpoints) {
      check(CVodeAdjReInit(mem_.get()), "CVodeAdjReInit");
      int checkpoints = 0;
      check(CVodeF(mem_.get(), t1, y_.get(), &t_ret, CV_NORMAL, &checkpoints), "CVodeF");
    } else {
      check(CVode(mem_.get(), t1, y_.get(), &t_ret, CV_NORMAL), "CVode");
    }
    check(CVodeGetQuad(mem_.get(), &t_ret, q_.get()), "CVodeGetQuad");
    forward_steps_ = 0;
    CVodeGetNumSteps(mem_.get(), &forward_steps_);
  }

  void copy_state(N_Vector y) {
    const double* data = N_VGetArrayPointer(y);
    for (int i = 0; i < n_; ++i) x_(i) = data[i];
  }

  // Derivatives at (t, y) are shared by rhs_b and quad_rhs_b, which CVODES calls at the same point.
  const Derivs& derivatives_at(double t, N_Vector y) {
    const double* data = N_VGetArrayPointer(y);
    if (!cache_valid_ || t != cache_t_ ||
        std::memcmp(data, x_.data(), sizeof(double) * static_cast<std::size_t>(n_)) != 0) {
      copy_state(y);
      problem_.derivatives(x_, p_, t, derivs_);
      cache_t_ = t;
      cache_valid_ = true;
    }
    return derivs_;
  }

  // Runs body(sweep) and keeps any exception away from the C frames of CVODES: it is stored and
  // rethrown by check() once CVODES has returned (the callback reports -1, unrecoverable).
  template <class Body>
  static int guarded(void* user_data, Body&& body) {
    auto* self = static_cast<CvodesSweep*>(user_data);
    try {
      return body(*self);
    } catch (...) {
      self->pending_ = std::current_exception();
      return -1;
    }
  }

  // f and L at (t, y) into f_; returns L.
  double forward_terms(double t, N_Vector y) {
    copy_state(y);
    cache_valid_ = false;
    double cost = 0.0;
    problem_.dynamics(x_, p_, t, f_, cost);
    return cost;
  }

  // Derivatives at (t, y), with λ read from yb into lambda_.
  const Derivs& backward_terms(double t, N_Vector y, N_Vector yb) {
    const Derivs& d = derivatives_at(t, y);
    const double* lb = N_VGetArrayPointer(yb);
    for (int i = 0; i < n_; ++i) lambda_(i) = lb[i];
    return d;
  }

  // ẋ = f; a non-finite value is a recoverable error, so CVODES retries with a smaller step.
  static int rhs(double t, N_Vector y, N_Vector ydot, void* user_data) {
    return guarded(user_data, [&](CvodesSweep& s) {
      s.forward_terms(t, y);
      double* out = N_VGetArrayPointer(ydot);
      for (int i = 0; i < s.n_; ++i) out[i] = s.f_(i);
      return s.f_.allFinite() ? 0 : 1;
    });
  }

  // q̇ = L.
  static int quad_rhs(double t, N_Vector y, N_Vector qdot, void* user_data) {
    return guarded(user_data, [&](CvodesSweep& s) {
      const double cost = s.forward_terms(t, y);
      N_VGetArrayPointer(qdot)[0] = cost;
      return std::isfinite(cost) ? 0 : 1;
    });
  }

  // λ̇ = -∂x L^T - ∂x f^T λ.
  static int rhs_b(double t, N_Vector y, N_Vector yb, N_Vector ybdot, void* user_data) {
    return guarded(user_data, [&](CvodesSweep& s) {
      const Derivs& d = s.backward_terms(t, y, yb);
      double* out = N_VGetArrayPointer(ybdot);
      for (int i = 0; i < s.n_; ++i) out[i] = -d.dcost_dx(i) - d.df_dx.col(i).dot(s.lambda_);
      return 0;
    });
  }

  // ξ̇ = -∂p L^T - ∂p f^T λ, integrated by CVODES from t0 + Δt back to t0, giving ξ(t0).
  static int quad_rhs_b(double t, N_Vector y, N_Vector yb, N_Vector qbdot, void* user_data) {
    return guarded(user_data, [&](CvodesSweep& s) {
      const Derivs& d = s.backward_terms(t, y, yb);
      double* out = N_VGetArrayPointer(qbdot);
      for (int j = 0; j < s.m_; ++j) out[j] = -d.dcost_dp(j) - d.df_dp.col(j).dot(s.lambda_);
      return 0;
    });
  }

  // Keeps CVODES's message of an error (not of a warning) for the exception check() throws.
  static void record_error(int code, const char* module, const char* function, char* msg,
                           void* user_data) noexcept {
    if (code >= 0) return;
    auto* self = static_cast<CvodesSweep*>(user_data);
    try {
      self->last_error_ = std::string(module) + "::" + function + ": " + msg;
    } catch (...) {
      self->last_error_.clear();  // out of memory: the flag alone will have to do
    }
  }

  const Problem& problem_;
  CvodesSettings settings_;
  int n_ = 0, m_ = 0, which_ = -1;
  bool backward_initialised_ = false;
  bool cache_valid_ = false;
  double cache_t_ = 0.0;
  // Declaration order is destruction order reversed: CVODES memory goes first, the context last.
  detail::ContextPtr context_;
  detail::VectorPtr y_, q_, yb_, qb_;
  detail::NonlinearSolverPtr nls_, nls_b_;
  detail::CvodePtr mem_;
  State x_, f_, lambda_;
  Param p_;
  Derivs derivs_;
  Result result_;
  std::string last_error_;
  long forward_steps_ = 0;
  std::exception_ptr pending_;
};

}  // namespace nidmpc
