// SPDX-License-Identifier: MIT
#include "gritsbot_sim/options.hpp"

#include <charconv>
#include <cmath>
#include <string_view>
#include <utility>

#include "gritsbot_sim/profile.hpp"

namespace gritsbot_sim {

namespace {

double to_double(const std::string& flag, std::string_view text) {
  double value = 0.0;
  const char* first = text.data();
  const char* last = text.data() + text.size();
  const auto r = std::from_chars(first, last, value);
  if (text.empty() || r.ec != std::errc() || r.ptr != last || !std::isfinite(value)) {
    throw UsageError(flag + ": '" + std::string(text) + "' is not a finite number");
  }
  return value;
}

double in_range(const std::string& flag, double value, double lo, double hi) {
  if (!(value >= lo && value <= hi)) {
    throw UsageError(flag + ": " + std::to_string(value) + " is outside [" + std::to_string(lo) +
                     ", " + std::to_string(hi) + "]");
  }
  return value;
}

std::uint64_t to_uint(const std::string& flag, std::string_view text) {
  std::uint64_t value = 0;
  const auto r = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || r.ec != std::errc() || r.ptr != text.data() + text.size()) {
    throw UsageError(flag + ": '" + std::string(text) + "' is not a non-negative integer");
  }
  return value;
}

std::vector<double> to_doubles(const std::string& flag, const std::string& text,
                               std::size_t count) {
  std::vector<double> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    out.push_back(to_double(flag, std::string_view(text).substr(start, comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (out.size() != count) {
    throw UsageError(flag + ": '" + text + "' must be " + std::to_string(count) +
                     " comma-separated numbers");
  }
  return out;
}

// A fault value: "VALUE" for every robot or "ROBOT:VALUE" for one.
struct FaultValue {
  std::optional<std::size_t> robot;
  double value;
};

FaultValue to_fault(const std::string& flag, const std::string& text) {
  const std::size_t colon = text.find(':');
  if (colon == std::string::npos) return {std::nullopt, to_double(flag, text)};
  return {static_cast<std::size_t>(to_uint(flag, std::string_view(text).substr(0, colon))),
          to_double(flag, std::string_view(text).substr(colon + 1))};
}

}  // namespace

std::string usage_text() {
  return "usage: gritsbot-sim [options]\n"
         "Emulates GRITSbot X-family motor boards, one pseudo-terminal per robot\n"
         "(docs/protocol.md).\n"
         "  --board gritsbot-x|gritsbot-x3|gternal  the firmware (default gritsbot-x)\n"
         "  --extensions               serve nidmpc's wheels, encoders and nidmpc_ext\n"
         "  --no-extensions            a real board (the default)\n"
         "  --boot-time SECONDS        boot silence (default 2.56, gternal 5.12)\n"
         "  --robots N                 number of robots (1-64, default 1)\n"
         "  --time-scale K             run K times faster than real time (default 1)\n"
         "  --pose X,Y,THETA           initial pose, repeatable, one per robot in order\n"
         "  --profile gritsbot-x|gternal|gritsbot  (default: the board's)\n"
         "  --wheel-model lag|pi       (default: lag, gternal pi)\n"
         "  --seed S\n"
         "  --tracker-rate HZ          frames per emulated second (default 100)\n"
         "  --tracker-noise SXY,STHETA Gaussian noise on published poses (m, rad)\n"
         "  --tracker-latency SECONDS  published poses are this old (emulated)\n"
         "  --tracker-port P           TCP port on 127.0.0.1 (default 0: ephemeral)\n"
         "  --charging                 charge_status true, battery charging\n"
         "  --battery-soc S            initial state of charge 0..1 (default 1)\n"
         "  --duration SECONDS         exit 0 after this emulated time\n"
         "  --exit-with-parent         exit 0 once the process that started it is gone\n"
         "fault injection, VALUE for all robots or ROBOT:VALUE for one:\n"
         "  --drop-rate F  --corrupt-rate F  --reply-delay SECONDS\n"
         "  --stop-answering-after SECONDS  --close-link-after SECONDS  --reopen-after SECONDS\n"
         "  --ignore-motion-after SECONDS  --dtr-low-after SECONDS (gritsbot-x)\n";
}

Options parse_options(const std::vector<std::string>& args) {
  Options o;
  std::optional<std::string> profile;
  std::optional<WheelModel> wheel_model;
  std::optional<double> boot_time;
  std::vector<Pose> poses;
  std::vector<std::pair<std::string, FaultValue>> faults;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& flag = args[i];
    auto value = [&]() -> const std::string& {
      if (i + 1 >= args.size()) throw UsageError(flag + ": missing value");
      return args[++i];
    };
    if (flag == "--help" || flag == "-h") {
      o.help = true;
    } else if (flag == "--robots") {
      const std::uint64_t n = to_uint(flag, value());
      if (n < 1 || n > 64) throw UsageError("--robots: " + std::to_string(n) + " is not in 1..64");
      o.robots = static_cast<std::size_t>(n);
    } else if (flag == "--time-scale") {
      o.time_scale = in_range(flag, to_double(flag, value()), 0.01, 1000.0);
    } else if (flag == "--pose") {
      const std::vector<double> p = to_doubles(flag, value(), 3);
      poses.push_back(Pose{p[0], p[1], wrap_angle(p[2])});
    } else if (flag == "--profile") {
      const std::string& name = value();
      if (!profile_by_name(name)) {
        throw UsageError("--profile: '" + name + "' is not gritsbot-x, gternal or gritsbot");
      }
      profile = name;
    } else if (flag == "--board") {
      const std::string& name = value();
      const std::optional<Variant> variant = variant_by_name(name);
      if (!variant) {
        throw UsageError("--board: '" + name + "' is not gritsbot-x, gritsbot-x3 or gternal");
      }
      o.board = *variant;
    } else if (flag == "--boot-time") {
      boot_time = in_range(flag, to_double(flag, value()), 0.0, 60.0);
    } else if (flag == "--extensions") {
      o.extensions = true;
    } else if (flag == "--wheel-model") {
      const std::string& name = value();
      if (name == "lag") {
        wheel_model = WheelModel::kLag;
      } else if (name == "pi") {
        wheel_model = WheelModel::kPi;
      } else {
        throw UsageError("--wheel-model: '" + name + "' is not lag or pi");
      }
    } else if (flag == "--seed") {
      o.seed = to_uint(flag, value());
    } else if (flag == "--tracker-rate") {
      o.tracker_rate = in_range(flag, to_double(flag, value()), 0.1, 1000.0);
    } else if (flag == "--tracker-noise") {
      const std::vector<double> n = to_doubles(flag, value(), 2);
      o.tracker_noise_xy = in_range(flag, n[0], 0.0, 10.0);
      o.tracker_noise_theta = in_range(flag, n[1], 0.0, 10.0);
    } else if (flag == "--tracker-latency") {
      o.tracker_latency = in_range(flag, to_double(flag, value()), 0.0, 10.0);
    } else if (flag == "--tracker-port") {
      const std::uint64_t port = to_uint(flag, value());
      if (port > 65535) throw UsageError("--tracker-port: " + std::to_string(port) + " > 65535");
      o.tracker_port = static_cast<int>(port);
    } else if (flag == "--no-extensions") {
      o.extensions = false;
    } else if (flag == "--exit-with-parent") {
      o.exit_with_parent = true;
    } else if (flag == "--charging") {
      o.charging = true;
    } else if (flag == "--battery-soc") {
      o.battery_soc = in_range(flag, to_double(flag, value()), 0.0, 1.0);
    } else if (flag == "--duration") {
      o.duration = in_range(flag, to_double(flag, value()), 0.0, 1e9);
    } else if (flag == "--drop-rate" || flag == "--corrupt-rate" || flag == "--reply-delay" ||
               flag == "--stop-answering-after" || flag == "--close-link-after" ||
               flag == "--reopen-after" || flag == "--ignore-motion-after" ||
               flag == "--dtr-low-after") {
      faults.emplace_back(flag, to_fault(flag, value()));
    } else {
      throw UsageError("unknown argument '" + flag + "' (see --help)");
    }
  }
  o.profile = profile ? *profile : default_profile(o.board).name;
  o.wheel_model = wheel_model ? *wheel_model : default_wheel_model(o.board);
  o.boot_time = boot_time ? *boot_time : default_boot_time(o.board);
  if (poses.size() > o.robots) {
    throw UsageError("--pose given " + std::to_string(poses.size()) + " times for " +
                     std::to_string(o.robots) + " robots");
  }
  for (std::size_t r = 0; r < o.robots; ++r) {
    o.poses.push_back(r < poses.size() ? poses[r] : Pose{0.3 * static_cast<double>(r), 0.0, 0.0});
  }
  o.faults.assign(o.robots, Faults{});
  // All-robot values first, then per-robot values override them.
  for (int pass = 0; pass < 2; ++pass) {
    for (const auto& [flag, fv] : faults) {
      if (fv.robot.has_value() != (pass == 1)) continue;
      if (fv.robot && *fv.robot >= o.robots) {
        throw UsageError(flag + ": robot " + std::to_string(*fv.robot) + " does not exist");
      }
      for (std::size_t r = 0; r < o.robots; ++r) {
        if (fv.robot && *fv.robot != r) continue;
        Faults& f = o.faults[r];
        if (flag == "--drop-rate") {
          f.drop_rate = in_range(flag, fv.value, 0.0, 1.0);
        } else if (flag == "--corrupt-rate") {
          f.corrupt_rate = in_range(flag, fv.value, 0.0, 1.0);
        } else if (flag == "--reply-delay") {
          f.reply_delay = in_range(flag, fv.value, 0.0, 3600.0);
        } else if (flag == "--stop-answering-after") {
          f.stop_answering_after = in_range(flag, fv.value, 0.0, 1e9);
        } else if (flag == "--close-link-after") {
          f.close_link_after = in_range(flag, fv.value, 0.0, 1e9);
        } else if (flag == "--ignore-motion-after") {
          f.ignore_motion_after = in_range(flag, fv.value, 0.0, 1e9);
        } else if (flag == "--dtr-low-after") {
          if (o.board != Variant::kGritsbotX) {
            throw UsageError(
                "--dtr-low-after: only the GRITSbot X (USB) gates its replies on DTR; the "
                "X3 and the GTernal talk over a UART");
          }
          f.dtr_low_after = in_range(flag, fv.value, 0.0, 1e9);
        } else {
          f.reopen_after = in_range(flag, fv.value, -1.0, 3600.0);
        }
      }
    }
  }
  return o;
}

}  // namespace gritsbot_sim
