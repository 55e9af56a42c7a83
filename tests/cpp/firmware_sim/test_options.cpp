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
  EXPECT_TRUE(o.extensions);
  EXPECT_DOUBLE_EQ(o.faults[1].reopen_after, 0.5);
}

TEST(Options, PerRobotFaultOverridesTheAllRobotsValue) {
  const Options o = parse_options(
      {"--robots", "2", "--drop-rate", "1:0.5", "--drop-rate", "0.1", "--reply-delay", "0.2"});
  EXPECT_DOUBLE_EQ(o.faults[0].drop_rate, 0.1);
  EXPECT_DOUBLE_EQ(o.faults[1].drop_rate, 0.5);
  EXPECT_DOUBLE_EQ(o.faults[1].reply_delay, 0.2);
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
                                             {"--profile", "gternal"},
                                             {"--wheel-model", "pid"},
                                             {"--drop-rate", "1.5"},
                                             {"--drop-rate", "3:0.5"},
                                             {"--bogus"}}) {
    EXPECT_THROW(parse_options(bad), UsageError) << bad[0];
  }
}

}  // namespace
}  // namespace gritsbot_sim
