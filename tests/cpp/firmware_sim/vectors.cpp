// SPDX-License-Identifier: MIT
#include "vectors.hpp"

#include <fstream>
#include <sstream>
#include <stdexcept>

namespace gritsbot_sim::test {

namespace {

std::string decode_hex(const std::string& hex) {
  auto nibble = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    throw std::runtime_error("bad hex digit in request_hex");
  };
  if (hex.size() % 2 != 0) throw std::runtime_error("odd request_hex length");
  std::string out;
  for (std::size_t i = 0; i < hex.size(); i += 2) {
    out.push_back(static_cast<char>(nibble(hex[i]) * 16 + nibble(hex[i + 1])));
  }
  return out;
}

std::vector<Vector> load() {
  std::ifstream in(NIDMPC_PROTOCOL_VECTORS, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " NIDMPC_PROTOCOL_VECTORS);
  std::stringstream ss;
  ss << in.rdbuf();
  JsonLimits limits;
  limits.max_depth = 64;
  const std::optional<JsonValue> root = parse_json(ss.str(), limits);
  if (!root || !root->find("vectors") || !root->find("vectors")->is_array()) {
    throw std::runtime_error("protocol_vectors.json does not parse");
  }
  std::vector<Vector> out;
  for (const JsonValue& v : root->find("vectors")->as_array()) {
    Vector vec;
    vec.name = v.find("name")->as_string();
    if (const JsonValue* r = v.find("request"); r && r->is_string()) {
      vec.bytes = r->as_string();
    } else {
      vec.bytes = decode_hex(v.find("request_hex")->as_string());
    }
    if (const JsonValue* c = v.find("chunks")) {
      for (const JsonValue& s : c->as_array()) vec.chunks.push_back(s.as_string());
    }
    vec.replies = v.find("replies")->as_array();
    if (const JsonValue* a = v.find("reply_after_idle")) vec.reply_after_idle = a->as_bool();
    if (const JsonValue* b = v.find("board")) {
      if (const JsonValue* e = b->find("extensions")) vec.extensions = e->as_bool();
      if (const JsonValue* vs = b->find("variants")) {
        vec.variants.clear();
        for (const JsonValue& name : vs->as_array()) {
          const std::optional<Variant> variant = variant_by_name(name.as_string());
          if (!variant) throw std::runtime_error("unknown variant " + name.as_string());
          vec.variants.push_back(*variant);
        }
      }
    }
    if (const JsonValue* si = v.find("split_invariant")) vec.split_invariant = si->as_bool();
    if (const JsonValue* fb = v.find("fresh_board")) vec.fresh_board = fb->as_bool();
    out.push_back(std::move(vec));
  }
  return out;
}

}  // namespace

const std::vector<Vector>& protocol_vectors() {
  static const std::vector<Vector> vectors = load();
  return vectors;
}

const Vector& vector_named(const std::string& name) {
  for (const Vector& v : protocol_vectors()) {
    if (v.name == name) return v;
  }
  throw std::runtime_error("no vector named " + name);
}

std::vector<Case> cases(bool (*keep)(const Vector&, Variant)) {
  std::vector<Case> out;
  for (const Vector& v : protocol_vectors()) {
    for (const Variant variant : v.variants) {
      if (keep(v, variant)) out.push_back(Case{v, variant});
    }
  }
  return out;
}

bool json_matches(const JsonValue& actual, const JsonValue& expected, std::string& why) {
  if (expected.is_string()) {
    const std::string& s = expected.as_string();
    if (s == "<number>") {
      if (actual.is_number()) return true;
      why = "expected a number, got " + to_json(actual);
      return false;
    }
    if (s == "<float>") {
      if (actual.is_number() && !actual.is_integral()) return true;
      why = "expected a float, got " + to_json(actual);
      return false;
    }
    if (s == "<int>") {
      if (actual.is_number() && actual.is_integral()) return true;
      why = "expected an int, got " + to_json(actual);
      return false;
    }
    if (s == "<bool>") {
      if (actual.is_bool()) return true;
      why = "expected a bool, got " + to_json(actual);
      return false;
    }
  }
  if (actual.type() != expected.type()) {
    why = "type differs: " + to_json(actual) + " vs " + to_json(expected);
    return false;
  }
  switch (expected.type()) {
    case JsonValue::Type::kNull:
      return true;
    case JsonValue::Type::kBool:
      if (actual.as_bool() == expected.as_bool()) return true;
      break;
    case JsonValue::Type::kNumber:
      if (actual.as_number() == expected.as_number() &&
          actual.is_integral() == expected.is_integral()) {
        return true;
      }
      break;
    case JsonValue::Type::kString:
      if (actual.as_string() == expected.as_string()) return true;
      break;
    case JsonValue::Type::kArray: {
      const auto& a = actual.as_array();
      const auto& e = expected.as_array();
      if (a.size() != e.size()) break;
      for (std::size_t i = 0; i < a.size(); ++i) {
        if (!json_matches(a[i], e[i], why)) return false;
      }
      return true;
    }
    case JsonValue::Type::kObject: {
      const auto& a = actual.as_object();
      const auto& e = expected.as_object();
      if (a.size() != e.size()) break;
      for (const auto& [key, value] : e) {
        const JsonValue* other = actual.find(key);
        if (other == nullptr) {
          why = "missing key " + key + " in " + to_json(actual);
          return false;
        }
        if (!json_matches(*other, value, why)) return false;
      }
      return true;
    }
  }
  why = to_json(actual) + " != " + to_json(expected);
  return false;
}

std::vector<std::string> run_board(const std::vector<std::string>& chunks, bool extensions,
                                   bool after_idle, Variant variant) {
  BoardConfig config;
  config.variant = variant;
  config.profile = default_profile(variant);
  config.wheel_model = default_wheel_model(variant);
  config.extensions = extensions;
  Board board(config);
  double t = 1.0;
  board.advance_to(t);
  std::vector<std::string> replies;
  std::string reply;
  for (const std::string& chunk : chunks) {
    board.receive(chunk);
    t += 0.001;
    board.advance_to(t);
  }
  if (after_idle) board.advance_to(t + 1.5);
  while (board.pop_reply(reply)) replies.push_back(reply);
  return replies;
}

}  // namespace gritsbot_sim::test
