// SPDX-License-Identifier: MIT
// nidmpc._core.CompiledProblem: a problem loaded from a shared object through the C ABI of
// nidmpc/c_problem.h (nidmpc.symbolic generates and compiles such objects).
#include <limits>
#include <string>

#include "bindings.hpp"
#include "nidmpc/compiled_problem.hpp"
#include "nidmpc/detail/validate.hpp"

namespace nidmpc::python {

namespace {

using Compiled = CompiledProblem<>;

// Every entry point checks sizes before calling into the object, which trusts them.
void check_point(const Compiled& c, const Eigen::VectorXd& x, const Eigen::VectorXd& p, double t) {
  detail::require_size("x", x, c.state_dim());
  detail::require_size("p", p, c.param_dim());
  detail::require_finite("t", t);
}

}  // namespace

void bind_compiled(py::module_& m) {
  py::class_<Compiled>(
      m, "CompiledProblem",
      "A PMPC problem loaded from a shared object that exports the C ABI of nidmpc/c_problem.h "
      "(nidmpc.symbolic.compile_problem builds one from CasADi expressions). Its sweeps never "
      "enter Python.")
      .def(py::init(&load_compiled_problem), py::arg("path"),
           "Loads the shared object at path (raises RuntimeError when it cannot be loaded or has "
           "no entry point, ValueError when its table is invalid).")
      .def_property_readonly("state_dim", &Compiled::state_dim)
      .def_property_readonly("param_dim", &Compiled::param_dim)
      .def_property_readonly("name", [](const Compiled& c) { return std::string(c.name()); })
      .def_property_readonly(
          "parameter_lower_bound",
          [](const Compiled& c) -> Eigen::VectorXd { return c.parameter_lower_bound(); },
          "Lower bounds on p, shape (m,) (-inf where none).")
      .def(
          "dynamics",
          [](const Compiled& c, const Eigen::VectorXd& x, const Eigen::VectorXd& p, double t) {
            check_point(c, x, p, t);
            Eigen::VectorXd f(c.state_dim());
            double cost = 0.0;
            c.dynamics(x, p, t, f, cost);
            return py::make_tuple(f, cost);
          },
          py::arg("x"), py::arg("p"), py::arg("t"), "(f(x, p, t) shape (n,), L(x, p, t)).")
      .def(
          "derivatives",
          [](const Compiled& c, const Eigen::VectorXd& x, const Eigen::VectorXd& p, double t) {
            check_point(c, x, p, t);
            Derivatives<Eigen::Dynamic, Eigen::Dynamic> d;
            d.resize(c.state_dim(), c.param_dim());
            c.derivatives(x, p, t, d);
            py::dict out;
            out["dynamics"] = d.f;
            out["running_cost"] = d.running_cost;
            out["df_dx"] = d.df_dx;
            out["df_dp"] = d.df_dp;
            out["df_dt"] = d.df_dt;
            out["dcost_dx"] = d.dcost_dx;
            out["dcost_dp"] = d.dcost_dp;
            out["dcost_dt"] = d.dcost_dt;
            return out;
          },
          py::arg("x"), py::arg("p"), py::arg("t"),
          "Values and first derivatives at (x, p, t): a dict with dynamics (n,), running_cost, "
          "df_dx (n, n), df_dp (n, m), df_dt (n,), dcost_dx (n,), dcost_dp (m,), dcost_dt.")
      .def(
          "adjoint",
          [](const Compiled& c, const Eigen::VectorXd& x, const Eigen::VectorXd& p, double t,
             const Eigen::VectorXd& bar_f, double bar_cost) {
            check_point(c, x, p, t);
            detail::require_size("bar_f", bar_f, c.state_dim());
            Compiled::StageData data;
            Eigen::VectorXd f(c.state_dim()), bar_x(c.state_dim());
            Eigen::VectorXd bar_p = Eigen::VectorXd::Zero(c.param_dim());
            double cost = 0.0, bar_t = 0.0;
            c.dynamics(x, p, t, f, cost, data);
            c.stage_adjoint(data, p, bar_f, bar_cost, bar_x, bar_p, bar_t);
            return py::make_tuple(bar_x, bar_p, bar_t);
          },
          py::arg("x"), py::arg("p"), py::arg("t"), py::arg("bar_f"), py::arg("bar_cost"),
          "The vector-Jacobian product (bar_x (n,), bar_p (m,), bar_t) of (f, L) at (x, p, t) "
          "with weights bar_f (n,) and bar_cost, as the RK4 adjoint uses it.")
      .def(
          "tangent",
          [](const Compiled& c, const Eigen::VectorXd& x, const Eigen::VectorXd& p, double t,
             const Eigen::MatrixXd& dx, double dtime) {
            check_point(c, x, p, t);
            const int n = c.state_dim(), m = c.param_dim();
            if (dx.rows() != n || dx.cols() != m + 1)
              throw std::invalid_argument("shape of dx = (" + std::to_string(dx.rows()) + ", " +
                                          std::to_string(dx.cols()) + "): expected (" +
                                          std::to_string(n) + ", " + std::to_string(m + 1) + ")");
            const Compiled::Tangents dx_rows = dx;
            Compiled::Tangents df(n, m + 1);
            Compiled::Decision dcost(m + 1);
            Eigen::VectorXd f(n);
            double cost = 0.0;
            c.value_tangent(x, p, t, dtime, dx_rows, f, cost, df, dcost);
            return py::make_tuple(f, cost, Eigen::MatrixXd(df), Eigen::VectorXd(dcost));
          },
          py::arg("x"), py::arg("p"), py::arg("t"), py::arg("dx"), py::arg("dtime"),
          "(f, L, df (n, m + 1), dcost (m + 1,)): f and L with their products along z = [p; dt] "
          "from the state tangents dx (n, m + 1), as the RK4 forward mode uses them (column j < m: "
          "∂x f dx_j + ∂p f e_j; column m: ∂x f dx_m + ∂t f dtime).")
      .def(
          "horizon_cost",
          [](const Compiled& c, double dt) {
            detail::require_finite("dt", dt);
            return c.horizon_cost(dt);
          },
          py::arg("dt"), "C(dt).")
      .def(
          "horizon_cost_derivative",
          [](const Compiled& c, double dt) {
            detail::require_finite("dt", dt);
            return c.horizon_cost_derivative(dt);
          },
          py::arg("dt"), "C'(dt).")
      .def("__repr__", [](const Compiled& c) {
        return "CompiledProblem(name='" + std::string(c.name()) +
               "', state_dim=" + std::to_string(c.state_dim()) +
               ", param_dim=" + std::to_string(c.param_dim()) + ")";
      });
}

}  // namespace nidmpc::python
