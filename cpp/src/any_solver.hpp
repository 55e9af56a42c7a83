// SPDX-License-Identifier: MIT
// The type-erased solver behind Python's Solver and FleetSolver: one interface over every
// problem (tracking or callback) and backend (CVODES or RK4).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>

#include "callback_problem.hpp"
#include "nidmpc/compiled_problem.hpp"
#include "nidmpc/cvodes_sweep.hpp"
#include "nidmpc/fleet_solver.hpp"
#include "nidmpc/solver.hpp"
#include "nidmpc/tracking_floor.hpp"

namespace nidmpc::python {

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

/// The 'floor' backend's sweep: TrackingFloorSweep as nidmpc::FleetSolver's lanes run it, able to
/// replay the results they give it; without a cache attached it is TrackingFloorSweep.
using FloorSweep = detail::FleetReplaySweep<TrackingFloorSweep>;
using FloorSolver = Solver<FloorSweep>;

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

  /// Why the last call failed (the solver's message; empty when it did not).
  virtual const char* message() const = 0;

  /// A TrackingProblem with a built-in EllipseReference: its reference, else null.
  virtual const EllipseReference* ellipse_reference() const = 0;
  /// A TrackingProblem with a built-in EllipseReference: replaces its reference (the next call
  /// follows it) and returns true; any other problem: false, nothing changed.
  virtual bool set_ellipse_reference(const EllipseReference& reference) = 0;

  // Fleet hot path, for problems of any size (n, m): no dynamic allocation (the state and
  // parameters are copied into work vectors made in the constructor), and no exception for what
  // the solver reports as a status. A failed status (no_solution, invalid_input,
  // integration_failed) leaves p and dt as they were in `out`, sets cost and gradients to NaN and
  // (v, w) to 0 (stop); message() says why. (v, w) are NaN for a problem without a tracking
  // controller (a compiled problem). An exception of the problem's own code (a Python
  // reference's) propagates, with `out` as it was.
  struct TickOutput {
    double* p;       ///< m values, owned by the caller: the last parameters
    double* grad_p;  ///< m values, owned by the caller: ∂J/∂p there
    double dt, cost, grad_dt, v, w;
    int iterations, sweeps, status;
  };
  /// x: state_dim() values; p0: param_dim() values.
  virtual void solve_tick(const double* x, double t0, const double* p0, double dt0,
                          TickOutput& out) = 0;
  virtual void step_tick(const double* x, double t0, int max_iterations, TickOutput& out) = 0;
  // A tick whose call stopped at a deferred sweep (the fleet's lanes replay it) leaves `out` as
  // it was.

  /// The 'floor' backend's solver, for the fleet's lanes; null for every other backend.
  virtual FloorSolver* floor_solver() { return nullptr; }
};

/// Backend choice and settings.
struct BackendOptions {
  std::string backend = "rk4";  ///< "rk4", "cvodes" or "floor"
  int rk4_steps = 50;           ///< the steps of "rk4" and "floor"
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
