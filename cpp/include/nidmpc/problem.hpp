// SPDX-License-Identifier: MIT
// What a PMPC problem provides: dimensions, dynamics, cost and derivatives (paper Sec. III).
#pragma once

#include <Eigen/Core>
#include <type_traits>
#include <utility>

namespace nidmpc {

/// Values and derivatives of a PMPC problem at one (x, p, t) (paper Sec. III).
/// N and M are the state and parameter dimensions, or Eigen::Dynamic.
template <int N, int M>
struct Derivatives {
  Eigen::Matrix<double, N, 1> f;      ///< ẋ = f(x, p, t), shape (n)
  double running_cost = 0.0;          ///< L(x, p, t)
  Eigen::Matrix<double, N, N> df_dx;  ///< ∂x f, shape (n, n)
  Eigen::Matrix<double, N, M> df_dp;  ///< ∂p f, shape (n, m)
  Eigen::Matrix<double, N, 1> df_dt;  ///< ∂t f, shape (n); needed by the exact RK4 adjoint only
  Eigen::Matrix<double, N, 1> dcost_dx;  ///< ∂x L^T, shape (n)
  Eigen::Matrix<double, M, 1> dcost_dp;  ///< ∂p L^T, shape (m)
  double dcost_dt = 0.0;                 ///< ∂t L

  /// Sizes every member for dimensions (n, m); a no-op for fixed sizes.
  void resize(int n, int m) {
    f.resize(n);
    df_dx.resize(n, n);
    df_dp.resize(n, m);
    df_dt.resize(n);
    dcost_dx.resize(n);
    dcost_dp.resize(m);
  }
};

/// Compile-time types of a problem with dimensions N (state) and M (parameters).
template <int N, int M>
struct ProblemTypes {
  static constexpr int kStateDim = N;
  static constexpr int kParamDim = M;
  /// Dimension of the decision vector z = [p; dt].
  static constexpr int kDecisionDim = M == Eigen::Dynamic ? Eigen::Dynamic : M + 1;
  using State = Eigen::Matrix<double, N, 1>;
  using Param = Eigen::Matrix<double, M, 1>;
  using Decision = Eigen::Matrix<double, kDecisionDim, 1>;
  using Derivs = Derivatives<N, M>;
  /// ∂x/∂z, shape (n, m + 1), column j the derivative with respect to z_j. Row-major, so that
  /// one state's derivatives along all directions sit side by side (one SIMD register for the
  /// paper's two).
  using Tangents =
      Eigen::Matrix<double, N, kDecisionDim, kDecisionDim == 1 ? Eigen::ColMajor : Eigen::RowMajor>;
};

// The Problem concept. A type P models it when it provides, with T = ProblemTypes<N, M>:
//   static constexpr int kStateDim, kParamDim;            (N, M; Eigen::Dynamic allowed)
//   int state_dim() const; int param_dim() const;
//   void check_parameters(const Param& p) const;          throws std::invalid_argument
//   void dynamics(const State& x, const Param& p, double t, State& f, double& running_cost) const;
//   void derivatives(const State& x, const Param& p, double t, Derivs& d) const;
//   double horizon_cost(double dt) const;                 C(Δt)
//   double horizon_cost_derivative(double dt) const;      C'(Δt)
// dynamics and derivatives must not allocate (write into the given objects), so that the RK4
// backend stays allocation-free. Optionally, a problem whose time dependence is costly declares
//   struct TimeTerms; void time_terms(double t, TimeTerms& tt) const;
// and overloads of dynamics and derivatives taking `const TimeTerms&` instead of t; the RK4
// backend then computes the time terms once per distinct stage time (two per step, not four).
template <class P, class = void>
struct HasTimeTerms : std::false_type {};
template <class P>
struct HasTimeTerms<P, std::void_t<typename P::TimeTerms>> : std::true_type {};

// Optionally, a problem also declares
//   struct StageData;
//   void dynamics(x, p, time, State& f, double& cost, StageData& data) const;  records data
//   void stage_adjoint(const StageData& data, const Param& p, const State& bar_f, double bar_cost,
//                      State& bar_x, Param& bar_p, double& bar_t) const;
// the vector-Jacobian product of (f, L) at a recorded point: bar_x = ∂x fᵀ bar_f + ∂x Lᵀ bar_cost,
// bar_p += ∂p fᵀ bar_f + ∂p Lᵀ bar_cost, bar_t = ∂t f · bar_f + ∂t L bar_cost. The RK4 backend
// then stores the small StageData instead of full Jacobians (time is its TimeTerms if declared).
template <class P, class = void>
struct HasStageAdjoint : std::false_type {};
template <class P>
struct HasStageAdjoint<P, std::void_t<typename P::StageData>> : std::true_type {};

// Optionally, a problem with StageData also declares
//   void stage_tangent(const StageData& data, const Param& p, const Tangents& dx, double dtime,
//                      Tangents& df, Decision& dcost) const;
// the Jacobian-vector products of (f, L) at a recorded point along the m + 1 directions of
// z = [p; Δt]: column j of df and dcost(j) are ∂x f dx_j + ∂p f p'_j + ∂t f T'_j and the same of
// L, with dx_j column j of dx, p'_j = e_j and T'_j = 0 for j < m, p'_m = 0 and T'_m = dtime.
// The RK4 backend can then compute the gradient in forward mode beside the forward pass, with
// nothing stored (see Rk4Gradient).
template <class P, class = void>
struct HasStageTangent : std::false_type {};
template <class P>
struct HasStageTangent<
    P, std::void_t<decltype(std::declval<const P&>().stage_tangent(
           std::declval<const typename P::StageData&>(),
           std::declval<const typename ProblemTypes<P::kStateDim, P::kParamDim>::Param&>(),
           std::declval<const typename ProblemTypes<P::kStateDim, P::kParamDim>::Tangents&>(), 0.0,
           std::declval<typename ProblemTypes<P::kStateDim, P::kParamDim>::Tangents&>(),
           std::declval<typename ProblemTypes<P::kStateDim, P::kParamDim>::Decision&>()))>>
    : std::true_type {};

// Optionally, a problem declares instead (or as well)
//   void value_tangent(const State& x, const Param& p, time, double dtime, const Tangents& dx,
//                      State& f, double& cost, Tangents& df, Decision& dcost) const;
// f and L at (x, p, time) with the same products as stage_tangent, in one call (a problem behind
// a function pointer, such as CompiledProblem, then evaluates each stage once). The RK4 backend's
// forward mode prefers it to stage_tangent.
template <class P, class = void>
struct HasValueTangent : std::false_type {};
template <class P>
struct HasValueTangent<
    P, std::void_t<decltype(std::declval<const P&>().value_tangent(
           std::declval<const typename ProblemTypes<P::kStateDim, P::kParamDim>::State&>(),
           std::declval<const typename ProblemTypes<P::kStateDim, P::kParamDim>::Param&>(), 0.0,
           0.0, std::declval<const typename ProblemTypes<P::kStateDim, P::kParamDim>::Tangents&>(),
           std::declval<typename ProblemTypes<P::kStateDim, P::kParamDim>::State&>(),
           std::declval<double&>(),
           std::declval<typename ProblemTypes<P::kStateDim, P::kParamDim>::Tangents&>(),
           std::declval<typename ProblemTypes<P::kStateDim, P::kParamDim>::Decision&>()))>>
    : std::true_type {};

namespace detail {
template <class T, class = void>
struct HasResize : std::false_type {};
template <class T>
struct HasResize<T, std::void_t<decltype(std::declval<T&>().resize(0, 0))>> : std::true_type {};

template <class P, bool = HasStageAdjoint<P>::value>
struct StageDataOf {
  struct type {};
};
template <class P>
struct StageDataOf<P, true> {
  using type = typename P::StageData;
};
}  // namespace detail

/// What a problem's dynamics take for time: its TimeTerms when it declares them, else t.
template <class P, bool = HasTimeTerms<P>::value>
struct TimeOf {
  using type = double;
};
template <class P>
struct TimeOf<P, true> {
  using type = typename P::TimeTerms;
};

template <class P>
using ProblemTypesOf = ProblemTypes<P::kStateDim, P::kParamDim>;

}  // namespace nidmpc
