// SPDX-License-Identifier: MIT
// The small-vector kernels that CvodesSweep installs in its N_Vectors must compute exactly what
// the serial module computes (bit for bit), for every special case the serial module takes, so
// that installing them changes the speed of a sweep and nothing else. Every check runs at the
// lengths with kernels compiled for them (1 to SmallVectorKernels::kMaxFixedLength) and at one
// beyond, which gets the kernels over a run-time length.
#include <gtest/gtest.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>

#include <cstring>
#include <functional>
#include <stdexcept>
#include <vector>

#include "nidmpc/cvodes_sweep.hpp"
#include "nidmpc/detail/nvector_kernels.hpp"

namespace {

using nidmpc::detail::SmallVectorKernels;

struct Vectors {
  explicit Vectors(int length) : n(length) {
    SUNContext ctx = nullptr;
    if (SUNContext_Create(nullptr, &ctx) != 0) throw std::runtime_error("SUNContext_Create");
    context.reset(ctx);
    serial_template.reset(N_VNew_Serial(n, ctx));
    kernel_template.reset(N_VNew_Serial(n, ctx));
    SmallVectorKernels::install(kernel_template.get());
  }
  // A serial vector (or one with the kernels) holding the first n values.
  N_Vector make(bool kernels, const std::vector<double>& values) {
    N_Vector v = N_VClone(kernels ? kernel_template.get() : serial_template.get());
    owned.emplace_back(v);
    std::memcpy(N_VGetArrayPointer(v), values.data(), sizeof(double) * static_cast<std::size_t>(n));
    return v;
  }
  int n;
  nidmpc::detail::ContextPtr context;
  nidmpc::detail::VectorPtr serial_template, kernel_template;
  std::vector<nidmpc::detail::VectorPtr> owned;
};

constexpr int kLengths[] = {1, 2, 3, 4, 5};
static_assert(nidmpc::detail::SmallVectorKernels::kMaxFixedLength == 4);
const std::vector<double> kX = {0.3, -1.7, 2.0 / 3.0, -1e-3, 4.25};
// x_0 = y_0 and x_3 = y_3, so that the sign of a zero difference is checked too; in kMinusX,
// x_0 = -y_0 and x_4 = -y_4, for the sign of a zero sum.
const std::vector<double> kY = {0.3, 5.5, -0.1, -1e-3, -7.0};
const std::vector<double> kMinusX = {-0.3, 5.5, -0.1, 1.0, -4.25};
const std::vector<double> kW = {1e6 / 3.0, 0.9, 1.0 / 11.0, 2.0, 1e-4};
const std::vector<double> kFill = {9, 9, 9, 9, 9};

bool identical(N_Vector a, N_Vector b) {
  return std::memcmp(N_VGetArrayPointer(a), N_VGetArrayPointer(b),
                     sizeof(double) * static_cast<std::size_t>(N_VGetLength(a))) == 0 &&
         N_VGetLength(a) == N_VGetLength(b);
}

// Runs op(x, y, z) on serial vectors and on kernel vectors, with z separate, z = x and z = y.
void expect_same(const std::function<void(N_Vector, N_Vector, N_Vector)>& op) {
  for (const std::vector<double>* ys : {&kY, &kMinusX}) {
    for (int n : kLengths) {
      for (int alias = 0; alias < 3; ++alias) {
        Vectors v(n);
        N_Vector out[2];
        for (int k = 0; k < 2; ++k) {
          N_Vector x = v.make(k == 1, kX), y = v.make(k == 1, *ys), z = v.make(k == 1, kFill);
          N_Vector target = alias == 0 ? z : alias == 1 ? x : y;
          op(x, y, target);
          out[k] = target;
        }
        EXPECT_TRUE(identical(out[0], out[1])) << "y " << (ys == &kY ? "kY" : "kMinusX")
                                               << ", length " << n << ", alias case " << alias;
      }
    }
  }
}

TEST(SmallVectorKernels, LinearSumMatchesTheSerialModuleInEverySpecialCase) {
  const double coefficients[] = {1.0, -1.0, 0.0, -0.0, 0.25, -0.25, 3.0 / 7.0, -2.5};
  for (double a : coefficients) {
    for (double b : coefficients) {
      SCOPED_TRACE(::testing::Message() << "a=" << a << " b=" << b);
      expect_same([&](N_Vector x, N_Vector y, N_Vector z) { N_VLinearSum(a, x, b, y, z); });
    }
  }
}

TEST(SmallVectorKernels, ElementwiseOperationsMatchTheSerialModule) {
  for (double c : {1.0, -1.0, 0.0, 1.0 / 3.0}) {
    expect_same([&](N_Vector x, N_Vector, N_Vector z) { N_VScale(c, x, z); });
    expect_same([&](N_Vector x, N_Vector, N_Vector z) { N_VAddConst(x, c, z); });
    expect_same([&](N_Vector, N_Vector, N_Vector z) { N_VConst(c, z); });
  }
  expect_same([](N_Vector x, N_Vector y, N_Vector z) { N_VProd(x, y, z); });
  expect_same([](N_Vector x, N_Vector y, N_Vector z) { N_VDiv(x, y, z); });
  expect_same([](N_Vector x, N_Vector, N_Vector z) { N_VAbs(x, z); });
  expect_same([](N_Vector x, N_Vector, N_Vector z) { N_VInv(x, z); });
}

TEST(SmallVectorKernels, NormsMatchTheSerialModule) {
  for (int n : kLengths) {
    Vectors v(n);
    N_Vector xs = v.make(false, kX), ws = v.make(false, kW);
    N_Vector xk = v.make(true, kX), wk = v.make(true, kW);
    EXPECT_EQ(N_VWrmsNorm(xs, ws), N_VWrmsNorm(xk, wk)) << "length " << n;
    EXPECT_EQ(N_VMaxNorm(xs), N_VMaxNorm(xk)) << "length " << n;
  }
}

// The fused operations against the generic fallback over the serial module, which CVODES uses
// when a vector has no fused operations (the serial module's default).
TEST(SmallVectorKernels, FusedOperationsMatchTheGenericFallback) {
  for (int n : kLengths) {
    for (double c0 : {1.0, 0.5}) {
      for (bool in_place : {false, true}) {
        N_Vector z[2];
        Vectors v(n);
        for (int k = 0; k < 2; ++k) {
          N_Vector x[3] = {v.make(k == 1, kX), v.make(k == 1, kY), v.make(k == 1, kW)};
          double c[3] = {c0, -1.0, 1.0 / 3.0};
          z[k] = in_place ? x[0] : v.make(k == 1, kFill);
          ASSERT_EQ(N_VLinearCombination(3, c, x, z[k]), 0);
        }
        EXPECT_TRUE(identical(z[0], z[1]))
            << "length " << n << ", c0=" << c0 << " in_place=" << in_place;
      }
    }
    for (bool in_place : {false, true}) {
      N_Vector z[2][2];
      Vectors v(n);
      for (int k = 0; k < 2; ++k) {
        N_Vector x = v.make(k == 1, kX);
        N_Vector y[2] = {v.make(k == 1, kY), v.make(k == 1, kW)};
        N_Vector out[2] = {v.make(k == 1, kFill), v.make(k == 1, kFill)};
        double a[2] = {1.0, -0.75};
        N_Vector* target = in_place ? y : out;
        ASSERT_EQ(N_VScaleAddMulti(2, a, x, y, target), 0);
        z[k][0] = target[0];
        z[k][1] = target[1];
      }
      EXPECT_TRUE(identical(z[0][0], z[1][0]) && identical(z[0][1], z[1][1]))
          << "length " << n << ", in_place=" << in_place;
    }
  }
}

TEST(SmallVectorKernels, ClonesCarryTheKernelsForTheirLength) {
  using nidmpc::detail::SizedVectorKernels;
  Vectors three(3), five(5);
  N_Vector clone = three.make(true, kX);
  EXPECT_EQ(clone->ops->nvlinearsum, &SizedVectorKernels<3>::linear_sum);
  EXPECT_EQ(clone->ops->nvwrmsnorm, &SizedVectorKernels<3>::wrms_norm);
  EXPECT_EQ(five.make(true, kX)->ops->nvlinearsum, &SizedVectorKernels<0>::linear_sum);
}

}  // namespace
