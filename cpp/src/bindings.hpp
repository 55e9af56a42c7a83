// SPDX-License-Identifier: MIT
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string>

namespace nidmpc::python {

namespace py = pybind11;

void bind_models(py::module_& m);
void bind_problems(py::module_& m);
void bind_solvers(py::module_& m);
void bind_compiled(py::module_& m);

/// A C-contiguous float64 view of `array` with `cols` columns: accepts shape (cols,) as one row
/// or (N, cols). Throws std::invalid_argument naming `name` for any other shape or a non-finite
/// entry.
struct Rows {
  py::array_t<double, py::array::c_style | py::array::forcecast> array;
  py::ssize_t count = 0;
  bool single = false;
  const double* row(py::ssize_t i) const { return array.data() + i * cols; }
  py::ssize_t cols = 0;
};

Rows as_rows(const py::handle& object, py::ssize_t cols, const char* name);

/// A new float64 array of shape (count, cols), or (cols,) when single.
py::array_t<double> new_rows(py::ssize_t count, py::ssize_t cols, bool single);

}  // namespace nidmpc::python
