// SPDX-License-Identifier: MIT
// Text of numbers for the loop's log, as Python's repr writes them, without a Python call per
// number.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "bindings.hpp"

namespace nidmpc::python {

namespace {

/// Appends Python's `repr(value)` (float.__repr__) to `out`: the shortest digits that read back
/// to the same double, in fixed notation for decimal exponents -4 to 15 (with ".0" when there
/// is no fraction), else `d.ddde±XX`; `nan`, `inf`, `-inf`.
void append_repr(std::string& out, double value) {
  if (std::isnan(value)) {
    out += "nan";
    return;
  }
  if (std::isinf(value)) {
    out += value < 0.0 ? "-inf" : "inf";
    return;
  }
  char text[32];
  const auto written =
      std::to_chars(text, text + sizeof text, value, std::chars_format::scientific);
  const char* at = text;
  const char* const end = written.ptr;
  if (*at == '-') {
    out += '-';
    ++at;
  }
  char digits[24];
  int count = 0;
  for (; at < end && *at != 'e'; ++at) {
    if (*at != '.') digits[count++] = *at;
  }
  ++at;  // 'e'
  const bool below = *at == '-';
  ++at;  // the exponent's sign
  int exponent = 0;
  for (; at < end; ++at) exponent = 10 * exponent + (*at - '0');
  if (below) exponent = -exponent;
  const int point = exponent + 1;  // digits before the decimal point
  if (point <= -4 || point > 16) {
    out += digits[0];
    if (count > 1) {
      out += '.';
      out.append(digits + 1, static_cast<std::size_t>(count - 1));
    }
    out += below ? "e-" : "e+";
    const int magnitude = std::abs(exponent);
    if (magnitude < 10) out += '0';
    out += std::to_string(magnitude);
  } else if (point <= 0) {
    out += "0.";
    out.append(static_cast<std::size_t>(-point), '0');
    out.append(digits, static_cast<std::size_t>(count));
  } else if (point >= count) {
    out.append(digits, static_cast<std::size_t>(count));
    out.append(static_cast<std::size_t>(point - count), '0');
    out += ".0";
  } else {
    out.append(digits, static_cast<std::size_t>(point));
    out += '.';
    out.append(digits + point, static_cast<std::size_t>(count - point));
  }
}

}  // namespace

void bind_text(py::module_& m) {
  m.def(
      "float_rows_text",
      [](const py::handle& values) {
        const RealArray a = as_real_array(values, "values");
        if (a.ndim() != 2) {
          throw std::invalid_argument("values: expected a 2-D array (rows, columns), got shape " +
                                      shape_of(a));
        }
        const auto view = a.unchecked<2>();
        py::list rows(view.shape(0));
        std::string line;
        for (py::ssize_t i = 0; i < view.shape(0); ++i) {
          line.clear();
          for (py::ssize_t j = 0; j < view.shape(1); ++j) {
            if (j) line += ',';
            append_repr(line, view(i, j));
          }
          rows[static_cast<std::size_t>(i)] = py::str(line);
        }
        return rows;
      },
      py::arg("values"),
      "Each row of the 2-D array `values` as text: its numbers as Python's repr writes them, "
      "joined by commas (the loop's log line without a Python call per number).");
}

}  // namespace nidmpc::python
