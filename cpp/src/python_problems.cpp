// SPDX-License-Identifier: MIT
#include "python_problems.hpp"

#include <cmath>
#include <stdexcept>

#include "nidmpc/detail/validate.hpp"

namespace nidmpc::python {

namespace {

std::string shape_of(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

py::array_t<double> as_array(const py::handle& value, const char* what) {
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(value);
  if (!a) {
    PyErr_Clear();
    throw std::invalid_argument(std::string(what) + " returned " +
                                std::string(py::str(py::type::handle_of(value))) +
                                ": expected an array of numbers");
  }
  return a;
}

py::array_t<double> to_numpy(const Eigen::VectorXd& v) {
  py::array_t<double> a(v.size());
  std::copy(v.data(), v.data() + v.size(), a.mutable_data());
  return a;
}

double read_scalar(const py::handle& value, const char* what) {
  double v = 0.0;
  try {
    v = value.cast<double>();
  } catch (const py::cast_error&) {
    throw std::invalid_argument(std::string(what) + " returned a non-number: expected a float");
  }
  return v;
}

}  // namespace

void read_vector(const py::handle& value, Eigen::Ref<Eigen::VectorXd> out, const char* what) {
  const auto a = as_array(value, what);
  if (a.size() != out.size() || a.ndim() > 2 || (a.ndim() == 2 && a.shape(0) != out.size())) {
    throw std::invalid_argument(std::string(what) + " returned shape " + shape_of(a) +
                                ": expected (" + std::to_string(out.size()) + ",)");
  }
  std::copy(a.data(), a.data() + a.size(), out.data());
}

void read_matrix(const py::handle& value, Eigen::Ref<Eigen::MatrixXd> out, const char* what) {
  const auto a = as_array(value, what);
  const bool column = out.cols() == 1 && a.ndim() == 1 && a.shape(0) == out.rows();
  if (!column && (a.ndim() != 2 || a.shape(0) != out.rows() || a.shape(1) != out.cols())) {
    throw std::invalid_argument(std::string(what) + " returned shape " + shape_of(a) +
                                ": expected (" + std::to_string(out.rows()) + ", " +
                                std::to_string(out.cols()) + ")");
  }
  const double* d = a.data();
  for (Eigen::Index i = 0; i < out.rows(); ++i)
    for (Eigen::Index j = 0; j < out.cols(); ++j) out(i, j) = d[i * out.cols() + j];
}

FunctionReference TrackingSpec::function_reference() const {
  py::object callable = reference;
  auto call = [callable](double t, Eigen::Vector2d& r, Eigen::Vector2d& rdot) -> py::tuple {
    py::object value = callable(t);
    if (!py::isinstance<py::tuple>(value) && !py::isinstance<py::list>(value)) {
      throw std::invalid_argument("reference(t) returned " +
                                  std::string(py::str(py::type::handle_of(value))) +
                                  ": expected (r, rdot) or (r, rdot, rddot)");
    }
    const py::tuple items = py::tuple(value);
    if (items.size() != 2 && items.size() != 3) {
      throw std::invalid_argument("reference(t) returned " + std::to_string(items.size()) +
                                  " items: expected (r, rdot) or (r, rdot, rddot)");
    }
    read_vector(items[0], r, "reference(t)[0] (r)");
    read_vector(items[1], rdot, "reference(t)[1] (rdot)");
    return items;
  };
  return FunctionReference(
      [call](double t, Eigen::Vector2d& r, Eigen::Vector2d& rdot, Eigen::Vector2d& rddot) {
        py::gil_scoped_acquire gil;
        const py::tuple items = call(t, r, rdot);
        if (items.size() == 3) {
          read_vector(items[2], rddot, "reference(t)[2] (rddot)");
        } else {
          // r̈ only enters the exact RK4 horizon gradient; take it from central differences of ṙ.
          constexpr double h = 1e-5;
          Eigen::Vector2d scratch, plus, minus;
          call(t + h, scratch, plus);
          call(t - h, scratch, minus);
          rddot = (plus - minus) / (2 * h);
        }
        if (!r.allFinite() || !rdot.allFinite() || !rddot.allFinite()) {
          throw std::invalid_argument("reference(t) at t = " + detail::format_value(t) +
                                      " returned a non-finite value");
        }
      });
}

CallbackProblem::CallbackProblem(int n, int m, Callables c)
    : n_(n), m_(m), c_(std::make_shared<Callables>(std::move(c))) {
  if (n < 1) detail::throw_invalid("state_dim", std::to_string(n), ">= 1");
  if (m < 1) detail::throw_invalid("param_dim", std::to_string(m), ">= 1");
}

void CallbackProblem::check_parameters(const Param& p) const {
  if (c_->check_parameters.is_none()) return;
  py::gil_scoped_acquire gil;
  c_->check_parameters(to_numpy(p));
}

void CallbackProblem::dynamics(const State& x, const Param& p, double t, State& f,
                               double& cost) const {
  py::gil_scoped_acquire gil;
  const auto xa = to_numpy(x), pa = to_numpy(p);
  read_vector(c_->dynamics(xa, pa, t), f, "dynamics(x, p, t)");
  cost = read_scalar(c_->running_cost(xa, pa, t), "running_cost(x, p, t)");
}

void CallbackProblem::derivatives(const State& x, const Param& p, double t, Derivs& d) const {
  py::gil_scoped_acquire gil;
  const auto xa = to_numpy(x), pa = to_numpy(p);
  read_vector(c_->dynamics(xa, pa, t), d.f, "dynamics(x, p, t)");
  d.running_cost = read_scalar(c_->running_cost(xa, pa, t), "running_cost(x, p, t)");
  read_matrix(c_->df_dx(xa, pa, t), d.df_dx, "df_dx(x, p, t)");
  read_matrix(c_->df_dp(xa, pa, t), d.df_dp, "df_dp(x, p, t)");
  read_vector(c_->dcost_dx(xa, pa, t), d.dcost_dx, "dcost_dx(x, p, t)");
  read_vector(c_->dcost_dp(xa, pa, t), d.dcost_dp, "dcost_dp(x, p, t)");
  // Time derivatives, used by the exact RK4 adjoint only: given, or central differences.
  constexpr double h = 1e-6;
  if (!c_->df_dt.is_none()) {
    read_vector(c_->df_dt(xa, pa, t), d.df_dt, "df_dt(x, p, t)");
  } else {
    Eigen::VectorXd plus(n_), minus(n_);
    read_vector(c_->dynamics(xa, pa, t + h), plus, "dynamics(x, p, t)");
    read_vector(c_->dynamics(xa, pa, t - h), minus, "dynamics(x, p, t)");
    d.df_dt = (plus - minus) / (2 * h);
  }
  if (!c_->dcost_dt.is_none()) {
    d.dcost_dt = read_scalar(c_->dcost_dt(xa, pa, t), "dcost_dt(x, p, t)");
  } else {
    d.dcost_dt = (read_scalar(c_->running_cost(xa, pa, t + h), "running_cost(x, p, t)") -
                  read_scalar(c_->running_cost(xa, pa, t - h), "running_cost(x, p, t)")) /
                 (2 * h);
  }
}

double CallbackProblem::horizon_cost(double dt) const {
  py::gil_scoped_acquire gil;
  return read_scalar(c_->horizon_cost(dt), "horizon_cost(dt)");
}

double CallbackProblem::horizon_cost_derivative(double dt) const {
  py::gil_scoped_acquire gil;
  return read_scalar(c_->horizon_cost_derivative(dt), "horizon_cost_derivative(dt)");
}

namespace {

template <class Problem, class Sweep>
class SolverImpl final : public AnySolver {
 public:
  using S = Solver<Sweep>;
  using State = typename S::State;
  using Param = typename S::Param;

  template <class... SweepArgs>
  SolverImpl(Problem problem, const SolverSettings& settings, SweepArgs&&... args)
      : problem_(std::move(problem)),
        solver_(settings, problem_, std::forward<SweepArgs>(args)...) {}

  int state_dim() const override { return problem_.state_dim(); }
  int param_dim() const override { return problem_.param_dim(); }

  SweepOutput evaluate(const Eigen::VectorXd& x0, double t0, const Eigen::VectorXd& p,
                       double dt) override {
    const auto& r = solver_.sweep().evaluate(state(x0, "x0"), t0, param(p, "p"), dt);
    return {r.cost, r.grad_p, r.grad_dt};
  }

  double evaluate_cost(const Eigen::VectorXd& x0, double t0, const Eigen::VectorXd& p,
                       double dt) override {
    return solver_.sweep().evaluate_cost(state(x0, "x0"), t0, param(p, "p"), dt);
  }

  SolveOutput solve(const Eigen::VectorXd& x0, double t0, const Eigen::VectorXd& p0,
                    double dt0) override {
    return output(solver_.solve(state(x0, "x0"), t0, param(p0, "p0"), dt0));
  }

  SolveOutput step(const Eigen::VectorXd& x0, double t0, int max_iterations) override {
    return output(solver_.step(state(x0, "x0"), t0, max_iterations));
  }

  SolveOutput solve_from(const AnySolver& coarse, const Eigen::VectorXd& x0, double t0) override {
    const State x = state(x0, "x0");
    if (const auto* c = dynamic_cast<const SolverImpl<Problem, Rk4Sweep<Problem>>*>(&coarse)) {
      return output(solver_.solve_from(c->solver_, x, t0));
    }
    if (const auto* c = dynamic_cast<const SolverImpl<Problem, CvodesSweep<Problem>>*>(&coarse)) {
      return output(solver_.solve_from(c->solver_, x, t0));
    }
    throw std::invalid_argument(
        "coarse: a solver of another kind of problem; expected one of the same kind (a "
        "TrackingProblem with the same kind of reference, or a Problem)");
  }

  bool has_solution() const override { return solver_.has_solution(); }
  void reset() override { solver_.reset(); }

  void solve_tick(const double* pose, double t0, double l0, double dt0, TickOutput& out) override {
    if constexpr (S::Types::kStateDim == 3 && S::Types::kParamDim == 1) {
      const State x(pose[0], pose[1], pose[2]);
      Param l;
      l << l0;
      tick(x, t0, raise_on_failure(solver_.solve(x, t0, l, dt0)), out);
    } else {
      throw std::logic_error("fleet ticks need the tracking problem (n = 3, m = 1)");
    }
  }

  void step_tick(const double* pose, double t0, int max_iterations, TickOutput& out) override {
    if constexpr (S::Types::kStateDim == 3 && S::Types::kParamDim == 1) {
      const State x(pose[0], pose[1], pose[2]);
      tick(x, t0, raise_on_failure(solver_.step(x, t0, max_iterations)), out);
    } else {
      throw std::logic_error("fleet ticks need the tracking problem (n = 3, m = 1)");
    }
  }

 private:
  State state(const Eigen::VectorXd& x, const char* name) const {
    detail::require_size(name, x, problem_.state_dim());
    return x;
  }
  Param param(const Eigen::VectorXd& p, const char* name) const {
    detail::require_size(name, p, problem_.param_dim());
    return p;
  }

  // The solver reports failures as statuses; Python keeps seeing them as the exceptions
  // (ValueError, nidmpc.IntegrationError) that it saw before they became statuses.
  const typename S::Result& raise_on_failure(const typename S::Result& r) const {
    if (r.status == SolverStatus::kNoSolution) throw std::logic_error(solver_.message());
    if (r.status == SolverStatus::kInvalidInput) throw std::invalid_argument(solver_.message());
    if (r.status == SolverStatus::kIntegrationFailed)
      throw IntegrationError(solver_.message(), solver_.integration_flag());
    return r;
  }

  SolveOutput output(const typename S::Result& result) const {
    const typename S::Result& r = raise_on_failure(result);
    return {r.p,          r.dt,      r.cost,
            r.grad_p,     r.grad_dt, r.gradient_norm,
            r.iterations, r.sweeps,  r.active.template cast<int>(),
            r.status};
  }

  template <class Result>
  void tick(const State& x, double t0, const Result& r, TickOutput& out) const {
    out.l = r.p(0);
    out.dt = r.dt;
    out.cost = r.cost;
    out.grad_l = r.grad_p(0);
    out.grad_dt = r.grad_dt;
    out.iterations = r.iterations;
    out.sweeps = r.sweeps;
    out.status = static_cast<int>(r.status);
    if constexpr (std::is_same_v<Problem, CallbackProblem>) {
      out.v = out.w = 0.0;
    } else {
      const Eigen::Vector2d u = problem_.control(x, r.p(0), t0);
      out.v = u(0);
      out.w = u(1);
    }
  }

  template <class, class>
  friend class SolverImpl;  // solve_from() hands the coarse solver_ to Solver::solve_from

  Problem problem_;  // declared before solver_, which keeps a reference to it
  S solver_;
};

template <class Problem>
std::unique_ptr<AnySolver> make_solver(Problem problem, const SolverSettings& settings,
                                       const BackendOptions& options) {
  if (options.backend == "cvodes") {
    return std::make_unique<SolverImpl<Problem, CvodesSweep<Problem>>>(std::move(problem), settings,
                                                                       options.cvodes);
  }
  if (options.backend == "rk4") {
    return std::make_unique<SolverImpl<Problem, Rk4Sweep<Problem>>>(std::move(problem), settings,
                                                                    options.rk4_steps);
  }
  throw std::invalid_argument("backend = '" + options.backend + "': expected 'cvodes' or 'rk4'");
}

}  // namespace

std::unique_ptr<AnySolver> make_tracking_solver(const TrackingSpec& spec,
                                                const SolverSettings& settings,
                                                const BackendOptions& options) {
  if (spec.uses_ellipse()) {
    return make_solver(TrackingProblem<EllipseReference>(spec.robot, spec.settings, spec.ellipse),
                       settings, options);
  }
  return make_solver(
      TrackingProblem<FunctionReference>(spec.robot, spec.settings, spec.function_reference()),
      settings, options);
}

std::unique_ptr<AnySolver> make_callback_solver(const CallbackProblem& problem,
                                                const SolverSettings& settings,
                                                const BackendOptions& options) {
  return make_solver(problem, settings, options);
}

}  // namespace nidmpc::python
