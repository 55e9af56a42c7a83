// SPDX-License-Identifier: MIT
#include <sstream>

#include "bindings.hpp"
#include "callback_problem.hpp"
#include "nidmpc/detail/validate.hpp"

namespace nidmpc::python {

namespace {

TrackingSpec make_spec(const RobotProfile& robot, double beta, double horizon_weight, double gain,
                       const py::object& reference) {
  return TrackingSpec(robot, {beta, horizon_weight, gain}, reference);
}

std::string repr(const EllipseReference& e) {
  std::ostringstream s;
  s << "EllipseReference(a=" << e.a << ", b=" << e.b << ", omega=" << e.omega
    << ", phase=" << e.phase << ", center_x=" << e.center_x << ", center_y=" << e.center_y << ")";
  return s.str();
}

}  // namespace

void bind_problems(py::module_& m) {
  py::class_<EllipseReference>(m, "EllipseReference",
                               "r(t) = c + [a cos(ω t + φ), b sin(ω t + φ)] (m); the defaults "
                               "are the paper's ellipse [0.4 cos(t/10), 0.2 sin(t/10)].")
      .def(py::init([](double a, double b, double omega, double phase, double cx, double cy) {
             for (auto [name, v] : {std::pair{"a", a},
                                    {"b", b},
                                    {"omega", omega},
                                    {"phase", phase},
                                    {"center_x", cx},
                                    {"center_y", cy}}) {
               detail::require_finite(name, v);
             }
             return EllipseReference{a, b, omega, phase, cx, cy};
           }),
           py::kw_only(), py::arg("a") = 0.4, py::arg("b") = 0.2, py::arg("omega") = 0.1,
           py::arg("phase") = 0.0, py::arg("center_x") = 0.0, py::arg("center_y") = 0.0,
           "Ellipse with semi-axes a, b (m), rate omega (rad/s), phase (rad) and centre (m).")
      .def_readonly("a", &EllipseReference::a)
      .def_readonly("b", &EllipseReference::b)
      .def_readonly("omega", &EllipseReference::omega)
      .def_readonly("phase", &EllipseReference::phase)
      .def_readonly("center_x", &EllipseReference::center_x)
      .def_readonly("center_y", &EllipseReference::center_y)
      .def(
          "__call__",
          [](const EllipseReference& e, double t) {
            detail::require_finite("t", t);
            Eigen::Vector2d r, rd, rdd;
            e.evaluate(t, r, rd, rdd);
            return py::make_tuple(r, rd);
          },
          py::arg("t"), "(r(t), ṙ(t)), each shape (2,).")
      .def("__repr__", &repr);

  py::class_<TrackingSpec>(
      m, "TrackingProblem",
      "The paper's PMPC problem (Sec. V): the NID point tracks r(t) with u_si = k (r - x_si) + ṙ; "
      "p = [l]; L = (1 - β) ((l_w/r_w) w)² + β l²; C(Δt) = c / Δt. State [x, y, θ].")
      .def(py::init(&make_spec), py::arg("robot") = RobotProfile::gritsbot(), py::kw_only(),
           py::arg("beta") = 0.01, py::arg("horizon_weight") = 1.0, py::arg("gain") = 1.0,
           py::arg("reference") = py::none(),
           "reference: None for the paper's ellipse, an EllipseReference, or a Python callable "
           "t -> (r, rdot) or (r, rdot, rddot) with arrays of shape (2,) (slower: it takes the "
           "GIL at every evaluation).")
      .def_property_readonly("robot", [](const TrackingSpec& s) { return s.robot(); })
      .def_property_readonly("beta", [](const TrackingSpec& s) { return s.settings().beta; })
      .def_property_readonly("horizon_weight",
                             [](const TrackingSpec& s) { return s.settings().horizon_weight; })
      .def_property_readonly("gain", [](const TrackingSpec& s) { return s.settings().gain; })
      .def_property_readonly(
          "reference", [](const TrackingSpec& s) { return s.reference(); },
          "The EllipseReference or the callable.")
      .def(
          "reference_at",
          [](const TrackingSpec& s, double t) {
            detail::require_finite("t", t);
            return s.visit([t](const auto& p) {
              Eigen::Vector2d r, rd, rdd;
              p.reference().evaluate(t, r, rd, rdd);
              return py::make_tuple(r, rd);
            });
          },
          py::arg("t"), "(r(t), ṙ(t)) of the reference, each shape (2,).")
      .def(
          "control",
          [](const TrackingSpec& s, const py::handle& poses, double l, double t) {
            detail::require_positive("l", l);
            detail::require_finite("t", t);
            const Rows x = as_rows(poses, 3, "poses");
            py::array_t<double> out = new_rows(x.count, 2, x.single);
            double* o = out.mutable_data();
            s.visit([&](const auto& p) {
              for (py::ssize_t i = 0; i < x.count; ++i) {
                const Eigen::Vector2d u =
                    p.control(Eigen::Vector3d(x.row(i)[0], x.row(i)[1], x.row(i)[2]), l, t);
                o[2 * i] = u(0);
                o[2 * i + 1] = u(1);
              }
              return 0;
            });
            return out;
          },
          py::arg("poses"), py::arg("l"), py::arg("t"),
          "Unicycle inputs [v, w] = R_l(θ)^{-1} (k (r(t) - x_si) + ṙ(t)) for poses (N, 3) or "
          "(3,); returns (N, 2) or (2,).")
      .def(
          "dynamics",
          [](const TrackingSpec& s, const py::handle& state, double l, double t) {
            const Eigen::VectorXd v = as_real_vector(state, "x");
            detail::require_size("x", v, 3);
            const Eigen::Vector3d x = v;
            detail::require_positive("l", l);
            detail::require_finite("t", t);
            return s.visit([&](const auto& p) {
              Eigen::Vector3d f;
              double cost = 0.0;
              Eigen::Matrix<double, 1, 1> pl;
              pl << l;
              p.dynamics(x, pl, t, f, cost);
              return py::make_tuple(f, cost);
            });
          },
          py::arg("x"), py::arg("l"), py::arg("t"),
          "(f(x, l, t) shape (3,), L(x, l, t)) of the closed loop.")
      .def("__repr__", [](const TrackingSpec& s) {
        std::ostringstream o;
        o << "TrackingProblem(beta=" << s.settings().beta
          << ", horizon_weight=" << s.settings().horizon_weight << ", gain=" << s.settings().gain
          << ", reference=" << (s.uses_ellipse() ? repr(s.ellipse()) : "<callable>") << ")";
        return o.str();
      });

  py::class_<CallbackProblem>(
      m, "Problem",
      "A PMPC problem defined by Python callables (any state_dim n and param_dim m). Each "
      "callable takes (x (n,), p (m,), t) and returns: dynamics (n,), running_cost float, "
      "df_dx (n, n), df_dp (n, m), dcost_dx (n,), dcost_dp (m,); horizon_cost(dt) and "
      "horizon_cost_derivative(dt) return floats. df_dt and dcost_dt (used only by the exact "
      "RK4 adjoint) default to central differences in t.")
      .def(py::init([](int n, int m, py::object dynamics, py::object running_cost,
                       py::object horizon_cost, py::object df_dx, py::object df_dp,
                       py::object dcost_dx, py::object dcost_dp, py::object horizon_cost_derivative,
                       py::object df_dt, py::object dcost_dt, py::object check_parameters) {
             for (auto [name, f] : {std::pair{"dynamics", &dynamics},
                                    {"running_cost", &running_cost},
                                    {"horizon_cost", &horizon_cost},
                                    {"df_dx", &df_dx},
                                    {"df_dp", &df_dp},
                                    {"dcost_dx", &dcost_dx},
                                    {"dcost_dp", &dcost_dp},
                                    {"horizon_cost_derivative", &horizon_cost_derivative}}) {
               if (!PyCallable_Check(f->ptr()))
                 throw std::invalid_argument(std::string(name) + ": expected a callable");
             }
             for (auto [name, f] : {std::pair{"df_dt", &df_dt},
                                    {"dcost_dt", &dcost_dt},
                                    {"check_parameters", &check_parameters}}) {
               if (!f->is_none() && !PyCallable_Check(f->ptr()))
                 throw std::invalid_argument(std::string(name) + ": expected a callable or None");
             }
             return CallbackProblem(
                 n, m,
                 {dynamics, running_cost, horizon_cost, df_dx, df_dp, dcost_dx, dcost_dp,
                  horizon_cost_derivative, df_dt, dcost_dt, check_parameters});
           }),
           py::arg("state_dim"), py::arg("param_dim"), py::kw_only(), py::arg("dynamics"),
           py::arg("running_cost"), py::arg("horizon_cost"), py::arg("df_dx"), py::arg("df_dp"),
           py::arg("dcost_dx"), py::arg("dcost_dp"), py::arg("horizon_cost_derivative"),
           py::arg("df_dt") = py::none(), py::arg("dcost_dt") = py::none(),
           py::arg("check_parameters") = py::none(),
           "Problem from callables; check_parameters(p) may raise ValueError for invalid p.")
      .def_property_readonly("state_dim", &CallbackProblem::state_dim)
      .def_property_readonly("param_dim", &CallbackProblem::param_dim)
      .def("__repr__", [](const CallbackProblem& p) {
        return "Problem(state_dim=" + std::to_string(p.state_dim()) +
               ", param_dim=" + std::to_string(p.param_dim()) + ")";
      });
}

}  // namespace nidmpc::python
