// SPDX-License-Identifier: MIT
#pragma once

#include <string>

namespace gritsbot_sim {

/// One pseudo-terminal in raw mode. Owns the master and one slave descriptor (held open so the
/// master never sees a hang-up when a client closes the device). Move-only.
class Pty {
 public:
  Pty() = default;
  ~Pty();
  Pty(Pty&& other) noexcept;
  Pty& operator=(Pty&& other) noexcept;
  Pty(const Pty&) = delete;
  Pty& operator=(const Pty&) = delete;

  /// Opens a new pty (posix_openpt, grantpt, unlockpt, cfmakeraw). Throws std::runtime_error.
  static Pty open_raw();

  int master() const { return master_; }
  const std::string& device() const { return device_; }
  bool is_open() const { return master_ >= 0; }
  void close();

 private:
  int master_ = -1;
  int slave_ = -1;
  std::string device_;
};

}  // namespace gritsbot_sim
