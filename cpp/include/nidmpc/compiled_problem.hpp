// SPDX-License-Identifier: MIT
#pragma once

#include <dlfcn.h>

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>

#include "nidmpc/c_problem.h"
#include "nidmpc/detail/inline.hpp"
#include "nidmpc/detail/validate.hpp"
#include "nidmpc/problem.hpp"

namespace nidmpc {

/// A problem behind the C ABI of c_problem.h (a table of function pointers), typically a shared
/// object generated and compiled by nidmpc.symbolic and loaded with load_compiled_problem. N and
/// M are fixed sizes or Eigen::Dynamic; they must match the table's dimensions. It declares
/// StageData (the point of a stage) with stage_adjoint, and value_tangent (f, L and their
/// tangents in one call), so that either RK4 gradient mode makes one call into the object per
/// stage. Copies share the loaded object, which stays loaded while any copy lives.
template <int N = Eigen::Dynamic, int M = Eigen::Dynamic>
class CompiledProblem {
 public:
  static constexpr int kStateDim = N;
  static constexpr int kParamDim = M;
  using Types = ProblemTypes<N, M>;
  using State = typename Types::State;
  using Param = typename Types::Param;
  using Derivs = typename Types::Derivs;
  using Decision = typename Types::Decision;
  using Tangents = typename Types::Tangents;

  /// table: the object's table; owner keeps whatever holds it alive (the dlopen handle).
  CompiledProblem(const nidmpc_problem_v1* table, std::shared_ptr<const void> owner)
      : table_(table), owner_(std::move(owner)) {
    if (table_ == nullptr) throw std::invalid_argument("compiled problem: the table is NULL");
    if (table_->abi_version != NIDMPC_PROBLEM_ABI_VERSION)
      detail::throw_invalid("compiled problem abi_version", std::to_string(table_->abi_version),
                            std::to_string(NIDMPC_PROBLEM_ABI_VERSION));
    if (table_->struct_size < sizeof(nidmpc_problem_v1))
      detail::throw_invalid("compiled problem struct_size", std::to_string(table_->struct_size),
                            ">= " + std::to_string(sizeof(nidmpc_problem_v1)));
    n_ = table_->state_dim;
    m_ = table_->param_dim;
    if (n_ < 1) detail::throw_invalid("compiled problem state_dim", std::to_string(n_), ">= 1");
    if (m_ < 1) detail::throw_invalid("compiled problem param_dim", std::to_string(m_), ">= 1");
    if (N != Eigen::Dynamic && n_ != N)
      detail::throw_invalid("compiled problem state_dim", std::to_string(n_), std::to_string(N));
    if (M != Eigen::Dynamic && m_ != M)
      detail::throw_invalid("compiled problem param_dim", std::to_string(m_), std::to_string(M));
    const void* functions[] = {reinterpret_cast<const void*>(table_->dynamics),
                               reinterpret_cast<const void*>(table_->derivatives),
                               reinterpret_cast<const void*>(table_->adjoint),
                               reinterpret_cast<const void*>(table_->tangent),
                               reinterpret_cast<const void*>(table_->horizon_cost),
                               reinterpret_cast<const void*>(table_->horizon_cost_derivative)};
    for (const void* f : functions)
      if (f == nullptr) throw std::invalid_argument("compiled problem: a function pointer is NULL");
    lower_ = Param::Constant(m_, -std::numeric_limits<double>::infinity());
    if (table_->parameter_lower_bound != nullptr)
      for (int i = 0; i < m_; ++i) lower_(i) = table_->parameter_lower_bound[i];
  }

  int state_dim() const { return n_; }
  int param_dim() const { return m_; }
  const char* name() const { return table_->name ? table_->name : "compiled problem"; }
  const nidmpc_problem_v1& table() const { return *table_; }

  /// The solver never steps below it (-inf where the problem declares no bound).
  const Param& parameter_lower_bound() const { return lower_; }

  void check_parameters(const Param& p) const {
    for (int i = 0; i < m_; ++i) {
      if (!(p(i) >= lower_(i)))
        detail::throw_invalid("p[" + std::to_string(i) + "]", detail::format_value(p(i)),
                              ">= the problem's lower bound " + detail::format_value(lower_(i)));
    }
  }

  NIDMPC_ALWAYS_INLINE void dynamics(const State& x, const Param& p, double t, State& f,
                                     double& cost) const {
    table_->dynamics(x.data(), p.data(), t, f.data(), &cost);
  }

  void derivatives(const State& x, const Param& p, double t, Derivs& d) const {
    table_->derivatives(x.data(), p.data(), t, d.f.data(), &d.running_cost, d.df_dx.data(),
                        d.df_dp.data(), d.df_dt.data(), d.dcost_dx.data(), d.dcost_dp.data(),
                        &d.dcost_dt);
  }

  /// The point of one stage, for stage_adjoint (which evaluates the product there).
  struct StageData {
    State x;
    double t = 0.0;
    void resize(int n, int /*m*/) { x.resize(n); }
  };

  NIDMPC_ALWAYS_INLINE void dynamics(const State& x, const Param& p, double t, State& f,
                                     double& cost, StageData& data) const {
    dynamics(x, p, t, f, cost);
    data.x = x;
    data.t = t;
  }

  /// See problem.hpp: bar_p is added to.
  NIDMPC_ALWAYS_INLINE void stage_adjoint(const StageData& data, const Param& p, const State& bar_f,
                                          double bar_cost, State& bar_x, Param& bar_p,
                                          double& bar_t) const {
    constexpr int kStack = 64;
    if (m_ <= kStack) {
      double add[kStack];
      table_->adjoint(data.x.data(), p.data(), data.t, bar_f.data(), bar_cost, bar_x.data(), add,
                      &bar_t);
      for (int i = 0; i < m_; ++i) bar_p(i) += add[i];
    } else {
      Eigen::VectorXd add(m_);
      table_->adjoint(data.x.data(), p.data(), data.t, bar_f.data(), bar_cost, bar_x.data(),
                      add.data(), &bar_t);
      bar_p += add;
    }
  }

  /// f, L and their tangents along z = [p; Δt] from X' = dx in one call (see problem.hpp).
  NIDMPC_ALWAYS_INLINE void value_tangent(const State& x, const Param& p, double t, double dtime,
                                          const Tangents& dx, State& f, double& cost, Tangents& df,
                                          Decision& dcost) const {
    table_->tangent(x.data(), p.data(), t, dx.data(), dtime, f.data(), &cost, df.data(),
                    dcost.data());
  }

  double horizon_cost(double dt) const { return table_->horizon_cost(dt); }
  double horizon_cost_derivative(double dt) const { return table_->horizon_cost_derivative(dt); }

  /// The same problem with other compile-time sizes (sharing the loaded object).
  template <int N2, int M2>
  CompiledProblem<N2, M2> with_sizes() const {
    return CompiledProblem<N2, M2>(table_, owner_);
  }

 private:
  static_assert(Types::Tangents::IsRowMajor || Types::kDecisionDim == 1,
                "the C ABI passes tangents row-major");
  const nidmpc_problem_v1* table_;
  std::shared_ptr<const void> owner_;
  int n_ = 0, m_ = 0;
  Param lower_;
};

/// Loads the shared object at `path` (dlopen, RTLD_NOW | RTLD_LOCAL) and returns its problem;
/// throws std::runtime_error naming the path and the loader's message when the object cannot be
/// loaded or lacks the entry point, std::invalid_argument when its table is not valid.
inline CompiledProblem<> load_compiled_problem(const std::string& path) {
  void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) {
    const char* message = ::dlerror();
    throw std::runtime_error("cannot load compiled problem '" + path +
                             "': " + (message ? message : "unknown error"));
  }
  std::shared_ptr<const void> owner(handle, [](const void* h) { ::dlclose(const_cast<void*>(h)); });
  void* symbol = ::dlsym(handle, NIDMPC_PROBLEM_SYMBOL);
  if (symbol == nullptr) {
    throw std::runtime_error("compiled problem '" + path + "' has no entry point " +
                             NIDMPC_PROBLEM_SYMBOL);
  }
  const auto entry = reinterpret_cast<nidmpc_problem_v1_entry>(symbol);
  return CompiledProblem<>(entry(), std::move(owner));
}

}  // namespace nidmpc
