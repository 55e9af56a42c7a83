// SPDX-License-Identifier: MIT
#include "callback_problem.hpp"

#include <cmath>
#include <stdexcept>

#include "nidmpc/detail/validate.hpp"

namespace nidmpc::python {

namespace {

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

namespace {

// The callable as a C++ FunctionReference that calls into Python under the GIL.
FunctionReference function_reference(const py::object& callable) {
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

}  // namespace

TrackingSpec::TrackingSpec(const RobotProfile& robot, const TrackingSettings& settings,
                           const py::object& reference)
    : robot_(robot),
      settings_(settings),
      reference_(py::none()),
      // Validates robot and weights with the C++ constructor's checks.
      problem_(TrackingProblem<EllipseReference>(robot, settings, EllipseReference{})) {
  if (reference.is_none()) {
  } else if (py::isinstance<EllipseReference>(reference)) {
    ellipse_ = reference.cast<EllipseReference>();
    problem_ = TrackingProblem<EllipseReference>(robot, settings, ellipse_);
  } else if (PyCallable_Check(reference.ptr())) {
    reference_ = reference;
    problem_ = TrackingProblem<FunctionReference>(robot, settings, function_reference(reference));
  } else {
    throw std::invalid_argument(
        "reference: expected None (the paper's ellipse), an EllipseReference or a callable t -> "
        "(r, rdot)");
  }
}

py::object TrackingSpec::reference() const {
  return uses_ellipse() ? py::cast(ellipse_) : reference_;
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

}  // namespace nidmpc::python
