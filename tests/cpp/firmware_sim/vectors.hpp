// SPDX-License-Identifier: MIT
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "gritsbot_sim/board.hpp"
#include "gritsbot_sim/json.hpp"

namespace gritsbot_sim::test {

/// One entry of tests/data/protocol_vectors.json (docs/protocol.md §9).
struct Vector {
  std::string name;
  std::string bytes;                ///< request, or request_hex decoded
  std::vector<std::string> chunks;  ///< empty: one write
  std::vector<JsonValue> replies;
  bool reply_after_idle = false;
  bool extensions = false;  ///< board.extensions: the board has nidmpc's extensions
  std::vector<Variant> variants{Variant::kGritsbotX, Variant::kGritsbotX3, Variant::kGternal};
  bool split_invariant = true;  ///< the replies do not depend on how bytes fall into reads
  bool fresh_board = false;     ///< the replies hold on a board that has served nothing yet
};

/// One vector on one board variant it holds for.
struct Case {
  Vector vector;
  Variant variant;
};

/// All vectors of the file named by NIDMPC_PROTOCOL_VECTORS; throws std::runtime_error.
const std::vector<Vector>& protocol_vectors();
const Vector& vector_named(const std::string& name);

/// gtest prints a case by its vector's name and variant.
inline void PrintTo(const Case& c, std::ostream* os) {
  *os << c.vector.name << " on " << variant_name(c.variant);
}

/// Every (vector, variant) pair the file lists, filtered by keep.
std::vector<Case> cases(bool (*keep)(const Vector&, Variant));

/// True when actual matches expected with the "<number>", "<float>", "<int>", "<bool>"
/// wildcards; else why.
bool json_matches(const JsonValue& actual, const JsonValue& expected, std::string& why);

/// Feeds chunks into a fresh board (after 1 s of idle running) and returns its replies; idles
/// 1.5 s more when after_idle.
std::vector<std::string> run_board(const std::vector<std::string>& chunks, bool extensions,
                                   bool after_idle, Variant variant = Variant::kGritsbotX);

}  // namespace gritsbot_sim::test
