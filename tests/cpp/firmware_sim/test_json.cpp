// SPDX-License-Identifier: MIT
#include <gtest/gtest.h>

#include <cmath>

#include "gritsbot_sim/json.hpp"

namespace gritsbot_sim {
namespace {

TEST(Json, ParsesTheRealHostsRequest) {
  const auto v = parse_json(
      R"({"request": ["read","write"], "iface": ["batt_volt","motor"], "body": [{}, {"v": 0.1, "w": -2e-1}]})");
  ASSERT_TRUE(v.has_value());
  const JsonValue& body = v->find("body")->as_array()[1];
  EXPECT_DOUBLE_EQ(body.find("v")->as_number(), 0.1);
  EXPECT_DOUBLE_EQ(body.find("w")->as_number(), -0.2);
  EXPECT_FALSE(body.find("v")->is_integral());
}

TEST(Json, RejectsWhatIsNotJson) {
  for (const char* bad : {"{", "{]", "{\"a\":}", "{\"a\":01}", "{\"a\":1.}", "{\"a\":.5}",
                          "{\"a\":+1}", "{'a':1}", "{\"a\":1,}", "[1,]", "{\"a\":tru}",
                          "{\"a\":\"\\x\"}", "{\"a\":\"\t\"}", "{} {}", "{\"\xc3\xa9\":1}", ""}) {
    EXPECT_FALSE(parse_json(bad).has_value()) << bad;
  }
}

TEST(Json, AcceptsPythonsNonFiniteTokensAndOverflow) {
  const auto v = parse_json(R"([NaN, Infinity, -Infinity, 1e999, -1e999, 1e-999])");
  ASSERT_TRUE(v.has_value());
  const auto& a = v->as_array();
  EXPECT_TRUE(std::isnan(a[0].as_number()));
  EXPECT_EQ(a[1].as_number(), INFINITY);
  EXPECT_EQ(a[2].as_number(), -INFINITY);
  EXPECT_EQ(a[3].as_number(), INFINITY);
  EXPECT_EQ(a[4].as_number(), -INFINITY);
  EXPECT_EQ(a[5].as_number(), 0.0);
}

TEST(Json, DecodesEscapes) {
  const auto v = parse_json(R"(["a\"b\\c\/\n\u0041\u00e9"])");
  ASSERT_TRUE(v.has_value());
  EXPECT_EQ(v->as_array()[0].as_string(), "a\"b\\c/\nA\xc3\xa9");
}

TEST(Json, DepthLimitCountsObjectsAndArrays) {
  std::string ok = std::string(16, '[') + std::string(16, ']');
  std::string deep = std::string(17, '[') + std::string(17, ']');
  EXPECT_TRUE(parse_json(ok).has_value());
  EXPECT_FALSE(parse_json(deep).has_value());
}

TEST(Json, FirstDuplicateKeyWins) {
  const auto v = parse_json(R"({"a":1,"a":2})");
  ASSERT_TRUE(v.has_value());
  EXPECT_EQ(v->find("a")->as_number(), 1.0);
}

TEST(Json, SerialisesCompactly) {
  const auto v = parse_json(R"({ "a" : [ 1 , 2.5 , true , null , "x\"" ] })");
  ASSERT_TRUE(v.has_value());
  EXPECT_EQ(to_json(*v), R"({"a":[1,2.5,true,null,"x\""]})");
}

}  // namespace
}  // namespace gritsbot_sim
