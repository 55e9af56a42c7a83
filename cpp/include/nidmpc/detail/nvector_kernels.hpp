// SPDX-License-Identifier: MIT
// Allocation-free kernels for CVODES's serial N_Vector on the 1 to 4 components of a robot problem.
#pragma once

#include <nvector/nvector_serial.h>

#include <cmath>

namespace nidmpc::detail {

// Kernels for the serial N_Vector, installed in each vector's operation table in place of the
// serial module's. On the 1 to 3 components of a robot problem CVODES spends most of a step in
// vector operations, and the serial module's dispatch (a generic wrapper, then special cases
// through a second static call) costs several times the arithmetic; these are single loops.
// Each computes what the serial module (or, for the fused operations, the generic fallback over
// it) computes, with the same roundings and the same signs of zero: a x + b y is factored as
// a (x ± y) where the serial module factors it (a = ±b, except a = b = -1 and a = -b = -1, which
// it computes as (-y) - x and y - x), and its other special cases (a or b = ±1) round the same.
// N_VClone copies the table, so every vector CVODES clones from these inherits the kernels; the
// data layout stays N_Vector_Serial's, so N_VGetArrayPointer and the serial constructors apply.
// A vector of 1 to kMaxFixedLength components gets kernels compiled for its length (straight-line
// code: a loop over a run-time length of 3 costs more in its checks than in its arithmetic);
// longer ones get the same kernels over a run-time length.
// The library is compiled with the user's flags: contraction of a x + b y into a fused
// multiply-add (GCC's default with -march=native or -mfma, Clang's within an expression) would
// round differently from the serial module, so it is switched off for these functions.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")
#define NIDMPC_NO_FP_CONTRACT
#elif defined(__clang__)
#define NIDMPC_NO_FP_CONTRACT _Pragma("clang fp contract(off)")
#else
#define NIDMPC_NO_FP_CONTRACT
#endif
template <int N>  // the vectors' length, or 0 for any length (read from the vector)
struct SizedVectorKernels {
  static void install(N_Vector v) {
    N_Vector_Ops ops = v->ops;
    ops->nvlinearsum = &linear_sum;
    ops->nvconst = &constant;
    ops->nvprod = &prod;
    ops->nvdiv = &div;
    ops->nvscale = &scale;
    ops->nvabs = &abs;
    ops->nvinv = &inv;
    ops->nvaddconst = &add_const;
    ops->nvmaxnorm = &max_norm;
    ops->nvmaxnormlocal = &max_norm;
    ops->nvwrmsnorm = &wrms_norm;
    ops->nvwsqrsumlocal = &wsqr_sum;
    ops->nvlinearcombination = &linear_combination;
    ops->nvscaleaddmulti = &scale_add_multi;
    ops->nvscalevectorarray = &scale_vector_array;
  }

  static sunrealtype* data(N_Vector v) { return NV_DATA_S(v); }
  static sunindextype size(N_Vector v) { return N > 0 ? N : NV_LENGTH_S(v); }

  // z = a x + b y.
  static void linear_sum(sunrealtype a, N_Vector x, sunrealtype b, N_Vector y, N_Vector z) {
    NIDMPC_NO_FP_CONTRACT
    const sunindextype n = size(z);
    const sunrealtype *xd = data(x), *yd = data(y);
    sunrealtype* zd = data(z);
    if (a == b) {  // the most frequent: CVODES's prediction sums with a = b = 1
      if (a == -1.0) {
        // The serial module's (-y) - x (not -(x + y)): +0, not -0, where x = -y.
        for (sunindextype i = 0; i < n; ++i) zd[i] = -yd[i] - xd[i];
      } else {
        for (sunindextype i = 0; i < n; ++i) zd[i] = a * (xd[i] + yd[i]);
      }
    } else if (a == -b) {
      if (a == -1.0) {
        // The serial module's y - x (not -(x - y)): +0, not -0, where x = y.
        for (sunindextype i = 0; i < n; ++i) zd[i] = yd[i] - xd[i];
      } else {
        for (sunindextype i = 0; i < n; ++i) zd[i] = a * (xd[i] - yd[i]);
      }
    } else {
      for (sunindextype i = 0; i < n; ++i) zd[i] = a * xd[i] + b * yd[i];
    }
  }
  static void constant(sunrealtype c, N_Vector z) {
    const sunindextype n = size(z);
    sunrealtype* zd = data(z);
    for (sunindextype i = 0; i < n; ++i) zd[i] = c;
  }
  static void prod(N_Vector x, N_Vector y, N_Vector z) {
    const sunindextype n = size(z);
    const sunrealtype *xd = data(x), *yd = data(y);
    sunrealtype* zd = data(z);
    for (sunindextype i = 0; i < n; ++i) zd[i] = xd[i] * yd[i];
  }
  static void div(N_Vector x, N_Vector y, N_Vector z) {
    const sunindextype n = size(z);
    const sunrealtype *xd = data(x), *yd = data(y);
    sunrealtype* zd = data(z);
    for (sunindextype i = 0; i < n; ++i) zd[i] = xd[i] / yd[i];
  }
  static void scale(sunrealtype c, N_Vector x, N_Vector z) {
    const sunindextype n = size(z);
    const sunrealtype* xd = data(x);
    sunrealtype* zd = data(z);
    for (sunindextype i = 0; i < n; ++i) zd[i] = c * xd[i];
  }
  static void abs(N_Vector x, N_Vector z) {
    const sunindextype n = size(z);
    const sunrealtype* xd = data(x);
    sunrealtype* zd = data(z);
    for (sunindextype i = 0; i < n; ++i) zd[i] = std::abs(xd[i]);
  }
  static void inv(N_Vector x, N_Vector z) {
    const sunindextype n = size(z);
    const sunrealtype* xd = data(x);
    sunrealtype* zd = data(z);
    for (sunindextype i = 0; i < n; ++i) zd[i] = 1.0 / xd[i];
  }
  static void add_const(N_Vector x, sunrealtype b, N_Vector z) {
    const sunindextype n = size(z);
    const sunrealtype* xd = data(x);
    sunrealtype* zd = data(z);
    for (sunindextype i = 0; i < n; ++i) zd[i] = xd[i] + b;
  }
  static sunrealtype max_norm(N_Vector x) {
    const sunindextype n = size(x);
    const sunrealtype* xd = data(x);
    sunrealtype norm = 0.0;
    for (sunindextype i = 0; i < n; ++i) {
      if (std::abs(xd[i]) > norm) norm = std::abs(xd[i]);
    }
    return norm;
  }
  static sunrealtype wsqr_sum(N_Vector x, N_Vector w) {
    NIDMPC_NO_FP_CONTRACT
    const sunindextype n = size(x);
    const sunrealtype *xd = data(x), *wd = data(w);
    sunrealtype sum = 0.0;
    for (sunindextype i = 0; i < n; ++i) {
      const sunrealtype p = xd[i] * wd[i];
      sum += p * p;
    }
    return sum;
  }
  static sunrealtype wrms_norm(N_Vector x, N_Vector w) {
    return std::sqrt(wsqr_sum(x, w) / static_cast<sunrealtype>(size(x)));
  }
  // z = Σ c_i X_i, accumulated in order from c_0 X_0 (skipped when X_0 is z and c_0 is 1).
  static int linear_combination(int nvec, sunrealtype* c, N_Vector* X, N_Vector z) {
    NIDMPC_NO_FP_CONTRACT
    const sunindextype n = size(z);
    sunrealtype* zd = data(z);
    if (!(X[0] == z && c[0] == 1.0)) {
      const sunrealtype* xd = data(X[0]);
      for (sunindextype j = 0; j < n; ++j) zd[j] = c[0] * xd[j];
    }
    for (int i = 1; i < nvec; ++i) {
      const sunrealtype* xd = data(X[i]);
      for (sunindextype j = 0; j < n; ++j) zd[j] += c[i] * xd[j];
    }
    return 0;
  }
  // Z_i = a_i x + Y_i.
  static int scale_add_multi(int nvec, sunrealtype* a, N_Vector x, N_Vector* Y, N_Vector* Z) {
    NIDMPC_NO_FP_CONTRACT
    const sunindextype n = size(x);
    const sunrealtype* xd = data(x);
    for (int i = 0; i < nvec; ++i) {
      const sunrealtype* yd = data(Y[i]);
      sunrealtype* zd = data(Z[i]);
      for (sunindextype j = 0; j < n; ++j) zd[j] = a[i] * xd[j] + yd[j];
    }
    return 0;
  }
  // Z_i = c_i X_i.
  static int scale_vector_array(int nvec, sunrealtype* c, N_Vector* X, N_Vector* Z) {
    for (int i = 0; i < nvec; ++i) scale(c[i], X[i], Z[i]);
    return 0;
  }
};

struct SmallVectorKernels {
  static constexpr int kMaxFixedLength = 4;
  /// Installs the kernels for v's length in v's operation table.
  static void install(N_Vector v) {
    switch (NV_LENGTH_S(v)) {
      case 1:
        return SizedVectorKernels<1>::install(v);
      case 2:
        return SizedVectorKernels<2>::install(v);
      case 3:
        return SizedVectorKernels<3>::install(v);
      case 4:
        return SizedVectorKernels<4>::install(v);
      default:
        return SizedVectorKernels<0>::install(v);
    }
  }
};
#undef NIDMPC_NO_FP_CONTRACT
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC pop_options
#endif

}  // namespace nidmpc::detail
