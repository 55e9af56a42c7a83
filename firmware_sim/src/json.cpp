// SPDX-License-Identifier: MIT
#include "gritsbot_sim/json.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <system_error>

namespace gritsbot_sim {

JsonValue JsonValue::make_bool(bool b) {
  JsonValue v;
  v.type_ = Type::kBool;
  v.bool_ = b;
  return v;
}

JsonValue JsonValue::make_number(double d, bool integral) {
  JsonValue v;
  v.type_ = Type::kNumber;
  v.number_ = d;
  v.integral_ = integral;
  return v;
}

JsonValue JsonValue::make_string(std::string s) {
  JsonValue v;
  v.type_ = Type::kString;
  v.string_ = std::move(s);
  return v;
}

JsonValue JsonValue::make_array(Array a) {
  JsonValue v;
  v.type_ = Type::kArray;
  v.array_ = std::move(a);
  return v;
}

JsonValue JsonValue::make_object(Object o) {
  JsonValue v;
  v.type_ = Type::kObject;
  v.object_ = std::move(o);
  return v;
}

const JsonValue* JsonValue::find(std::string_view key) const {
  if (type_ != Type::kObject) return nullptr;
  for (const auto& member : object_) {
    if (member.first == key) return &member.second;
  }
  return nullptr;
}

namespace {

class Parser {
 public:
  Parser(std::string_view text, const JsonLimits& limits) : text_(text), limits_(limits) {}

  std::optional<JsonValue> parse_document() {
    skip_ws();
    std::optional<JsonValue> v = parse_value(0);
    if (!v) return std::nullopt;
    skip_ws();
    if (pos_ != text_.size()) return std::nullopt;
    return v;
  }

 private:
  bool at_end() const { return pos_ >= text_.size(); }
  unsigned char peek() const { return static_cast<unsigned char>(text_[pos_]); }

  void skip_ws() {
    while (!at_end()) {
      const unsigned char c = peek();
      if (c != ' ' && c != '\t' && c != '\n' && c != '\r') break;
      ++pos_;
    }
  }

  bool consume_literal(std::string_view lit) {
    if (text_.substr(pos_, lit.size()) != lit) return false;
    pos_ += lit.size();
    return true;
  }

  std::optional<JsonValue> parse_value(std::size_t depth) {
    if (at_end()) return std::nullopt;
    const unsigned char c = peek();
    switch (c) {
      case '{':
        return parse_object(depth + 1);
      case '[':
        return parse_array(depth + 1);
      case '"': {
        std::string s;
        if (!parse_string(s)) return std::nullopt;
        return JsonValue::make_string(std::move(s));
      }
      case 't':
        if (consume_literal("true")) return JsonValue::make_bool(true);
        return std::nullopt;
      case 'f':
        if (consume_literal("false")) return JsonValue::make_bool(false);
        return std::nullopt;
      case 'n':
        if (consume_literal("null")) return JsonValue();
        return std::nullopt;
      case 'N':
        if (consume_literal("NaN")) {
          return JsonValue::make_number(std::numeric_limits<double>::quiet_NaN(), false);
        }
        return std::nullopt;
      case 'I':
        if (consume_literal("Infinity")) {
          return JsonValue::make_number(std::numeric_limits<double>::infinity(), false);
        }
        return std::nullopt;
      default:
        if (c == '-' || (c >= '0' && c <= '9')) return parse_number();
        return std::nullopt;
    }
  }

  std::optional<JsonValue> parse_object(std::size_t depth) {
    if (depth > limits_.max_depth) return std::nullopt;
    ++pos_;  // '{'
    JsonValue::Object members;
    skip_ws();
    if (!at_end() && peek() == '}') {
      ++pos_;
      return JsonValue::make_object(std::move(members));
    }
    while (true) {
      skip_ws();
      if (at_end() || peek() != '"') return std::nullopt;
      std::string key;
      if (!parse_string(key)) return std::nullopt;
      skip_ws();
      if (at_end() || peek() != ':') return std::nullopt;
      ++pos_;
      skip_ws();
      std::optional<JsonValue> v = parse_value(depth);
      if (!v) return std::nullopt;
      members.emplace_back(std::move(key), std::move(*v));
      skip_ws();
      if (at_end()) return std::nullopt;
      if (peek() == ',') {
        ++pos_;
        continue;
      }
      if (peek() == '}') {
        ++pos_;
        return JsonValue::make_object(std::move(members));
      }
      return std::nullopt;
    }
  }

  std::optional<JsonValue> parse_array(std::size_t depth) {
    if (depth > limits_.max_depth) return std::nullopt;
    ++pos_;  // '['
    JsonValue::Array items;
    skip_ws();
    if (!at_end() && peek() == ']') {
      ++pos_;
      return JsonValue::make_array(std::move(items));
    }
    while (true) {
      skip_ws();
      std::optional<JsonValue> v = parse_value(depth);
      if (!v) return std::nullopt;
      items.push_back(std::move(*v));
      skip_ws();
      if (at_end()) return std::nullopt;
      if (peek() == ',') {
        ++pos_;
        continue;
      }
      if (peek() == ']') {
        ++pos_;
        return JsonValue::make_array(std::move(items));
      }
      return std::nullopt;
    }
  }

  static int hex_digit(unsigned char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  }

  static void append_utf8(std::string& out, unsigned cp) {
    if (cp < 0x80) {
      out.push_back(static_cast<char>(cp));
    } else if (cp < 0x800) {
      out.push_back(static_cast<char>(0xC0 | (cp >> 6)));
      out.push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    } else {
      out.push_back(static_cast<char>(0xE0 | (cp >> 12)));
      out.push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
      out.push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    }
  }

  bool parse_string(std::string& out) {
    ++pos_;  // opening quote
    while (!at_end()) {
      const unsigned char c = peek();
      ++pos_;
      if (c == '"') return true;
      if (c < 0x20 || c >= 0x80) return false;
      if (c != '\\') {
        out.push_back(static_cast<char>(c));
        continue;
      }
      if (at_end()) return false;
      const unsigned char e = peek();
      ++pos_;
      switch (e) {
        case '"':
        case '\\':
        case '/':
          out.push_back(static_cast<char>(e));
          break;
        case 'b':
          out.push_back('\b');
          break;
        case 'f':
          out.push_back('\f');
          break;
        case 'n':
          out.push_back('\n');
          break;
        case 'r':
          out.push_back('\r');
          break;
        case 't':
          out.push_back('\t');
          break;
        case 'u': {
          if (text_.size() - pos_ < 4) return false;
          unsigned cp = 0;
          for (int i = 0; i < 4; ++i) {
            const int d = hex_digit(peek());
            if (d < 0) return false;
            cp = cp * 16 + static_cast<unsigned>(d);
            ++pos_;
          }
          append_utf8(out, cp);
          break;
        }
        default:
          return false;
      }
    }
    return false;
  }

  std::optional<JsonValue> parse_number() {
    const std::size_t start = pos_;
    bool integral = true;
    if (peek() == '-') {
      ++pos_;
      if (consume_literal("Infinity")) {
        return JsonValue::make_number(-std::numeric_limits<double>::infinity(), false);
      }
    }
    if (at_end()) return std::nullopt;
    if (peek() == '0') {
      ++pos_;
    } else if (peek() >= '1' && peek() <= '9') {
      while (!at_end() && peek() >= '0' && peek() <= '9') ++pos_;
    } else {
      return std::nullopt;
    }
    if (!at_end() && peek() == '.') {
      integral = false;
      ++pos_;
      const std::size_t digits = pos_;
      while (!at_end() && peek() >= '0' && peek() <= '9') ++pos_;
      if (pos_ == digits) return std::nullopt;
    }
    if (!at_end() && (peek() == 'e' || peek() == 'E')) {
      integral = false;
      ++pos_;
      if (!at_end() && (peek() == '+' || peek() == '-')) ++pos_;
      const std::size_t digits = pos_;
      while (!at_end() && peek() >= '0' && peek() <= '9') ++pos_;
      if (pos_ == digits) return std::nullopt;
    }
    const char* first = text_.data() + start;
    const char* last = text_.data() + pos_;
    double value = 0.0;
    const auto result = std::from_chars(first, last, value);
    if (result.ec == std::errc::result_out_of_range) {
      // Overflow gives +-HUGE_VAL (infinity), underflow gives 0 or a subnormal.
      const std::string token(first, last);
      value = std::strtod(token.c_str(), nullptr);
    } else if (result.ec != std::errc() || result.ptr != last) {
      return std::nullopt;
    }
    return JsonValue::make_number(value, integral);
  }

  std::string_view text_;
  const JsonLimits& limits_;
  std::size_t pos_ = 0;
};

void append_number(std::string& out, double d, bool integral) {
  if (std::isnan(d)) {
    out += "NaN";
    return;
  }
  if (std::isinf(d)) {
    out += d > 0 ? "Infinity" : "-Infinity";
    return;
  }
  char buf[64];
  if (integral && std::fabs(d) < 9.0e15) {
    const auto r = std::to_chars(buf, buf + sizeof buf, static_cast<long long>(d));
    out.append(buf, r.ptr);
    return;
  }
  const auto r = std::to_chars(buf, buf + sizeof buf, d);
  std::string_view s(buf, static_cast<std::size_t>(r.ptr - buf));
  out += s;
  if (s.find_first_of(".eE") == std::string_view::npos) out += ".0";
}

void append_value(std::string& out, const JsonValue& v) {
  switch (v.type()) {
    case JsonValue::Type::kNull:
      out += "null";
      break;
    case JsonValue::Type::kBool:
      out += v.as_bool() ? "true" : "false";
      break;
    case JsonValue::Type::kNumber:
      append_number(out, v.as_number(), v.is_integral());
      break;
    case JsonValue::Type::kString:
      append_json_string(out, v.as_string());
      break;
    case JsonValue::Type::kArray: {
      out += '[';
      bool first = true;
      for (const auto& item : v.as_array()) {
        if (!first) out += ',';
        first = false;
        append_value(out, item);
      }
      out += ']';
      break;
    }
    case JsonValue::Type::kObject: {
      out += '{';
      bool first = true;
      for (const auto& member : v.as_object()) {
        if (!first) out += ',';
        first = false;
        append_json_string(out, member.first);
        out += ':';
        append_value(out, member.second);
      }
      out += '}';
      break;
    }
  }
}

}  // namespace

std::optional<JsonValue> parse_json(std::string_view text, const JsonLimits& limits) {
  return Parser(text, limits).parse_document();
}

void append_json_string(std::string& out, std::string_view s) {
  out += '"';
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += ch;
    } else if (c < 0x20 || c >= 0x7F) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
      out += buf;
    } else {
      out += ch;
    }
  }
  out += '"';
}

std::string to_json(const JsonValue& value) {
  std::string out;
  append_value(out, value);
  return out;
}

}  // namespace gritsbot_sim
