// SPDX-License-Identifier: MIT
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <string>

#include "nidmpc/errors.hpp"

namespace nidmpc::detail {

/// snprintf that may cut: texts longer than the buffer are cut, on purpose.
#if defined(__GNUC__)
__attribute__((format(printf, 3, 4)))
#endif
inline void
format_cut(char* out, std::size_t size, const char* format, ...) {
  std::va_list args;
  va_start(args, format);
  std::vsnprintf(out, size, format, args);
  va_end(args);
}

/// The text of a failed check, in a fixed buffer: reporting a bad input on the hot path allocates
/// nothing. Longer texts are cut at kCapacity - 1 characters.
struct Message {
  static constexpr std::size_t kCapacity = 256;
  char text[kCapacity] = "";

  void clear() { text[0] = '\0'; }
  void set(const char* s) { format_cut(text, kCapacity, "%s", s); }
  /// "name = value: expected expected", the form of every validation message.
  void set_invalid(const char* name, const char* value, const char* expected) {
    format_cut(text, kCapacity, "%s = %s: expected %s", name, value, expected);
  }
  const char* c_str() const { return text; }
};

/// Writes v as the shortest-safe %.17g (what std::ostream prints at precision 17).
inline void format_into(char* out, std::size_t size, double v) {
  std::snprintf(out, size, "%.17g", v);
}

/// "[a, b, ...]" at precision 17, cut to fit size.
template <class Derived>
void format_into(char* out, std::size_t size, const Eigen::DenseBase<Derived>& v) {
  std::size_t used = static_cast<std::size_t>(std::snprintf(out, size, "["));
  for (Eigen::Index i = 0; i < v.size() && used + 1 < size; ++i) {
    used += static_cast<std::size_t>(std::snprintf(out + used, size - used, "%s%.17g",
                                                   i ? ", " : "", static_cast<double>(v(i))));
  }
  if (used + 1 < size) std::snprintf(out + used, size - used, "]");
}

inline std::string format_value(double v) {
  char s[32];
  format_into(s, sizeof s, v);
  return s;
}

template <class Derived>
std::string format_vector(const Eigen::DenseBase<Derived>& v) {
  std::string s;
  s.resize(static_cast<std::size_t>(v.size()) * 26 + 3);
  format_into(s.data(), s.size(), v);
  s.resize(std::strlen(s.c_str()));
  return s;
}

/// The last validation failure of this thread under NIDMPC_NO_EXCEPTIONS (where the checks below
/// cannot throw): `failed` is set by every failed check and cleared by whoever tests it.
struct ValidationFailure {
  bool failed = false;
  Message message;
};
inline ValidationFailure& validation_failure() {
  thread_local ValidationFailure f;
  return f;
}

/// Reports an invalid value: throws std::invalid_argument("name = value: expected ..."), or
/// under NIDMPC_NO_EXCEPTIONS records it as this thread's validation failure. Returns false.
inline bool report_invalid(const char* name, const char* value, const char* expected) {
#if NIDMPC_HAS_EXCEPTIONS
  throw std::invalid_argument(std::string(name) + " = " + value + ": expected " + expected);
#else
  ValidationFailure& f = validation_failure();
  f.failed = true;
  f.message.set_invalid(name, value, expected);
  return false;
#endif
}

#if NIDMPC_HAS_EXCEPTIONS
[[noreturn]] inline void throw_invalid(const std::string& name, const std::string& value,
                                       const std::string& expected) {
  throw std::invalid_argument(name + " = " + value + ": expected " + expected);
}
#endif

inline bool invalid_int(const char* name, long long value, const char* expected) {
  char s[24];
  std::snprintf(s, sizeof s, "%lld", value);
  return report_invalid(name, s, expected);
}

inline bool invalid_value(const char* name, double v, const char* expected) {
  char s[32];
  format_into(s, sizeof s, v);
  return report_invalid(name, s, expected);
}

// The checks return true when the value is valid; on failure see report_invalid.
inline bool require_finite(const char* name, double v) {
  return std::isfinite(v) || invalid_value(name, v, "a finite number");
}

inline bool require_positive(const char* name, double v) {
  return (std::isfinite(v) && v > 0.0) || invalid_value(name, v, "a finite number > 0");
}

inline bool require_in_open_unit(const char* name, double v) {
  return (std::isfinite(v) && v > 0.0 && v < 1.0) || invalid_value(name, v, "a number in (0, 1)");
}

template <class Derived>
bool require_finite(const char* name, const Eigen::DenseBase<Derived>& v) {
  if (v.allFinite()) return true;
  char s[Message::kCapacity];
  format_into(s, sizeof s, v);
  return report_invalid(name, s, "finite entries");
}

template <class Derived>
bool require_size(const char* name, const Eigen::DenseBase<Derived>& v, Eigen::Index n) {
  if (v.size() == n) return true;
  char what[96], value[24], expected[24];
  format_cut(what, sizeof what, "size of %s", name);
  std::snprintf(value, sizeof value, "%lld", static_cast<long long>(v.size()));
  std::snprintf(expected, sizeof expected, "%lld", static_cast<long long>(n));
  return report_invalid(what, value, expected);
}

// The same checks for the hot path, in both modes: never throw, write the text into `why`.
inline bool check_finite(Message& why, const char* name, double v) {
  if (std::isfinite(v)) return true;
  char s[32];
  format_into(s, sizeof s, v);
  why.set_invalid(name, s, "a finite number");
  return false;
}

inline bool check_positive(Message& why, const char* name, double v) {
  if (std::isfinite(v) && v > 0.0) return true;
  char s[32];
  format_into(s, sizeof s, v);
  why.set_invalid(name, s, "a finite number > 0");
  return false;
}

template <class Derived>
bool check_finite(Message& why, const char* name, const Eigen::DenseBase<Derived>& v) {
  if (v.allFinite()) return true;
  char s[Message::kCapacity];
  format_into(s, sizeof s, v);
  why.set_invalid(name, s, "finite entries");
  return false;
}

template <class Derived>
bool check_size(Message& why, const char* name, const Eigen::DenseBase<Derived>& v,
                Eigen::Index n) {
  if (v.size() == n) return true;
  char what[96], value[24], expected[24];
  format_cut(what, sizeof what, "size of %s", name);
  std::snprintf(value, sizeof value, "%lld", static_cast<long long>(v.size()));
  std::snprintf(expected, sizeof expected, "%lld", static_cast<long long>(n));
  why.set_invalid(what, value, expected);
  return false;
}

/// problem.check_parameters(p) without letting an invalid p escape as an exception: its
/// std::invalid_argument (or, under NIDMPC_NO_EXCEPTIONS, the recorded failure) becomes `why`.
/// Any other exception (a Python callback's error) propagates.
template <class Problem, class Param>
bool check_parameters(Message& why, const Problem& problem, const Param& p) {
#if NIDMPC_HAS_EXCEPTIONS
  try {
    problem.check_parameters(p);
  } catch (const std::invalid_argument& e) {
    why.set(e.what());
    return false;
  }
  return true;
#else
  ValidationFailure& f = validation_failure();
  const bool earlier = f.failed;  // a construction's failure stays visible
  f.failed = false;
  problem.check_parameters(p);
  if (!f.failed) {
    f.failed = earlier;
    return true;
  }
  f.failed = earlier;
  why.set(f.message.c_str());
  return false;
#endif
}

}  // namespace nidmpc::detail

namespace nidmpc {

/// Under NIDMPC_NO_EXCEPTIONS: the text of the last validation failure of this thread (a
/// constructor or validate() given a bad value, which would have thrown std::invalid_argument),
/// or nullptr when there was none since clear_validation_error(). Always nullptr with exceptions.
inline const char* last_validation_error() {
  const detail::ValidationFailure& f = detail::validation_failure();
  return f.failed ? f.message.c_str() : nullptr;
}

inline void clear_validation_error() { detail::validation_failure().failed = false; }

}  // namespace nidmpc
