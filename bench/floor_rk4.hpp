// SPDX-License-Identifier: MIT
#pragma once

// The floor: a plain RK4 forward sweep plus its exact discrete adjoint (evaluate), and the same
// gradient in forward mode (evaluate_tangent), written by hand for the paper's problem only
// (Sec. V, corrected forms), with fixed arrays and no library but nidmpc's inline sin and cos
// (nidmpc/detail/sin_cos.hpp, a self-contained header), so that it bounds what any RK4 backend
// with those can reach on this problem in either mode. Used by floor_rk4.cpp (checks and
// benchmark) and by bench_nidmpc.cpp (timed beside nidmpc in the same process).

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include "nidmpc/detail/inline.hpp"
#include "nidmpc/detail/sin_cos.hpp"

namespace nidmpc_bench {

constexpr double kWheelRadius = 0.005;
constexpr double kBaseLength = 0.03;
constexpr double kGain = kBaseLength / kWheelRadius;  // l_w / r_w
constexpr double kBeta = 0.01;
constexpr double kA = 0.4;      // ellipse semi-axis along x (m)
constexpr double kB = 0.2;      // ellipse semi-axis along y (m)
constexpr double kOmega = 0.1;  // ellipse angular rate (rad/s)
constexpr int kMaxSteps = 256;

struct Gradient {
  double cost;
  double d_l;
  double d_dt;
};

// What the adjoint needs from one stage evaluation g(y, l, t) = (f, L).
struct Stage {
  double c, s;      // cos, sin of theta
  double e1, e2;    // e = r + rdot - [x1, x2]
  double de1, de2;  // de/dt at fixed state
  double v, w;      // unicycle input (m/s, rad/s)
};

// g(y, l, t): writes f (3) and returns L; fills the stage record for the adjoint.
NIDMPC_ALWAYS_INLINE double stage_eval(const double* y, double l, double inv_l, double cos_t,
                                       double sin_t, double* f, Stage& st) {
  nidmpc::detail::sin_cos(y[2], st.s, st.c);
  // r = (a cos wt, b sin wt), rdot = (-a w sin wt, b w cos wt), rddot = -w^2 r.
  const double r1 = kA * cos_t, r2 = kB * sin_t;
  const double rd1 = -kA * kOmega * sin_t, rd2 = kB * kOmega * cos_t;
  st.e1 = r1 + rd1 - y[0];
  st.e2 = r2 + rd2 - y[1];
  st.de1 = rd1 - kOmega * kOmega * r1;
  st.de2 = rd2 - kOmega * kOmega * r2;
  // u = e - l (c, s): v = c e1 + s e2 - l, w = (-s e1 + c e2) / l (the l terms cancel in w).
  st.v = st.c * st.e1 + st.s * st.e2 - l;
  st.w = st.c * (st.e2 * inv_l) - st.s * (st.e1 * inv_l);
  f[0] = st.v * st.c;
  f[1] = st.v * st.s;
  f[2] = st.w;
  return (1 - kBeta) * kGain * kGain * st.w * st.w + kBeta * l * l;
}

// Vector-Jacobian product of g at a stage: given bar f (3) and bar L, add to bar y (3), bar l and
// return bar t.
NIDMPC_ALWAYS_INLINE double stage_vjp(const Stage& st, double l, double inv_l, const double* bf,
                                      double bL, double* by, double& bl) {
  const double bv = st.c * bf[0] + st.s * bf[1];
  const double bw = bf[2] + 2 * (1 - kBeta) * kGain * kGain * st.w * bL;
  const double bwl = bw * inv_l;
  bl += 2 * kBeta * l * bL - bv - st.w * bwl;
  const double bc = st.v * bf[0] + st.e1 * bv + st.e2 * bwl;
  const double bs = st.v * bf[1] + st.e2 * bv - st.e1 * bwl;
  const double be1 = st.c * bv - st.s * bwl;
  const double be2 = st.s * bv + st.c * bwl;
  by[0] -= be1;
  by[1] -= be2;
  by[2] += -st.s * bc + st.c * bs;
  return be1 * st.de1 + be2 * st.de2;
}

// Two doubles in one SSE2 register (GCC's and Clang's vector extension): the forward mode's two
// directions, l and dt, side by side.
typedef double Pair __attribute__((vector_size(16)));

// Jacobian-vector products of g at a stage along the two directions: dy (3) the state's
// tangents, l' = (1, 0), t' = (0, dt_dt); writes df (3) and returns dL.
NIDMPC_ALWAYS_INLINE Pair stage_jvp(const Stage& st, double l, double inv_l, const Pair* dy,
                                    double dt_dt, Pair* df) {
  const Pair along = st.c * dy[0] + st.s * dy[1], across = st.c * dy[1] - st.s * dy[0];
  const double rho = st.v + l, sigma = st.w * l;  // c e1 + s e2 and -s e1 + c e2
  const Pair dv = sigma * dy[2] - along + Pair{-1.0, dt_dt * (st.c * st.de1 + st.s * st.de2)};
  const Pair dw =
      (Pair{-st.w, dt_dt * (st.c * st.de2 - st.s * st.de1)} - rho * dy[2] - across) * inv_l;
  df[0] = st.c * dv - (st.v * st.s) * dy[2];
  df[1] = st.s * dv + (st.v * st.c) * dy[2];
  df[2] = dw;
  return (2 * (1 - kBeta) * kGain * kGain * st.w) * dw + Pair{2 * kBeta * l, 0.0};
}

// cos and sin of the ellipse's angle at the middle and the end of step k (of length h from t0).
NIDMPC_ALWAYS_INLINE void step_reference(double t0, double h, int k, double& cos_m, double& sin_m,
                                         double& cos_e, double& sin_e) {
  const double tk = t0 + k * h;
  nidmpc::detail::sin_cos(kOmega * (tk + h / 2), sin_m, cos_m);
  nidmpc::detail::sin_cos(kOmega * (tk + h), sin_e, cos_e);
}

// RK4 with N steps over [t0, t0 + dt] plus its exact discrete adjoint.
class FloorRk4 {
 public:
  explicit FloorRk4(int steps) : steps_(steps) {
    if (steps < 1 || steps > kMaxSteps) throw std::invalid_argument("steps must be in [1, 256]");
  }

  // Discrete cost J = q_N + 1/dt only.
  double cost(const double* x0, double t0, double l, double dt) { return sweep(x0, t0, l, dt); }

  // Discrete cost and its exact gradient with respect to l and dt.
  Gradient evaluate(const double* x0, double t0, double l, double dt) {
    const double j = sweep(x0, t0, l, dt);
    const int n = steps_;
    const double h = dt / n, inv_l = 1 / l;
    double lam[3] = {0, 0, 0};  // adjoint of x_{k+1}; the quadrature's adjoint is 1 throughout
    double bl = 0, bh = 0;
    for (int k = n - 1; k >= 0; --k) {
      const Stage* st = &stages_[4 * k];
      const double* kk = &slopes_[16 * k];  // k1..k4, each (f0, f1, f2, L)
      // x_{k+1} = x_k + h/6 (k1 + 2k2 + 2k3 + k4), same for q.
      for (int i = 0; i < 4; ++i) {
        const double* ki = kk + 4 * i;
        const double wgt = (i == 0 || i == 3) ? 1.0 : 2.0;
        bh += wgt / 6 * (lam[0] * ki[0] + lam[1] * ki[1] + lam[2] * ki[2] + ki[3]);
      }
      double bx[3] = {lam[0], lam[1], lam[2]};
      double bk[4][4];
      for (int i = 0; i < 4; ++i) {
        const double wgt = ((i == 0 || i == 3) ? 1.0 : 2.0) * h / 6;
        bk[i][0] = wgt * lam[0];
        bk[i][1] = wgt * lam[1];
        bk[i][2] = wgt * lam[2];
        bk[i][3] = wgt;
      }
      // Stages 4, 3, 2: y_i = x_k + a_i h k_{i-1} with a = 1, 1/2, 1/2 and c = 1, 1/2, 1/2.
      constexpr double kA4[4] = {0, 0.5, 0.5, 1.0};
      for (int i = 3; i >= 1; --i) {
        double by[3] = {0, 0, 0};
        const double bt = stage_vjp(st[i], l, inv_l, bk[i], bk[i][3], by, bl);
        bh += bt * (k + kA4[i]);
        const double* kprev = kk + 4 * (i - 1);
        for (int d = 0; d < 3; ++d) {
          bx[d] += by[d];
          bk[i - 1][d] += kA4[i] * h * by[d];
        }
        bh += kA4[i] * (kprev[0] * by[0] + kprev[1] * by[1] + kprev[2] * by[2]);
      }
      double by[3] = {0, 0, 0};
      bh += stage_vjp(st[0], l, inv_l, bk[0], bk[0][3], by, bl) * k;
      lam[0] = bx[0] + by[0];
      lam[1] = bx[1] + by[1];
      lam[2] = bx[2] + by[2];
    }
    return {j, bl, bh / n - 1 / (dt * dt)};
  }

  // The same cost and gradient in forward mode: dx/dl and dx/ddt carried beside the forward
  // sweep, nothing stored. Along dt, h' = 1/N and each stage's time t0 + (k + c_i) h moves by
  // (k + c_i)/N.
  Gradient evaluate_tangent(const double* x0, double t0, double l, double dt) {
    const int n = steps_;
    const double h = dt / n, dh = 1.0 / n, inv_l = 1 / l;
    constexpr double kC4[4] = {0, 0.5, 0.5, 1.0}, kW[4] = {1, 2, 2, 1};
    const Pair along_dt = {0.0, 1.0};
    double x[3] = {x0[0], x0[1], x0[2]};
    Pair sx[3] = {{0, 0}, {0, 0}, {0, 0}};  // (dx/dl, dx/ddt) per state
    double q = 0;
    Pair dq = {0, 0};
    double cos_a, sin_a;
    nidmpc::detail::sin_cos(kOmega * t0, sin_a, cos_a);
    for (int k = 0; k < n; ++k) {
      double cos_m, sin_m, cos_e, sin_e;
      step_reference(t0, h, k, cos_m, sin_m, cos_e, sin_e);
      const double cs[4][2] = {{cos_a, sin_a}, {cos_m, sin_m}, {cos_m, sin_m}, {cos_e, sin_e}};
      double y[3] = {x[0], x[1], x[2]};
      Pair sy[3] = {sx[0], sx[1], sx[2]};
      double acc[3] = {0, 0, 0};
      Pair sacc[3] = {{0, 0}, {0, 0}, {0, 0}};
      NIDMPC_UNROLL_STAGES
      for (int i = 0; i < 4; ++i) {
        Stage st;
        double f[3];
        Pair df[3];
        q += kW[i] * stage_eval(y, l, inv_l, cs[i][0], cs[i][1], f, st);
        dq += kW[i] * stage_jvp(st, l, inv_l, sy, (k + kC4[i]) * dh, df);
        for (int d = 0; d < 3; ++d) {
          acc[d] += kW[i] * f[d];
          sacc[d] += kW[i] * df[d];
        }
        if (i < 3) {
          const double ch = kC4[i + 1] * h;
          for (int d = 0; d < 3; ++d) {
            y[d] = x[d] + ch * f[d];
            sy[d] = sx[d] + ch * df[d] + (kC4[i + 1] * dh * f[d]) * along_dt;
          }
        }
      }
      for (int d = 0; d < 3; ++d) {
        x[d] += h / 6 * acc[d];
        sx[d] += h / 6 * sacc[d] + (dh / 6 * acc[d]) * along_dt;
      }
      cos_a = cos_e;
      sin_a = sin_e;
    }
    return {h / 6 * q + 1 / dt, h / 6 * dq[0], dh / 6 * q + h / 6 * dq[1] - 1 / (dt * dt)};
  }

 private:
  double sweep(const double* x0, double t0, double l, double dt) {
    const int n = steps_;
    const double h = dt / n, inv_l = 1 / l;
    double x[3] = {x0[0], x0[1], x0[2]};
    double q = 0;
    double cos_a, sin_a;
    nidmpc::detail::sin_cos(kOmega * t0, sin_a, cos_a);
    for (int k = 0; k < n; ++k) {
      double cos_m, sin_m, cos_e, sin_e;
      step_reference(t0, h, k, cos_m, sin_m, cos_e, sin_e);
      Stage* st = &stages_[4 * k];
      double kk[16];  // this step's slopes, copied to slopes_ for the adjoint after the step
      double y[3];
      kk[3] = stage_eval(x, l, inv_l, cos_a, sin_a, kk, st[0]);
      for (int d = 0; d < 3; ++d) y[d] = x[d] + h / 2 * kk[d];
      kk[7] = stage_eval(y, l, inv_l, cos_m, sin_m, kk + 4, st[1]);
      for (int d = 0; d < 3; ++d) y[d] = x[d] + h / 2 * kk[4 + d];
      kk[11] = stage_eval(y, l, inv_l, cos_m, sin_m, kk + 8, st[2]);
      for (int d = 0; d < 3; ++d) y[d] = x[d] + h * kk[8 + d];
      kk[15] = stage_eval(y, l, inv_l, cos_e, sin_e, kk + 12, st[3]);
      std::copy(kk, kk + 16, &slopes_[16 * k]);
      for (int d = 0; d < 4; ++d) {
        const double inc = h / 6 * (kk[d] + 2 * kk[4 + d] + 2 * kk[8 + d] + kk[12 + d]);
        if (d < 3) {
          x[d] += inc;
        } else {
          q += inc;
        }
      }
      cos_a = cos_e;
      sin_a = sin_e;
    }
    return q + 1 / dt;
  }

  int steps_;
  std::array<Stage, 4 * kMaxSteps> stages_{};
  std::array<double, 16 * kMaxSteps> slopes_{};
};

}  // namespace nidmpc_bench
