// SPDX-License-Identifier: MIT
// The real gritsbot-sim process on real ptys. Every wait has a deadline; the child is killed and
// reaped whatever happens.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "gritsbot_sim/json.hpp"

namespace gritsbot_sim {
namespace {

using Clock = std::chrono::steady_clock;

class Process {
 public:
  explicit Process(const std::vector<std::string>& args) {
    int out[2];
    if (::pipe2(out, O_CLOEXEC) != 0) return;
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(out[1], STDOUT_FILENO);
      std::vector<char*> argv;
      std::string exe = GRITSBOT_SIM_EXE;
      argv.push_back(exe.data());
      std::vector<std::string> copy = args;
      for (std::string& a : copy) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(exe.c_str(), argv.data());
      ::_exit(127);
    }
    ::close(out[1]);
    stdout_ = out[0];
  }
  ~Process() {
    if (pid_ > 0 && !exit_code_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    if (stdout_ >= 0) ::close(stdout_);
  }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  /// One line of stdout, or nullopt after timeout seconds.
  std::optional<std::string> read_line(double timeout) {
    const auto deadline = Clock::now() + std::chrono::duration<double>(timeout);
    while (true) {
      const std::size_t nl = buffer_.find('\n');
      if (nl != std::string::npos) {
        std::string line = buffer_.substr(0, nl);
        buffer_.erase(0, nl + 1);
        return line;
      }
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
      if (left.count() <= 0) return std::nullopt;
      pollfd p{stdout_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) continue;
      char buf[4096];
      const ssize_t n = ::read(stdout_, buf, sizeof buf);
      if (n <= 0) return std::nullopt;
      buffer_.append(buf, static_cast<std::size_t>(n));
    }
  }

  /// The exit code once the process ends within timeout seconds (-1 if killed by a signal).
  std::optional<int> wait(double timeout) {
    const auto deadline = Clock::now() + std::chrono::duration<double>(timeout);
    while (Clock::now() < deadline) {
      int status = 0;
      const pid_t r = ::waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
        return exit_code_;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return std::nullopt;
  }

  void signal(int sig) { ::kill(pid_, sig); }
  bool started() const { return pid_ > 0; }

 private:
  pid_t pid_ = -1;
  int stdout_ = -1;
  std::string buffer_;
  std::optional<int> exit_code_;
};

/// Reads from fd until one brace-balanced object has arrived or timeout seconds pass.
std::optional<std::string> read_frame(int fd, double timeout) {
  const auto deadline = Clock::now() + std::chrono::duration<double>(timeout);
  std::string frame;
  int depth = 0;
  bool in_string = false;
  bool escape = false;
  while (Clock::now() < deadline) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 20) <= 0) continue;
    char c = 0;
    if (::read(fd, &c, 1) != 1) continue;
    if (depth == 0 && c != '{') continue;
    frame.push_back(c);
    if (in_string) {
      if (escape) {
        escape = false;
      } else if (c == '\\') {
        escape = true;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '{') {
      ++depth;
    } else if (c == '}' && --depth == 0) {
      return frame;
    }
  }
  return std::nullopt;
}

struct Ready {
  JsonValue json;
  std::string device;
  int tracker_port = 0;
};

std::optional<Ready> read_ready(Process& p) {
  const std::optional<std::string> line = p.read_line(10.0);
  if (!line) return std::nullopt;
  std::optional<JsonValue> json = parse_json(*line);
  if (!json || !json->find("event") || json->find("event")->as_string() != "ready") {
    return std::nullopt;
  }
  Ready r;
  r.device = json->find("robots")->as_array().at(0).find("device")->as_string();
  r.tracker_port = static_cast<int>(json->find("tracker")->find("port")->as_number());
  r.json = std::move(*json);
  return r;
}

class Fd {
 public:
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }

 private:
  int fd_;
};

TEST(Executable, AnswersARequestOnItsPtyAndExitsZeroOnSigterm) {
  Process sim({"--robots", "2", "--boot-time", "0"});
  ASSERT_TRUE(sim.started());
  const std::optional<Ready> ready = read_ready(sim);
  ASSERT_TRUE(ready.has_value()) << "no ready line within 10 s";
  EXPECT_EQ(ready->json.find("robots")->as_array().size(), 2u);
  EXPECT_EQ(ready->json.find("profile")->as_string(), "gritsbot-x");
  EXPECT_FALSE(ready->json.find("extensions")->as_bool());
  EXPECT_EQ(ready->json.find("board")->as_string(), "gritsbot-x");
  EXPECT_EQ(ready->json.find("boot_time")->as_number(), 0.0);
  EXPECT_EQ(ready->json.find("tracker")->find("host")->as_string(), "127.0.0.1");

  Fd pty(::open(ready->device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK));
  ASSERT_GE(pty.get(), 0) << ready->device;
  const std::string request =
      R"({"request":["read","read","write"],"iface":["batt_volt","charge_status","motor"],)"
      R"("body":[{},{},{"v":0.1,"w":0.0}]})";
  ASSERT_EQ(::write(pty.get(), request.data(), request.size()),
            static_cast<ssize_t>(request.size()));
  const std::optional<std::string> reply = read_frame(pty.get(), 5.0);
  ASSERT_TRUE(reply.has_value()) << "no reply within 5 s";
  const std::optional<JsonValue> parsed = parse_json(*reply);
  ASSERT_TRUE(parsed.has_value()) << *reply;
  EXPECT_EQ(parsed->find("status")->as_array().size(), 3u) << *reply;
  EXPECT_NEAR(parsed->find("body")->as_array()[0].find("batt_volt")->as_number(), 4.18, 0.05);

  sim.signal(SIGTERM);
  EXPECT_EQ(sim.wait(5.0), std::optional<int>(0));
}

TEST(Executable, TrackerFeedShowsTheRobotMovingThenStoppedByTheWatchdog) {
  Process sim({"--time-scale", "5", "--pose", "0.5,0.25,0", "--boot-time", "0"});
  ASSERT_TRUE(sim.started());
  const std::optional<Ready> ready = read_ready(sim);
  ASSERT_TRUE(ready.has_value());
  Fd pty(::open(ready->device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK));
  ASSERT_GE(pty.get(), 0);
  Fd sock(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(ready->tracker_port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::connect(sock.get(), reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);

  const std::string request =
      R"({"request":["write"],"iface":["motor"],"body":[{"v":0.1,"w":0.0}]})";
  ASSERT_EQ(::write(pty.get(), request.data(), request.size()),
            static_cast<ssize_t>(request.size()));
  ASSERT_TRUE(read_frame(pty.get(), 5.0).has_value());

  // Read frames for 1.5 s of emulated time (0.3 s real): the robot moves, then stops.
  std::string buffer;
  double max_speed = 0.0;
  std::optional<JsonValue> last;
  const auto deadline = Clock::now() + std::chrono::seconds(5);
  while (Clock::now() < deadline) {
    pollfd p{sock.get(), POLLIN, 0};
    if (::poll(&p, 1, 50) <= 0) continue;
    char buf[8192];
    const ssize_t n = ::recv(sock.get(), buf, sizeof buf, 0);
    ASSERT_GT(n, 0);
    buffer.append(buf, static_cast<std::size_t>(n));
    std::size_t nl;
    while ((nl = buffer.find('\n')) != std::string::npos) {
      last = parse_json(buffer.substr(0, nl));
      buffer.erase(0, nl + 1);
      ASSERT_TRUE(last.has_value());
      max_speed =
          std::max(max_speed, last->find("wheels")->as_array()[0].as_array()[0].as_number());
    }
    if (last && last->find("t")->as_number() > 1.5) break;
  }
  ASSERT_TRUE(last.has_value()) << "no tracker frames";
  EXPECT_GT(max_speed, 5.0) << "motor v=0.1 drives each wheel at 6.25 rad/s";
  const auto& pose = last->find("poses")->as_array()[0].as_array();
  // One write: 0.5 s of emulated time at 0.1 m/s less the lag and ramp (~57 ms), whatever the
  // host's scheduling, because the watchdog counts emulated time from the write.
  EXPECT_NEAR(pose[0].as_number(), 0.5 + 0.1 * (0.5 - 0.057), 0.003);
  EXPECT_NEAR(pose[1].as_number(), 0.25, 1e-6);
  EXPECT_EQ(last->find("wheels")->as_array()[0].as_array()[0].as_number(), 0.0);

  sim.signal(SIGINT);
  EXPECT_EQ(sim.wait(5.0), std::optional<int>(0));
}

TEST(Executable, DurationEndsTheRunWithExitZero) {
  Process sim({"--duration", "0.2", "--time-scale", "10"});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(read_ready(sim).has_value());
  EXPECT_EQ(sim.wait(5.0), std::optional<int>(0));
}

TEST(Executable, BadCommandLineExitsTwo) {
  Process sim({"--robots", "zero"});
  ASSERT_TRUE(sim.started());
  EXPECT_EQ(sim.wait(5.0), std::optional<int>(2));
}

TEST(Executable, ClosedLinkIsReopenedOnANewPty) {
  Process sim({"--close-link-after", "0.2", "--reopen-after", "0.1", "--time-scale", "2",
               "--boot-time", "0"});
  ASSERT_TRUE(sim.started());
  const std::optional<Ready> ready = read_ready(sim);
  ASSERT_TRUE(ready.has_value());
  const std::optional<std::string> line = sim.read_line(5.0);
  ASSERT_TRUE(line.has_value()) << "no reopened event";
  const std::optional<JsonValue> event = parse_json(*line);
  ASSERT_TRUE(event.has_value()) << *line;
  EXPECT_EQ(event->find("event")->as_string(), "reopened");
  const std::string device = event->find("device")->as_string();
  Fd pty(::open(device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK));
  ASSERT_GE(pty.get(), 0) << device;
  const std::string request = R"({"request":["read"],"iface":["encoders"],"body":[{}]})";
  ASSERT_EQ(::write(pty.get(), request.data(), request.size()),
            static_cast<ssize_t>(request.size()));
  EXPECT_TRUE(read_frame(pty.get(), 5.0).has_value());
  sim.signal(SIGTERM);
  EXPECT_EQ(sim.wait(5.0), std::optional<int>(0));
}

TEST(Executable, StopsAnsweringAfterTheGivenTime) {
  Process sim({"--stop-answering-after", "0.0", "--boot-time", "0"});
  ASSERT_TRUE(sim.started());
  const std::optional<Ready> ready = read_ready(sim);
  ASSERT_TRUE(ready.has_value());
  Fd pty(::open(ready->device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK));
  ASSERT_GE(pty.get(), 0);
  const std::string request = R"({"request":["read"],"iface":["batt_volt"],"body":[{}]})";
  ASSERT_EQ(::write(pty.get(), request.data(), request.size()),
            static_cast<ssize_t>(request.size()));
  EXPECT_FALSE(read_frame(pty.get(), 0.5).has_value());
  sim.signal(SIGTERM);
  EXPECT_EQ(sim.wait(5.0), std::optional<int>(0));
}

}  // namespace
}  // namespace gritsbot_sim
