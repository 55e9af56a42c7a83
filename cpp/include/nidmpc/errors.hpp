// SPDX-License-Identifier: MIT
// IntegrationError, the exception of a failed integration (nidmpc.IntegrationError in Python).
#pragma once

#include <stdexcept>
#include <string>

namespace nidmpc {

/// An integration failed: CVODES returned an error flag, or a sweep produced a non-finite value.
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
