// SPDX-License-Identifier: MIT
// IntegrationError, the exception of a failed integration (nidmpc.IntegrationError in Python).
#pragma once

#include <stdexcept>
#include <string>

/// NIDMPC_NO_EXCEPTIONS: nidmpc throws nothing; constructors and validations that would throw
/// std::invalid_argument record the failure instead (see nidmpc::last_validation_error()), and
/// solve(), step() and the sweeps' try_evaluate() report statuses, as they do in both modes.
/// On by itself where the compiler has exceptions switched off (-fno-exceptions); define it
/// to 1 to ask for it anyway.
#if !defined(NIDMPC_NO_EXCEPTIONS)
#if defined(__cpp_exceptions) || defined(__EXCEPTIONS) || defined(_CPPUNWIND)
#define NIDMPC_NO_EXCEPTIONS 0
#else
#define NIDMPC_NO_EXCEPTIONS 1
#endif
#endif
#if NIDMPC_NO_EXCEPTIONS
#define NIDMPC_HAS_EXCEPTIONS 0
#else
#define NIDMPC_HAS_EXCEPTIONS 1
#endif

namespace nidmpc {

/// An integration failed: CVODES returned an error flag, or a sweep produced a non-finite value.
/// Thrown by the sweeps' evaluate() and evaluate_cost() (try_evaluate() reports it as a status).
/// Python sees it as nidmpc.IntegrationError (a RuntimeError).
class IntegrationError : public std::runtime_error {
 public:
  /// Flag stored when the failure is a non-finite value rather than a CVODES return flag.
  static constexpr int kNonFiniteFlag = -1000;

  IntegrationError(const std::string& what, int flag) : std::runtime_error(what), flag_(flag) {}

  /// The CVODES return flag (negative), or kNonFiniteFlag.
  int flag() const noexcept { return flag_; }

 private:
  int flag_;
};

}  // namespace nidmpc
