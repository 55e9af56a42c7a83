// SPDX-License-Identifier: MIT
#include <pybind11/pybind11.h>

#include <cmath>
#include <stdexcept>

#include "bindings.hpp"
#include "nidmpc/errors.hpp"

namespace nidmpc::python {

Rows as_rows(const py::handle& object, py::ssize_t cols, const char* name) {
  Rows rows;
  rows.cols = cols;
  try {
    rows.array = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(object);
  } catch (const py::error_already_set&) {
    rows.array = {};
  }
  if (!rows.array) {
    throw std::invalid_argument(std::string(name) + ": expected an array of numbers");
  }
  const auto& a = rows.array;
  if (a.ndim() == 1 && a.shape(0) == cols) {
    rows.count = 1;
    rows.single = true;
  } else if (a.ndim() == 2 && a.shape(1) == cols) {
    rows.count = a.shape(0);
  } else {
    std::string shape = "(";
    for (py::ssize_t i = 0; i < a.ndim(); ++i)
      shape += (i ? ", " : "") + std::to_string(a.shape(i));
    shape += a.ndim() == 1 ? ",)" : ")";
    throw std::invalid_argument(std::string("shape of ") + name + " = " + shape + ": expected (" +
                                std::to_string(cols) + ",) or (N, " + std::to_string(cols) + ")");
  }
  const double* d = a.data();
  for (py::ssize_t i = 0; i < rows.count * cols; ++i) {
    if (!std::isfinite(d[i])) {
      throw std::invalid_argument(std::string(name) + " has a non-finite entry " +
                                  std::to_string(d[i]) + " at flat index " + std::to_string(i) +
                                  ": expected finite numbers");
    }
  }
  return rows;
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
  auto& error =
      py::register_exception<nidmpc::IntegrationError>(m, "IntegrationError", PyExc_RuntimeError);
  error.attr("__doc__") =
      "An integration failed: CVODES returned an error flag (named in the message), or a sweep "
      "produced a non-finite value.";
  nidmpc::python::bind_models(m);
  nidmpc::python::bind_problems(m);
  nidmpc::python::bind_compiled(m);
  nidmpc::python::bind_solvers(m);
}
