// SPDX-License-Identifier: MIT
#include "gritsbot_sim/board.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>

#include "gritsbot_sim/json.hpp"

namespace gritsbot_sim {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr std::string_view kEmptyReply = R"({"status":[],"body":[]})";
constexpr std::size_t kMaxOutbox = 256;  // replies; the host drains it after every receive

void append_fixed(std::string& out, double value, int decimals) {
  if (!std::isfinite(value)) value = 0.0;
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, value, std::chars_format::fixed, decimals);
  if (r.ec != std::errc()) {
    out += "0.0";
    return;
  }
  out.append(buf, r.ptr);
}

void append_int(std::string& out, std::int64_t value) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, value);
  out.append(buf, r.ptr);
}

bool finite_number(const JsonValue* v, double& out) {
  if (v == nullptr || !v->is_number() || !std::isfinite(v->as_number())) return false;
  out = v->as_number();
  return true;
}

bool parse_rgb(const JsonValue& body, Rgb& out) {
  const JsonValue* rgb = body.find("rgb");
  if (rgb == nullptr || !rgb->is_array() || rgb->as_array().size() != 3) return false;
  int c[3];
  for (std::size_t i = 0; i < 3; ++i) {
    const JsonValue& e = rgb->as_array()[i];
    if (!e.is_number()) return false;
    const double d = e.as_number();
    if (!(d >= 0.0 && d <= 255.0) || std::floor(d) != d) return false;
    c[i] = static_cast<int>(d);
  }
  out = Rgb{c[0], c[1], c[2]};
  return true;
}

const JsonValue::Array& array_or_empty(const JsonValue& root, std::string_view key) {
  static const JsonValue::Array kEmpty;
  const JsonValue* v = root.find(key);
  return (v != nullptr && v->is_array()) ? v->as_array() : kEmpty;
}

}  // namespace

Board::Board(const BoardConfig& config)
    : config_(config), battery_(config.battery, config.battery_soc) {
  WheelParams params;
  params.limit = config_.profile.wheel_limit;
  left_ = WheelController(config_.wheel_model, params);
  right_ = WheelController(config_.wheel_model, params);
}

std::array<std::int64_t, 2> Board::encoder_counts() const {
  const double per_rad = config_.profile.counts_per_rev / (2.0 * kPi);
  return {static_cast<std::int64_t>(std::llround(angles_.left * per_rad)),
          static_cast<std::int64_t>(std::llround(angles_.right * per_rad))};
}

BatteryReading Board::battery_reading() const {
  return battery_.read(left_.speed(), right_.speed());
}

bool Board::pop_reply(std::string& reply) {
  if (outbox_.empty()) return false;
  reply = std::move(outbox_.front());
  outbox_.pop_front();
  return true;
}

double Board::next_event_time() const {
  double t = static_cast<double>(ticks_ + 1) * kTick;
  if (!braked_ && last_write_) t = std::min(t, *last_write_ + kWatchdogTimeout);
  return std::min(t, framer_.idle_deadline());
}

void Board::integrate(double dt) {
  if (!(dt > 0.0)) return;
  angles_.left += left_.speed() * dt;
  angles_.right += right_.speed() * dt;
  battery_.drain(left_.speed(), right_.speed(), dt, config_.charging);
}

void Board::brake() {
  braked_ = true;
  set_points_ = WheelPair{};
  left_.brake();
  right_.brake();
}

void Board::advance_to(double t) {
  if (!std::isfinite(t) || !(t > now_)) return;
  while (true) {
    const double te = next_event_time();
    if (te > t) break;
    integrate(te - now_);
    now_ = te;
    if (!braked_ && last_write_ && now_ >= *last_write_ + kWatchdogTimeout) brake();
    framer_.poll(now_, frames_);
    process_frames();
    if (now_ >= static_cast<double>(ticks_ + 1) * kTick) {
      ++ticks_;
      left_.step(set_points_.left);
      right_.step(set_points_.right);
    }
  }
  integrate(t - now_);
  now_ = t;
}

void Board::receive(std::string_view bytes) {
  framer_.feed(bytes, now_, frames_);
  process_frames();
}

void Board::process_frames() {
  for (const Framer::Frame& frame : frames_) {
    std::string reply = frame.kind == Framer::FrameKind::kMessage ? handle_message(frame.text)
                                                                  : std::string(kEmptyReply);
    if (outbox_.size() >= kMaxOutbox) outbox_.pop_front();  // nobody is draining: keep newest
    outbox_.push_back(std::move(reply));
  }
  frames_.clear();
}

std::optional<std::string> Board::read_iface(const std::string& iface) const {
  std::string out = "{";
  append_json_string(out, iface);
  out += ':';
  const BatteryReading b = battery_reading();
  if (iface == "batt_volt") {
    append_fixed(out, b.volts, 3);
  } else if (iface == "charge_status") {
    out += config_.charging ? "true" : "false";
  } else if (iface == "bus_volt") {
    append_fixed(out, b.volts * 1000.0, 1);
  } else if (iface == "bus_current") {
    append_fixed(out, b.current_ma, 1);
  } else if (iface == "power") {
    append_fixed(out, b.power_mw, 1);
  } else if (iface == "encoders" && config_.extensions) {
    const auto counts = encoder_counts();
    out += '[';
    append_int(out, counts[0]);
    out += ',';
    append_int(out, counts[1]);
    out += ']';
  } else {
    return std::nullopt;
  }
  out += '}';
  return out;
}

bool Board::write_iface(const std::string& iface, const JsonValue& body) {
  if (!body.is_object()) return false;
  if (iface == "motor") {
    double v = 0.0;
    double w = 0.0;
    if (!finite_number(body.find("v"), v) || !finite_number(body.find("w"), w)) return false;
    const WheelPair wheels = unicycle_to_wheels(config_.profile, v, w);
    const double limit = config_.profile.wheel_limit;
    // A huge v or w can overflow to infinity in the mapping; clip before storing.
    set_points_.left = std::isfinite(wheels.left) ? std::clamp(wheels.left, -limit, limit)
                                                  : std::copysign(limit, wheels.left);
    set_points_.right = std::isfinite(wheels.right) ? std::clamp(wheels.right, -limit, limit)
                                                    : std::copysign(limit, wheels.right);
    if (std::isnan(wheels.left) || std::isnan(wheels.right)) set_points_ = WheelPair{};
    return true;
  }
  if (iface == "wheels" && config_.extensions) {
    double left = 0.0;
    double right = 0.0;
    if (!finite_number(body.find("left"), left) || !finite_number(body.find("right"), right)) {
      return false;
    }
    const double limit = config_.profile.wheel_limit;
    set_points_ = WheelPair{std::clamp(left, -limit, limit), std::clamp(right, -limit, limit)};
    return true;
  }
  if (iface == "left_led" || iface == "right_led") {
    Rgb rgb;
    if (!parse_rgb(body, rgb)) return false;
    (iface == "left_led" ? left_led_ : right_led_) = rgb;
    return true;
  }
  return false;
}

std::string Board::handle_message(std::string_view text) {
  const std::optional<JsonValue> root = parse_json(text);
  if (!root || !root->is_object()) return std::string(kEmptyReply);
  const JsonValue::Array& requests = array_or_empty(*root, "request");
  const JsonValue::Array& ifaces = array_or_empty(*root, "iface");
  const JsonValue::Array& bodies = array_or_empty(*root, "body");
  const std::size_t n = std::min({requests.size(), ifaces.size(), bodies.size()});

  enum class Method { kNone, kRead, kWrite };
  Method method = Method::kNone;
  std::size_t recognised = 0;
  std::string body_out;
  for (std::size_t i = 0; i < n; ++i) {
    if (requests[i].is_string()) {
      if (requests[i].as_string() == "read") method = Method::kRead;
      if (requests[i].as_string() == "write") method = Method::kWrite;
    }
    if (i > 0) body_out += ',';
    const std::string iface = ifaces[i].is_string() ? ifaces[i].as_string() : std::string();
    if (method == Method::kRead) {
      if (std::optional<std::string> value = read_iface(iface)) {
        ++recognised;
        body_out += *value;
        continue;
      }
    } else if (method == Method::kWrite && write_iface(iface, bodies[i])) {
      ++recognised;
      last_write_ = now_;
      braked_ = false;
    }
    body_out += "{}";
  }
  std::string reply = R"({"status":[)";
  for (std::size_t i = 0; i < recognised; ++i) reply += i == 0 ? "1" : ",1";
  reply += R"(],"body":[)";
  reply += body_out;
  reply += "]}";
  return reply;
}

}  // namespace gritsbot_sim
