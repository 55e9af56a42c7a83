// SPDX-License-Identifier: MIT
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace nidmpc::detail {

[[noreturn]] inline void throw_invalid(const std::string& name, const std::string& value,
                                       const std::string& expected) {
  throw std::invalid_argument(name + " = " + value + ": expected " + expected);
}

inline std::string format_value(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

template <class Derived>
std::string format_vector(const Eigen::DenseBase<Derived>& v) {
  std::ostringstream s;
  s.precision(17);
  s << "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) s << (i ? ", " : "") << v(i);
  s << "]";
  return s.str();
}

inline void require_finite(const char* name, double v) {
  if (!std::isfinite(v)) throw_invalid(name, format_value(v), "a finite number");
}

inline void require_positive(const char* name, double v) {
  if (!(std::isfinite(v) && v > 0.0)) throw_invalid(name, format_value(v), "a finite number > 0");
}

inline void require_in_open_unit(const char* name, double v) {
  if (!(std::isfinite(v) && v > 0.0 && v < 1.0))
    throw_invalid(name, format_value(v), "a number in (0, 1)");
}

template <class Derived>
void require_finite(const char* name, const Eigen::DenseBase<Derived>& v) {
  if (!v.allFinite()) throw_invalid(name, format_vector(v), "finite entries");
}

template <class Derived>
void require_size(const char* name, const Eigen::DenseBase<Derived>& v, Eigen::Index n) {
  if (v.size() != n) {
    throw_invalid(std::string("size of ") + name, std::to_string(v.size()), std::to_string(n));
  }
}

}  // namespace nidmpc::detail
