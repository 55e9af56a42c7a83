// SPDX-License-Identifier: MIT
// A bounded random run of the libFuzzer target's idea: random and mutated bytes in random chunks.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "gritsbot_sim/board.hpp"
#include "gritsbot_sim/json.hpp"
#include "vectors.hpp"

namespace gritsbot_sim {
namespace {

std::string mutate(std::string s, std::mt19937_64& rng) {
  std::uniform_int_distribution<int> byte(0, 255);
  std::uniform_int_distribution<int> op(0, 5);
  const int edits = 1 + static_cast<int>(rng() % 4);
  for (int e = 0; e < edits && !s.empty(); ++e) {
    const std::size_t pos = rng() % s.size();
    switch (op(rng)) {
      case 0:
        s[pos] = static_cast<char>(byte(rng));
        break;
      case 1:
        s.insert(pos, 1, "{}[]\",:\\"[rng() % 8]);
        break;
      case 2:
        s.erase(pos, 1 + rng() % 8);
        break;
      case 3:
        s.insert(pos, s.substr(0, rng() % s.size()));
        break;
      case 4:
        s[pos] = "0123456789-.eE"[rng() % 14];
        break;
      default:
        s.insert(pos, std::string(rng() % 3000, "{\"x"[rng() % 3]));
        break;
    }
  }
  return s;
}

void check_reply(const std::string& reply) {
  const std::optional<JsonValue> parsed = parse_json(reply);
  ASSERT_TRUE(parsed.has_value()) << reply;
  const JsonValue* status = parsed->find("status");
  const JsonValue* body = parsed->find("body");
  ASSERT_TRUE(status && status->is_array() && body && body->is_array()) << reply;
  ASSERT_LE(status->as_array().size(), body->as_array().size()) << reply;
  for (const JsonValue& s : status->as_array()) ASSERT_EQ(s.as_number(), 1.0);
}

TEST(Fuzz, TwoHundredThousandRandomAndMutatedChunksNeverCrashOrGrowTheBuffer) {
  std::mt19937_64 rng(20240613);
  const auto& vectors = test::protocol_vectors();
  BoardConfig config;
  Board board(config);
  double t = 0.0;
  std::string reply;
  std::string pending;
  std::size_t replies = 0;
  for (int i = 0; i < 200000; ++i) {
    if (pending.empty()) {
      const int kind = static_cast<int>(rng() % 4);
      if (kind == 0) {
        pending.resize(1 + rng() % 128);
        for (char& c : pending) c = static_cast<char>(rng() & 0xFF);
      } else {
        pending = vectors[rng() % vectors.size()].bytes;
        if (kind != 3) pending = mutate(pending, rng);
      }
    }
    const std::size_t n = std::min<std::size_t>(pending.size(), 1 + rng() % 64);
    board.receive(std::string_view(pending).substr(0, n));
    pending.erase(0, n);
    (void)parse_json(std::string_view(pending).substr(0, n));
    t += (rng() % 16 == 0) ? 1.2 : 0.001 * static_cast<double>(rng() % 5);
    board.advance_to(t);
    ASSERT_LE(board.framer().buffered(), Framer::kMaxMessage);
    while (board.pop_reply(reply)) {
      ++replies;
      check_reply(reply);
      if (HasFatalFailure()) return;
    }
    ASSERT_LE(std::fabs(board.wheel_speeds().left), config.profile.wheel_limit);
    ASSERT_TRUE(std::isfinite(board.wheel_speeds().right));
  }
  EXPECT_GT(replies, 1000u) << "the run exercised the request handlers";
}

TEST(Fuzz, UnconsumedRepliesAreBounded) {
  Board board;
  const std::string request = R"({"request":["read"],"iface":["batt_volt"],"body":[{}]})";
  for (int i = 0; i < 10000; ++i) board.receive(request);
  EXPECT_LE(board.pending_replies(), 256u);
}

TEST(Fuzz, DeepNestingIsRejectedWithoutRecursingDeeply) {
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  EXPECT_FALSE(parse_json(deep).has_value());
  Board board;
  board.receive("{\"a\":" + std::string(1000, '[') + std::string(1000, ']') + "}");
  std::string reply;
  ASSERT_TRUE(board.pop_reply(reply));
  EXPECT_EQ(reply, R"({"status":[],"body":[]})");
}

}  // namespace
}  // namespace gritsbot_sim
