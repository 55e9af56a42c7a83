// SPDX-License-Identifier: MIT
#include "any_solver.hpp"

#include <limits>
#include <stdexcept>
#include <type_traits>
#include <utility>

#include "nidmpc/detail/validate.hpp"
#include "nidmpc/rk4_sweep.hpp"

namespace nidmpc::python {

namespace {

template <class P, class = void>
struct HasControl : std::false_type {};
template <class P>
struct HasControl<P, std::void_t<decltype(std::declval<const P&>().control(
                         std::declval<const Eigen::Vector3d&>(), 0.0, 0.0))>> : std::true_type {};

template <class Problem, class Sweep>
class SolverImpl final : public AnySolver {
 public:
  using S = Solver<Sweep>;
  using State = typename S::State;
  using Param = typename S::Param;

  template <class... SweepArgs>
  SolverImpl(Problem problem, const SolverSettings& settings, SweepArgs&&... args)
      : problem_(std::move(problem)),
        solver_(settings, problem_, std::forward<SweepArgs>(args)...) {
    x_tick_.resize(problem_.state_dim());
    p_tick_.resize(problem_.param_dim());
    x_tick_.setZero();
    p_tick_.setZero();
  }

  int state_dim() const override { return problem_.state_dim(); }
  int param_dim() const override { return problem_.param_dim(); }

  SweepOutput evaluate(const Eigen::VectorXd& x0, double t0, const Eigen::VectorXd& p,
                       double dt) override {
    const auto& r = solver_.sweep().evaluate(state(x0, "x0"), t0, param(p, "p"), dt);
    return {r.cost, r.grad_p, r.grad_dt};
  }

  double evaluate_cost(const Eigen::VectorXd& x0, double t0, const Eigen::VectorXd& p,
                       double dt) override {
    return solver_.sweep().evaluate_cost(state(x0, "x0"), t0, param(p, "p"), dt);
  }

  SolveOutput solve(const Eigen::VectorXd& x0, double t0, const Eigen::VectorXd& p0,
                    double dt0) override {
    return output(solver_.solve(state(x0, "x0"), t0, param(p0, "p0"), dt0));
  }

  SolveOutput step(const Eigen::VectorXd& x0, double t0, int max_iterations) override {
    return output(solver_.step(state(x0, "x0"), t0, max_iterations));
  }

  SolveOutput solve_from(const AnySolver& coarse, const Eigen::VectorXd& x0, double t0) override {
    const State x = state(x0, "x0");
    if (const auto* c = dynamic_cast<const SolverImpl<Problem, Rk4Sweep<Problem>>*>(&coarse)) {
      return output(solver_.solve_from(c->solver_, x, t0));
    }
    if (const auto* c = dynamic_cast<const SolverImpl<Problem, CvodesSweep<Problem>>*>(&coarse)) {
      return output(solver_.solve_from(c->solver_, x, t0));
    }
    throw std::invalid_argument(
        "coarse: a solver of another kind of problem; expected one of the same kind (a "
        "TrackingProblem with the same kind of reference, or a Problem)");
  }

  bool has_solution() const override { return solver_.has_solution(); }
  void reset() override { solver_.reset(); }
  const char* message() const override { return solver_.message(); }

  const EllipseReference* ellipse_reference() const override {
    if constexpr (std::is_same_v<Problem, TrackingProblem<EllipseReference>>) {
      return &problem_.reference();
    } else {
      return nullptr;
    }
  }

  bool set_ellipse_reference(const EllipseReference& reference) override {
    if constexpr (std::is_same_v<Problem, TrackingProblem<EllipseReference>>) {
      problem_.set_reference(reference);  // solver_'s sweep refers to problem_
      return true;
    } else {
      return false;
    }
  }

  void solve_tick(const double* x, double t0, const double* p0, double dt0,
                  TickOutput& out) override {
    x_tick_ = Eigen::Map<const Eigen::VectorXd>(x, x_tick_.size());
    p_tick_ = Eigen::Map<const Eigen::VectorXd>(p0, p_tick_.size());
    const auto& r = solver_.solve(x_tick_, t0, p_tick_, dt0);
    if (!solver_.deferred()) tick(t0, r, out);
  }

  void step_tick(const double* x, double t0, int max_iterations, TickOutput& out) override {
    x_tick_ = Eigen::Map<const Eigen::VectorXd>(x, x_tick_.size());
    const auto& r = solver_.step(x_tick_, t0, max_iterations);
    if (!solver_.deferred()) tick(t0, r, out);
  }

  FloorSolver* floor_solver() override {
    if constexpr (std::is_same_v<Sweep, FloorSweep>) {
      return &solver_;
    } else {
      return nullptr;
    }
  }

 private:
  State state(const Eigen::VectorXd& x, const char* name) const {
    detail::require_size(name, x, problem_.state_dim());
    return x;
  }
  Param param(const Eigen::VectorXd& p, const char* name) const {
    detail::require_size(name, p, problem_.param_dim());
    return p;
  }

  // The solver reports failures as statuses; Python keeps seeing them as the exceptions
  // (ValueError, nidmpc.IntegrationError) that it saw before they became statuses.
  const typename S::Result& raise_on_failure(const typename S::Result& r) const {
    if (r.status == SolverStatus::kNoSolution) throw std::logic_error(solver_.message());
    if (r.status == SolverStatus::kInvalidInput) throw std::invalid_argument(solver_.message());
    if (r.status == SolverStatus::kIntegrationFailed)
      throw IntegrationError(solver_.message(), solver_.integration_flag());
    return r;
  }

  SolveOutput output(const typename S::Result& result) const {
    const typename S::Result& r = raise_on_failure(result);
    return {r.p,          r.dt,      r.cost,
            r.grad_p,     r.grad_dt, r.gradient_norm,
            r.iterations, r.sweeps,  r.active.template cast<int>(),
            r.status};
  }

  template <class Result>
  void tick(double t0, const Result& r, TickOutput& out) const {
    const Eigen::Index m = p_tick_.size();
    if (static_cast<int>(r.status) >= static_cast<int>(SolverStatus::kNoSolution)) {
      out.iterations = r.iterations;
      out.sweeps = r.sweeps;
      out.status = static_cast<int>(r.status);
      out.cost = out.grad_dt = std::numeric_limits<double>::quiet_NaN();
      for (Eigen::Index k = 0; k < m; ++k) out.grad_p[k] = std::numeric_limits<double>::quiet_NaN();
      out.v = out.w = 0.0;  // a robot whose solve failed stops; p and dt stay as they were
      return;
    }
    double v = std::numeric_limits<double>::quiet_NaN(), w = v;  // no tracking controller
    if constexpr (HasControl<Problem>::value) {
      // First, as a reference written in Python may raise here: out is then left as it was.
      const Eigen::Vector2d u = problem_.control(x_tick_, r.p(0), t0);
      v = u(0);
      w = u(1);
    }
    out.iterations = r.iterations;
    out.sweeps = r.sweeps;
    out.status = static_cast<int>(r.status);
    for (Eigen::Index k = 0; k < m; ++k) {
      out.p[k] = r.p(k);
      out.grad_p[k] = r.grad_p(k);
    }
    out.dt = r.dt;
    out.cost = r.cost;
    out.grad_dt = r.grad_dt;
    out.v = v;
    out.w = w;
  }

  template <class, class>
  friend class SolverImpl;  // solve_from() hands the coarse solver_ to Solver::solve_from

  Problem problem_;  // declared before solver_, which keeps a reference to it
  S solver_;
  State x_tick_;  // the fleet tick's state and start, sized once: a tick allocates nothing
  Param p_tick_;
};

template <class Problem>
std::string problem_kind() {
  if constexpr (std::is_same_v<Problem, TrackingProblem<FunctionReference>>) {
    return "a TrackingProblem with a callable reference";
  } else if constexpr (std::is_same_v<Problem, CallbackProblem>) {
    return "a Problem defined in Python";
  } else {
    return "a CompiledProblem";
  }
}

template <class Problem>
std::unique_ptr<AnySolver> make_solver(Problem problem, const SolverSettings& settings,
                                       const BackendOptions& options) {
  if (options.backend == "cvodes") {
    return std::make_unique<SolverImpl<Problem, CvodesSweep<Problem>>>(std::move(problem), settings,
                                                                       options.cvodes);
  }
  if (options.backend == "rk4") {
    return std::make_unique<SolverImpl<Problem, Rk4Sweep<Problem>>>(std::move(problem), settings,
                                                                    options.rk4_steps);
  }
  if (options.backend == "floor") {
    if constexpr (std::is_same_v<Problem, TrackingProblem<EllipseReference>>) {
      return std::make_unique<SolverImpl<Problem, FloorSweep>>(std::move(problem), settings,
                                                               options.rk4_steps);
    } else {
      throw std::invalid_argument(
          "backend = 'floor': only for a TrackingProblem with the built-in ellipse or an "
          "EllipseReference (the floor sweep is built on that reference's closed form), not for " +
          problem_kind<Problem>() + "; expected 'rk4' or 'cvodes' for it");
    }
  }
  throw std::invalid_argument("backend = '" + options.backend +
                              "': expected 'rk4', 'cvodes' or 'floor'");
}

}  // namespace

std::unique_ptr<AnySolver> make_tracking_solver(const TrackingSpec& spec,
                                                const SolverSettings& settings,
                                                const BackendOptions& options) {
  return spec.visit([&](const auto& problem) { return make_solver(problem, settings, options); });
}

std::unique_ptr<AnySolver> make_callback_solver(const CallbackProblem& problem,
                                                const SolverSettings& settings,
                                                const BackendOptions& options) {
  return make_solver(problem, settings, options);
}

namespace {

// The (n, m) pairs a compiled problem gets fixed sizes for.
template <int N, int M>
struct Size {};

template <int N, int M, class... Rest>
std::unique_ptr<AnySolver> make_compiled(const CompiledProblem<>& problem,
                                         const SolverSettings& settings,
                                         const BackendOptions& options, Size<N, M>, Rest... rest) {
  if (problem.state_dim() == N && problem.param_dim() == M)
    return make_solver(problem.with_sizes<N, M>(), settings, options);
  if constexpr (sizeof...(Rest) > 0) {
    return make_compiled(problem, settings, options, rest...);
  } else {
    return make_solver(problem, settings, options);
  }
}

}  // namespace

std::unique_ptr<AnySolver> make_compiled_solver(const CompiledProblem<>& problem,
                                                const SolverSettings& settings,
                                                const BackendOptions& options) {
  // Fixed sizes keep the RK4 sweep's work vectors in registers: on the paper's problem written
  // symbolically, a sweep with (3, 1) fixed takes about 0.7 of the time of one with dynamic
  // sizes (bench/symbolic_problem.py). Each pair costs compile time, so only small, common ones.
  return make_compiled(problem, settings, options, Size<2, 1>(), Size<2, 2>(), Size<3, 1>(),
                       Size<3, 2>(), Size<4, 1>(), Size<4, 2>(), Size<6, 2>());
}

}  // namespace nidmpc::python
