// SPDX-License-Identifier: MIT
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <utility>

#include "bindings.hpp"
#include "nidmpc/compiled_problem.hpp"
#include "nidmpc/cvodes_sweep.hpp"
#include "nidmpc/problem.hpp"
#include "nidmpc/reference.hpp"
#include "nidmpc/rk4_sweep.hpp"
#include "nidmpc/robot.hpp"
#include "nidmpc/solver.hpp"
#include "nidmpc/tracking_problem.hpp"

namespace nidmpc::python {

/// Copies a NumPy result of a Python callback into `out`, checking its size.
void read_vector(const py::handle& value, Eigen::Ref<Eigen::VectorXd> out, const char* what);
void read_matrix(const py::handle& value, Eigen::Ref<Eigen::MatrixXd> out, const char* what);

/// What a Python `TrackingProblem` holds: the paper's problem with the built-in ellipse or a
/// Python callable t -> (r, ṙ) or (r, ṙ, r̈).
struct TrackingSpec {
  RobotProfile robot;
  TrackingSettings settings;
  EllipseReference ellipse;
  py::object reference;  ///< None for the ellipse

  bool uses_ellipse() const { return reference.is_none(); }
  /// The reference as a C++ FunctionReference that calls into Python under the GIL.
  FunctionReference function_reference() const;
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

/// Solve output with dynamic sizes, as Python sees it.
struct SolveOutput {
  Eigen::VectorXd p;
  double dt = 0.0, cost = 0.0;
  Eigen::VectorXd grad_p;
  double grad_dt = 0.0, gradient_norm = 0.0;
  int iterations = 0, sweeps = 0;
  Eigen::VectorXi active;
  SolverStatus status = SolverStatus::kMaxIterations;
};

struct SweepOutput {
  double cost = 0.0;
  Eigen::VectorXd grad_p;
  double grad_dt = 0.0;
};

/// One solver over any problem and backend, behind a virtual interface for the bindings.
class AnySolver {
 public:
  virtual ~AnySolver() = default;
  virtual int state_dim() const = 0;
  virtual int param_dim() const = 0;
  virtual SweepOutput evaluate(const Eigen::VectorXd& x0, double t0, const Eigen::VectorXd& p,
                               double dt) = 0;
  virtual double evaluate_cost(const Eigen::VectorXd& x0, double t0, const Eigen::VectorXd& p,
                               double dt) = 0;
  virtual SolveOutput solve(const Eigen::VectorXd& x0, double t0, const Eigen::VectorXd& p0,
                            double dt0) = 0;
  virtual SolveOutput step(const Eigen::VectorXd& x0, double t0, int max_iterations) = 0;
  /// Solver::solve_from: coarse must be a solver of the same kind of problem (either backend).
  virtual SolveOutput solve_from(const AnySolver& coarse, const Eigen::VectorXd& x0, double t0) = 0;
  virtual bool has_solution() const = 0;
  virtual void reset() = 0;

  // Fleet hot path for tracking problems (n = 3, m = 1): no dynamic allocation.
  struct TickOutput {
    double l, dt, cost, grad_l, grad_dt, v, w;
    int iterations, sweeps, status;
  };
  virtual void solve_tick(const double* pose, double t0, double l0, double dt0,
                          TickOutput& out) = 0;
  virtual void step_tick(const double* pose, double t0, int max_iterations, TickOutput& out) = 0;
};

/// Backend choice and settings.
struct BackendOptions {
  std::string backend = "rk4";  ///< "rk4" or "cvodes"
  int rk4_steps = 50;
  CvodesSettings cvodes;
};

std::unique_ptr<AnySolver> make_tracking_solver(const TrackingSpec& spec,
                                                const SolverSettings& settings,
                                                const BackendOptions& options);
std::unique_ptr<AnySolver> make_callback_solver(const CallbackProblem& problem,
                                                const SolverSettings& settings,
                                                const BackendOptions& options);
/// A solver of a compiled problem, with fixed sizes where its (n, m) is one of a few common
/// pairs (faster sweeps) and Eigen::Dynamic sizes otherwise.
std::unique_ptr<AnySolver> make_compiled_solver(const CompiledProblem<>& problem,
                                                const SolverSettings& settings,
                                                const BackendOptions& options);

}  // namespace nidmpc::python
