// SPDX-License-Identifier: MIT
// AutoDiffProblem: a PMPC problem from templated f, L and C, derivatives by forward autodiff.
#pragma once

#include <Eigen/Core>
#include <type_traits>
#include <unsupported/Eigen/AutoDiff>
#include <utility>

#include "nidmpc/problem.hpp"

namespace nidmpc {

namespace detail {

template <class T, class = void>
struct HasCheckParameters : std::false_type {};
template <class T>
struct HasCheckParameters<T, std::void_t<decltype(std::declval<const T&>().check_parameters(
                                 std::declval<const typename ProblemTypesOf<T>::Param&>()))>>
    : std::true_type {};

template <class T, class = void>
struct HasStateDim : std::false_type {};
template <class T>
struct HasStateDim<T, std::void_t<decltype(std::declval<const T&>().state_dim())>>
    : std::true_type {};

}  // namespace detail

/// A Problem whose derivatives come from forward-mode automatic differentiation (Eigen's
/// AutoDiffScalar), so a user writes only f, L and C. Model provides:
///   static constexpr int kStateDim, kParamDim;
///   template <class T> void evaluate(const Eigen::Matrix<T, N, 1>& x,
///       const Eigen::Matrix<T, M, 1>& p, const T& t, Eigen::Matrix<T, N, 1>& f, T& cost) const;
///   template <class T> T horizon_cost(const T& dt) const;
/// and optionally state_dim()/param_dim() (required for Eigen::Dynamic sizes) and
/// check_parameters(p). With fixed sizes nothing allocates.
template <class Model>
class AutoDiffProblem {
 public:
  static constexpr int kStateDim = Model::kStateDim;
  static constexpr int kParamDim = Model::kParamDim;
  using Types = ProblemTypes<kStateDim, kParamDim>;
  using State = typename Types::State;
  using Param = typename Types::Param;
  using Derivs = typename Types::Derivs;
  static constexpr int kVars = (kStateDim == Eigen::Dynamic || kParamDim == Eigen::Dynamic)
                                   ? Eigen::Dynamic
                                   : kStateDim + kParamDim + 1;
  using Scalar = Eigen::AutoDiffScalar<Eigen::Matrix<double, kVars, 1>>;
  using ScalarState = Eigen::Matrix<Scalar, kStateDim, 1>;
  using ScalarParam = Eigen::Matrix<Scalar, kParamDim, 1>;

  static_assert((kStateDim != Eigen::Dynamic && kParamDim != Eigen::Dynamic) ||
                    detail::HasStateDim<Model>::value,
                "a model with Eigen::Dynamic sizes must provide state_dim() and param_dim()");

  explicit AutoDiffProblem(Model model = Model()) : model_(std::move(model)) {}

  const Model& model() const { return model_; }

  int state_dim() const {
    if constexpr (detail::HasStateDim<Model>::value)
      return model_.state_dim();
    else
      return kStateDim;
  }
  int param_dim() const {
    if constexpr (detail::HasStateDim<Model>::value)
      return model_.param_dim();
    else
      return kParamDim;
  }

  void check_parameters(const Param& p) const {
    if constexpr (detail::HasCheckParameters<Model>::value) model_.check_parameters(p);
  }

  void dynamics(const State& x, const Param& p, double t, State& f, double& cost) const {
    model_.template evaluate<double>(x, p, t, f, cost);
  }

  void derivatives(const State& x, const Param& p, double t, Derivs& d) const {
    const int n = state_dim(), m = param_dim(), nv = n + m + 1;
    ScalarState xs(n), fs(n);
    ScalarParam ps(m);
    for (int i = 0; i < n; ++i) xs(i) = Scalar(x(i), nv, i);
    for (int j = 0; j < m; ++j) ps(j) = Scalar(p(j), nv, n + j);
    const Scalar ts(t, nv, n + m);
    Scalar cost;
    model_.template evaluate<Scalar>(xs, ps, ts, fs, cost);
    for (int i = 0; i < n; ++i) {
      d.f(i) = fs(i).value();
      const auto& der = fs(i).derivatives();
      if (der.size() == 0) {  // a constant component
        d.df_dx.row(i).setZero();
        d.df_dp.row(i).setZero();
        d.df_dt(i) = 0.0;
        continue;
      }
      d.df_dx.row(i) = der.head(n).transpose();
      d.df_dp.row(i) = der.segment(n, m).transpose();
      d.df_dt(i) = der(n + m);
    }
    d.running_cost = cost.value();
    if (cost.derivatives().size() == 0) {
      d.dcost_dx.setZero();
      d.dcost_dp.setZero();
      d.dcost_dt = 0.0;
    } else {
      d.dcost_dx = cost.derivatives().head(n);
      d.dcost_dp = cost.derivatives().segment(n, m);
      d.dcost_dt = cost.derivatives()(n + m);
    }
  }

  double horizon_cost(double dt) const { return model_.template horizon_cost<double>(dt); }

  double horizon_cost_derivative(double dt) const {
    using S1 = Eigen::AutoDiffScalar<Eigen::Matrix<double, 1, 1>>;
    const S1 c = model_.template horizon_cost<S1>(S1(dt, 1, 0));
    return c.derivatives().size() ? c.derivatives()(0) : 0.0;
  }

 private:
  Model model_;
};

}  // namespace nidmpc
