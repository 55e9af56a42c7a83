// SPDX-License-Identifier: MIT
// Problems defined from Python: the tracking problem (with the ellipse or a Python reference) and
// the Problem of Python callables, with the readers that check what the callables return.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <utility>
#include <variant>

#include "bindings.hpp"
#include "nidmpc/problem.hpp"
#include "nidmpc/reference.hpp"
#include "nidmpc/robot.hpp"
#include "nidmpc/tracking_problem.hpp"

namespace nidmpc::python {

/// Copies a NumPy result of a Python callback into `out`, checking its size.
void read_vector(const py::handle& value, Eigen::Ref<Eigen::VectorXd> out, const char* what);
void read_matrix(const py::handle& value, Eigen::Ref<Eigen::MatrixXd> out, const char* what);

/// What a Python `TrackingProblem` holds: the paper's problem with the built-in ellipse or a
/// Python callable t -> (r, ṙ) or (r, ṙ, r̈). The C++ problem is built (and validated) once, in
/// the constructor; visit() hands it to a function, which is the one place that tells the two
/// kinds of reference apart.
class TrackingSpec {
 public:
  /// reference: None (the paper's ellipse), an EllipseReference or a callable.
  TrackingSpec(const RobotProfile& robot, const TrackingSettings& settings,
               const py::object& reference);

  const RobotProfile& robot() const { return robot_; }
  const TrackingSettings& settings() const { return settings_; }
  bool uses_ellipse() const { return reference_.is_none(); }
  const EllipseReference& ellipse() const { return ellipse_; }
  /// The EllipseReference or the callable.
  py::object reference() const;

  /// fn(problem) with the C++ TrackingProblem<EllipseReference> or
  /// TrackingProblem<FunctionReference>.
  template <class F>
  decltype(auto) visit(F&& fn) const {
    return std::visit(std::forward<F>(fn), problem_);
  }

 private:
  RobotProfile robot_;
  TrackingSettings settings_;
  EllipseReference ellipse_;
  py::object reference_;  ///< None for the ellipse
  std::variant<TrackingProblem<EllipseReference>, TrackingProblem<FunctionReference>> problem_;
};

/// A problem defined in Python by callables (any n, m; Eigen::Dynamic sizes). Each evaluation
/// takes the GIL, so it is correct but slower than a C++ problem.
class CallbackProblem {
 public:
  static constexpr int kStateDim = Eigen::Dynamic;
  static constexpr int kParamDim = Eigen::Dynamic;
  using Types = ProblemTypes<Eigen::Dynamic, Eigen::Dynamic>;
  using State = Types::State;
  using Param = Types::Param;
  using Derivs = Types::Derivs;

  struct Callables {
    py::object dynamics, running_cost, horizon_cost;
    py::object df_dx, df_dp, dcost_dx, dcost_dp, horizon_cost_derivative;
    py::object df_dt, dcost_dt, check_parameters;  ///< optional (None)
  };

  CallbackProblem(int n, int m, Callables c);

  int state_dim() const { return n_; }
  int param_dim() const { return m_; }
  void check_parameters(const Param& p) const;
  void dynamics(const State& x, const Param& p, double t, State& f, double& cost) const;
  void derivatives(const State& x, const Param& p, double t, Derivs& d) const;
  double horizon_cost(double dt) const;
  double horizon_cost_derivative(double dt) const;

 private:
  int n_, m_;
  std::shared_ptr<Callables> c_;
};

}  // namespace nidmpc::python
