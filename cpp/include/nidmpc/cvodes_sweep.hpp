// SPDX-License-Identifier: MIT
// The CVODES backend: J and its adjoint gradient (paper Prop. 1) by SUNDIALS CVODES.
#pragma once

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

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

  /// Throws std::invalid_argument naming the first bad field (under NIDMPC_NO_EXCEPTIONS
  /// records it and returns false).
  bool validate() const {
    if (!detail::require_positive("rtol", rtol) || !detail::require_positive("atol", atol))
      return false;
    if (max_steps < 1) return detail::invalid_int("max_steps", max_steps, ">= 1");
    if (checkpoint_steps < 1)
      return detail::invalid_int("checkpoint_steps", checkpoint_steps, ">= 1");
    return true;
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

// Keeps the serial vectors CVODES destroys and hands them back when it clones one of the same
// length, so that its per-sweep vectors (each checkpoint's Nordsieck history, for one) are
// allocated by the first sweeps only. CVodeAdjReInit deletes every checkpoint and CVodeF makes
// new ones: without the pool, each checkpoint costs four allocations per vector. A vector
// belongs to the pool through its operation table: an extended table (malloc'ed, so that
// N_VDestroy_Serial frees it as its own) holding the pool's address. The pool must outlive
// everything that holds its vectors, and destroys what it kept.
class VectorPool {
 public:
  VectorPool() { free_.reserve(kReserve); }
  VectorPool(const VectorPool&) = delete;
  VectorPool& operator=(const VectorPool&) = delete;
  ~VectorPool() {
    for (N_Vector v : free_) N_VDestroy_Serial(v);
  }

  /// Makes v's clones and its destruction go through the pool; false when out of memory.
  bool adopt(N_Vector v) {
    auto* ops = static_cast<Ops*>(std::malloc(sizeof(Ops)));
    if (!ops) return false;
    std::memcpy(&ops->table, v->ops, sizeof(ops->table));
    ops->table.nvclone = &clone;
    ops->table.nvdestroy = &destroy;
    ops->pool = this;
    std::free(v->ops);
    v->ops = &ops->table;
    return true;
  }

  /// Vectors kept for reuse.
  std::size_t kept() const { return free_.size(); }

 private:
  static constexpr std::size_t kReserve = 256;
  struct Ops {
    _generic_N_Vector_Ops table;  // first: v->ops points here
    VectorPool* pool;
  };
  static VectorPool* pool_of(N_Vector v) { return reinterpret_cast<Ops*>(v->ops)->pool; }

  static N_Vector clone(N_Vector w) {
    VectorPool* pool = pool_of(w);
    const sunindextype n = NV_LENGTH_S(w);
    for (std::size_t i = pool->free_.size(); i-- > 0;) {
      N_Vector v = pool->free_[i];
      if (NV_LENGTH_S(v) == n) {
        pool->free_[i] = pool->free_.back();
        pool->free_.pop_back();
        return v;
      }
    }
    N_Vector v = N_VClone_Serial(w);  // the table is copied: kernels included
    if (v && !pool->adopt(v)) {
      N_VDestroy_Serial(v);
      return nullptr;
    }
    return v;
  }

  static void destroy(N_Vector v) {
    if (!v) return;
    VectorPool* pool = pool_of(v);
    if (pool->free_.size() < pool->free_.capacity()) {
      pool->free_.push_back(v);  // never reallocates: bounded by kReserve
    } else {
      N_VDestroy_Serial(v);
    }
  }

  std::vector<N_Vector> free_;
};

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
    // Throws std::invalid_argument for invalid settings and IntegrationError when SUNDIALS
    // cannot create its objects; under NIDMPC_NO_EXCEPTIONS every evaluation then reports
    // kInvalidInput with the text instead.
    if (!settings_.validate()) {
      construction_error_.set(detail::validation_failure().message.c_str());
      return;
    }
    n_ = problem.state_dim();
    m_ = problem.param_dim();
    SUNContext ctx = nullptr;
    if (!construct(SUNContext_Create(nullptr, &ctx), "SUNContext_Create")) return;
    context_.reset(ctx);
    y_.reset(new_vector(n_));
    q_.reset(new_vector(1));
    yb_.reset(new_vector(n_));
    qb_.reset(new_vector(m_));
    if (!y_ || !q_ || !yb_ || !qb_) {
      construct(CV_MEM_FAIL, "N_VNew_Serial");
      return;
    }
    x_.resize(n_);
    f_.resize(n_);
    lambda_.resize(n_);
    p_.resize(m_);
    derivs_.resize(n_, m_);
    result_.grad_p.resize(m_);

    const int lmm = settings_.method == CvodesMethod::kAdams ? CV_ADAMS : CV_BDF;
    mem_.reset(CVodeCreate(lmm, context_.get()));
    if (!mem_) {
      construct(CV_MEM_NULL, "CVodeCreate");
      return;
    }
    N_VConst(0.0, y_.get());
    N_VConst(0.0, q_.get());
    const bool ok =
        construct(CVodeSetErrHandlerFn(mem_.get(), &CvodesSweep::record_error, this),
                  "CVodeSetErrHandlerFn") &&
        construct(CVodeInit(mem_.get(), &CvodesSweep::rhs, 0.0, y_.get()), "CVodeInit") &&
        construct(CVodeSStolerances(mem_.get(), settings_.rtol, settings_.atol),
                  "CVodeSStolerances") &&
        construct(CVodeSetUserData(mem_.get(), this), "CVodeSetUserData") &&
        construct(CVodeSetMaxNumSteps(mem_.get(), settings_.max_steps), "CVodeSetMaxNumSteps") &&
        (nls_.reset(SUNNonlinSol_FixedPoint(y_.get(), 0, context_.get())), true) &&
        construct(nls_ ? CV_SUCCESS : CV_MEM_FAIL, "SUNNonlinSol_FixedPoint") &&
        construct(CVodeSetNonlinearSolver(mem_.get(), nls_.get()), "CVodeSetNonlinearSolver") &&
        construct(CVodeQuadInit(mem_.get(), &CvodesSweep::quad_rhs, q_.get()), "CVodeQuadInit") &&
        construct(CVodeQuadSStolerances(mem_.get(), settings_.rtol, settings_.atol),
                  "CVodeQuadSStolerances") &&
        construct(
            CVodeSetQuadErrCon(mem_.get(), settings_.quadrature_error_control ? SUNTRUE : SUNFALSE),
            "CVodeSetQuadErrCon") &&
        construct(CVodeAdjInit(mem_.get(), settings_.checkpoint_steps, CV_HERMITE),
                  "CVodeAdjInit") &&
        construct(CVodeCreateB(mem_.get(), lmm, &which_), "CVodeCreateB");
    if (!ok) return;
    nls_b_.reset(SUNNonlinSol_FixedPoint(yb_.get(), 0, context_.get()));
    construct(nls_b_ ? CV_SUCCESS : CV_MEM_FAIL, "SUNNonlinSol_FixedPoint");
  }

  CvodesSweep(const CvodesSweep&) = delete;
  CvodesSweep& operator=(const CvodesSweep&) = delete;

  const Problem& problem() const { return problem_; }
  const CvodesSettings& settings() const { return settings_; }

  /// J only: the forward sweep with ∫ L as a quadrature. x0 shape (n), p shape (m), Δt > 0 (s).
  /// Throws as evaluate() does; under NIDMPC_NO_EXCEPTIONS returns NaN on failure.
  double evaluate_cost(const State& x0, double t0, const Param& p, double dt) {
    double j = 0.0;
    const SweepStatus status = try_evaluate_cost(x0, t0, p, dt, j);  // sets j first
    return detail::cost_or_raise(status, j, result_, message_);
  }

  /// J only, without exceptions for a failure: the status, and J in `cost` when it is kOk.
  SweepStatus try_evaluate_cost(const State& x0, double t0, const Param& p, double dt,
                                double& cost) {
    result_.flag = 0;
    if (!forward(x0, t0, p, dt, /*store_checkpoints=*/false)) return result_.status;
    cost = N_VGetArrayPointer(q_.get())[0] + problem_.horizon_cost(dt);
    if (!std::isfinite(cost)) {
      message_.set("CVODES sweep produced a non-finite cost");
      result_.flag = IntegrationError::kNonFiniteFlag;
      return SweepStatus::kIntegrationFailed;
    }
    return SweepStatus::kOk;
  }

  /// J, ∂J/∂p and ∂J/∂Δt by the forward sweep and the adjoint sweep. Throws
  /// std::invalid_argument for an invalid argument and IntegrationError when CVODES fails or
  /// the result is not finite; under NIDMPC_NO_EXCEPTIONS returns them as the result's status.
  const Result& evaluate(const State& x0, double t0, const Param& p, double dt) {
    return detail::raise_on_failure(try_evaluate(x0, t0, p, dt), message_);
  }

  /// evaluate() without exceptions for a failure: the result's status says whether it is valid
  /// (kOk), flag which CVODES error it was, message() why. An exception thrown by the problem
  /// itself (a Python callback's) still propagates.
  const Result& try_evaluate(const State& x0, double t0, const Param& p, double dt) {
    result_.flag = 0;
    if (!forward(x0, t0, p, dt, /*store_checkpoints=*/true)) return result_;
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
      const bool ok =
          check(CVodeInitB(mem_.get(), which_, &CvodesSweep::rhs_b, t1, yb_.get()), "CVodeInitB") &&
          check(CVodeSStolerancesB(mem_.get(), which_, settings_.rtol, settings_.atol),
                "CVodeSStolerancesB") &&
          check(CVodeSetUserDataB(mem_.get(), which_, this), "CVodeSetUserDataB") &&
          check(CVodeSetMaxNumStepsB(mem_.get(), which_, settings_.max_steps),
                "CVodeSetMaxNumStepsB") &&
          check(CVodeSetNonlinearSolverB(mem_.get(), which_, nls_b_.get()),
                "CVodeSetNonlinearSolverB") &&
          check(CVodeQuadInitB(mem_.get(), which_, &CvodesSweep::quad_rhs_b, qb_.get()),
                "CVodeQuadInitB") &&
          check(CVodeQuadSStolerancesB(mem_.get(), which_, settings_.rtol, settings_.atol),
                "CVodeQuadSStolerancesB") &&
          check(CVodeSetQuadErrConB(mem_.get(), which_,
                                    settings_.quadrature_error_control ? SUNTRUE : SUNFALSE),
                "CVodeSetQuadErrConB");
      if (!ok) return result_;
      void* mem_b = CVodeGetAdjCVodeBmem(mem_.get(), which_);
      if (mem_b && !check(CVodeSetErrHandlerFn(mem_b, &CvodesSweep::record_error, this),
                          "CVodeSetErrHandlerFn(backward)")) {
        return result_;
      }
      backward_initialised_ = true;
    } else if (!check(CVodeReInitB(mem_.get(), which_, t1, yb_.get()), "CVodeReInitB") ||
               !check(CVodeQuadReInitB(mem_.get(), which_, qb_.get()), "CVodeQuadReInitB")) {
      return result_;
    }
    cache_valid_ = false;
    double t_ret = 0.0;
    if (!check(CVodeB(mem_.get(), t0, CV_NORMAL), "CVodeB") ||
        !check(CVodeGetQuadB(mem_.get(), which_, &t_ret, qb_.get()), "CVodeGetQuadB")) {
      return result_;
    }
    const double* xi = N_VGetArrayPointer(qb_.get());
    for (int i = 0; i < m_; ++i) result_.grad_p(i) = xi[i];
    if (detail::sweep_output_finite(message_, result_, "CVODES")) {
      result_.status = SweepStatus::kOk;
    } else {
      result_.status = SweepStatus::kIntegrationFailed;
      result_.flag = IntegrationError::kNonFiniteFlag;
    }
    return result_;
  }

  /// Why the last evaluation failed (empty after a success).
  const char* message() const { return message_.c_str(); }

  /// Steps taken by the last forward sweep (counted before the adjoint sweep re-integrates
  /// between checkpoints).
  long last_forward_steps() const { return forward_steps_; }

 private:
  N_Vector new_vector(int size) {
    N_Vector v = N_VNew_Serial(size, context_.get());
    if (!v) return nullptr;
    // Kernels for small lengths, bit for bit the serial module's: see detail/nvector_kernels.hpp.
    detail::SmallVectorKernels::install(v);
    if (!pool_.adopt(v)) {
      N_VDestroy_Serial(v);
      return nullptr;
    }
    return v;
  }

  // A SUNDIALS call of the constructor: throws IntegrationError when it failed (under
  // NIDMPC_NO_EXCEPTIONS keeps the text for every evaluation to report) and returns false.
  bool construct(int flag, const char* function) {
    if (flag >= 0) return true;
    describe(flag, function);
#if NIDMPC_HAS_EXCEPTIONS
    throw IntegrationError(message_.c_str(), flag);
#else
    construction_error_.set(message_.c_str());
    return false;
#endif
  }

  // message_ = "function failed with CVODES flag F (NAME): CVODES's own message".
  void describe(int flag, const char* function) {
    // SUNDIALS 6 returns the flag's name in memory the caller frees.
    char* name = CVodeGetReturnFlagName(flag);
    detail::format_cut(message_.text, detail::Message::kCapacity,
                       "%s failed with CVODES flag %d (%s)%s%s", function, flag, name ? name : "?",
                       last_error_.text[0] ? ": " : "", last_error_.text);
    std::free(name);
    last_error_.clear();
  }

  // A SUNDIALS call of an evaluation: false, with status kIntegrationFailed, flag and message,
  // when it failed. An exception a callback held back from CVODES's C frames is rethrown.
  bool check(int flag, const char* function) {
#if NIDMPC_HAS_EXCEPTIONS
    if (pending_) {
      // An exception thrown inside a callback (for example by a Python-defined problem) was
      // held back from the C frames of CVODES; it is the real error.
      std::exception_ptr e = std::exchange(pending_, nullptr);
      last_error_.clear();
      std::rethrow_exception(e);
    }
#endif
    if (flag >= 0) return true;
    describe(flag, function);
    result_.status = SweepStatus::kIntegrationFailed;
    result_.flag = flag;
    return false;
  }

  bool forward(const State& x0, double t0, const Param& p, double dt, bool store_checkpoints) {
    if (construction_error_.text[0] != '\0') {
      message_.set(construction_error_.c_str());
      result_.status = SweepStatus::kInvalidInput;
      return false;
    }
    message_.clear();
    if (!detail::sweep_inputs_valid(message_, problem_, x0, t0, p, dt)) {
      result_.status = SweepStatus::kInvalidInput;
      return false;
    }
    last_error_.clear();
    p_ = p;
    double* y = N_VGetArrayPointer(y_.get());
    for (int i = 0; i < n_; ++i) y[i] = x0(i);
    N_VConst(0.0, q_.get());
    const double t1 = t0 + dt;
    double t_ret = t0;
    if (!check(CVodeReInit(mem_.get(), t0, y_.get()), "CVodeReInit") ||
        !check(CVodeQuadReInit(mem_.get(), q_.get()), "CVodeQuadReInit") ||
        !check(CVodeSetStopTime(mem_.get(), t1), "CVodeSetStopTime")) {
      return false;
    }
    if (store_checkpoints) {
      int checkpoints = 0;
      if (!check(CVodeAdjReInit(mem_.get()), "CVodeAdjReInit") ||
          !check(CVodeF(mem_.get(), t1, y_.get(), &t_ret, CV_NORMAL, &checkpoints), "CVodeF")) {
        return false;
      }
    } else if (!check(CVode(mem_.get(), t1, y_.get(), &t_ret, CV_NORMAL), "CVode")) {
      return false;
    }
    if (!check(CVodeGetQuad(mem_.get(), &t_ret, q_.get()), "CVodeGetQuad")) return false;
    forward_steps_ = 0;
    CVodeGetNumSteps(mem_.get(), &forward_steps_);
    result_.status = SweepStatus::kOk;
    return true;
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
#if NIDMPC_HAS_EXCEPTIONS
    try {
      return body(*self);
    } catch (...) {
      self->pending_ = std::current_exception();
      return -1;
    }
#else
    return body(*self);
#endif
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

  // Keeps CVODES's message of an error (not of a warning) for the message of check().
  static void record_error(int code, const char* module, const char* function, char* msg,
                           void* user_data) noexcept {
    if (code >= 0) return;
    auto* self = static_cast<CvodesSweep*>(user_data);
    detail::format_cut(self->last_error_.text, detail::Message::kCapacity, "%s::%s: %s", module,
                       function, msg);
  }

  const Problem& problem_;
  CvodesSettings settings_;
  int n_ = 0, m_ = 0, which_ = -1;
  bool backward_initialised_ = false;
  bool cache_valid_ = false;
  double cache_t_ = 0.0;
  // Declaration order is destruction order reversed: CVODES memory goes first, the context last.
  detail::ContextPtr context_;
  detail::VectorPool pool_;  // after the context, before everything that holds its vectors
  detail::VectorPtr y_, q_, yb_, qb_;
  detail::NonlinearSolverPtr nls_, nls_b_;
  detail::CvodePtr mem_;
  State x_, f_, lambda_;
  Param p_;
  Derivs derivs_;
  Result result_;
  detail::Message message_, construction_error_, last_error_;
  long forward_steps_ = 0;
#if NIDMPC_HAS_EXCEPTIONS
  std::exception_ptr pending_;
#endif
};

}  // namespace nidmpc
