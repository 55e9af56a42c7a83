// SPDX-License-Identifier: MIT
// Firmware behaviour of one Board: watchdog, wheel loop, limits, encoders, battery, pose.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "gritsbot_sim/board.hpp"
#include "gritsbot_sim/json.hpp"
#include "gritsbot_sim/robot_sim.hpp"

namespace gritsbot_sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string motor(double v, double w) {
  return R"({"request":["write"],"iface":["motor"],"body":[{"v":)" + std::to_string(v) +
         R"(,"w":)" + std::to_string(w) + "}]}";
}

std::string wheels(double left, double right) {
  return R"({"request":["write"],"iface":["wheels"],"body":[{"left":)" + std::to_string(left) +
         R"(,"right":)" + std::to_string(right) + "}]}";
}

std::string read(const std::string& iface) {
  return R"({"request":["read"],"iface":[")" + iface + R"("],"body":[{}]})";
}

/// Sends request at the board's current time and returns the single reply, parsed.
JsonValue transact(Board& board, const std::string& request) {
  board.receive(request);
  std::string reply;
  EXPECT_TRUE(board.pop_reply(reply));
  std::string extra;
  EXPECT_FALSE(board.pop_reply(extra)) << "more than one reply";
  std::optional<JsonValue> parsed = parse_json(reply);
  EXPECT_TRUE(parsed.has_value()) << reply;
  return parsed.value_or(JsonValue());
}

double read_number(Board& board, const std::string& iface) {
  const JsonValue reply = transact(board, read(iface));
  return reply.find("body")->as_array().at(0).find(iface)->as_number();
}

bool moving(const Board& b) {
  return b.wheel_speeds().left != 0.0 || b.wheel_speeds().right != 0.0;
}

TEST(Watchdog, BoardStartsBraked) {
  Board board;
  board.advance_to(2.0);
  EXPECT_TRUE(board.braked());
  EXPECT_FALSE(moving(board));
}

TEST(Watchdog, StopsExactly500msAfterTheLastWrite) {
  Board board;
  board.advance_to(1.003);
  transact(board, motor(0.1, 0.0));
  board.advance_to(1.003 + 0.499);
  EXPECT_TRUE(moving(board));
  EXPECT_FALSE(board.braked());
  board.advance_to(1.003 + 0.5);
  EXPECT_TRUE(board.braked());
  EXPECT_FALSE(moving(board));
  EXPECT_EQ(board.set_points().left, 0.0);
  EXPECT_EQ(board.set_points().right, 0.0);
  board.advance_to(3.0);
  EXPECT_FALSE(moving(board)) << "stays stopped without a new write";
}

TEST(Watchdog, ReadsDoNotFeedIt) {
  Board board;
  board.advance_to(1.0);
  transact(board, motor(0.1, 0.0));
  for (double t = 1.05; t < 1.5; t += 0.05) {
    board.advance_to(t);
    transact(board, read("batt_volt"));
    transact(board, read("encoders"));
  }
  board.advance_to(1.5);
  EXPECT_TRUE(board.braked());
  EXPECT_FALSE(moving(board));
}

TEST(Watchdog, WritesEvery400msKeepTheRobotMoving) {
  Board board;
  board.advance_to(1.0);
  transact(board, motor(0.1, 0.0));
  for (double t = 1.4; t < 5.0; t += 0.4) {
    board.advance_to(t);
    // An LED write feeds the watchdog as well as a motor write.
    transact(board, R"({"request":["write"],"iface":["left_led"],"body":[{"rgb":[1,2,3]}]})");
    EXPECT_TRUE(moving(board)) << "t=" << t;
  }
}

TEST(Watchdog, EveryWriteEntryFeedsItRecognisedOrNot) {
  // The firmware resets its timeout after the iface chain for every write entry: a real board
  // sent nidmpc's wheels (unknown to it) keeps driving on its last motor set-point.
  for (const Variant variant : {Variant::kGritsbotX, Variant::kGritsbotX3, Variant::kGternal}) {
    BoardConfig config;
    config.variant = variant;
    config.extensions = false;
    Board board(config);
    board.advance_to(1.0);
    transact(board, motor(0.1, 0.0));
    double last = 1.0;
    for (int i = 1; i <= 9; ++i) {
      last = 1.0 + 0.3 * i;
      board.advance_to(last);
      const JsonValue reply = transact(board, wheels(0.0, 0.0));
      EXPECT_TRUE(reply.find("status")->as_array().empty()) << "wheels is unknown";
      EXPECT_TRUE(moving(board)) << variant_name(variant) << " t=" << last;
    }
    board.advance_to(last + 0.5);
    EXPECT_TRUE(board.braked()) << "and stops 0.5 s after the last of them";
  }
}

TEST(Faults, IgnoredMotionIsAcknowledgedKeepsTheSetPointAndFeedsTheWatchdog) {
  Board board;
  board.advance_to(1.0);
  transact(board, motor(0.1, 0.0));
  const WheelPair driving = board.set_points();
  board.ignore_motion();
  board.advance_to(1.2);
  const JsonValue reply = transact(board, motor(0.0, 0.0));
  EXPECT_EQ(reply.find("status")->as_array().size(), 1u) << "acknowledged";
  EXPECT_EQ(board.set_points().left, driving.left);
  EXPECT_EQ(board.set_points().right, driving.right);
  board.advance_to(1.2 + 0.499);
  EXPECT_TRUE(moving(board)) << "the ignored write still fed the watchdog";
  board.advance_to(1.2 + 0.5);
  EXPECT_TRUE(board.braked());
  EXPECT_FALSE(moving(board));
}

TEST(Watchdog, DoesNotRunWhileAMessageIsHalfReceived) {
  // loop() is blocked in parseObject while bytes keep coming (each may wait 1 s).
  Board board;
  board.advance_to(1.0);
  transact(board, motor(0.1, 0.0));
  board.advance_to(1.4);
  board.receive(R"({"request":["read"],)");
  board.advance_to(1.8);
  board.receive(R"("iface":["batt_volt"],)");
  board.advance_to(2.3);
  EXPECT_FALSE(board.braked()) << "1.3 s after the last write, the parse still open";
  board.receive(R"("body":[{}]})");
  EXPECT_TRUE(board.braked()) << "checked as soon as the parse returns";
}

TEST(Variants, ZeroCommandBrakesOnXCoastsOnUartBoards) {
  for (const Variant variant : {Variant::kGritsbotX, Variant::kGritsbotX3, Variant::kGternal}) {
    BoardConfig config;
    config.variant = variant;
    config.profile = default_profile(variant);
    config.wheel_model = default_wheel_model(variant);
    Board board(config);
    board.advance_to(1.0);
    transact(board, motor(0.1, 0.0));
    board.advance_to(1.4);
    ASSERT_GT(board.wheel_speeds().left, 5.0);
    transact(board, motor(0.0, 0.0));
    board.advance_to(1.415);
    if (variant == Variant::kGritsbotX) {
      EXPECT_EQ(board.wheel_speeds().left, 0.0) << "brake()";
    } else {
      EXPECT_GT(board.wheel_speeds().left, 0.5) << "noMotion(): the wheel runs down";
    }
    board.advance_to(1.6);
    EXPECT_EQ(board.wheel_speeds().left, 0.0) << variant_name(variant);
  }
}

TEST(Variants, GternalIgnoresATinyTurnAtStandstill) {
  BoardConfig config;
  config.variant = Variant::kGternal;
  config.profile = gternal_profile();
  config.wheel_model = WheelModel::kPi;
  Board board(config);
  board.advance_to(1.0);
  transact(board, motor(0.0, 0.009));
  board.advance_to(1.3);
  EXPECT_FALSE(moving(board)) << "|w| < 0.01: no motion";
  transact(board, motor(0.0, 0.5));
  board.advance_to(1.5);
  EXPECT_TRUE(moving(board));
}

TEST(Variants, BootSilenceAndUsbBoardReadsWhatCameMeanwhile) {
  for (const Variant variant : {Variant::kGritsbotX, Variant::kGritsbotX3}) {
    BoardConfig config;
    config.variant = variant;
    config.boot_time = 2.56;
    Board board(config);
    board.advance_to(1.0);
    board.receive(read("charge_status"));
    std::string reply;
    EXPECT_FALSE(board.pop_reply(reply)) << "silent while booting";
    board.advance_to(2.6);
    EXPECT_EQ(board.pop_reply(reply), variant == Variant::kGritsbotX) << variant_name(variant);
    EXPECT_EQ(transact(board, read("charge_status")).find("status")->as_array().size(), 1u);
  }
}

TEST(Variants, FastChargeStopsServingAndKeepsFollowingTheLastCommand) {
  BoardConfig config;
  config.variant = Variant::kGternal;
  config.profile = gternal_profile();
  config.wheel_model = WheelModel::kPi;
  Board board(config);
  board.advance_to(1.0);
  transact(board, motor(0.1, 0.0));
  const JsonValue reply =
      transact(board, R"({"request":["write"],"iface":["fast_charge"],"body":[{}]})");
  EXPECT_EQ(reply.find("status")->as_array().size(), 1u);
  EXPECT_TRUE(board.fast_charging());
  board.advance_to(3.0);
  board.receive(read("batt_volt"));
  std::string none;
  EXPECT_FALSE(board.pop_reply(none)) << "the loop no longer reads serial";
  EXPECT_TRUE(moving(board)) << "and no longer runs the watchdog: the ISR follows v, w";
}

TEST(Variants, ReadsOfEachFirmware) {
  BoardConfig x;
  Board board_x(x);
  EXPECT_TRUE(transact(board_x, read("bus_volt")).find("status")->as_array().empty());
  BoardConfig g;
  g.variant = Variant::kGternal;
  Board board_g(g);
  EXPECT_EQ(read_number(board_g, "power"), std::round(read_number(board_g, "power") / 10) * 10);
  const JsonValue d = transact(board_g, read("distances"));
  EXPECT_EQ(d.find("body")->as_array().at(0).find("distances")->as_array().size(), 7u);
}

TEST(Numbers, WrittenAsArduinoJson5WritesFloats) {
  const std::pair<double, const char*> cases[] = {{2410.0, "2410"},
                                                  {4.187, "4.187"},
                                                  {0.5, "0.5"},
                                                  {-1.25, "-1.25"},
                                                  {0.0, "0"},
                                                  {1e8, "1e8"},
                                                  {4.1806451, "4.180645"},
                                                  {std::nan(""), "NaN"},
                                                  {-INFINITY, "-Infinity"}};
  for (const auto& [value, text] : cases) {
    std::string out;
    append_arduinojson_float(out, value);
    EXPECT_EQ(out, text) << value;
  }
}

TEST(ParsePool, IsAMemoryPoolNotAByteCount) {
  std::string many = R"({"request":[)";
  std::string ifaces = R"("iface":[)";
  std::string bodies = R"("body":[)";
  for (int i = 0; i < 60; ++i) {
    many += std::string(i ? "," : "") + R"("read")";
    ifaces += std::string(i ? "," : "") + R"("charge_status")";
    bodies += std::string(i ? "," : "") + "{}";
  }
  many += "]," + ifaces + "]," + bodies + "]}";
  ASSERT_LT(many.size(), 2048u);
  Board board;
  EXPECT_TRUE(transact(board, many).find("body")->as_array().empty()) << "pool overflow";
  const std::string padded =
      R"({"request":["read"],)" + std::string(3000, ' ') + R"("iface":["batt_volt"],"body":[{}]})";
  EXPECT_EQ(transact(board, padded).find("status")->as_array().size(), 1u) << "spaces are free";
}

TEST(Watchdog, WriteAfterBrakeStartsFromRest) {
  Board board;
  board.advance_to(1.0);
  transact(board, motor(0.1, 0.0));
  board.advance_to(2.0);
  ASSERT_FALSE(moving(board));
  transact(board, motor(0.1, 0.0));
  EXPECT_FALSE(board.braked());
  board.advance_to(2.2);
  EXPECT_TRUE(moving(board));
}

class WheelModels : public ::testing::TestWithParam<WheelModel> {};

TEST_P(WheelModels, SlewLimitRespectedOnFullReversal) {
  BoardConfig config;
  config.wheel_model = GetParam();
  Board board(config);
  const double limit = config.profile.wheel_limit;
  const WheelParams params;
  double prev_speed = 0.0;
  double prev_command = 0.0;
  double t = 0.0;
  // Full forward, then full reverse, feeding the watchdog every 0.1 s.
  for (int step = 0; step < 200; ++step) {
    if (step % 10 == 0) transact(board, step < 100 ? wheels(100.0, 100.0) : wheels(-100, -100));
    t += Board::kTick;
    board.advance_to(t);
    const double speed = board.wheel_speeds().left;
    const double command = board.wheel_commands().left;
    if (GetParam() == WheelModel::kLag) {
      const double slew = limit * WheelParams::kPwmSlew / WheelParams::kPwmMax;
      EXPECT_LE(std::fabs(speed - prev_speed), slew + 1e-12) << "tick " << step;
      EXPECT_LE(std::fabs(command - prev_command), slew + 1e-12) << "tick " << step;
    } else {
      EXPECT_LE(std::fabs(command - prev_command), WheelParams::kPwmSlew + 1e-9) << "tick " << step;
    }
    EXPECT_LE(std::fabs(speed), limit + 1e-12);
    prev_speed = speed;
    prev_command = command;
  }
  EXPECT_NEAR(board.wheel_speeds().left, -limit, 0.02 * limit) << "reaches the limit";
}

TEST_P(WheelModels, WheelLimitRespectedForHugeCommands) {
  BoardConfig config;
  config.wheel_model = GetParam();
  Board board(config);
  const double limit = config.profile.wheel_limit;
  for (int i = 0; i < 20; ++i) {
    transact(board, R"({"request":["write"],"iface":["motor"],"body":[{"v":0.0,"w":-1e300}]})");
    board.advance_to(0.1 * (i + 1));
    EXPECT_LE(std::fabs(board.wheel_speeds().left), limit);
    EXPECT_LE(std::fabs(board.wheel_speeds().right), limit);
  }
  EXPECT_EQ(board.set_points().left, limit);
  EXPECT_EQ(board.set_points().right, -limit);
  EXPECT_NEAR(board.wheel_speeds().left, limit, 0.02 * limit);
  EXPECT_NEAR(board.wheel_speeds().right, -limit, 0.02 * limit);
}

TEST_P(WheelModels, WheelSpeedsSettleOnTheSetPointWithin300ms) {
  BoardConfig config;
  config.wheel_model = GetParam();
  Board board(config);
  transact(board, wheels(5.0, -3.0));
  board.advance_to(0.3);
  EXPECT_NEAR(board.wheel_speeds().left, 5.0, 0.05);
  EXPECT_NEAR(board.wheel_speeds().right, -3.0, 0.05);
}

INSTANTIATE_TEST_SUITE_P(Board, WheelModels, ::testing::Values(WheelModel::kLag, WheelModel::kPi),
                         [](const ::testing::TestParamInfo<WheelModel>& info) {
                           return std::string(info.param == WheelModel::kLag ? "Lag" : "Pi");
                         });

TEST(WheelLoop, RunsAt100Hz) {
  Board board;
  board.advance_to(1.0);
  EXPECT_EQ(board.ticks(), 100u);
}

TEST(WheelLoop, MotorMapsToWheelsByTheKinematics) {
  Board board;
  transact(board, motor(0.1, 0.0));
  EXPECT_NEAR(board.set_points().left, 0.1 / 0.016, 1e-12);
  EXPECT_NEAR(board.set_points().right, 0.1 / 0.016, 1e-12);
  transact(board, motor(0.0, 1.0));
  EXPECT_NEAR(board.set_points().right, 0.105 / 2 / 0.016, 1e-12);
  EXPECT_NEAR(board.set_points().left, -0.105 / 2 / 0.016, 1e-12);
}

TEST(WheelLoop, UnextendedBoardIgnoresWheelsWrites) {
  BoardConfig config;
  config.extensions = false;
  Board board(config);
  const JsonValue reply = transact(board, wheels(5.0, 5.0));
  EXPECT_TRUE(reply.find("status")->as_array().empty());
  board.advance_to(0.3);
  EXPECT_FALSE(moving(board));
}

TEST(Encoders, CountAsTheWheelsTurn) {
  Board board;
  double t = 0.0;
  const double per_rad = 28.0 * 100.37 / (2.0 * kPi);
  double angle_left = 0.0;
  double angle_right = 0.0;
  for (int step = 0; step < 300; ++step) {
    if (step % 10 == 0) transact(board, wheels(6.0, -2.0));
    const double wl = board.wheel_speeds().left;
    const double wr = board.wheel_speeds().right;
    t = (step + 1) * Board::kTick;  // exactly the board's tick times
    board.advance_to(t);
    angle_left += wl * Board::kTick;  // speeds are constant between ticks
    angle_right += wr * Board::kTick;
  }
  const JsonValue reply = transact(board, read("encoders"));
  const JsonValue& counts = *reply.find("body")->as_array().at(0).find("encoders");
  ASSERT_EQ(counts.as_array().size(), 2u);
  EXPECT_TRUE(counts.as_array()[0].is_integral());
  EXPECT_EQ(counts.as_array()[0].as_number(), std::llround(angle_left * per_rad));
  EXPECT_EQ(counts.as_array()[1].as_number(), std::llround(angle_right * per_rad));
  // About 3 s at 6 rad/s: 18 rad, minus the ramp; backwards wheel counts down.
  EXPECT_GT(counts.as_array()[0].as_number(), 17.0 * per_rad);
  EXPECT_LT(counts.as_array()[1].as_number(), -5.0 * per_rad);
}

TEST(Encoders, OneWheelRevolutionIs2810Counts) {
  Board board;
  // Turn until exactly one revolution has accumulated, checking the count at that moment.
  transact(board, wheels(5.0, 5.0));
  double t = 0.0;
  while (board.wheel_angles().left < 2.0 * kPi) {
    t += 0.001;
    if (std::fmod(t, 0.2) < 0.001) transact(board, wheels(5.0, 5.0));
    board.advance_to(t);
  }
  const std::int64_t counts = board.encoder_counts()[0];
  EXPECT_NEAR(static_cast<double>(counts), 2810.36, 3.0);
}

TEST(Battery, DischargesUnderLoad) {
  Board board;
  const double v0 = read_number(board, "batt_volt");
  EXPECT_NEAR(v0, 4.2 - 0.15 * 0.12, 0.002);
  double t = 0.0;
  for (t = 0.0; t < 1.0; t += 0.25) {
    transact(board, wheels(12.5, 12.5));
    board.advance_to(t + 0.25);
  }
  const double loaded_start = read_number(board, "batt_volt");
  EXPECT_LT(loaded_start, v0) << "load drops the terminal voltage";
  for (t = 1.0; t < 1800.0; t += 0.25) {
    transact(board, wheels(12.5, 12.5));
    board.advance_to(t + 0.25);
  }
  const double loaded_end = read_number(board, "batt_volt");
  EXPECT_LT(loaded_end, loaded_start - 0.01) << "half an hour at full speed drains the cell";
  EXPECT_GT(loaded_end, 3.5) << "but only slowly";
  EXPECT_LT(board.battery().soc(), 0.9);
}

TEST(Battery, InaReadingsAreConsistent) {
  BoardConfig config;
  config.variant = Variant::kGritsbotX3;  // the GRITSbot X has no INA260
  Board board(config);
  transact(board, wheels(8.0, -4.0));
  board.advance_to(0.4);
  const double volts = read_number(board, "batt_volt");
  const double millivolts = read_number(board, "bus_volt");
  const double milliamps = read_number(board, "bus_current");
  const double milliwatts = read_number(board, "power");
  // Within the quantisation: 4.3 mV per ADC step, 1.25 mV/mA and 10 mW per INA260 step.
  EXPECT_NEAR(millivolts, volts * 1000.0, 2.2 + 0.7);
  EXPECT_EQ(std::fmod(millivolts, 1.25), 0.0);
  EXPECT_NEAR(milliamps, 150.0 + 20.0 * 12.0, 0.7);
  EXPECT_NEAR(milliwatts, millivolts * milliamps / 1000.0, 5.0 + 0.5);
  EXPECT_EQ(std::fmod(milliwatts, 10.0), 0.0);
}

TEST(Battery, ChargingBoardReportsChargeStatusAndCharges) {
  BoardConfig config;
  config.charging = true;
  config.battery_soc = 0.5;
  Board board(config);
  const JsonValue reply = transact(board, read("charge_status"));
  EXPECT_TRUE(reply.find("body")->as_array().at(0).find("charge_status")->as_bool());
  board.advance_to(600.0);
  EXPECT_GT(board.battery().soc(), 0.5);
}

TEST(Framer, IdleTimeoutAnswersAnUnfinishedMessageOnce) {
  Board board;
  board.receive(R"({"request":["read"],"iface":["batt)");
  board.advance_to(0.999);
  std::string reply;
  EXPECT_FALSE(board.pop_reply(reply));
  board.advance_to(1.0);
  ASSERT_TRUE(board.pop_reply(reply));
  EXPECT_EQ(reply, R"({"status":[],"body":[]})");
  board.advance_to(5.0);
  EXPECT_FALSE(board.pop_reply(reply));
  EXPECT_EQ(board.framer().buffered(), 0u);
}

TEST(Framer, BytesTrickleInWithoutTimingOut) {
  Board board;
  const std::string request = read("batt_volt");
  double t = 0.0;
  for (const char c : request) {
    board.receive(std::string(1, c));
    t += 0.5;  // half a second per byte: never a full second of silence
    board.advance_to(t);
  }
  std::string reply;
  ASSERT_TRUE(board.pop_reply(reply));
  EXPECT_NE(reply.find("batt_volt"), std::string::npos);
}

TEST(RobotSim, DrivesStraightAsTheKinematicsPredict) {
  RobotSim robot(BoardConfig{}, Pose{1.0, 2.0, kPi / 2});
  for (int i = 0; i < 20; ++i) {
    robot.board().receive(motor(0.1, 0.0));
    robot.advance_to(0.1 * (i + 1));
  }
  // Distance = integral of v; compare with the wheel angles the board integrated.
  const double expected = 0.016 * robot.board().wheel_angles().left;
  EXPECT_NEAR(robot.pose().x, 1.0, 1e-9);
  EXPECT_NEAR(robot.pose().y, 2.0 + expected, 1e-9);
  EXPECT_NEAR(robot.pose().theta, kPi / 2, 1e-9);
  EXPECT_NEAR(expected, 0.1 * 2.0, 0.01);  // 2 s at 0.1 m/s, less the 50 ms lag
}

TEST(RobotSim, TurnsOnTheSpotAsTheKinematicsPredict) {
  RobotSim robot(BoardConfig{}, Pose{});
  for (int i = 0; i < 10; ++i) {
    robot.board().receive(motor(0.0, 1.0));
    robot.advance_to(0.1 * (i + 1));
  }
  const WheelPair a = robot.board().wheel_angles();
  EXPECT_NEAR(robot.pose().x, 0.0, 1e-12);
  EXPECT_NEAR(robot.pose().y, 0.0, 1e-12);
  EXPECT_NEAR(robot.pose().theta, 0.016 * (a.right - a.left) / 0.105, 1e-9);
  // 1 s at 1 rad/s, less about 65 ms of lag, slew ramp and tick hold.
  EXPECT_NEAR(robot.pose().theta, 1.0 - 0.065, 0.02);
}

TEST(RobotSim, ArcMatchesFineRk4Integration) {
  const Pose start{0.2, -0.1, 0.3};
  const double v = 0.15;
  const double w = 1.7;
  const Pose exact = integrate_unicycle(start, v, w, 2.0);
  Pose p = start;
  const double h = 1e-4;
  for (int i = 0; i < 20000; ++i) {
    auto f = [&](const Pose& q) { return Pose{v * std::cos(q.theta), v * std::sin(q.theta), w}; };
    const Pose k1 = f(p);
    const Pose k2 = f({p.x + h / 2 * k1.x, p.y + h / 2 * k1.y, p.theta + h / 2 * k1.theta});
    const Pose k3 = f({p.x + h / 2 * k2.x, p.y + h / 2 * k2.y, p.theta + h / 2 * k2.theta});
    const Pose k4 = f({p.x + h * k3.x, p.y + h * k3.y, p.theta + h * k3.theta});
    p.x += h / 6 * (k1.x + 2 * k2.x + 2 * k3.x + k4.x);
    p.y += h / 6 * (k1.y + 2 * k2.y + 2 * k3.y + k4.y);
    p.theta += h / 6 * (k1.theta + 2 * k2.theta + 2 * k3.theta + k4.theta);
  }
  EXPECT_NEAR(exact.x, p.x, 1e-10);
  EXPECT_NEAR(exact.y, p.y, 1e-10);
  EXPECT_NEAR(exact.theta, p.theta, 1e-10);
}

TEST(RobotSim, PoseHistoryServesALaggingTracker) {
  RobotSim robot(BoardConfig{}, Pose{}, 1.0);
  for (int i = 0; i < 30; ++i) {
    robot.board().receive(motor(0.1, 0.0));
    robot.advance_to(0.1 * (i + 1));
  }
  const Pose now = robot.pose();
  const Pose earlier = robot.pose_at(3.0 - 0.5);
  EXPECT_NEAR(now.x - earlier.x, 0.05, 1e-3);  // 0.5 s at 0.1 m/s, at steady speed
  EXPECT_LT(robot.history_size(), 200u) << "history is bounded by its window";
}

}  // namespace
}  // namespace gritsbot_sim
