// SPDX-License-Identifier: MIT
#include "gritsbot_sim/board.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>

#include "gritsbot_sim/json.hpp"

namespace gritsbot_sim {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr std::string_view kEmptyReply = R"({"status":[],"body":[]})";
constexpr std::size_t kMaxOutbox = 256;  // replies; the host drains it after every receive
constexpr double kFastChargeThresholdMv = 4000.0;  // GTernal's _battVoltThreshold
constexpr double kCoastTolerance = 1e-4;           // GTernal: |v| below this ...
constexpr double kCoastTurnTolerance = 0.01;       // ... and |w| below this: no motion

void append_int(std::string& out, std::int64_t value) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, value);
  out.append(buf, r.ptr);
}

// Reads a motor or LED value the way ArduinoJson 5's JsonVariant::as<float>() converts it: a
// number as itself, true as 1, a string by its leading number (parseFloat), anything else
// (missing, null, array, object) as 0. The emulator maps a non-finite result to 0 where a real
// board would drive with it.
double lenient_number(const JsonValue* v) {
  if (v == nullptr) return 0.0;
  double d = 0.0;
  if (v->is_number()) {
    d = v->as_number();
  } else if (v->is_bool()) {
    d = v->as_bool() ? 1.0 : 0.0;
  } else if (v->is_string()) {
    d = std::strtod(v->as_string().c_str(), nullptr);
  }
  return std::isfinite(d) ? d : 0.0;
}

bool finite_number(const JsonValue* v, double& out) {
  if (v == nullptr || !v->is_number() || !std::isfinite(v->as_number())) return false;
  out = v->as_number();
  return true;
}

const JsonValue* element(const JsonValue* array, std::size_t i) {
  if (array == nullptr || !array->is_array() || i >= array->as_array().size()) return nullptr;
  return &array->as_array()[i];
}

const JsonValue* member(const JsonValue* object, std::string_view key) {
  return object == nullptr ? nullptr : object->find(key);
}

// An LED channel as setPixelColor(uint8_t) receives it: the integer part, modulo 256.
int led_channel(const JsonValue* v) {
  const double d = lenient_number(v);
  const double clipped = std::clamp(d, -2147483648.0, 2147483647.0);
  return static_cast<int>(static_cast<std::uint32_t>(static_cast<std::int64_t>(clipped)) & 0xffu);
}

}  // namespace

void append_arduinojson_float(std::string& out, double value) {
  // ArduinoJson 5 on a 32-bit board stores a float and writes it with writeFloat: NaN/Infinity
  // as bare tokens, exponent form beyond 1e7 or below 1e-5, at most 6 decimals, trailing zeros
  // removed, and no decimal point at all for an integral value.
  const double v = static_cast<double>(static_cast<float>(value));
  if (std::isnan(v)) {
    out += "NaN";
    return;
  }
  if (std::isinf(v)) {
    out += v < 0 ? "-Infinity" : "Infinity";
    return;
  }
  double x = v;
  if (x < 0) {
    out += '-';
    x = -x;
  }
  int exponent = 0;
  if (x >= 1e7 || (x != 0.0 && x < 1e-5)) {
    exponent = static_cast<int>(std::floor(std::log10(x)));
    x /= std::pow(10.0, exponent);
  }
  double integral = std::floor(x);
  auto decimal = static_cast<std::uint32_t>(std::llround((x - integral) * 1e6));
  if (decimal >= 1000000u) {
    integral += 1.0;
    decimal = 0;
  }
  int places = 6;
  while (places > 0 && decimal % 10u == 0) {
    decimal /= 10u;
    --places;
  }
  append_int(out, static_cast<std::int64_t>(integral));
  if (places > 0) {
    char digits[16];
    std::snprintf(digits, sizeof digits, "%0*u", places, static_cast<unsigned>(decimal));
    out += '.';
    out += digits;
  }
  if (exponent != 0) {
    out += 'e';
    append_int(out, exponent);
  }
}

std::string_view variant_name(Variant variant) {
  switch (variant) {
    case Variant::kGritsbotX3:
      return "gritsbot-x3";
    case Variant::kGternal:
      return "gternal";
    case Variant::kGritsbotX:
      break;
  }
  return "gritsbot-x";
}

std::optional<Variant> variant_by_name(std::string_view name) {
  if (name == "gritsbot-x") return Variant::kGritsbotX;
  if (name == "gritsbot-x3") return Variant::kGritsbotX3;
  if (name == "gternal") return Variant::kGternal;
  return std::nullopt;
}

double default_boot_time(Variant variant) {
  // setup(): rainbow(10) is 256 steps of 10 ms; GTernal's also fades a white LED in and out
  // (2 x 256 steps of 5 ms).
  return variant == Variant::kGternal ? 5.12 : 2.56;
}

RobotProfile default_profile(Variant variant) {
  return variant == Variant::kGternal ? gternal_profile() : gritsbot_x_profile();
}

WheelModel default_wheel_model(Variant variant) {
  return variant == Variant::kGternal ? WheelModel::kPi : WheelModel::kLag;
}

std::size_t Board::pool_cost(const JsonValue& value) {
  // A model of StaticJsonBuffer<2048> on a 32-bit board (docs/protocol.md, "Parse pool"): 8 bytes
  // per array or object, 16 per array slot, 20 per object member (list node with key pointer and
  // variant), and every scalar token copied into the pool with its terminating NUL.
  std::size_t cost = 0;
  switch (value.type()) {
    case JsonValue::Type::kArray:
      cost = 8;
      for (const JsonValue& e : value.as_array()) cost += 16 + pool_cost(e);
      return cost;
    case JsonValue::Type::kObject:
      cost = 8;
      for (const auto& m : value.as_object()) cost += 20 + m.first.size() + 1 + pool_cost(m.second);
      return cost;
    case JsonValue::Type::kString:
      return value.as_string().size() + 1;
    case JsonValue::Type::kNull:
      return 5;
    case JsonValue::Type::kBool:
      return value.as_bool() ? 5 : 6;
    case JsonValue::Type::kNumber:
      return to_json(value).size() + 1;
  }
  return 0;
}

Board::Board(const BoardConfig& config)
    : config_(config),
      framer_(config.variant != Variant::kGritsbotX),
      battery_(config.battery, config.battery_soc) {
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
  if (!booted()) t = std::min(t, config_.boot_time);
  if (!braked_ && last_write_ && !parse_blocked() && !fast_charging_) {
    t = std::min(t, *last_write_ + kWatchdogTimeout);
  }
  if (fast_charging_) t = std::min(t, next_charge_check_);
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
  idle_ = true;
  v_ = 0.0;
  w_ = 0.0;
  set_points_ = WheelPair{};
  left_.brake();
  right_.brake();
}

void Board::check_watchdog() {
  // communicationCheck(500) runs in loop(), which is blocked while a parse is open, and which
  // the GTernal no longer reaches in fast-charge mode.
  if (braked_ || !last_write_ || parse_blocked() || fast_charging_) return;
  if (now_ >= *last_write_ + kWatchdogTimeout) brake();
}

void Board::check_fast_charge() {
  if (!fast_charging_ || now_ < next_charge_check_) return;
  next_charge_check_ = now_ + 1.0;
  volt_history_[volt_index_] = battery_reading().volts * 1000.0;
  volt_index_ = (volt_index_ + 1) % volt_history_.size();
  double sum = 0.0;
  for (double mv : volt_history_) sum += mv;
  if (sum / static_cast<double>(volt_history_.size()) > kFastChargeThresholdMv) {
    fast_charging_ = false;  // the firmware then wakes the Raspberry Pi and serves again
  }
}

void Board::tick() {
  ++ticks_;
  // GritsbotX/X3 run their wheel loop in loop(), blocked inside a parse; GTernal's is an ISR.
  if (parse_blocked() && config_.variant != Variant::kGternal) return;
  if (!idle_) {
    left_.step(set_points_.left);
    right_.step(set_points_.right);
  } else if (config_.variant == Variant::kGritsbotX) {
    left_.brake();  // followCommands(): brake() on an exact zero command
    right_.brake();
  } else {
    left_.coast();  // noMotion(): the H-bridge is disabled and the wheels run down
    right_.coast();
  }
}

void Board::advance_to(double t) {
  if (!std::isfinite(t) || !(t > now_)) return;
  while (true) {
    const double te = next_event_time();
    if (te > t) break;
    const bool was_booted = booted();
    integrate(te - now_);
    now_ = te;
    if (!was_booted && booted() && !boot_input_.empty()) {
      const std::string input = std::move(boot_input_);
      boot_input_.clear();
      receive(input);
    }
    check_watchdog();
    framer_.poll(now_, frames_);
    process_frames();
    check_watchdog();
    check_fast_charge();
    if (now_ >= static_cast<double>(ticks_ + 1) * kTick) tick();
  }
  integrate(t - now_);
  now_ = t;
}

void Board::receive(std::string_view bytes) {
  if (!booted()) {
    // setup() has not reached the serial loop: the USB board's host-side buffers keep what
    // arrives (bounded), the UART boards' input is cleared before the first read.
    if (config_.variant == Variant::kGritsbotX) {
      const std::size_t room = kMaxBootBuffer - std::min(kMaxBootBuffer, boot_input_.size());
      boot_input_.append(bytes.substr(0, std::min(room, bytes.size())));
    }
    return;
  }
  if (fast_charging_) return;  // the GTernal no longer reads serial
  framer_.feed(bytes, now_, frames_);
  process_frames();
  check_watchdog();
}

void Board::process_frames() {
  for (const Framer::Frame& frame : frames_) {
    if (fast_charging_) break;  // the rest is never read
    std::string reply = frame.kind == Framer::FrameKind::kMessage ? handle_message(frame.text)
                                                                  : std::string(kEmptyReply);
    if (outbox_.size() >= kMaxOutbox) outbox_.pop_front();  // nobody is draining: keep newest
    outbox_.push_back(std::move(reply));
  }
  frames_.clear();
}

std::optional<std::string> Board::read_iface(const std::string& iface) const {
  const bool x = config_.variant == Variant::kGritsbotX;
  const bool gternal = config_.variant == Variant::kGternal;
  std::string out = "{";
  append_json_string(out, iface);
  out += ':';
  const BatteryReading b = battery_reading();
  if (iface == "batt_volt") {
    // analogRead(pin) * 3.3 / 1023 * 20 / 15 (a 10-bit ADC behind a 15k/5k divider).
    const double raw = std::clamp(std::round(b.volts * 15.0 / 20.0 * 1023.0 / 3.3), 0.0, 1023.0);
    append_arduinojson_float(out, raw * 3.3 / 1023.0 * 20.0 / 15.0);
  } else if (iface == "charge_status") {
    out += config_.charging ? "true" : "false";
  } else if (!x && iface == "bus_volt") {
    append_arduinojson_float(out, std::round(b.volts * 1000.0 / 1.25) * 1.25);  // INA260 LSBs
  } else if (!x && iface == "bus_current") {
    append_arduinojson_float(out, std::round(b.current_ma / 1.25) * 1.25);
  } else if (!x && iface == "power") {
    append_arduinojson_float(out, std::round(b.power_mw / 10.0) * 10.0);
  } else if (gternal && iface == "distances") {
    out += '[';  // seven VL53L4CD ranges (m): nothing in range
    for (int i = 0; i < 7; ++i) out += i == 0 ? "1.3" : ",1.3";
    out += ']';
  } else if (gternal && iface == "orientation") {
    // BNO055 Euler angles (degrees): heading from the wheel angles, level roll and pitch.
    const double r = config_.profile.wheel_radius;
    double heading = std::fmod(
        r * (angles_.left - angles_.right) / config_.profile.axle_length * 180.0 / kPi, 360.0);
    if (heading < 0) heading += 360.0;
    out += '[';
    append_arduinojson_float(out, heading);
    out += ",0,0]";
  } else if (config_.extensions && iface == "encoders") {
    const auto counts = encoder_counts();
    out += '[';
    append_int(out, counts[0]);
    out += ',';
    append_int(out, counts[1]);
    out += ']';
  } else if (config_.extensions && iface == "nidmpc_ext") {
    out += "1";  // the version of nidmpc's extensions (wheels, encoders)
  } else {
    return std::nullopt;
  }
  out += '}';
  return out;
}

void Board::set_motor(double v, double w) {
  v_ = v;
  w_ = w;
  if (config_.variant == Variant::kGternal) {
    idle_ = std::abs(v) < kCoastTolerance && std::abs(w) < kCoastTurnTolerance;
  } else {
    idle_ = v == 0.0 && w == 0.0;
  }
  const WheelPair wheels = unicycle_to_wheels(config_.profile, v, w);
  const double limit = config_.profile.wheel_limit;
  // A huge v or w can overflow to infinity in the mapping; clip before storing.
  set_points_.left = std::isfinite(wheels.left) ? std::clamp(wheels.left, -limit, limit)
                                                : std::copysign(limit, wheels.left);
  set_points_.right = std::isfinite(wheels.right) ? std::clamp(wheels.right, -limit, limit)
                                                  : std::copysign(limit, wheels.right);
  if (std::isnan(wheels.left) || std::isnan(wheels.right)) set_points_ = WheelPair{};
}

bool Board::write_iface(const std::string& iface, const JsonValue& body) {
  const JsonValue* b = body.is_object() ? &body : nullptr;
  if (ignore_motion_ && (iface == "motor" || (iface == "wheels" && config_.extensions))) {
    return true;  // acknowledged, not applied (--ignore-motion-after)
  }
  if (iface == "motor") {
    set_motor(lenient_number(member(b, "v")), lenient_number(member(b, "w")));
    return true;
  }
  if (iface == "left_led" || iface == "right_led") {
    const JsonValue* rgb = member(b, "rgb");
    (iface == "left_led" ? left_led_ : right_led_) = Rgb{
        led_channel(element(rgb, 0)), led_channel(element(rgb, 1)), led_channel(element(rgb, 2))};
    return true;
  }
  if (iface == "fast_charge" && config_.variant == Variant::kGternal) {
    fast_charging_ = true;  // setFastChargingFlag(1): the loop stops reading serial
    volt_history_.fill(0.0);
    volt_index_ = 0;
    next_charge_check_ = now_ + 1.0;
    return true;
  }
  if (iface == "wheels" && config_.extensions && b != nullptr) {
    double left = 0.0;
    double right = 0.0;
    if (!finite_number(b->find("left"), left) || !finite_number(b->find("right"), right)) {
      return false;
    }
    const double limit = config_.profile.wheel_limit;
    set_points_ = WheelPair{std::clamp(left, -limit, limit), std::clamp(right, -limit, limit)};
    idle_ = left == 0.0 && right == 0.0;
    const Unicycle u = wheels_to_unicycle(config_.profile, set_points_);
    v_ = u.v;
    w_ = u.w;
    return true;
  }
  return false;
}

std::string Board::handle_message(std::string_view text) {
  JsonLimits limits;
  limits.max_depth = kMaxDepth;
  std::optional<JsonValue> root = parse_json(text, limits);
  // A message the pool cannot hold fails to parse, like any other bad message.
  if (root && pool_cost(*root) > kParsePool) root.reset();
  if (!root || !root->is_object()) return std::string(kEmptyReply);
  // The firmware loops over the request array; a missing iface is unknown, a missing body
  // reads as an empty one.
  const JsonValue* requests = root->find("request");
  const JsonValue* ifaces = root->find("iface");
  const JsonValue* bodies = root->find("body");
  const std::size_t n =
      (requests != nullptr && requests->is_array()) ? requests->as_array().size() : 0;
  static const JsonValue kEmptyObject = JsonValue::make_object({});

  std::size_t recognised = 0;
  std::size_t entries = 0;
  std::string body_out;
  for (std::size_t i = 0; i < n; ++i) {
    const JsonValue& request = requests->as_array()[i];
    if (request.is_string()) {
      if (request.as_string() == "read") method_ = 0;
      if (request.as_string() == "write") method_ = 1;
    }
    if (method_ < 0) continue;  // no method yet: no case of the switch, no body entry
    if (entries++ > 0) body_out += ',';
    const JsonValue* iface_value = element(ifaces, i);
    const std::string iface =
        (iface_value != nullptr && iface_value->is_string()) ? iface_value->as_string() : "";
    if (method_ == 0) {
      if (std::optional<std::string> value = read_iface(iface)) {
        ++recognised;
        body_out += *value;
        continue;
      }
    } else {
      const JsonValue* body = element(bodies, i);
      if (write_iface(iface, body != nullptr ? *body : kEmptyObject)) ++recognised;
      // _communicationTimeout = millis() runs for every write entry, recognised or not.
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
