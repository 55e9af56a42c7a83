// SPDX-License-Identifier: MIT
#include "emulator.hpp"

#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <limits>

#include "gritsbot_sim/json.hpp"

namespace gritsbot_sim {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kMaxPollWait = 0.05;  // real s; bounds the loop's reaction time

void append_fixed(std::string& out, double value, int decimals) {
  if (!std::isfinite(value)) value = 0.0;
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, value, std::chars_format::fixed, decimals);
  out.append(buf, r.ptr);
}

BoardConfig board_config(const Options& o) {
  BoardConfig c;
  c.variant = o.board;
  c.boot_time = o.boot_time;
  c.profile = *profile_by_name(o.profile);
  c.wheel_model = o.wheel_model;
  c.extensions = o.extensions;
  c.charging = o.charging;
  c.battery_soc = o.battery_soc;
  return c;
}

}  // namespace

Emulator::Emulator(const Options& options) : options_(options), noise_rng_(options.seed) {
  const BoardConfig config = board_config(options_);
  // Keep a little more history than the latency so pose_at never runs off the end.
  const double history = options_.tracker_latency > 0.0 ? options_.tracker_latency + 0.1 : 0.0;
  for (std::size_t i = 0; i < options_.robots; ++i) {
    Robot r{RobotSim(config, options_.poses[i], history),
            options_.faults[i],
            Pty(),
            false,
            {},
            {},
            {},
            std::mt19937_64(options_.seed * 1000003u + i + 1)};
    robots_.push_back(std::move(r));
  }
}

double Emulator::real_now() const {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

void Emulator::print_line(const std::string& line) {
  std::fwrite(line.data(), 1, line.size(), stdout);
  std::fputc('\n', stdout);
  std::fflush(stdout);
}

void Emulator::start() {
  for (Robot& r : robots_) r.pty = Pty::open_raw();
  tracker_.open(options_.tracker_port);
  std::string line = R"({"event":"ready","robots":[)";
  for (std::size_t i = 0; i < robots_.size(); ++i) {
    if (i > 0) line += ',';
    line += R"({"id":)" + std::to_string(i) + R"(,"device":)";
    append_json_string(line, robots_[i].pty.device());
    line += '}';
  }
  line += R"(],"tracker":{"host":"127.0.0.1","port":)" + std::to_string(tracker_.port()) +
          R"(},"time_scale":)";
  line += to_json(JsonValue::make_number(options_.time_scale, false));
  line += R"(,"extensions":)";
  line += options_.extensions ? "true" : "false";
  line += R"(,"profile":)";
  append_json_string(line, options_.profile);
  line += R"(,"board":)";
  append_json_string(line, variant_name(options_.board));
  line += R"(,"boot_time":)";
  line += to_json(JsonValue::make_number(options_.boot_time, false));
  line += '}';
  start_real_ = real_now();
  next_frame_t_ = 0.0;
  print_line(line);
}

void Emulator::advance_all(double t) {
  for (Robot& r : robots_) {
    r.sim.advance_to(t);
    drain_replies(r, t);
  }
}

void Emulator::drain_replies(Robot& r, double t) {
  // A GRITSbot X prints its replies only while the host asserts DTR; with DTR low it still
  // reads and serves every request (and so feeds its watchdog), silently.
  const bool mute = (r.faults.stop_answering_after && t >= *r.faults.stop_answering_after) ||
                    (r.faults.dtr_low_after && t >= *r.faults.dtr_low_after);
  std::string reply;
  while (r.sim.board().pop_reply(reply)) {
    if (mute || r.link_closed) continue;
    if (r.faults.reply_delay > 0.0) {
      if (r.delayed.size() < kMaxDelayedReplies) {
        r.delayed.emplace_back(t + r.faults.reply_delay, std::move(reply));
      }
    } else {
      emit(r, std::move(reply));
    }
  }
  while (!r.delayed.empty() && r.delayed.front().first <= t) {
    std::string delayed = std::move(r.delayed.front().second);
    r.delayed.pop_front();
    if (!mute && !r.link_closed) emit(r, std::move(delayed));
  }
}

void Emulator::emit(Robot& r, std::string reply) {
  if (r.faults.drop_rate > 0.0 || r.faults.corrupt_rate > 0.0) {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::uniform_int_distribution<int> bit(0, 7);
    std::string out;
    out.reserve(reply.size());
    for (char ch : reply) {
      if (r.faults.drop_rate > 0.0 && u(r.rng) < r.faults.drop_rate) continue;
      if (r.faults.corrupt_rate > 0.0 && u(r.rng) < r.faults.corrupt_rate) {
        ch = static_cast<char>(static_cast<unsigned char>(ch) ^ (1u << bit(r.rng)));
      }
      out.push_back(ch);
    }
    reply = std::move(out);
  }
  if (reply.empty() || !r.pty.is_open()) return;
  if (r.pending.size() + reply.size() > kMaxPendingBytes) return;  // like a full TX buffer
  const bool was_empty = r.pending.empty();
  r.pending += reply;
  if (was_empty) flush(r);  // one write per reply while the pty keeps up
}

void Emulator::flush(Robot& r) {
  while (!r.pending.empty() && r.pty.is_open()) {
    const ssize_t n = ::write(r.pty.master(), r.pending.data(), r.pending.size());
    if (n <= 0) {
      if (n < 0 && errno == EINTR) continue;
      return;  // EAGAIN: the pty is full; POLLOUT resumes
    }
    r.pending.erase(0, static_cast<std::size_t>(n));
  }
}

void Emulator::read_link(Robot& r) {
  char buf[4096];
  const ssize_t n = ::read(r.pty.master(), buf, sizeof buf);
  if (n <= 0) return;
  const double t = emulated(real_now());
  r.sim.advance_to(t);
  drain_replies(r, t);
  const bool mute = r.faults.stop_answering_after && t >= *r.faults.stop_answering_after;
  if (r.faults.ignore_motion_after && t >= *r.faults.ignore_motion_after) {
    r.sim.board().ignore_motion();
  }
  if (!mute) r.sim.board().receive(std::string_view(buf, static_cast<std::size_t>(n)));
  drain_replies(r, t);
}

void Emulator::update_links(double t, double real) {
  for (std::size_t i = 0; i < robots_.size(); ++i) {
    Robot& r = robots_[i];
    if (!r.link_closed && r.faults.close_link_after && t >= *r.faults.close_link_after) {
      r.pty.close();
      r.link_closed = true;
      r.pending.clear();
      r.delayed.clear();
      if (r.faults.reopen_after >= 0.0) r.reopen_at_real = real + r.faults.reopen_after;
    }
    if (r.link_closed && r.reopen_at_real && real >= *r.reopen_at_real) {
      r.reopen_at_real.reset();
      r.faults.close_link_after.reset();  // the link closes once
      r.pty = Pty::open_raw();
      r.link_closed = false;
      std::string line = R"({"event":"reopened","robot":)" + std::to_string(i) + R"(,"device":)";
      append_json_string(line, r.pty.device());
      line += '}';
      print_line(line);
    }
  }
}

void Emulator::publish_tracker(double t) {
  const double period = 1.0 / options_.tracker_rate;
  if (t < next_frame_t_) return;
  // One frame per call; frames the loop could not keep up with are skipped.
  next_frame_t_ = (std::floor(t / period) + 1.0) * period;
  const double sample_t = std::max(0.0, t - options_.tracker_latency);
  std::normal_distribution<double> nxy(0.0, options_.tracker_noise_xy);
  std::normal_distribution<double> nth(0.0, options_.tracker_noise_theta);
  std::string line = R"({"t":)";
  append_fixed(line, t, 6);
  line += R"(,"sample_t":)";
  append_fixed(line, sample_t, 6);
  line += R"(,"seq":)" + std::to_string(seq_++) + R"(,"poses":[)";
  for (std::size_t i = 0; i < robots_.size(); ++i) {
    Pose p = robots_[i].sim.pose_at(sample_t);
    if (options_.tracker_noise_xy > 0.0) {
      p.x += nxy(noise_rng_);
      p.y += nxy(noise_rng_);
    }
    if (options_.tracker_noise_theta > 0.0) p.theta = wrap_angle(p.theta + nth(noise_rng_));
    if (i > 0) line += ',';
    line += '[';
    append_fixed(line, p.x, 6);
    line += ',';
    append_fixed(line, p.y, 6);
    line += ',';
    append_fixed(line, p.theta, 6);
    line += ']';
  }
  line += R"(],"wheels":[)";
  for (std::size_t i = 0; i < robots_.size(); ++i) {
    const WheelPair w = robots_[i].sim.board().wheel_speeds();
    if (i > 0) line += ',';
    line += '[';
    append_fixed(line, w.left, 6);
    line += ',';
    append_fixed(line, w.right, 6);
    line += ']';
  }
  line += "]}\n";
  tracker_.broadcast(line);
}

double Emulator::next_deadline(double t) const {
  // Tracker frames wake the loop at most once per kMinFrameGap of real time; at a large time
  // scale the frames in between are skipped rather than spinning the CPU.
  constexpr double kMinFrameGap = 0.001;
  double d = std::max(next_frame_t_, t + kMinFrameGap * options_.time_scale);
  if (options_.duration) d = std::min(d, *options_.duration);
  for (const Robot& r : robots_) {
    if (!r.delayed.empty()) d = std::min(d, r.delayed.front().first);
    d = std::min(d, r.sim.board().framer().idle_deadline());
    if (!r.link_closed && r.faults.close_link_after) d = std::min(d, *r.faults.close_link_after);
  }
  return std::max(d, t);
}

int Emulator::run(int stop_fd) {
  std::vector<pollfd> fds;
  // A parent killed with SIGKILL cannot stop us; reparenting shows that it is gone. Checked every
  // pass, so within kMaxPollWait of real time.
  const pid_t parent = ::getppid();
  while (true) {
    if (options_.exit_with_parent && ::getppid() != parent) return 0;
    const double real = real_now();
    double t = emulated(real);
    if (options_.duration && t >= *options_.duration) {
      advance_all(*options_.duration);
      return 0;
    }
    advance_all(t);
    update_links(t, real);
    publish_tracker(t);

    double wait = (next_deadline(t) - t) / options_.time_scale;
    for (const Robot& r : robots_) {
      if (r.reopen_at_real) wait = std::min(wait, *r.reopen_at_real - real);
    }
    wait = std::clamp(wait, 0.0, kMaxPollWait);

    fds.clear();
    fds.push_back({stop_fd, POLLIN, 0});
    for (const Robot& r : robots_) {
      const short ev = r.pty.is_open()
                           ? static_cast<short>(POLLIN | (r.pending.empty() ? 0 : POLLOUT))
                           : static_cast<short>(0);
      fds.push_back({r.pty.is_open() ? r.pty.master() : -1, ev, 0});
    }
    const std::size_t tracker_first = fds.size();
    tracker_.add_poll_fds(fds);

    timespec ts{};
    ts.tv_sec = static_cast<time_t>(wait);
    ts.tv_nsec = static_cast<long>((wait - static_cast<double>(ts.tv_sec)) * 1e9);
    const int rc = ::ppoll(fds.data(), fds.size(), &ts, nullptr);
    if (rc < 0) {
      if (errno == EINTR) continue;  // a signal: the self-pipe is readable on the next pass
      std::perror("gritsbot-sim: ppoll");
      return 1;
    }
    if (fds[0].revents & POLLIN) return 0;
    for (std::size_t i = 0; i < robots_.size(); ++i) {
      Robot& r = robots_[i];
      const short ev = fds[1 + i].revents;
      if (!r.pty.is_open() || ev == 0) continue;
      if (ev & POLLIN) read_link(r);
      if (ev & POLLOUT) flush(r);
    }
    tracker_.handle_poll(fds, tracker_first);
  }
}

}  // namespace gritsbot_sim
