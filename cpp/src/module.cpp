// SPDX-License-Identifier: MIT
#include <pybind11/pybind11.h>

#include <cmath>
#include <stdexcept>

#include "bindings.hpp"
#include "nidmpc/detail/validate.hpp"
#include "nidmpc/errors.hpp"
#include "nidmpc/tracking_floor.hpp"

namespace nidmpc::python {

RealArray as_real_array(const py::handle& object, const char* name) {
  py::array raw;
  try {
    raw = py::array::ensure(object);  // NumPy's own dtype for the input, nothing converted yet
  } catch (const py::error_already_set&) {
    raw = {};
  }
  if (!raw) {
    PyErr_Clear();
    throw std::invalid_argument(std::string(name) + ": expected real numbers, got " +
                                std::string(py::str(py::type::handle_of(object).attr("__name__"))));
  }
  const char kind = raw.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u') {
    const char* what = kind == 'c'                  ? "complex"
                       : kind == 'b'                ? "bool"
                       : kind == 'U' || kind == 'S' ? "string"
                                                    : "non-numeric";
    throw std::invalid_argument(std::string(name) + ": expected real numbers, got " + what +
                                " values (dtype " + std::string(py::str(raw.dtype())) + ")");
  }
  RealArray a = RealArray::ensure(raw);
  if (!a) {
    PyErr_Clear();
    throw std::invalid_argument(std::string(name) + ": expected real numbers");
  }
  return a;
}

std::string shape_of(const py::array& a) {
  std::string shape = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(a.shape(i));
  return shape + (a.ndim() == 1 ? ",)" : ")");
}

namespace {

void require_finite_entries(const RealArray& a, const char* name) {
  const double* d = a.data();
  for (py::ssize_t i = 0; i < a.size(); ++i) {
    if (!std::isfinite(d[i])) {
      throw std::invalid_argument(std::string(name) + " has a non-finite entry " +
                                  detail::format_value(d[i]) + " at flat index " +
                                  std::to_string(i) + ": expected finite numbers");
    }
  }
}

}  // namespace

Eigen::VectorXd as_real_vector(const py::handle& object, const char* name) {
  const RealArray a = as_real_array(object, name);
  if (a.ndim() > 1) {
    throw std::invalid_argument(std::string("shape of ") + name + " = " + shape_of(a) +
                                ": expected a number or a 1-D array");
  }
  Eigen::VectorXd v(a.size());
  std::copy(a.data(), a.data() + a.size(), v.data());
  detail::require_finite(name, v);
  return v;
}

Rows as_rows(const py::handle& object, py::ssize_t cols, const char* name, bool finite) {
  Rows rows;
  rows.cols = cols;
  rows.name = name;
  rows.array = as_real_array(object, name);
  const auto& a = rows.array;
  if (a.ndim() == 1 && a.shape(0) == cols) {
    rows.count = 1;
    rows.single = true;
  } else if (a.ndim() == 2 && a.shape(1) == cols) {
    rows.count = a.shape(0);
  } else {
    throw std::invalid_argument(std::string("shape of ") + name + " = " + shape_of(a) +
                                ": expected (" + std::to_string(cols) + ",) or (N, " +
                                std::to_string(cols) + ")");
  }
  if (finite) require_finite_entries(a, name);
  return rows;
}

std::string Rows::describe(py::ssize_t i) const {
  return std::string(name) + (single ? "" : "[" + std::to_string(i) + "]") + " = " +
         detail::format_vector(Eigen::Map<const Eigen::VectorXd>(row(i), cols));
}

PerRow as_positive_per_row(const py::handle& object, py::ssize_t count, const char* name) {
  PerRow values;
  values.name = name;
  const RealArray a = as_real_array(object, name);
  if (a.ndim() == 0) {
    values.scalar = *a.data();
    detail::require_positive(name, values.scalar);
    return values;
  }
  if (a.ndim() != 1 || a.shape(0) != count) {
    throw std::invalid_argument(std::string("shape of ") + name + " = " + shape_of(a) +
                                ": expected a scalar or (" + std::to_string(count) +
                                ",), one per pose");
  }
  for (py::ssize_t i = 0; i < count; ++i) {
    const double v = a.data()[i];
    if (!(std::isfinite(v) && v > 0.0)) {
      detail::throw_invalid(std::string(name) + "[" + std::to_string(i) + "]",
                            detail::format_value(v), "a finite number > 0");
    }
  }
  values.array = a;
  values.per_row = true;
  return values;
}

std::string PerRow::describe(py::ssize_t i) const {
  if (!per_row) return std::string(name) + " = " + detail::format_value(scalar);
  return std::string(name) + "[" + std::to_string(i) + "] = " + detail::format_value((*this)[i]);
}

py::array_t<double> new_rows(py::ssize_t count, py::ssize_t cols, bool single) {
  if (single) return py::array_t<double>(cols);
  return py::array_t<double>({count, cols});
}

}  // namespace nidmpc::python

PYBIND11_MODULE(_core, m) {
  namespace py = pybind11;
  m.doc() = "nidmpc._core: compiled core of nidmpc (PMPC for the near-identity diffeomorphism)";
  m.attr("__version__") = NIDMPC_VERSION_INFO;
  // Whether the floor backend's SIMD lanes equal its scalar sweep to the bit in this build.
  m.attr("FLOOR_LANES_EXACT") = py::bool_(NIDMPC_FLOOR_LANES_EXACT != 0);
  auto& error =
      py::register_exception<nidmpc::IntegrationError>(m, "IntegrationError", PyExc_RuntimeError);
  error.attr("__doc__") =
      "An integration failed: CVODES returned an error flag (named in the message), or a sweep "
      "produced a non-finite value.";
  nidmpc::python::bind_models(m);
  nidmpc::python::bind_problems(m);
  nidmpc::python::bind_compiled(m);
  nidmpc::python::bind_solvers(m);
  nidmpc::python::bind_text(m);
}
