// SPDX-License-Identifier: MIT
// gritsbot-sim: GRITSbot X motor boards on pseudo-terminals (docs/protocol.md §10).
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "emulator.hpp"
#include "gritsbot_sim/options.hpp"

namespace {

int g_signal_pipe[2] = {-1, -1};

extern "C" void on_signal(int) {
  const int saved = errno;
  const char byte = 1;
  [[maybe_unused]] const ssize_t n = ::write(g_signal_pipe[1], &byte, 1);
  errno = saved;
}

bool install_signal_handlers() {
  if (::pipe2(g_signal_pipe, O_CLOEXEC | O_NONBLOCK) != 0) return false;
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  if (sigaction(SIGINT, &sa, nullptr) != 0 || sigaction(SIGTERM, &sa, nullptr) != 0) return false;
  struct sigaction ignore {};
  ignore.sa_handler = SIG_IGN;
  sigemptyset(&ignore.sa_mask);
  return sigaction(SIGPIPE, &ignore, nullptr) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  gritsbot_sim::Options options;
  try {
    options = gritsbot_sim::parse_options(std::vector<std::string>(argv + 1, argv + argc));
  } catch (const gritsbot_sim::UsageError& e) {
    std::fprintf(stderr, "gritsbot-sim: %s\n", e.what());
    return 2;
  }
  if (options.help) {
    std::fputs(gritsbot_sim::usage_text().c_str(), stdout);
    return 0;
  }
  if (!install_signal_handlers()) {
    std::perror("gritsbot-sim: signal handlers");
    return 1;
  }
  try {
    gritsbot_sim::Emulator emulator(options);
    emulator.start();
    return emulator.run(g_signal_pipe[0]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gritsbot-sim: %s\n", e.what());
    return 1;
  }
}
