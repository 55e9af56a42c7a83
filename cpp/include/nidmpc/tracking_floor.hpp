// SPDX-License-Identifier: MIT
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <string>

#include "nidmpc/detail/inline.hpp"
#include "nidmpc/detail/sin_cos.hpp"
#include "nidmpc/detail/validate.hpp"
#include "nidmpc/errors.hpp"
#include "nidmpc/reference.hpp"
#include "nidmpc/sweep.hpp"
#include "nidmpc/tracking_problem.hpp"

namespace nidmpc {

namespace detail {

// The lanes of TrackingFloorSweep's arithmetic: double (one robot), or W doubles side by side (W
// robots, each lane an independent problem, computed by the same operations in the same order, so
// that a lane's result is the one robot's to the bit wherever the compiler contracts neither into
// fused multiply-adds).
// GCC only: Clang's vectors of the same attribute do not bind a lane to a double& (which at()
// below needs), so Clang and other compilers take Eigen arrays; NIDMPC_NO_LANE_VECTORS forces
// those (the tests build both).
#if defined(__GNUC__) && !defined(__clang__) && !defined(NIDMPC_NO_LANE_VECTORS)
// W doubles in one GCC vector: SSE2, AVX or NEON registers as the target has them, plain loops
// where it has none. Arithmetic on it is IEEE arithmetic on each lane.
template <int W>
struct LaneVector {
  typedef double type __attribute__((vector_size(8 * W)));
};
#define NIDMPC_LANE_VECTORS_ 1
#else
template <int W>
struct LaneVector {
  using type = Eigen::Array<double, W, 1>;
};
#endif

template <class V>
struct FloorLanes {
  static constexpr int kCount = static_cast<int>(sizeof(V) / sizeof(double));
  NIDMPC_ALWAYS_INLINE static double& at(V& v, int i) { return v[i]; }
  NIDMPC_ALWAYS_INLINE static double at(const V& v, int i) { return v[i]; }
  // (Out parameters, not return values: a function returning a vector wider than the target's
  // registers draws GCC's ABI warning.)
  NIDMPC_ALWAYS_INLINE static void set(V& v, double x) {
    for (int i = 0; i < kCount; ++i) at(v, i) = x;
  }
  NIDMPC_ALWAYS_INLINE static bool all_within(const V& v, double limit) {
    bool within = true;
    for (int i = 0; i < kCount; ++i) within &= std::fabs(at(v, i)) <= limit;
    return within;
  }
};

template <>
struct FloorLanes<double> {
  static constexpr int kCount = 1;
  NIDMPC_ALWAYS_INLINE static double& at(double& v, int) { return v; }
  NIDMPC_ALWAYS_INLINE static double at(const double& v, int) { return v; }
  NIDMPC_ALWAYS_INLINE static void set(double& v, double x) { v = x; }
  NIDMPC_ALWAYS_INLINE static bool all_within(double v, double limit) {
    return std::fabs(v) <= limit;
  }
};

// The inputs of one sweep per lane: the pose, t0, l, Δt, and the problem's constants.
template <class V>
struct FloorInput {
  V x, y, theta, t0, l, dt;
  V center_x, center_y, a, b, omega, phase;    // the EllipseReference
  V gain, beta, horizon_weight, wheel_weight;  // k, β, c, (1 - β) (l_w / r_w)²
};

template <class V>
struct FloorOutput {
  V cost, grad_l, grad_dt;
};

// sin and cos of θ + δ from those of θ by the angle-addition formulas, with δ's by the polynomial
// kernel alone when |δ| <= π/4 (every stage and step of a resolved horizon): the argument
// reduction and its quadrant selection stay off the chain of dependent operations through θ.
// Larger δ take the full sin_cos of θ + δ (lanes: every lane on its own, when any lane needs it).
// The rounding of the carried pair grows by about an ulp per step, far below the scheme's error.
template <class V>
NIDMPC_ALWAYS_INLINE void floor_rotate(const V& theta, const V& sin_theta, const V& cos_theta,
                                       const V& delta, V& s, V& c) {
  using L = FloorLanes<V>;
  constexpr double kQuarterPi = 0.78539816339744830962;
  if (L::all_within(delta, kQuarterPi)) {
    V sd, cd;
    sin_cos_kernel(delta, sd, cd);
    const V s_new = sin_theta * cd + cos_theta * sd;
    c = cos_theta * cd - sin_theta * sd;
    s = s_new;
  } else if constexpr (L::kCount == 1) {
    sin_cos(theta + delta, s, c);
  } else {
    for (int i = 0; i < L::kCount; ++i) {
      floor_rotate(L::at(theta, i), L::at(sin_theta, i), L::at(cos_theta, i), L::at(delta, i),
                   L::at(s, i), L::at(c, i));
    }
  }
}

// sin_cos and exp lane by lane (once per sweep, off the stage loop).
template <class V>
NIDMPC_ALWAYS_INLINE void floor_sin_cos(const V& x, V& s, V& c) {
  using L = FloorLanes<V>;
  for (int i = 0; i < L::kCount; ++i) sin_cos(L::at(x, i), L::at(s, i), L::at(c, i));
}

template <class V>
NIDMPC_ALWAYS_INLINE void floor_exp(const V& x, V& out) {
  using L = FloorLanes<V>;
  for (int i = 0; i < L::kCount; ++i) L::at(out, i) = std::exp(L::at(x, i));
}

// The sweep of TrackingFloorSweep (its comment gives the method), in lanes V: `steps` RK4 steps.
// Where GCC fuses multiplies and adds (-ffp-contract=fast, its default, on a target with fast FMA
// such as AArch64), it fuses them differently in the scalar sweep and in the lanes, whose
// results then differ by rounding. There the kernel is one function compiled without
// contraction, so that every instance does the operations as written and a lane equals the
// scalar sweep to the bit. x86-64 builds contract nothing unless FMA is enabled, and then (with
// -march=native, measured) the two still agree, so the kernel stays inline there.
// NIDMPC_FLOOR_LANES_EXACT is 1 where a lane equals the scalar sweep to the bit by construction:
// GCC on a target without fast FMA (nothing to contract), or with contraction off as here and
// GCC's vector lanes; 0 elsewhere (other compilers, x86-64 with FMA enabled, and the Eigen-array
// lanes on AArch64, whose NEON packets fuse on their own: measured, 1.7e-14 relative), where the
// tests allow a rounding.
#if defined(__GNUC__) && !defined(__clang__) && defined(__FP_FAST_FMA) && !defined(__x86_64__)
#define NIDMPC_FLOOR_KERNEL_ __attribute__((noinline, optimize("fp-contract=off")))
#if defined(NIDMPC_LANE_VECTORS_)
#define NIDMPC_FLOOR_LANES_EXACT 1
#else
#define NIDMPC_FLOOR_LANES_EXACT 0
#endif
#else
#define NIDMPC_FLOOR_KERNEL_ NIDMPC_ALWAYS_INLINE
#if defined(__GNUC__) && !defined(__clang__) && !defined(__FP_FAST_FMA)
#define NIDMPC_FLOOR_LANES_EXACT 1
#else
#define NIDMPC_FLOOR_LANES_EXACT 0
#endif
#endif

template <class V, bool kGradient>
NIDMPC_FLOOR_KERNEL_ void tracking_floor_sweep(const FloorInput<V>& in, int steps,
                                               FloorOutput<V>& out) {
  using L = FloorLanes<V>;
  const V& k = in.gain;
  const V& l = in.l;
  const V& dt = in.dt;
  const int n = steps;
  const V h = dt / static_cast<double>(n);
  const double dh = 1.0 / n;
  const V inv_l = 1.0 / l;

  V s0, c0;
  floor_sin_cos(in.theta, s0, c0);
  // The ellipse's angle φ as [cos φ, sin φ], and e^{-k τ}: advanced by recurrences over half
  // steps (off the chain of dependent operations through θ), by a rotation and by a product.
  // Their rounding grows by about an ulp per half step, far below the scheme's error.
  V phi_c, phi_s;
  floor_sin_cos(V(in.omega * in.t0 + in.phase), phi_s, phi_c);
  V decay;
  L::set(decay, 1.0);
  // d0 = x_si(t0) - r(t0) and its derivative in l, [cos θ0, sin θ0]; pre-multiplied by -k / l
  // (what u_si / l takes of them) and by k² / l (what its time derivative takes). The
  // reference's ṙ / l = [-a ω sin φ, b ω cos φ] / l and r̈ / l = -ω² [a cos φ, b sin φ] / l.
  const V d0x = in.x + l * c0 - (in.center_x + in.a * phi_c);
  const V d0y = in.y + l * s0 - (in.center_y + in.b * phi_s);
  const V kl = k * inv_l, nkl = -kl, kkl = k * kl;
  const V gx = nkl * d0x, gy = nkl * d0y;
  const V glx = nkl * c0, gly = nkl * s0;
  const V gtx = kkl * d0x, gty = kkl * d0y;
  const V omega_l = in.omega * inv_l, omega2_l = (-in.omega * in.omega) * inv_l;
  const V rdx = -in.a * omega_l, rdy = in.b * omega_l;
  const V rddx = in.a * omega2_l, rddy = in.b * omega2_l;
  V rot_s, rot_c;
  floor_sin_cos(V(0.5 * in.omega * h), rot_s, rot_c);
  V half_decay;
  floor_exp(V(-0.5 * k * h), half_decay);

  // u_si / l at one time, and its tangents along l and Δt (also divided by l) per component.
  struct Input {
    V u1, u2, du1_l, du1_t, du2_l, du2_t;
  };
  // Inputs at half step j (time t0 + j h / 2, which moves by j / (2 n) per unit of Δt).
  auto input = [&](int j, Input& at) {
    at.u1 = decay * gx + rdx * phi_s;
    at.u2 = decay * gy + rdy * phi_c;
    if (kGradient) {
      // ∂(u_si / l)/∂l = (∂u_si/∂l) / l - (u_si / l) / l, with ∂u_si/∂l = -k e^{-kτ} ∂d0/∂l;
      // d/dτ (u_si / l) = (k² e^{-kτ} d0 + r̈) / l, times ∂τ/∂Δt = j / (2 n).
      const double f = (0.5 * j) * dh;
      at.du1_l = decay * glx - inv_l * at.u1;
      at.du2_l = decay * gly - inv_l * at.u2;
      at.du1_t = f * (decay * gtx + rddx * phi_c);
      at.du2_t = f * (decay * gty + rddy * phi_s);
    }
  };
  auto advance = [&]() {
    const V c = rot_c * phi_c + rot_s * (-phi_s);
    phi_s = rot_c * phi_s + rot_s * phi_c;
    phi_c = c;
    decay *= half_decay;
  };

  Input at[3];  // start, middle, end of the step; the end is the next step's start
  input(0, at[0]);
  // θ and its tangents ∂θ/∂l, ∂θ/∂Δt; Σ b w² and Σ b w w_z (J's quadrature).
  // sin θ_k, cos θ_k are carried from step to step (see floor_rotate).
  V theta = in.theta, q, sin_k = s0, cos_k = c0;
  L::set(q, 0.0);
  V theta_l = q, theta_t = q, q_l = q, q_t = q;
  constexpr double kC[4] = {0.0, 0.5, 0.5, 1.0};
  constexpr double kB[4] = {1.0, 2.0, 2.0, 1.0};
  constexpr int kAt[4] = {0, 1, 1, 2};
  const V h6 = h / 6.0;
  const double dh6 = dh / 6.0;
  for (int step = 0; step < n; ++step) {
    advance();
    input(2 * step + 1, at[1]);
    advance();
    input(2 * step + 2, at[2]);
    V sum, s = sin_k, c = cos_k;
    L::set(sum, 0.0);
    V stage_l = theta_l, stage_t = theta_t, sum_l = sum, sum_t = sum;
    NIDMPC_UNROLL_STAGES
    for (int i = 0; i < 4; ++i) {
      const Input& u = at[kAt[i]];
      // w = [-sin θ, cos θ] · u_si / l; ∂w/∂θ = -[cos θ, sin θ] · u_si / l.
      const V w = c * u.u2 - s * u.u1;
      q += kB[i] * (w * w);
      sum += kB[i] * w;
      if (kGradient) {
        const V rho = c * u.u1 + s * u.u2;
        const V w_l = (c * u.du2_l - s * u.du1_l) - rho * stage_l;
        const V w_t = (c * u.du2_t - s * u.du1_t) - rho * stage_t;
        const V bw = kB[i] * w;
        q_l += bw * w_l;
        q_t += bw * w_t;
        sum_l += kB[i] * w_l;
        sum_t += kB[i] * w_t;
        // X'_i = θ'_k + c_i (h w'_{i-1} + h' w_{i-1}), with h' = 1/N along Δt only.
        if (i < 3) {
          const V ch = kC[i + 1] * h;
          stage_l = theta_l + ch * w_l;
          stage_t = theta_t + ch * w_t + (kC[i + 1] * dh) * w;
        }
      }
      if (i < 3) floor_rotate(theta, sin_k, cos_k, V((kC[i + 1] * h) * w), s, c);
    }
    const V increment = h6 * sum;
    const V sin_prev = sin_k, cos_prev = cos_k;
    floor_rotate(theta, sin_prev, cos_prev, increment, sin_k, cos_k);
    theta += increment;
    if (kGradient) {
      theta_l += h6 * sum_l;
      theta_t += h6 * sum_t + dh6 * sum;
    }
    at[0] = at[2];
  }
  const V& c_h = in.horizon_weight;
  const V& weight = in.wheel_weight;
  const V& beta = in.beta;
  out.cost = weight * h6 * q + beta * l * l * dt + c_h / dt;
  if (kGradient) {
    out.grad_l = 2.0 * weight * h6 * q_l + 2.0 * beta * l * dt;
    out.grad_dt = weight * (dh6 * q + 2.0 * h6 * q_t) + beta * l * l - c_h / (dt * dt);
  }
}

// The lanes' sweep with the gradient. On x86-64 with GCC's vector lanes, where the build's target
// has no AVX2 (the default x86-64 target has SSE2 only), a copy compiled for AVX2 runs on
// processors that have it: W = 4 lanes fill one 256-bit register where SSE2 needs two. It is
// compiled without FMA, so its arithmetic is the same IEEE arithmetic, lane for lane.
#if defined(NIDMPC_LANE_VECTORS_) && defined(__x86_64__) && !defined(__AVX2__) && \
    !defined(NIDMPC_NO_AVX2_DISPATCH)
template <class V>
__attribute__((target("avx2"), noinline)) void floor_lanes_sweep_avx2(const FloorInput<V>& in,
                                                                      int steps,
                                                                      FloorOutput<V>& out) {
  tracking_floor_sweep<V, true>(in, steps, out);
}

inline bool floor_lanes_have_avx2() {
  static const bool avx2 = __builtin_cpu_supports("avx2");
  return avx2;
}

template <class V>
void floor_lanes_sweep(const FloorInput<V>& in, int steps, FloorOutput<V>& out) {
  if (floor_lanes_have_avx2()) {
    floor_lanes_sweep_avx2(in, steps, out);
  } else {
    tracking_floor_sweep<V, true>(in, steps, out);
  }
}
#else
template <class V>
void floor_lanes_sweep(const FloorInput<V>& in, int steps, FloorOutput<V>& out) {
  tracking_floor_sweep<V, true>(in, steps, out);
}
#endif

// One lane's inputs from a problem (wheel_weight: its (1 - β) (l_w / r_w)²).
template <class V>
NIDMPC_ALWAYS_INLINE void floor_input(const TrackingProblem<EllipseReference>& problem,
                                      double wheel_weight, const Eigen::Vector3d& x0, double t0,
                                      double l, double dt, FloorInput<V>& in, int lane = 0) {
  using L = FloorLanes<V>;
  const EllipseReference& ref = problem.reference();
  const TrackingSettings& set = problem.settings();
  L::at(in.x, lane) = x0(0);
  L::at(in.y, lane) = x0(1);
  L::at(in.theta, lane) = x0(2);
  L::at(in.t0, lane) = t0;
  L::at(in.l, lane) = l;
  L::at(in.dt, lane) = dt;
  L::at(in.center_x, lane) = ref.center_x;
  L::at(in.center_y, lane) = ref.center_y;
  L::at(in.a, lane) = ref.a;
  L::at(in.b, lane) = ref.b;
  L::at(in.omega, lane) = ref.omega;
  L::at(in.phase, lane) = ref.phase;
  L::at(in.gain, lane) = set.gain;
  L::at(in.beta, lane) = set.beta;
  L::at(in.horizon_weight, lane) = set.horizon_weight;
  L::at(in.wheel_weight, lane) = wheel_weight;
}

// (1 - β) (l_w / r_w)²: the weight of w² in the running cost.
inline double floor_wheel_weight(const TrackingProblem<EllipseReference>& problem) {
  const double ratio = problem.robot().base_length / problem.robot().wheel_radius;
  return (1.0 - problem.settings().beta) * ratio * ratio;
}

}  // namespace detail

/// J(l, Δt) and its gradient for the paper's problem (TrackingProblem with the ellipse), from its
/// structure: under u_si = k (r - x_si) + ṙ the NID point x_si = [x, y] + l [cos θ, sin θ]
/// obeys d/dt (x_si - r) = -k (x_si - r), so
///   x_si(t) = r(t) + e^{-k (t - t0)} d0,  d0 = x_si(t0) - r(t0),
///   u_si(t) = ṙ(t) - k e^{-k (t - t0)} d0
/// are known in closed form, and only the heading θ' = w = [-sin θ, cos θ] · u_si(t) / l is
/// integrated: RK4 with `steps` steps on this scalar ODE, with the running cost
/// L = (1 - β) ((l_w / r_w) w)² + β l² by the same stages (the β l² term integrates exactly to
/// β l² Δt) and C(Δt) = c / Δt. The gradient is the exact derivative of this discrete J (forward
/// mode: ∂θ/∂l and ∂θ/∂Δt carried beside θ), where l enters through 1 / l in w and through d0,
/// and Δt through h = Δt / steps and the stage times.
///
/// This is a different discretisation of the same continuous J than Rk4Sweep's (which integrates
/// [x, y, θ] and so does not reproduce the exponential exactly): both are fourth order and agree
/// to their discretisation error, not to rounding. Measured
/// (tests/cpp/core/tracking_floor_test.cpp): at 20000 steps the two agree to 1e-11 relative in J
/// and 1e-9 in the gradient; at 50 steps their errors against that are of one order (1e-11 to 3e-5
/// relative over the test's cases, the structural one the smaller in all but one, by at most 2.1x).
/// The model has no saturation, as TrackingProblem. Models the sweep interface of Rk4Sweep
/// (ProblemType, evaluate, evaluate_cost), so it can drive a Solver. The problem is held by
/// reference and must outlive the sweep; nothing allocates.
class TrackingFloorSweep {
 public:
  using ProblemType = TrackingProblem<EllipseReference>;
  using State = ProblemType::State;
  using Param = ProblemType::Param;
  using Result = SweepResult<1>;

  /// Most steps a sweep may take (as Rk4Sweep).
  static constexpr int kMaxSteps = 1000000;

  /// steps >= 1: number of RK4 steps over the horizon.
  TrackingFloorSweep(const ProblemType& problem, int steps) : problem_(problem), steps_(steps) {
    if (steps < 1 || steps > kMaxSteps) {
      detail::throw_invalid("steps", std::to_string(steps),
                            "an integer in [1, " + std::to_string(kMaxSteps) + "]");
    }
    wheel_weight_ = detail::floor_wheel_weight(problem);
    result_.grad_p.setZero();
  }

  TrackingFloorSweep(const TrackingFloorSweep&) = delete;
  TrackingFloorSweep& operator=(const TrackingFloorSweep&) = delete;

  const ProblemType& problem() const { return problem_; }
  int steps() const { return steps_; }

  /// J only. x0 = [x, y, θ] (m, m, rad), p = [l] (m, > 0), Δt > 0 (s). Throws as evaluate();
  /// under NIDMPC_NO_EXCEPTIONS returns NaN on failure.
  double evaluate_cost(const State& x0, double t0, const Param& p, double dt) {
    double j = 0.0;
    const SweepStatus status = try_evaluate_cost(x0, t0, p, dt, j);  // sets j first
    return detail::cost_or_raise(status, j, result_, message_);
  }

  /// J only, never throwing: the status, and J in `cost_out` when it is kOk.
  SweepStatus try_evaluate_cost(const State& x0, double t0, const Param& p, double dt,
                                double& cost_out) {
    if (!detail::sweep_inputs_valid(message_, problem_, x0, t0, p, dt)) {
      return SweepStatus::kInvalidInput;
    }
    Result r;
    sweep<false>(x0, t0, p(0), dt, r);
    cost_out = r.cost;
    if (!std::isfinite(r.cost)) {
      message_.set("tracking floor sweep produced a non-finite cost");
      return SweepStatus::kIntegrationFailed;
    }
    return SweepStatus::kOk;
  }

  /// J, ∂J/∂l and ∂J/∂Δt in one forward sweep. Throws std::invalid_argument for an invalid
  /// argument and IntegrationError for a non-finite result.
  const Result& evaluate(const State& x0, double t0, const Param& p, double dt) {
    return detail::raise_on_failure(try_evaluate(x0, t0, p, dt), message_);
  }

  /// evaluate() without exceptions: the result's status says whether it is valid, message() why
  /// not (the interface Solver drives).
  const Result& try_evaluate(const State& x0, double t0, const Param& p, double dt) {
    result_.flag = 0;
    if (!detail::sweep_inputs_valid(message_, problem_, x0, t0, p, dt)) {
      result_.status = SweepStatus::kInvalidInput;
      return result_;
    }
    sweep<true>(x0, t0, p(0), dt, result_);
    if (detail::sweep_output_finite(message_, result_, "tracking floor")) {
      result_.status = SweepStatus::kOk;
    } else {
      result_.status = SweepStatus::kIntegrationFailed;
      result_.flag = IntegrationError::kNonFiniteFlag;
    }
    return result_;
  }

  /// Why the last evaluation failed.
  const char* message() const { return message_.c_str(); }

 private:
  template <bool kGradient>
  NIDMPC_ALWAYS_INLINE void sweep(const State& x0, double t0, double l, double dt,
                                  Result& out) const {
    detail::FloorInput<double> in;
    detail::floor_input(problem_, wheel_weight_, x0, t0, l, dt, in);
    detail::FloorOutput<double> o;
    detail::tracking_floor_sweep<double, kGradient>(in, steps_, o);
    out.cost = o.cost;
    if (kGradient) {
      out.grad_p(0) = o.grad_l;
      out.grad_dt = o.grad_dt;
    }
  }

  const ProblemType& problem_;
  int steps_;
  double wheel_weight_ = 0.0;
  detail::Message message_;
  Result result_;
};

/// TrackingFloorSweep for W robots at once, each in a lane of a vector of W doubles (SSE2 or
/// AVX registers on x86-64, NEON on AArch64, plain loops elsewhere). One robot's sweep is a chain
/// of dependent operations from stage to stage, which leaves most of a core idle; W independent
/// chains side by side fill it. Each lane runs TrackingFloorSweep's arithmetic, operation for
/// operation: a lane's cost and gradient are the ones TrackingFloorSweep(problem, steps) gives,
/// to the bit where NIDMPC_FLOOR_LANES_EXACT (GCC on x86-64 without FMA, AArch64 and armhf;
/// measured also on x86-64 with -march=native), else within a rounding. The lanes share `steps`;
/// each has its own problem, pose, t0, l and Δt. Nothing allocates; the problems are read during
/// the call only.
template <int W = 4>
class TrackingFloorLanes {
  static_assert(W >= 1, "at least one lane");

 public:
  static constexpr int kLanes = W;
  using ProblemType = TrackingProblem<EllipseReference>;
  using State = ProblemType::State;
  using Param = ProblemType::Param;
  using Result = SweepResult<1>;

  /// steps: as TrackingFloorSweep's.
  explicit TrackingFloorLanes(int steps) : steps_(steps) {
    if (steps < 1 || steps > TrackingFloorSweep::kMaxSteps) {
      detail::throw_invalid(
          "steps", std::to_string(steps),
          "an integer in [1, " + std::to_string(TrackingFloorSweep::kMaxSteps) + "]");
    }
  }

  int steps() const { return steps_; }

  /// Lanes i < count (1 <= count <= W): J and its gradient for *problems[i] at (*x0[i], t0[i],
  /// l[i], dt[i]) into out[i], as TrackingFloorSweep::try_evaluate would give them. A lane's
  /// status is kOk, kInvalidInput (nothing integrated) or kIntegrationFailed (a non-finite result;
  /// flag IntegrationError::kNonFiniteFlag); the text of why is the robot's own sweep's to give.
  void try_evaluate(int count, const ProblemType* const* problems, const State* const* x0,
                    const double* t0, const double* l, const double* dt, Result* out) {
    int lane_of[W];
    int used = 0;
    Param p;
    for (int i = 0; i < count && i < W; ++i) {
      p(0) = l[i];
      out[i].flag = 0;
      if (!detail::sweep_inputs_valid(message_, *problems[i], *x0[i], t0[i], p, dt[i])) {
        out[i].status = SweepStatus::kInvalidInput;
        continue;
      }
      put(i, used, problems, x0, t0, l, dt);
      lane_of[used++] = i;
    }
    if (used == 0) return;
    for (int lane = used; lane < W; ++lane) put(lane_of[0], lane, problems, x0, t0, l, dt);
    detail::FloorOutput<Lanes> o;
    detail::floor_lanes_sweep(in_, steps_, o);
    for (int lane = 0; lane < used; ++lane) {
      Result& r = out[lane_of[lane]];
      r.cost = L::at(o.cost, lane);
      r.grad_p(0) = L::at(o.grad_l, lane);
      r.grad_dt = L::at(o.grad_dt, lane);
      if (std::isfinite(r.cost) && std::isfinite(r.grad_p(0)) && std::isfinite(r.grad_dt)) {
        r.status = SweepStatus::kOk;
      } else {
        r.status = SweepStatus::kIntegrationFailed;
        r.flag = IntegrationError::kNonFiniteFlag;
      }
    }
  }

 private:
  using Lanes = typename detail::LaneVector<W>::type;
  using L = detail::FloorLanes<Lanes>;

  void put(int i, int lane, const ProblemType* const* problems, const State* const* x0,
           const double* t0, const double* l, const double* dt) {
    const ProblemType& problem = *problems[i];
    detail::floor_input(problem, detail::floor_wheel_weight(problem), *x0[i], t0[i], l[i], dt[i],
                        in_, lane);
  }

  int steps_;
  detail::FloorInput<Lanes> in_;
  detail::Message message_;
};

}  // namespace nidmpc
