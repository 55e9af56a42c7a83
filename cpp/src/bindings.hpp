// SPDX-License-Identifier: MIT
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Core>
#include <string>

namespace nidmpc::python {

namespace py = pybind11;

void bind_models(py::module_& m);
void bind_problems(py::module_& m);
void bind_solvers(py::module_& m);
void bind_compiled(py::module_& m);
void bind_text(py::module_& m);

using RealArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// The one entry point from Python numbers to float64: `object` (a number, a sequence or an
/// array) as a C-contiguous float64 array. Integer and float inputs are converted; complex, bool,
/// string and other non-numeric inputs throw std::invalid_argument naming `name` (NumPy would
/// drop an imaginary part or read True as 1 without a word).
RealArray as_real_array(const py::handle& object, const char* name);

/// The shape of `a` as Python prints it: "(3,)", "(2, 3)".
std::string shape_of(const py::array& a);

/// A finite real vector of any size from a number, a sequence or a 1-D array (x0, p, ...).
Eigen::VectorXd as_real_vector(const py::handle& object, const char* name);

/// A C-contiguous float64 view of `array` with `cols` columns: accepts shape (cols,) as one row
/// or (N, cols). Throws std::invalid_argument naming `name` for any other shape, a non-real
/// dtype or (when `finite`) a non-finite entry.
struct Rows {
  RealArray array;
  const char* name = "";
  py::ssize_t cols = 0;
  py::ssize_t count = 0;
  bool single = false;
  const double* row(py::ssize_t i) const { return array.data() + i * cols; }
  /// "poses[2] = [x, y, θ]" (or "poses = [...]" for a single row), for error messages.
  std::string describe(py::ssize_t i) const;
};

Rows as_rows(const py::handle& object, py::ssize_t cols, const char* name, bool finite = true);

/// A scalar or one value per row, each finite and > 0 (the NID distance l of each robot).
struct PerRow {
  RealArray array;  ///< one value per row when per_row
  const char* name = "";
  double scalar = 0.0;
  bool per_row = false;
  double operator[](py::ssize_t i) const { return per_row ? array.data()[i] : scalar; }
  /// "l = 0.1" or "l[3] = 0.1", for error messages.
  std::string describe(py::ssize_t i) const;
};

/// `object` as a scalar or an array of shape (count,) whose entries are finite and > 0; throws
/// std::invalid_argument naming `name`, its shape and the expected one.
PerRow as_positive_per_row(const py::handle& object, py::ssize_t count, const char* name);

/// Throws std::invalid_argument when a result computed from finite inputs is not finite (an
/// overflow): "<function>: <inputs> give a non-finite result ...". `inputs` is only called then.
template <class Value, class Describe>
void require_finite_result(const char* function, const Value& value, Describe inputs) {
  if (!value.allFinite()) {
    throw std::invalid_argument(std::string(function) + ": " + inputs() +
                                " give a non-finite result (overflow): expected inputs whose " +
                                "result is finite");
  }
}

/// A new float64 array of shape (count, cols), or (cols,) when single.
py::array_t<double> new_rows(py::ssize_t count, py::ssize_t cols, bool single);

}  // namespace nidmpc::python
