// SPDX-License-Identifier: MIT
// Every vector of tests/data/protocol_vectors.json: whole, as its recorded chunks, byte by byte,
// and glued to a neighbour.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "vectors.hpp"

namespace gritsbot_sim::test {
namespace {

void expect_replies(const std::vector<std::string>& actual,
                    const std::vector<JsonValue>& expected) {
  ASSERT_EQ(actual.size(), expected.size()) << "number of replies";
  for (std::size_t i = 0; i < actual.size(); ++i) {
    EXPECT_EQ(actual[i].find_first_of(" \n\r\t"), std::string::npos)
        << "reply is not compact: " << actual[i];
    const std::optional<JsonValue> parsed = parse_json(actual[i]);
    ASSERT_TRUE(parsed.has_value()) << "reply is not JSON: " << actual[i];
    std::string why;
    EXPECT_TRUE(json_matches(*parsed, expected[i], why)) << actual[i] << ": " << why;
  }
}

class ProtocolVector : public ::testing::TestWithParam<Case> {};
class ChunkedVector : public ::testing::TestWithParam<Case> {};
class SplitVector : public ::testing::TestWithParam<Case> {};
class GlueableVector : public ::testing::TestWithParam<Case> {};
class SingleReplyVector : public ::testing::TestWithParam<Case> {};

TEST_P(ProtocolVector, AnsweredWhenSentWhole) {
  const auto& [v, variant] = GetParam();
  expect_replies(run_board({v.bytes}, v.extensions, v.reply_after_idle, variant), v.replies);
}

TEST_P(ChunkedVector, AnsweredWhenSentInItsChunks) {
  const auto& [v, variant] = GetParam();
  expect_replies(run_board(v.chunks, v.extensions, v.reply_after_idle, variant), v.replies);
}

TEST_P(SplitVector, AnsweredWhenSplitByteByByte) {
  const auto& [v, variant] = GetParam();
  std::vector<std::string> bytes;
  for (const char c : v.bytes) bytes.emplace_back(1, c);
  expect_replies(run_board(bytes, v.extensions, v.reply_after_idle, variant), v.replies);
}

TEST_P(GlueableVector, AnsweredWhenGluedToNeighbours) {
  // The USB board answers glued requests in turn (a UART board clears them: see the vectors).
  const auto& [v, variant] = GetParam();
  const Vector& other = vector_named("read_charge_status");
  std::vector<JsonValue> expected = other.replies;
  expected.insert(expected.end(), v.replies.begin(), v.replies.end());
  expected.insert(expected.end(), other.replies.begin(), other.replies.end());
  expect_replies(run_board({other.bytes + v.bytes + other.bytes}, v.extensions, false, variant),
                 expected);
  // The same bytes, with the glue points falling inside single reads of 7 bytes.
  const std::string all = other.bytes + v.bytes + other.bytes;
  std::vector<std::string> chunks;
  for (std::size_t i = 0; i < all.size(); i += 7) chunks.push_back(all.substr(i, 7));
  expect_replies(run_board(chunks, v.extensions, false, variant), expected);
}

TEST_P(SingleReplyVector, RepliesOnlyOnceTheMessageIsComplete) {
  const auto& [v, variant] = GetParam();
  const std::size_t last = v.bytes.find_last_of('}');
  ASSERT_NE(last, std::string::npos);
  EXPECT_TRUE(run_board({v.bytes.substr(0, last)}, v.extensions, false, variant).empty());
}

std::string case_name(const ::testing::TestParamInfo<Case>& info) {
  std::string name = info.param.vector.name + "_" + std::string(variant_name(info.param.variant));
  for (char& c : name) {
    if (c == '-') c = '_';
  }
  return name;
}

INSTANTIATE_TEST_SUITE_P(Vectors, ProtocolVector,
                         ::testing::ValuesIn(cases([](const Vector&, Variant) { return true; })),
                         case_name);
INSTANTIATE_TEST_SUITE_P(Vectors, ChunkedVector,
                         ::testing::ValuesIn(cases([](const Vector& v, Variant) {
                           return !v.chunks.empty();
                         })),
                         case_name);
INSTANTIATE_TEST_SUITE_P(Vectors, SplitVector,
                         ::testing::ValuesIn(cases([](const Vector& v, Variant variant) {
                           // Byte by byte, a UART board reads every byte on its own: nothing is
                           // cleared, so vectors that show a clear do not hold that way.
                           return v.split_invariant || variant == Variant::kGritsbotX;
                         })),
                         case_name);
// An unfinished message swallows whatever follows it, so those vectors are not glued; a vector
// that holds only on a fresh board cannot follow another request.
INSTANTIATE_TEST_SUITE_P(Vectors, GlueableVector,
                         ::testing::ValuesIn(cases([](const Vector& v, Variant variant) {
                           return variant == Variant::kGritsbotX && !v.reply_after_idle &&
                                  !v.fresh_board && v.split_invariant;
                         })),
                         case_name);
INSTANTIATE_TEST_SUITE_P(Vectors, SingleReplyVector,
                         ::testing::ValuesIn(cases([](const Vector& v, Variant) {
                           return v.replies.size() == 1 && !v.reply_after_idle &&
                                  v.split_invariant && v.bytes.size() > 0 && v.bytes[0] == '{';
                         })),
                         case_name);

TEST(ProtocolVectorFile, HasAtLeastTwentyFiveUniquelyNamedVectors) {
  const auto& vectors = protocol_vectors();
  EXPECT_GE(vectors.size(), 25u);
  for (std::size_t i = 0; i < vectors.size(); ++i) {
    for (std::size_t j = i + 1; j < vectors.size(); ++j) {
      EXPECT_NE(vectors[i].name, vectors[j].name);
    }
  }
}

}  // namespace
}  // namespace gritsbot_sim::test
