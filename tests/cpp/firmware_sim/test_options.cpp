// SPDX-License-Identifier: MIT
#include <gtest/gtest.h>

#include "gritsbot_sim/options.hpp"

namespace gritsbot_sim {
namespace {

TEST(Options, DefaultsMatchTheSpecification) {
  const Options o = parse_options({"--robots", "3"});
  ASSERT_EQ(o.poses.size(), 3u);
  EXPECT_DOUBLE_EQ(o.poses[2].x, 0.6);
  EXPECT_EQ(o.profile, "gritsbot-x");
  EXPECT_DOUBLE_EQ(o.time_scale, 1.0);
  EXPECT_DOUBLE_EQ(o.tracker_rate, 100.0);
  EXPECT_FALSE(o.extensions) << "the default emulator is a real board";
  EXPECT_EQ(o.board, Variant::kGritsbotX);
  EXPECT_DOUBLE_EQ(o.boot_time, 2.56);
  EXPECT_EQ(o.wheel_model, WheelModel::kLag);
  EXPECT_DOUBLE_EQ(o.faults[1].reopen_after, 0.5);
}

TEST(Options, TheBoardImpliesProfileWheelModelAndBootTime) {
  const Options g = parse_options({"--board", "gternal"});
  EXPECT_EQ(g.board, Variant::kGternal);
  EXPECT_EQ(g.profile, "gternal");
  EXPECT_EQ(g.wheel_model, WheelModel::kPi);
  EXPECT_DOUBLE_EQ(g.boot_time, 5.12);
  const Options x3 = parse_options({"--board", "gritsbot-x3", "--boot-time", "0.2", "--profile",
                                    "gritsbot", "--wheel-model", "pi", "--extensions"});
  EXPECT_EQ(x3.board, Variant::kGritsbotX3);
  EXPECT_EQ(x3.profile, "gritsbot");
  EXPECT_EQ(x3.wheel_model, WheelModel::kPi);
  EXPECT_DOUBLE_EQ(x3.boot_time, 0.2);
  EXPECT_TRUE(x3.extensions);
  EXPECT_FALSE(parse_options({"--extensions", "--no-extensions"}).extensions);
}

TEST(Options, PerRobotFaultOverridesTheAllRobotsValue) {
  const Options o = parse_options(
      {"--robots", "2", "--drop-rate", "1:0.5", "--drop-rate", "0.1", "--reply-delay", "0.2"});
  EXPECT_DOUBLE_EQ(o.faults[0].drop_rate, 0.1);
  EXPECT_DOUBLE_EQ(o.faults[1].drop_rate, 0.5);
  EXPECT_DOUBLE_EQ(o.faults[1].reply_delay, 0.2);
  const Options m = parse_options({"--robots", "2", "--ignore-motion-after", "1:0.75"});
  EXPECT_FALSE(m.faults[0].ignore_motion_after.has_value());
  EXPECT_DOUBLE_EQ(m.faults[1].ignore_motion_after.value_or(-1.0), 0.75);
  EXPECT_DOUBLE_EQ(parse_options({"--dtr-low-after", "2"}).faults[0].dtr_low_after.value_or(-1), 2);
}

TEST(Options, PosesAreGivenInRobotOrder) {
  const Options o = parse_options({"--robots", "2", "--pose", "0.1,0.2,0.3", "--pose", "-1,0,3"});
  EXPECT_DOUBLE_EQ(o.poses[0].y, 0.2);
  EXPECT_DOUBLE_EQ(o.poses[1].x, -1.0);
}

TEST(Options, BadValuesAreUsageErrors) {
  for (const std::vector<std::string>& bad :
       std::vector<std::vector<std::string>>{{"--robots", "0"},
                                             {"--robots"},
                                             {"--time-scale", "nan"},
                                             {"--time-scale", "0"},
                                             {"--pose", "1,2"},
                                             {"--profile", "gternal-x"},
                                             {"--board", "gternal", "--dtr-low-after", "1"},
                                             {"--board", "gritsbot"},
                                             {"--boot-time", "-1"},
                                             {"--wheel-model", "pid"},
                                             {"--drop-rate", "1.5"},
                                             {"--drop-rate", "3:0.5"},
                                             {"--bogus"}}) {
    EXPECT_THROW(parse_options(bad), UsageError) << bad[0];
  }
}

}  // namespace
}  // namespace gritsbot_sim
