// SPDX-License-Identifier: MIT
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace gritsbot_sim {

/// A parsed JSON value. Invariant: exactly the member named by type() is meaningful.
class JsonValue {
 public:
  enum class Type { kNull, kBool, kNumber, kString, kArray, kObject };
  using Array = std::vector<JsonValue>;
  using Member = std::pair<std::string, JsonValue>;
  using Object = std::vector<Member>;

  JsonValue() = default;
  static JsonValue make_bool(bool b);
  /// integral: the token had no fraction and no exponent (e.g. `12`, not `12.0`).
  static JsonValue make_number(double d, bool integral);
  static JsonValue make_string(std::string s);
  static JsonValue make_array(Array a);
  static JsonValue make_object(Object o);

  Type type() const { return type_; }
  bool is_null() const { return type_ == Type::kNull; }
  bool is_bool() const { return type_ == Type::kBool; }
  bool is_number() const { return type_ == Type::kNumber; }
  bool is_string() const { return type_ == Type::kString; }
  bool is_array() const { return type_ == Type::kArray; }
  bool is_object() const { return type_ == Type::kObject; }

  bool as_bool() const { return bool_; }
  double as_number() const { return number_; }
  bool is_integral() const { return integral_; }
  const std::string& as_string() const { return string_; }
  const Array& as_array() const { return array_; }
  const Object& as_object() const { return object_; }

  /// First member named key of an object, or nullptr (also for non-objects).
  const JsonValue* find(std::string_view key) const;

 private:
  Type type_ = Type::kNull;
  bool bool_ = false;
  double number_ = 0.0;
  bool integral_ = false;
  std::string string_;
  Array array_;
  Object object_;
};

/// Bounds on what parse_json accepts; input beyond them is rejected, never truncated.
struct JsonLimits {
  std::size_t max_depth = 16;  ///< objects and arrays nested together
};

/// Parses one complete JSON text (surrounding whitespace allowed). Accepts strict JSON plus the
/// tokens NaN, Infinity and -Infinity (as Python's json writes them); numbers beyond the range of a
/// double become +-infinity. Rejects bytes >= 0x80 anywhere and control bytes inside strings.
/// Returns std::nullopt for anything else; never throws on bad input.
std::optional<JsonValue> parse_json(std::string_view text, const JsonLimits& limits = {});

/// Compact serialisation (for diagnostics and tests); numbers with up to 17 significant digits.
std::string to_json(const JsonValue& value);

/// Appends a JSON string literal (with escapes) for s.
void append_json_string(std::string& out, std::string_view s);

}  // namespace gritsbot_sim
