// SPDX-License-Identifier: MIT
// GRAMPC against nidmpc on the paper's problem (Sec. V, corrected forms), in one process, with
// randomly ordered, interleaved rounds: one value and gradient, a cold solve and a warm
// closed-loop tick. GRAMPC optimises exactly a parameter and a free horizon (OptimParam,
// OptimTime) by adjoint gradients; its problem is bench/grampc_problem.c. Both solvers are
// checked against the true optimum (nidmpc converged to a tight tolerance, its cost re-evaluated
// by RK4 with many steps) on every solve and every tick: a figure counts only where the solver
// reached it, since GRAMPC's step-size convergence test can report a tick converged without
// having moved. bench/harness/peers.py builds this (with GRAMPC's C sources, outside the tree)
// and runs it. Prints its checks to stderr and one JSON object to stdout (or --out FILE).
// Times are CPU time of this thread (CLOCK_THREAD_CPUTIME_ID), medians over rounds.

#include <time.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <memory>
#include <nidmpc/rk4_sweep.hpp>
#include <nidmpc/solver.hpp>
#include <nidmpc/tracking_floor.hpp>
#include <nidmpc/tracking_problem.hpp>
#include <random>
#include <string>
#include <vector>

extern "C" {
#include "grampc.h"
#include "grampc_problem.h"
}

#include "bench_util.hpp"

namespace {

using Problem = nidmpc::TrackingProblem<>;
using State = Problem::State;
using Param = Problem::Param;
using Rk4 = nidmpc::Rk4Sweep<Problem>;
using Rk4Solver = nidmpc::Solver<Rk4>;
// nidmpc's structural sweep for this problem (closed-form NID point, only θ integrated).
using Structural = nidmpc::TrackingFloorSweep;
using StructuralSolver = nidmpc::Solver<Structural>;

constexpr double kHalfPi = 1.5707963267948966;
constexpr double kTick = 0.033;
constexpr int kRk4Steps = 50;
constexpr int kAccurateSteps = 4000;  // RK4-4000: J and its gradient to about 1e-13
constexpr double kColdL = 0.1, kColdDt = 1.0;
constexpr double kLMin = 0.01, kLMax = 0.5, kDtMin = 0.05, kDtMax = 5.0;
constexpr double kSameOptimum = 1e-6;  // relative cost above the true optimum that still counts
constexpr int kTicks = 300;
constexpr int kCoarseSteps = 10;

const Problem& problem() {
  static const Problem p(nidmpc::RobotProfile::gritsbot(), nidmpc::TrackingSettings{0.01});
  return p;
}
State state_of(int which) { return which == 0 ? State(0.4, 0.0, kHalfPi) : State(0.0, 0.0, 0.0); }
Param param(double l) { return Param::Constant(l); }

nidmpc::SolverSettings solver_settings(double tolerance = 1e-6) {
  nidmpc::SolverSettings s;
  s.method = nidmpc::SolverMethod::kProjectedBfgs;
  s.tolerance = tolerance;
  s.max_iterations = 500;
  s.p_lower = Eigen::VectorXd::Constant(1, kLMin);
  s.p_upper = Eigen::VectorXd::Constant(1, kLMax);
  s.dt_lower = kDtMin;
  s.dt_upper = kDtMax;
  return s;
}

Rk4& accurate() {
  static Rk4 sweep(problem(), kAccurateSteps);
  return sweep;
}
double accurate_cost(const State& x0, double t0, double l, double dt) {
  return accurate().evaluate_cost(x0, t0, param(l), dt);
}

using nidmpc_bench::median;
using nidmpc_bench::thread_seconds;

// Runs every contender once per round, in a random order each round, and returns the median
// over rounds of each one's seconds per call: a contender returns (seconds, calls) of its round.
std::vector<double> interleaved(const std::vector<std::function<std::pair<double, int>()>>& runs,
                                int rounds) {
  std::vector<std::vector<double>> per(runs.size());
  std::vector<std::size_t> order(runs.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::mt19937 rng(11);
  for (int r = 0; r < rounds; ++r) {
    std::shuffle(order.begin(), order.end(), rng);
    for (std::size_t i : order) {
      const auto [seconds, calls] = runs[i]();
      per[i].push_back(seconds / calls);
    }
  }
  std::vector<double> out;
  for (auto& v : per) out.push_back(median(v));
  return out;
}

// ---- GRAMPC --------------------------------------------------------------------------------

NidmpcGrampcProblem grampc_constants() {
  const auto& p = problem();
  const double k = p.robot().base_length / p.robot().wheel_radius;
  NidmpcGrampcProblem c;
  c.beta = p.settings().beta;
  c.wheel_weight = (1.0 - c.beta) * k * k;
  c.gain = p.settings().gain;
  c.horizon_weight = p.settings().horizon_weight;
  c.a = p.reference().a;
  c.b = p.reference().b;
  c.omega = p.reference().omega;
  return c;
}

struct GrampcConfig {
  std::string integrator = "erk4";
  int nhor = kRk4Steps + 1;  // grid points: 50 RK4 steps
  std::string cost = "trapezoidal";
  double rel_tol = 1e-8;  // ConvergenceGradientRelTol
  int max_grad_iter = 1000;
  // > 0: warm ticks run this many iterations with ConvergenceCheck off (cold solves keep the
  // check and max_grad_iter).
  int tick_iterations = 0;
  double line_search_max = 1e3;
  double line_search_init = 1e-2;
  bool defaults = false;  // GRAMPC's own defaults but for OptimParam/OptimTime and the bounds
  std::string describe() const {
    char s[200];
    if (defaults) {
      std::snprintf(s, sizeof s, "defaults (erk2, Nhor 30, adaptive line search), MaxGradIter %d",
                    max_grad_iter);
    } else {
      std::snprintf(s, sizeof s,
                    "%s, Nhor %d, cost %s, explicit1, LineSearchMax %g, LineSearchInit %g, "
                    "ConvergenceGradientRelTol %g, MaxGradIter %d",
                    integrator.c_str(), nhor, cost.c_str(), line_search_max, line_search_init,
                    rel_tol, max_grad_iter);
    }
    std::string out = s;
    if (tick_iterations > 0) {
      out +=
          "; warm ticks: " + std::to_string(tick_iterations) + " iterations, ConvergenceCheck off";
    }
    return out;
  }
};

class Grampc {
 public:
  explicit Grampc(const GrampcConfig& config) : config_(config), constants_(grampc_constants()) {
    grampc_init(&g_, &constants_);
    const double pmin[1] = {kLMin}, pmax[1] = {kLMax}, p0[1] = {kColdL}, u0[1] = {0.0};
    grampc_setparam_real_vector(g_, "pmin", pmin);
    grampc_setparam_real_vector(g_, "pmax", pmax);
    grampc_setparam_real_vector(g_, "u0", u0);
    grampc_setparam_real(g_, "Tmin", kDtMin);
    grampc_setparam_real(g_, "Tmax", kDtMax);
    grampc_setparam_real(g_, "Thor", kColdDt);
    grampc_setparam_real(g_, "dt", kTick);
    grampc_setopt_string(g_, "OptimControl", "off");
    grampc_setopt_string(g_, "OptimParam", "on");
    grampc_setopt_string(g_, "OptimTime", "on");
    grampc_setopt_int(g_, "MaxMultIter", 1);
    grampc_setopt_int(g_, "MaxGradIter", config.max_grad_iter);
    grampc_setopt_string(g_, "ConvergenceCheck", "on");
    grampc_setopt_string(g_, "EqualityConstraints", "off");
    grampc_setopt_string(g_, "InequalityConstraints", "off");
    grampc_setopt_string(g_, "TerminalEqualityConstraints", "off");
    grampc_setopt_string(g_, "TerminalInequalityConstraints", "off");
    if (!config.defaults) {
      // The horizon is re-optimised each tick, not shortened by a sampling period.
      grampc_setopt_string(g_, "ShiftControl", "off");
      grampc_setopt_int(g_, "Nhor", config.nhor);
      grampc_setopt_string(g_, "Integrator", config.integrator.c_str());
      grampc_setopt_string(g_, "IntegratorCost", config.cost.c_str());
      grampc_setopt_string(g_, "LineSearchType", "explicit1");
      grampc_setopt_real(g_, "LineSearchMax", config.line_search_max);
      grampc_setopt_real(g_, "LineSearchInit", config.line_search_init);
      grampc_setopt_real(g_, "ConvergenceGradientRelTol", config.rel_tol);
    }
    grampc_setparam_real_vector(g_, "p0", p0);
  }
  ~Grampc() { grampc_free(&g_); }
  Grampc(const Grampc&) = delete;
  Grampc& operator=(const Grampc&) = delete;

  const GrampcConfig& config() const { return config_; }

  // J, dJ/dl, dJ/dT at (x0, t0, l, T): GRAMPC's forward integration, cost, backward adjoint
  // integration and the parameter and horizon gradients, as one iteration of grampc_run does.
  void value_gradient(const State& x0, double t0, double l, double T, double out[3]) {
    const double x[3] = {x0(0), x0(1), x0(2)};
    grampc_setparam_real_vector(g_, "x0", x);
    g_->param->t0 = t0;
    std::memcpy(g_->rws->x, x, sizeof x);
    g_->rws->p[0] = l;
    g_->rws->T = T;
    discretize_time(g_->rws->t, T, g_);
    double j[2];
    evaluate_sys(g_->rws->t, g_->rws->u, g_->rws->p, g_);
    evaluate_constraints(g_->rws->t, g_->rws->u, g_->rws->p, 1, 0, g_);
    evaluate_cost(j, g_->rws->t, g_->rws->u, g_->rws->p, g_);
    evaluate_adjsys(g_->rws->t, g_->rws->u, g_->rws->p, g_);
    evaluate_gradp(g_);
    evaluate_gradT(g_);
    out[0] = j[0];
    out[1] = g_->rws->gradp[0];
    out[2] = g_->rws->gradT;
  }

  // Cold solve from (l, T) = (0.1, 1).
  void solve(const State& x0, double t0) {
    const double p0[1] = {kColdL};
    grampc_setparam_real_vector(g_, "p0", p0);
    grampc_setparam_real(g_, "Thor", kColdDt);
    g_->opt->MaxGradIter = config_.max_grad_iter;
    g_->opt->ConvergenceCheck = INT_ON;
    run(x0, t0);
  }
  // One closed-loop tick, warm-started from the last solution.
  void tick(const State& x0, double t0) {
    if (config_.tick_iterations > 0) {
      g_->opt->MaxGradIter = config_.tick_iterations;
      g_->opt->ConvergenceCheck = INT_OFF;
    }
    run(x0, t0);
  }
  void run(const State& x0, double t0) {
    const double x[3] = {x0(0), x0(1), x0(2)};
    grampc_setparam_real_vector(g_, "x0", x);
    grampc_setparam_real(g_, "t0", t0);
    grampc_run(g_);
  }
  double l() const { return g_->sol->pnext[0]; }
  double T() const { return g_->sol->Tnext; }
  int iterations() const { return g_->sol->iter[0]; }
  bool says_converged() const { return (g_->sol->status & STATUS_GRADIENT_CONVERGED) != 0; }

 private:
  GrampcConfig config_;
  NidmpcGrampcProblem constants_;
  typeGRAMPC* g_ = nullptr;
};

// ---- accuracy -------------------------------------------------------------------------------

struct Point {
  int which;
  double l, dt;
};
const Point kPoints[] = {{0, 0.1, 1.0}, {0, 0.5, 4.0}, {1, 0.1, 1.0}, {1, 0.5, 4.0}};

// Largest relative error of the gradient (dJ/dl, dJ/ddt; 2-norm) and of J over kPoints, against
// RK4-4000.
struct Accuracy {
  double grad = 0.0, cost = 0.0;
};

Accuracy accuracy_of(const std::function<void(const Point&, double[3])>& f) {
  Accuracy a;
  for (const Point& q : kPoints) {
    const auto& r = accurate().evaluate(state_of(q.which), 0.0, param(q.l), q.dt);
    const double truth[3] = {r.cost, r.grad_p(0), r.grad_dt};
    double got[3];
    f(q, got);
    a.cost = std::max(a.cost, std::abs(got[0] - truth[0]) / std::abs(truth[0]));
    a.grad = std::max(
        a.grad, std::hypot(got[1] - truth[1], got[2] - truth[2]) / std::hypot(truth[1], truth[2]));
  }
  return a;
}

template <class Sweep>
Accuracy nidmpc_accuracy() {
  Sweep sweep(problem(), kRk4Steps);
  return accuracy_of([&](const Point& q, double out[3]) {
    const auto& r = sweep.evaluate(state_of(q.which), 0.0, param(q.l), q.dt);
    out[0] = r.cost;
    out[1] = r.grad_p(0);
    out[2] = r.grad_dt;
  });
}

Accuracy grampc_accuracy(const GrampcConfig& c) {
  Grampc g(c);
  return accuracy_of([&](const Point& q, double out[3]) {
    g.value_gradient(state_of(q.which), 0.0, q.l, q.dt, out);
  });
}

// ---- the closed loop and its true optima ----------------------------------------------------

// Poses one tick apart, the robot driven by the NID controller with the l nidmpc picks (as
// bench_nidmpc's closed loop), and the true optimum's cost at each pose.
struct Loop {
  std::vector<State> poses;
  std::vector<double> optimum;  // accurate J at nidmpc's solution converged to 1e-10
  std::vector<double> l, dt;    // that solution
};

Loop closed_loop(int which) {
  Loop loop;
  Rk4Solver solver(solver_settings(1e-10), problem(), kRk4Steps);
  State x = state_of(which);
  solver.solve(x, 0.0, param(kColdL), kColdDt);
  for (int k = 0; k < kTicks; ++k) {
    if (k > 0) {
      nidmpc_bench::advance(problem(), x, param(solver.result().p(0)), (k - 1) * kTick, kTick);
      solver.step(x, k * kTick, 500);
    }
    loop.poses.push_back(x);
    const auto& r = solver.result();
    loop.optimum.push_back(accurate_cost(x, k * kTick, r.p(0), r.dt));
    loop.l.push_back(r.p(0));
    loop.dt.push_back(r.dt);
  }
  return loop;
}

bool at_optimum(const State& x, double t0, double l, double dt, double optimum) {
  return accurate_cost(x, t0, l, dt) <= optimum * (1.0 + kSameOptimum);
}

// ---- output ---------------------------------------------------------------------------------

std::string json;
void put(const char* key, double value) {
  char s[160];
  std::snprintf(s, sizeof s, "%s\"%s\": %.6g", json.empty() ? "{" : ", ", key, value);
  json += s;
}
void put(const char* key, const std::string& value) {
  json += (json.empty() ? "{" : ", ") + std::string("\"") + key + "\": \"" + value + "\"";
}

}  // namespace

int main(int argc, char** argv) {
  bool quick = false;
  const char* out_path = nullptr;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--quick")) {
      quick = true;
    } else if (!std::strcmp(argv[i], "--out") && i + 1 < argc) {
      out_path = argv[++i];
    } else {
      std::fprintf(stderr, "usage: %s [--quick] [--out FILE]\n", argv[0]);
      return 2;
    }
  }
  const int rounds = quick ? 5 : 21;

  // 0. The closed loops (x0 = A and B) and their true optima; GRAMPC's convergence tolerance
  // tuned on them: the loosest ConvergenceGradientRelTol at which every warm tick of both loops
  // ends at the true optimum (its test compares successive iterates, not the gradient).
  const Loop loops[2] = {closed_loop(0), closed_loop(1)};
  GrampcConfig tuned;  // erk4, 51 points (50 steps), trapezoidal cost
  int fewest_missed = 1 << 30;
  double loosest = 0.0;
  for (double tol : {1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11}) {
    tuned.rel_tol = tol;
    int missed = 0, claimed = 0;
    for (const Loop& loop : loops) {
      Grampc g(tuned);
      g.solve(loop.poses[0], 0.0);
      for (int k = 1; k < kTicks; ++k) {
        g.tick(loop.poses[k], k * kTick);
        const bool ok = at_optimum(loop.poses[k], k * kTick, g.l(), g.T(), loop.optimum[k]);
        missed += !ok;
        claimed += !ok && g.says_converged();
        if (!ok && tol <= 1e-8) {
          const double j = accurate_cost(loop.poses[k], k * kTick, g.l(), g.T());
          std::fprintf(stderr,
                       "  x0=%c tick %d: grampc l=%.6f dt=%.6f (%d iterations, %s), rel err %.1e; "
                       "optimum l=%.6f dt=%.6f\n",
                       &loop == &loops[0] ? 'A' : 'B', k, g.l(), g.T(), g.iterations(),
                       g.says_converged() ? "says converged" : "not converged",
                       (j - loop.optimum[k]) / loop.optimum[k], loop.l[k], loop.dt[k]);
        }
      }
    }
    std::fprintf(stderr,
                 "grampc ConvergenceGradientRelTol %g: %d of %d warm ticks not at the true "
                 "optimum, %d of them reported converged\n",
                 tol, missed, 2 * (kTicks - 1), claimed);
    char key[64];
    std::snprintf(key, sizeof key, "tune_missed_%g", tol);
    put(key, missed);
    std::snprintf(key, sizeof key, "tune_claimed_%g", tol);
    put(key, claimed);
    if (missed < fewest_missed) fewest_missed = missed, loosest = tol;
    if (missed == 0) break;
  }
  tuned.rel_tol = loosest;  // the loosest tolerance with the fewest ticks missed
  put("grampc_rel_tol", tuned.rel_tol);
  // Without the convergence test: the fewest iterations per warm tick with every tick of both
  // loops at the true optimum.
  GrampcConfig fixed = tuned;
  for (int n : {1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 20, 30}) {
    fixed.tick_iterations = n;
    int missed = 0;
    for (const Loop& loop : loops) {
      Grampc g(fixed);
      g.solve(loop.poses[0], 0.0);
      for (int k = 1; k < kTicks; ++k) {
        g.tick(loop.poses[k], k * kTick);
        missed += !at_optimum(loop.poses[k], k * kTick, g.l(), g.T(), loop.optimum[k]);
      }
    }
    std::fprintf(stderr,
                 "grampc warm ticks of %d iterations, ConvergenceCheck off: %d of %d not at the "
                 "true optimum\n",
                 n, missed, 2 * (kTicks - 1));
    if (missed == 0) break;
    if (n == 30) fixed.tick_iterations = 0;  // none found: time the tolerance-tuned ticks only
  }
  put("grampc_tick_iterations", fixed.tick_iterations);

  // 1. Gradient accuracy: nidmpc's RK4-50 against GRAMPC's integrators on grids of growing size.
  const Accuracy nid_acc = nidmpc_accuracy<Rk4>();
  const Accuracy st_acc = nidmpc_accuracy<Structural>();
  std::fprintf(stderr,
               "accuracy against RK4-%d over %zu points: nidmpc rk4-50 grad %.1e cost %.1e; "
               "structural-50 grad %.1e cost %.1e\n",
               kAccurateSteps, std::size(kPoints), nid_acc.grad, nid_acc.cost, st_acc.grad,
               st_acc.cost);
  put("nidmpc_grad_err", nid_acc.grad);
  put("nidmpc_cost_err", nid_acc.cost);
  put("nidmpc_structural_grad_err", st_acc.grad);
  put("nidmpc_structural_cost_err", st_acc.cost);
  const Accuracy tuned_acc = grampc_accuracy(tuned);
  std::fprintf(stderr, "grampc %s: grad %.1e cost %.1e\n", tuned.describe().c_str(), tuned_acc.grad,
               tuned_acc.cost);
  put("grampc_grad_err", tuned_acc.grad);
  put("grampc_cost_err", tuned_acc.cost);
  // The smallest grid at which each integrator's gradient is as accurate as nidmpc's RK4-50.
  std::vector<GrampcConfig> equal;
  for (const char* integrator : {"erk4", "ruku45"}) {
    for (const char* cost : {"trapezoidal", "simpson"}) {
      for (int n : {51, 101, 151, 201, 301, 401, 601, 801, 1201, 1601}) {
        GrampcConfig c;
        c.integrator = integrator;
        c.cost = cost;
        c.nhor = n;
        const Accuracy a = grampc_accuracy(c);
        std::fprintf(stderr, "grampc %s, cost %s, Nhor %d: grad %.1e cost %.1e\n", integrator, cost,
                     n, a.grad, a.cost);
        put(("grad_err_" + c.integrator + "_" + c.cost + "_" + std::to_string(n)).c_str(), a.grad);
        if (a.grad <= nid_acc.grad) {
          const std::string key = c.integrator + "_" + c.cost;
          equal.push_back(c);
          put(("equal_nhor_" + key).c_str(), n);
          put(("equal_grad_err_" + key).c_str(), a.grad);
          break;
        }
      }
    }
  }

  // 2. Value and gradient, x0 = A, l = 0.1, dt = 1.
  {
    const State x = state_of(0);
    Rk4 sweep(problem(), kRk4Steps);
    Structural structural(problem(), kRk4Steps);
    std::vector<std::unique_ptr<Grampc>> peers;
    peers.push_back(std::make_unique<Grampc>(tuned));
    for (const auto& c : equal) peers.push_back(std::make_unique<Grampc>(c));
    const int calls = quick ? 200 : 1000;
    std::vector<std::function<std::pair<double, int>()>> runs;
    runs.push_back([&] {
      double sink = 0.0;
      const double t = thread_seconds();
      for (int i = 0; i < calls; ++i) sink += sweep.evaluate(x, 0.0, param(0.1), 1.0).cost;
      const double s = thread_seconds() - t;
      if (sink == 42.0) std::fprintf(stderr, " ");
      return std::make_pair(s, calls);
    });
    runs.push_back([&] {
      double sink = 0.0;
      const double t = thread_seconds();
      for (int i = 0; i < calls; ++i) sink += structural.evaluate(x, 0.0, param(0.1), 1.0).cost;
      const double s = thread_seconds() - t;
      if (sink == 42.0) std::fprintf(stderr, " ");
      return std::make_pair(s, calls);
    });
    for (auto& g : peers) {
      runs.push_back([&, gp = g.get()] {
        double out[3], sink = 0.0;
        const int n = std::max(20, calls * kRk4Steps / gp->config().nhor);
        const double t = thread_seconds();
        for (int i = 0; i < n; ++i) {
          gp->value_gradient(x, 0.0, 0.1, 1.0, out);
          sink += out[0];
        }
        const double s = thread_seconds() - t;
        if (sink == 42.0) std::fprintf(stderr, " ");
        return std::make_pair(s, n);
      });
    }
    const auto med = interleaved(runs, rounds);
    put("nidmpc_value_grad_s", med[0]);
    put("nidmpc_structural_value_grad_s", med[1]);
    put("grampc_value_grad_s", med[2]);
    std::fprintf(stderr, "value+gradient: nidmpc %.2f us, structural %.2f us, grampc tuned %.2f us",
                 1e6 * med[0], 1e6 * med[1], 1e6 * med[2]);
    for (std::size_t i = 0; i < equal.size(); ++i) {
      put(("grampc_value_grad_equal_" + equal[i].integrator + "_" + equal[i].cost + "_s").c_str(),
          med[3 + i]);
      std::fprintf(stderr, ", grampc %s %s Nhor %d %.2f us", equal[i].integrator.c_str(),
                   equal[i].cost.c_str(), equal[i].nhor, 1e6 * med[3 + i]);
    }
    std::fprintf(stderr, "\n");
  }

  // 3. Cold solves from (0.1, 1), x0 = A and B; each must reach the true optimum.
  for (int which = 0; which < 2; ++which) {
    const char tag = which == 0 ? 'A' : 'B';
    const State x = state_of(which);
    Rk4Solver truth(solver_settings(1e-10), problem(), kRk4Steps);
    const auto& tr = truth.solve(x, 0.0, param(kColdL), kColdDt);
    const double best = accurate_cost(x, 0.0, tr.p(0), tr.dt);
    Rk4Solver one(solver_settings(), problem(), kRk4Steps);
    Rk4Solver coarse(solver_settings(), problem(), kCoarseSteps),
        fine(solver_settings(), problem(), kRk4Steps);
    StructuralSolver s_one(solver_settings(), problem(), kRk4Steps);
    StructuralSolver s_coarse(solver_settings(), problem(), kCoarseSteps),
        s_fine(solver_settings(), problem(), kRk4Steps);
    Grampc g(tuned);
    GrampcConfig def;
    def.defaults = true;
    def.max_grad_iter = 5000;
    Grampc gdef(def);
    // What each reaches.
    one.solve(x, 0.0, param(kColdL), kColdDt);
    coarse.solve(x, 0.0, param(kColdL), kColdDt);
    fine.solve_from(coarse, x, 0.0);
    s_one.solve(x, 0.0, param(kColdL), kColdDt);
    s_coarse.solve(x, 0.0, param(kColdL), kColdDt);
    s_fine.solve_from(s_coarse, x, 0.0);
    g.solve(x, 0.0);
    gdef.solve(x, 0.0);
    auto rel = [&](double l, double dt) { return (accurate_cost(x, 0.0, l, dt) - best) / best; };
    const double e_one = rel(one.result().p(0), one.result().dt);
    const double e_two = rel(fine.result().p(0), fine.result().dt);
    const double e_s = std::max(rel(s_one.result().p(0), s_one.result().dt),
                                rel(s_fine.result().p(0), s_fine.result().dt));
    const double e_g = rel(g.l(), g.T()), e_def = rel(gdef.l(), gdef.T());
    std::fprintf(stderr,
                 "cold x0=%c: optimum l=%.6f dt=%.6f J=%.10f | nidmpc one level rel err %.1e, two "
                 "level %.1e | grampc tuned: %d iterations, l=%.6f dt=%.6f rel err %.1e%s | grampc "
                 "defaults: %d iterations, rel err %.1e\n",
                 tag, tr.p(0), tr.dt, best, e_one, e_two, g.iterations(), g.l(), g.T(), e_g,
                 g.says_converged() ? " (says converged)" : " (not converged)", gdef.iterations(),
                 e_def);
    const std::string t(1, tag);
    put(("cold_grampc_iterations_" + t).c_str(), g.iterations());
    put(("cold_grampc_rel_err_" + t).c_str(), e_g);
    put(("cold_grampc_defaults_iterations_" + t).c_str(), gdef.iterations());
    put(("cold_grampc_defaults_rel_err_" + t).c_str(), e_def);
    put(("cold_nidmpc_rel_err_" + t).c_str(), std::max(e_one, e_two));
    put(("cold_nidmpc_structural_rel_err_" + t).c_str(), e_s);
    const int calls = quick ? 5 : 20;
    std::vector<std::function<std::pair<double, int>()>> runs;
    runs.push_back([&] {
      const double t0 = thread_seconds();
      for (int i = 0; i < calls; ++i) one.solve(x, 0.0, param(kColdL), kColdDt);
      return std::make_pair(thread_seconds() - t0, calls);
    });
    runs.push_back([&] {
      const double t0 = thread_seconds();
      for (int i = 0; i < calls; ++i) {
        coarse.solve(x, 0.0, param(kColdL), kColdDt);
        fine.solve_from(coarse, x, 0.0);
      }
      return std::make_pair(thread_seconds() - t0, calls);
    });
    runs.push_back([&] {
      const double t0 = thread_seconds();
      for (int i = 0; i < calls; ++i) g.solve(x, 0.0);
      return std::make_pair(thread_seconds() - t0, calls);
    });
    runs.push_back([&] {
      const double t0 = thread_seconds();
      gdef.solve(x, 0.0);
      return std::make_pair(thread_seconds() - t0, 1);
    });
    runs.push_back([&] {
      const double t0 = thread_seconds();
      for (int i = 0; i < calls; ++i) s_one.solve(x, 0.0, param(kColdL), kColdDt);
      return std::make_pair(thread_seconds() - t0, calls);
    });
    runs.push_back([&] {
      const double t0 = thread_seconds();
      for (int i = 0; i < calls; ++i) {
        s_coarse.solve(x, 0.0, param(kColdL), kColdDt);
        s_fine.solve_from(s_coarse, x, 0.0);
      }
      return std::make_pair(thread_seconds() - t0, calls);
    });
    const auto med = interleaved(runs, quick ? 3 : 9);
    put(("cold_nidmpc_one_level_s_" + t).c_str(), med[0]);
    put(("cold_nidmpc_two_level_s_" + t).c_str(), med[1]);
    put(("cold_grampc_s_" + t).c_str(), med[2]);
    put(("cold_grampc_defaults_s_" + t).c_str(), med[3]);
    put(("cold_nidmpc_structural_one_level_s_" + t).c_str(), med[4]);
    put(("cold_nidmpc_structural_two_level_s_" + t).c_str(), med[5]);
    std::fprintf(stderr,
                 "cold x0=%c: nidmpc one level %.1f us, two level %.1f us, structural %.1f / %.1f "
                 "us (rel err %.1e); grampc tuned %.1f us, defaults %.1f us\n",
                 tag, 1e6 * med[0], 1e6 * med[1], 1e6 * med[4], 1e6 * med[5], e_s, 1e6 * med[2],
                 1e6 * med[3]);
  }

  // 4. Warm closed-loop ticks, x0 = A and B, each checked against the true optimum.
  for (int which = 0; which < 2; ++which) {
    const char tag = which == 0 ? 'A' : 'B';
    const std::string t(1, tag);
    const Loop& loop = loops[which];
    Rk4Solver plain(solver_settings(), problem(), kRk4Steps);
    auto ex_settings = solver_settings();
    ex_settings.extrapolate_warm_start = true;
    Rk4Solver extrapolated(ex_settings, problem(), kRk4Steps);
    StructuralSolver structural(ex_settings, problem(), kRk4Steps);
    Grampc g_check(tuned), g_fixed(fixed);
    // One pass over the loop: ticks 1..kTicks-1 after an untimed cold solve at pose 0, timed as
    // a whole; with check, counts the ticks at the true optimum instead (its time is not used).
    struct Pass {
      double seconds = 0.0;
      int at_optimum = 0, says_converged = 0;
      long iterations = 0;
    };
    auto pass_nidmpc = [&](auto& s, bool check) {
      Pass p;
      s.solve(loop.poses[0], 0.0, param(kColdL), kColdDt);
      const double t0 = thread_seconds();
      for (int k = 1; k < kTicks; ++k) {
        const auto& r = s.step(loop.poses[k], k * kTick, 50);
        p.iterations += r.iterations;
        p.says_converged += r.status == nidmpc::SolverStatus::kConverged;
        if (check)
          p.at_optimum += at_optimum(loop.poses[k], k * kTick, r.p(0), r.dt, loop.optimum[k]);
      }
      p.seconds = thread_seconds() - t0;
      return p;
    };
    auto pass_grampc = [&](Grampc& g, bool check) {
      Pass p;
      g.solve(loop.poses[0], 0.0);
      const double t0 = thread_seconds();
      for (int k = 1; k < kTicks; ++k) {
        g.tick(loop.poses[k], k * kTick);
        p.iterations += g.iterations();
        p.says_converged += g.says_converged();
        if (check)
          p.at_optimum += at_optimum(loop.poses[k], k * kTick, g.l(), g.T(), loop.optimum[k]);
      }
      p.seconds = thread_seconds() - t0;
      return p;
    };
    const Pass cp = pass_nidmpc(plain, true), ce = pass_nidmpc(extrapolated, true),
               cg = pass_grampc(g_check, true), cf = pass_grampc(g_fixed, true),
               cs = pass_nidmpc(structural, true);
    const int n = kTicks - 1;
    std::fprintf(stderr,
                 "warm x0=%c, %d ticks at the true optimum (1e-6): nidmpc %d (extrapolated %d), "
                 "grampc %d (says converged %d, %.2f iterations per tick)\n",
                 tag, n, cp.at_optimum, ce.at_optimum, cg.at_optimum, cg.says_converged,
                 static_cast<double>(cg.iterations) / n);
    std::fprintf(stderr,
                 "warm x0=%c: grampc with %d iterations per tick, no check: %d at the "
                 "true optimum\n",
                 tag, fixed.tick_iterations, cf.at_optimum);
    put(("warm_grampc_fixed_at_optimum_" + t).c_str(), cf.at_optimum);
    put(("warm_nidmpc_structural_at_optimum_" + t).c_str(), cs.at_optimum);
    put(("warm_ticks_" + t).c_str(), n);
    put(("warm_nidmpc_at_optimum_" + t).c_str(), cp.at_optimum);
    put(("warm_nidmpc_extrapolated_at_optimum_" + t).c_str(), ce.at_optimum);
    put(("warm_grampc_at_optimum_" + t).c_str(), cg.at_optimum);
    put(("warm_grampc_says_converged_" + t).c_str(), cg.says_converged);
    put(("warm_grampc_iterations_" + t).c_str(), static_cast<double>(cg.iterations) / n);
    std::vector<std::function<std::pair<double, int>()>> runs;
    runs.push_back([&] { return std::make_pair(pass_nidmpc(plain, false).seconds, n); });
    runs.push_back([&] { return std::make_pair(pass_nidmpc(extrapolated, false).seconds, n); });
    runs.push_back([&] { return std::make_pair(pass_grampc(g_check, false).seconds, n); });
    runs.push_back([&] { return std::make_pair(pass_grampc(g_fixed, false).seconds, n); });
    runs.push_back([&] { return std::make_pair(pass_nidmpc(structural, false).seconds, n); });
    const auto med = interleaved(runs, quick ? 3 : 11);
    put(("warm_nidmpc_structural_s_" + t).c_str(), med[4]);
    put(("warm_grampc_fixed_s_" + t).c_str(), med[3]);
    put(("warm_nidmpc_s_" + t).c_str(), med[0]);
    put(("warm_nidmpc_extrapolated_s_" + t).c_str(), med[1]);
    put(("warm_grampc_s_" + t).c_str(), med[2]);
    std::fprintf(stderr,
                 "warm x0=%c: nidmpc %.2f us, extrapolated %.2f us, structural extrapolated %.2f "
                 "us (%d at the optimum); grampc %.2f us (convergence test), %.2f us (%d "
                 "iterations)\n",
                 tag, 1e6 * med[0], 1e6 * med[1], 1e6 * med[4], cs.at_optimum, 1e6 * med[2],
                 1e6 * med[3], fixed.tick_iterations);
  }
  put("grampc_tuned", tuned.describe());
  put("grampc_fixed", fixed.describe());
  json += "}\n";
  if (out_path) {
    FILE* f = std::fopen(out_path, "w");
    if (!f) {
      std::perror(out_path);
      return 1;
    }
    std::fputs(json.c_str(), f);
    std::fclose(f);
  } else {
    std::fputs(json.c_str(), stdout);
  }
  return 0;
}
