// SPDX-License-Identifier: MIT
#include "pty.hpp"

#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <utility>

namespace gritsbot_sim {

namespace {

[[noreturn]] void fail(const char* what) {
  throw std::runtime_error(std::string(what) + ": " + std::strerror(errno));
}

}  // namespace

Pty::~Pty() { close(); }

Pty::Pty(Pty&& other) noexcept
    : master_(std::exchange(other.master_, -1)),
      slave_(std::exchange(other.slave_, -1)),
      device_(std::move(other.device_)) {}

Pty& Pty::operator=(Pty&& other) noexcept {
  if (this != &other) {
    close();
    master_ = std::exchange(other.master_, -1);
    slave_ = std::exchange(other.slave_, -1);
    device_ = std::move(other.device_);
  }
  return *this;
}

void Pty::close() {
  if (slave_ >= 0) ::close(slave_);
  if (master_ >= 0) ::close(master_);
  slave_ = -1;
  master_ = -1;
}

Pty Pty::open_raw() {
  Pty pty;
  pty.master_ = posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (pty.master_ < 0) fail("posix_openpt");
  if (grantpt(pty.master_) != 0) fail("grantpt");
  if (unlockpt(pty.master_) != 0) fail("unlockpt");
  char name[256];
  if (ptsname_r(pty.master_, name, sizeof name) != 0) fail("ptsname_r");
  pty.device_ = name;
  pty.slave_ = ::open(name, O_RDWR | O_NOCTTY | O_CLOEXEC | O_NONBLOCK);
  if (pty.slave_ < 0) fail("open pty slave");
  termios tio{};
  if (tcgetattr(pty.slave_, &tio) != 0) fail("tcgetattr");
  cfmakeraw(&tio);
  cfsetispeed(&tio, B500000);
  cfsetospeed(&tio, B500000);
  if (tcsetattr(pty.slave_, TCSANOW, &tio) != 0) fail("tcsetattr");
  const int flags = fcntl(pty.master_, F_GETFL);
  if (flags < 0 || fcntl(pty.master_, F_SETFL, flags | O_NONBLOCK) != 0) fail("fcntl O_NONBLOCK");
  return pty;
}

}  // namespace gritsbot_sim
