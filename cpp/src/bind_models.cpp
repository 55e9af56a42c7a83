// SPDX-License-Identifier: MIT
#include <sstream>

#include "bindings.hpp"
#include "nidmpc/robot.hpp"
#include "nidmpc/static_selection.hpp"
#include "nidmpc/unicycle.hpp"

namespace nidmpc::python {

namespace {

std::string repr(const RobotProfile& r) {
  std::ostringstream s;
  s << "RobotProfile(wheel_radius=" << r.wheel_radius << ", base_length=" << r.base_length
    << ", max_speed=" << r.max_speed << ", wheel_speed_limit=" << r.wheel_speed_limit
    << ", period=" << r.period << ")";
  return s.str();
}

// Applies `map(pose, l, u) -> Vector2d` row by row over (N, 3) poses, a scalar l or one per
// pose, and (N, 2) inputs (or single rows); the GIL is released while the loop runs. A result
// that overflows names the row's inputs.
template <class Map>
py::array_t<double> map_pose_rows(const char* function, const py::handle& poses,
                                  const py::handle& lengths, const py::handle& inputs,
                                  const char* input_name, Map map) {
  const Rows x = as_rows(poses, 3, "poses");
  const Rows u = as_rows(inputs, 2, input_name);
  if (x.count != u.count) {
    throw std::invalid_argument(std::string("poses has ") + std::to_string(x.count) + " rows but " +
                                input_name + " has " + std::to_string(u.count) +
                                ": expected the same number");
  }
  const PerRow l = as_positive_per_row(lengths, x.count, "l");
  py::array_t<double> out = new_rows(x.count, 2, x.single && u.single);
  double* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    for (py::ssize_t i = 0; i < x.count; ++i) {
      const Eigen::Vector3d pose(x.row(i)[0], x.row(i)[1], x.row(i)[2]);
      const Eigen::Vector2d value = map(pose, l[i], Eigen::Vector2d(u.row(i)[0], u.row(i)[1]));
      require_finite_result(function, value, [&] {
        return x.describe(i) + ", " + l.describe(i) + " and " + u.describe(i);
      });
      o[2 * i] = value(0);
      o[2 * i + 1] = value(1);
    }
  }
  return out;
}

template <class Map>
py::array_t<double> map_rows(const char* function, const py::handle& inputs, const char* name,
                             Map map) {
  const Rows u = as_rows(inputs, 2, name);
  py::array_t<double> out = new_rows(u.count, 2, u.single);
  double* o = out.mutable_data();
  for (py::ssize_t i = 0; i < u.count; ++i) {
    const Eigen::Vector2d value = map(Eigen::Vector2d(u.row(i)[0], u.row(i)[1]));
    require_finite_result(function, value, [&] { return u.describe(i); });
    o[2 * i] = value(0);
    o[2 * i + 1] = value(1);
  }
  return out;
}

// R_l(θ) or its inverse, with θ finite and l finite and > 0 (R_l is singular at l = 0).
template <class Matrix>
Eigen::Matrix2d rotation(const char* function, double theta, double l, Matrix matrix) {
  detail::require_finite("theta", theta);
  detail::require_positive("l", l);
  const Eigen::Matrix2d m = matrix(theta, l);
  require_finite_result(function, m, [&] {
    return "theta = " + detail::format_value(theta) + " and l = " + detail::format_value(l);
  });
  return m;
}

}  // namespace

void bind_models(py::module_& m) {
  py::class_<RobotProfile>(
      m, "RobotProfile",
      "Physical profile of a differential-drive robot (SI units); read-only, validated "
      "when made.")
      .def(py::init([](double wheel_radius, double base_length, double max_speed,
                       double wheel_speed_limit, double period) {
             RobotProfile r{wheel_radius, base_length, max_speed, wheel_speed_limit, period};
             r.validate();
             return r;
           }),
           py::kw_only(), py::arg("wheel_radius"), py::arg("base_length"), py::arg("max_speed"),
           py::arg("wheel_speed_limit"), py::arg("period") = 0.033,
           "Profile from r_w (m), l_w (m), v̄ (m/s), wheel limit (rad/s) and control period (s); "
           "every value must be finite and > 0.")
      .def_static("gritsbot", &RobotProfile::gritsbot,
                  "The paper's GRITSbot: r_w 0.005 m, l_w 0.03 m, v̄ 0.1 m/s, 20 rad/s.")
      .def_static("gritsbot_x", &RobotProfile::gritsbot_x,
                  "The GRITSbot X: r_w 0.016 m, l_w 0.105 m, 0.2 m/s, 12.5 rad/s.")
      .def_static("gternal", &RobotProfile::gternal,
                  "The GTernal: r_w 0.016 m, l_w 0.11 m, 0.2 m/s, 12.5 rad/s.")
      .def_readonly("wheel_radius", &RobotProfile::wheel_radius, "r_w (m)")
      .def_readonly("base_length", &RobotProfile::base_length, "l_w (m)")
      .def_readonly("max_speed", &RobotProfile::max_speed, "v̄ (m/s)")
      .def_readonly("wheel_speed_limit", &RobotProfile::wheel_speed_limit,
                    "per-wheel speed limit (rad/s)")
      .def_readonly("period", &RobotProfile::period, "control period (s)")
      .def("validate", &RobotProfile::validate, "Raise ValueError naming a non-positive field.")
      .def("__repr__", &repr);

  m.def(
      "nid_point",
      [](const py::handle& poses, const py::handle& lengths) {
        const Rows x = as_rows(poses, 3, "poses");
        const PerRow l = as_positive_per_row(lengths, x.count, "l");
        py::array_t<double> out = new_rows(x.count, 2, x.single);
        double* o = out.mutable_data();
        for (py::ssize_t i = 0; i < x.count; ++i) {
          const Eigen::Vector2d p =
              nid_point(Eigen::Vector3d(x.row(i)[0], x.row(i)[1], x.row(i)[2]), l[i]);
          require_finite_result("nid_point", p,
                                [&] { return x.describe(i) + " and " + l.describe(i); });
          o[2 * i] = p(0);
          o[2 * i + 1] = p(1);
        }
        return out;
      },
      py::arg("poses"), py::arg("l"),
      "NID points x_si = x̄ + l R(θ) e1 (paper Eq. (4)) of poses (N, 3) or (3,), with l a "
      "scalar or one per pose (N,); returns (N, 2).");
  m.def(
      "rotation_l",
      [](double theta, double l) {
        return rotation("rotation_l", theta, l,
                        [](double t, double d) { return rotation_l(t, d); });
      },
      py::arg("theta"), py::arg("l"),
      "R_l(θ) = [[cos θ, -l sin θ], [sin θ, l cos θ]] (paper Eq. (6)), shape (2, 2); θ finite, "
      "l finite and > 0 (R_l is singular at l = 0).");
  m.def(
      "rotation_l_inverse",
      [](double theta, double l) {
        return rotation("rotation_l_inverse", theta, l,
                        [](double t, double d) { return rotation_l_inverse(t, d); });
      },
      py::arg("theta"), py::arg("l"), "R_l(θ)^{-1}, shape (2, 2); θ finite, l finite and > 0.");
  m.def(
      "si_to_unicycle",
      [](const py::handle& poses, const py::handle& u_si, const py::handle& l) {
        return map_pose_rows(
            "si_to_unicycle", poses, l, u_si, "u_si",
            [](const auto& x, double d, const auto& u) { return si_to_unicycle(x, u, d); });
      },
      py::arg("poses"), py::arg("u_si"), py::arg("l"),
      "Unicycle inputs [v, w] = R_l(θ)^{-1} u_si (paper Eq. (9)) for poses (N, 3), "
      "single-integrator velocities (N, 2) and l a scalar or one per pose (N,); returns (N, 2) "
      "(m/s, rad/s).");
  m.def(
      "unicycle_to_si",
      [](const py::handle& poses, const py::handle& u_x, const py::handle& l) {
        return map_pose_rows(
            "unicycle_to_si", poses, l, u_x, "u_x",
            [](const auto& x, double d, const auto& u) { return unicycle_to_si(x, u, d); });
      },
      py::arg("poses"), py::arg("u_x"), py::arg("l"),
      "NID-point velocities u_si = R_l(θ) [v, w] for poses (N, 3), inputs (N, 2) and l a "
      "scalar or one per pose (N,).");
  m.def(
      "unicycle_to_wheels",
      [](const py::handle& u_x, const RobotProfile& robot) {
        return map_rows("unicycle_to_wheels", u_x, "u_x",
                        [&](const auto& u) { return unicycle_to_wheels(u, robot); });
      },
      py::arg("u_x"), py::arg("robot"),
      "Wheel speeds [left, right] (rad/s) from [v, w] (N, 2) for a robot profile.");
  m.def(
      "wheels_to_unicycle",
      [](const py::handle& wheels, const RobotProfile& robot) {
        return map_rows("wheels_to_unicycle", wheels, "wheels",
                        [&](const auto& w) { return wheels_to_unicycle(w, robot); });
      },
      py::arg("wheels"), py::arg("robot"),
      "[v, w] (m/s, rad/s) from wheel speeds [left, right] (N, 2) (paper Eq. (10)).");
  m.def(
      "saturate_scaled",
      [](const py::handle& wheels, double limit) {
        detail::require_positive("limit", limit);
        return map_rows("saturate_scaled", wheels, "wheels",
                        [limit](const auto& w) { return saturate_scaled(w, limit); });
      },
      py::arg("wheels"), py::arg("limit"),
      "Direction-preserving saturation: scales each row's wheels by one factor so that "
      "max |ω| <= limit (keeps the curvature).");
  m.def(
      "saturate_clipped",
      [](const py::handle& wheels, double limit) {
        detail::require_positive("limit", limit);
        return map_rows("saturate_clipped", wheels, "wheels",
                        [limit](const auto& w) { return saturate_clipped(w, limit); });
      },
      py::arg("wheels"), py::arg("limit"),
      "Per-wheel clipping to [-limit, limit], as the Robotarium simulator does.");
  m.def("precision_cost", &precision_cost, py::arg("l"), "D1(l) = l (paper Eq. (20)).");
  m.def("maneuverability_cost", &maneuverability_cost, py::arg("l"), py::arg("robot"),
        "D2(l) = l_w v̄ / (r_w l) (paper Eq. (27)).");
  m.def("abstraction_cost", &abstraction_cost, py::arg("l"), py::arg("alpha"), py::arg("robot"),
        "D(l) = α D1(l) + (1 - α) D2(l) (paper Eq. (28)).");
  m.def("optimal_static_l", &optimal_static_l, py::arg("alpha"), py::arg("robot"),
        "l* = sqrt((1 - α)/α · l_w v̄ / r_w) (paper Prop. 4); 0.0778 m for the GRITSbot at "
        "α = 0.99.");
}

}  // namespace nidmpc::python
