// SPDX-License-Identifier: MIT
#pragma once

#include <cmath>

#include "nidmpc/detail/inline.hpp"

namespace nidmpc::detail {

// sin(x) and cos(x) together, inline. The paper's problem evaluates cos θ and sin θ at every
// stage, where θ is on the chain of dependent operations from one integrator stage to the next;
// libm's sincos is a call of about 110 instructions, and every value live across it is saved and
// reloaded. This is FreeBSD's (fdlibm's) polynomial kernels on [-π/4, π/4] after a Cody-Waite
// reduction by n π/2, |n| < 2^16, with π/2 as 33 + 53 bits:
// - the error is below 2^-52 absolute (at most 2 ulp of a result in [1/2, 1]) against glibc's
//   sin and cos (themselves within about 0.55 ulp); measured 2^-53 at worst over 14 million
//   arguments, and within 1 ulp relative on [-π/4, π/4];
// - relative to the result it is larger near the zeros of sin and cos away from x = 0, where the
//   reduction's own error (up to about 1e-21 at |x| = 1e5) is not small against the result;
// - |x| ≥ 1e5, ±∞ and NaN go to libm (so NaN and ∞ give NaN, as there);
// - sin(0) = 0 and cos(0) = 1 exactly (sin(-0) gives +0).
// These bounds are for IEEE double arithmetic: -ffast-math lets the compiler reassociate the
// reduction and the kernels' compensated sums. The branch on n (usually |n| ≤ 2 for a heading) is
// predicted, so the reduced argument does not wait for the computation of n.
// A template over the number type: double, or an Eigen array (each coefficient as the double).
template <class T>
NIDMPC_ALWAYS_INLINE void sin_cos_kernel(const T& x, T& s, T& c) {
  constexpr double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
                   S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
                   S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
  constexpr double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
                   C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
                   C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
  const T z = x * x, w = z * z;
  // FreeBSD's polynomials, evaluated by Estrin's scheme (pairs, then powers of z) rather than
  // nested: the same terms with a shorter chain of dependent operations.
  const T ps = (S1 + z * S2) + w * ((S3 + z * S4) + w * (S5 + z * S6));
  s = x + (z * x) * ps;
  const T pc = (C1 + z * C2) + w * ((C3 + z * C4) + w * (C5 + z * C6));
  const T hz = 0.5 * z, one_minus_hz = 1.0 - hz;
  c = one_minus_hz + (((1.0 - one_minus_hz) - hz) + w * pc);
}

/// Largest |x| that sin_cos reduces itself; beyond it (and for ±∞, NaN) it calls libm.
constexpr double kSinCosReductionLimit = 1e5;

// libm's, out of line: kept off the inlined path.
NIDMPC_COLD inline void sin_cos_libm(double x, double& s, double& c) {
  s = std::sin(x);
  c = std::cos(x);
}

NIDMPC_ALWAYS_INLINE void sin_cos(double x, double& s, double& c) {
  if (!(std::fabs(x) < kSinCosReductionLimit)) {
    sin_cos_libm(x, s, c);
    return;
  }
  constexpr double kTwoOverPi = 6.36619772367581382433e-01;
  constexpr double kPio2High = 1.57079632673412561417e+00;  // first 33 bits of π/2
  constexpr double kPio2Low = 6.07710050650619224932e-11;   // π/2 - kPio2High
  // n = x 2/π rounded half away from zero, |n| < 2^16 (a conversion, not the 1.5 * 2^52 shift
  // trick, which -ffast-math folds away and x87 excess precision breaks).
  const int n = static_cast<int>(x * kTwoOverPi + std::copysign(0.5, x));
  const double fn = n;
  // x - n π/2: n kPio2High is exact (33 + 17 bits) and so is the subtraction (Sterbenz).
  double y;
  switch (n) {
    case 0:
      y = x;
      break;
    case 1:
      y = (x - kPio2High) - kPio2Low;
      break;
    case -1:
      y = (x + kPio2High) + kPio2Low;
      break;
    case 2:
      y = (x - 2.0 * kPio2High) - 2.0 * kPio2Low;
      break;
    case -2:
      y = (x + 2.0 * kPio2High) + 2.0 * kPio2Low;
      break;
    default:
      y = (x - fn * kPio2High) - fn * kPio2Low;
  }
  double sy, cy;
  sin_cos_kernel(y, sy, cy);
  switch (static_cast<unsigned>(n) & 3u) {  // n mod 4, also for negative n
    case 0:
      s = sy;
      c = cy;
      break;
    case 1:
      s = cy;
      c = -sy;
      break;
    case 2:
      s = -sy;
      c = -cy;
      break;
    default:
      s = -cy;
      c = sy;
  }
}

}  // namespace nidmpc::detail
