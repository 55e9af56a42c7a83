// SPDX-License-Identifier: MIT
// nidmpc's inline sin and cos (detail/sin_cos.hpp) against glibc's (within about 0.55 ulp).

#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <limits>
#include <nidmpc/detail/sin_cos.hpp>
#include <random>

namespace {

struct Errors {
  double absolute = 0.0;  // largest |ours - libm's| of sin and cos
  double worst_x = 0.0;
};

void accumulate(double x, Errors& e) {
  double s = 0.0, c = 0.0;
  nidmpc::detail::sin_cos(x, s, c);
  const double err = std::fmax(std::fabs(s - std::sin(x)), std::fabs(c - std::cos(x)));
  if (!(err <= e.absolute)) {
    e.absolute = err;
    e.worst_x = x;
  }
}

TEST(SinCos, WithinOneUlpOfOneOfLibmUpToTheReductionLimit) {
  std::mt19937_64 rng(7);
  for (const double range : {1.0, 4.0, 20.0, 1e3, 0.999 * nidmpc::detail::kSinCosReductionLimit}) {
    std::uniform_real_distribution<double> x(-range, range);
    Errors e;
    for (int i = 0; i < 200000; ++i) accumulate(x(rng), e);
    EXPECT_LE(e.absolute, DBL_EPSILON) << "range " << range << ", worst at x = " << e.worst_x;
  }
}

TEST(SinCos, WithinOneUlpOfOneOfLibmAtMultiplesOfHalfPi) {
  // Where the reduction cancels most: k π/2 rounded, and the doubles either side.
  Errors e;
  for (int k = -60000; k <= 60000; k += 7) {
    const double x = k * 1.5707963267948966;
    accumulate(x, e);
    accumulate(std::nextafter(x, -1e300), e);
    accumulate(std::nextafter(x, 1e300), e);
  }
  EXPECT_LE(e.absolute, DBL_EPSILON) << "worst at x = " << e.worst_x;
}

TEST(SinCos, RelativeErrorWithinTwoUlpOnTheKernelInterval) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> x(-0.7853981633974483, 0.7853981633974483);
  double worst = 0.0;
  for (int i = 0; i < 200000; ++i) {
    const double v = x(rng);
    double s = 0.0, c = 0.0;
    nidmpc::detail::sin_cos(v, s, c);
    worst = std::fmax(worst, std::fabs(s - std::sin(v)) / std::fabs(std::sin(v)));
    worst = std::fmax(worst, std::fabs(c - std::cos(v)) / std::fabs(std::cos(v)));
  }
  EXPECT_LE(worst, 2 * DBL_EPSILON);
}

TEST(SinCos, ZeroIsExact) {
  double s = 1.0, c = 0.0;
  nidmpc::detail::sin_cos(0.0, s, c);
  EXPECT_EQ(s, 0.0);
  EXPECT_EQ(c, 1.0);
}

TEST(SinCos, LargeAndNonFiniteArgumentsGoToLibm) {
  for (const double x : {1e5, -1e5, 3.7e7, -1e300}) {
    double s = 0.0, c = 0.0;
    nidmpc::detail::sin_cos(x, s, c);
    EXPECT_EQ(s, std::sin(x)) << x;
    EXPECT_EQ(c, std::cos(x)) << x;
  }
  for (const double x :
       {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
        -std::numeric_limits<double>::infinity()}) {
    double s = 0.0, c = 0.0;
    nidmpc::detail::sin_cos(x, s, c);
    EXPECT_TRUE(std::isnan(s)) << x;
    EXPECT_TRUE(std::isnan(c)) << x;
  }
}

}  // namespace
