// SPDX-License-Identifier: MIT
#include <exception>
#include <limits>
#include <map>
#include <mutex>
#include <sstream>
#include <vector>

#include "any_solver.hpp"
#include "bindings.hpp"
#include "nidmpc/detail/thread_pool.hpp"
#include "nidmpc/detail/validate.hpp"

namespace nidmpc::python {

namespace {

Eigen::VectorXd as_vector(const py::handle& value, const char* name) {
  return as_real_vector(value, name);
}

Eigen::VectorXd optional_bounds(const py::object& value, const char* name) {
  return value.is_none() ? Eigen::VectorXd() : as_vector(value, name);
}

std::string format(const Eigen::VectorXd& v) { return detail::format_vector(v); }

std::string repr(const SolverSettings& s) {
  std::ostringstream o;
  o << "SolverSettings(method=" << to_string(s.method) << ", gamma_p=" << s.gamma_p
    << ", gamma_dt=" << s.gamma_dt << ", tolerance=" << s.tolerance
    << ", max_iterations=" << s.max_iterations << ", p_lower=" << format(s.p_lower)
    << ", p_upper=" << format(s.p_upper) << ", dt_lower=" << s.dt_lower
    << ", dt_upper=" << s.dt_upper << ", max_sweeps=" << s.max_sweeps
    << ", extrapolate_warm_start=" << (s.extrapolate_warm_start ? "True" : "False")
    << ", armijo=" << s.armijo << ", backtrack=" << s.backtrack
    << ", max_backtracks=" << s.max_backtracks << ", max_expansions=" << s.max_expansions << ")";
  return o.str();
}

std::string repr(const SolveOutput& r) {
  std::ostringstream o;
  o.precision(10);
  o << "SolveResult(p=" << format(r.p) << ", dt=" << r.dt << ", cost=" << r.cost
    << ", gradient_norm=" << r.gradient_norm << ", iterations=" << r.iterations
    << ", sweeps=" << r.sweeps << ", status=" << to_string(r.status) << ")";
  return o.str();
}

BackendOptions backend_options(const std::string& backend, int rk4_steps, double rtol, double atol,
                               CvodesMethod method, long max_steps) {
  BackendOptions o;
  o.backend = backend;
  o.rk4_steps = rk4_steps;
  o.cvodes.rtol = rtol;
  o.cvodes.atol = atol;
  o.cvodes.method = method;
  o.cvodes.max_steps = max_steps;
  o.cvodes.validate();
  return o;
}

/// The Python Solver: one problem, one backend.
class PySolver {
 public:
  PySolver(py::object problem, const SolverSettings& settings, const BackendOptions& options)
      : problem_(std::move(problem)), settings_(settings), options_(options) {
    if (py::isinstance<TrackingSpec>(problem_)) {
      impl_ = make_tracking_solver(problem_.cast<const TrackingSpec&>(), settings, options);
    } else if (py::isinstance<CallbackProblem>(problem_)) {
      impl_ = make_callback_solver(problem_.cast<const CallbackProblem&>(), settings, options);
    } else if (py::isinstance<CompiledProblem<>>(problem_)) {
      impl_ = make_compiled_solver(problem_.cast<const CompiledProblem<>&>(), settings, options);
    } else {
      throw std::invalid_argument(
          "problem: expected a TrackingProblem, a Problem or a CompiledProblem");
    }
  }
  /// Runs f(solver) with the GIL released and the solver locked, so that Python threads sharing
  /// one Solver take turns instead of racing on its CVODES memory and work vectors.
  template <class F>
  auto locked(F&& f) {
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(mutex_);
    return f(*impl_);
  }
  /// The same with `other` locked too (both locks taken together, once when other is this).
  template <class F>
  auto locked_with(PySolver& other, F&& f) {
    py::gil_scoped_release release;
    if (&other == this) {
      std::lock_guard<std::mutex> lock(mutex_);
      return f(*impl_, *impl_);
    }
    std::scoped_lock lock(mutex_, other.mutex_);
    return f(*impl_, *other.impl_);
  }
  const SolverSettings& settings() const { return settings_; }
  const BackendOptions& options() const { return options_; }
  const py::object& problem() const { return problem_; }

 private:
  py::object problem_;
  SolverSettings settings_;
  BackendOptions options_;
  std::unique_ptr<AnySolver> impl_;
  std::mutex mutex_;
};

/// Per-robot arrays returned by a fleet call.
struct FleetOutput {
  py::array_t<double> p, grad_p;  // (N, m)
  py::array_t<double> l, dt, cost, grad_l, grad_dt, v, w;
  py::array_t<int> iterations, sweeps, status;
  py::array_t<bool> updated;
  /// robot index -> why its solve failed, for the robots this call advanced (allocates only then)
  std::map<int, std::string> failures;
};

bool failed(int status) { return status >= static_cast<int>(SolverStatus::kNoSolution); }

std::string count_of(int k, const char* what) {
  return std::to_string(k) + " " + what + (k == 1 ? "" : "s");
}

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// N solvers (TrackingProblems, or CompiledProblems of any n states and m parameters, the same
/// n and m for every robot) advanced by one call, on a fixed pool of threads created in the
/// constructor: robot i belongs to thread i * threads / N (contiguous blocks), as in
/// nidmpc::FleetSolver. Each robot runs exactly as a Solver of its own would, so results do not
/// depend on the thread count. A robot's failure (its status, or an exception of its problem's
/// code) is its own: it is caught on the thread that ran the robot and reported in the robot's
/// status and in `failures`; the others run on.
class FleetSolver {
 public:
  FleetSolver(const py::object& problems, const SolverSettings& settings,
              const BackendOptions& options, const py::object& count, int threads) {
    std::vector<py::object> list;
    if (py::isinstance<TrackingSpec>(problems) || py::isinstance<CompiledProblem<>>(problems)) {
      if (count.is_none()) throw std::invalid_argument("count: required when one problem is given");
      const int n = count.cast<int>();
      if (n < 1) detail::throw_invalid("count", std::to_string(n), ">= 1");
      list.assign(static_cast<std::size_t>(n), problems);
    } else if (!py::isinstance<py::iterable>(problems)) {
      throw std::invalid_argument(
          "problems: FleetSolver takes TrackingProblems or CompiledProblems (one with count, or "
          "a list of them), got " +
          type_name(problems) + "; a Python-defined Problem runs on a Solver");
    } else {
      for (const py::handle item : problems)
        list.push_back(py::reinterpret_borrow<py::object>(item));
      if (list.empty()) throw std::invalid_argument("problems: expected at least one problem");
      if (!count.is_none() && count.cast<std::size_t>() != list.size())
        throw std::invalid_argument("count = " + std::to_string(count.cast<int>()) +
                                    " differs from the " + std::to_string(list.size()) +
                                    " problems given");
    }
    // Checked before any solver or thread is made: the kinds, then the sizes, then the threads.
    for (const py::object& p : list) {
      if (!py::isinstance<TrackingSpec>(p) && !py::isinstance<CompiledProblem<>>(p)) {
        throw std::invalid_argument(
            "problems: FleetSolver takes TrackingProblems or CompiledProblems, got an entry of "
            "type " +
            type_name(p));
      }
    }
    const auto [n0, m0] = sizes(list[0]);
    for (std::size_t k = 1; k < list.size(); ++k) {
      const auto [n, m] = sizes(list[k]);
      if (n != n0 || m != m0) {
        throw std::invalid_argument(
            "problems[" + std::to_string(k) + "]: " + describe(list[k]) + " has " +
            count_of(n, "state") + " and " + count_of(m, "parameter") + ", problems[0] (" +
            describe(list[0]) + ") " + count_of(n0, "state") + " and " + count_of(m0, "parameter") +
            ": the robots of one fleet share n and m");
      }
    }
    n_ = n0;
    m_ = m0;
    const int pool = detail::ThreadPool::size_for(static_cast<int>(list.size()), threads);
    for (const py::object& p : list) {
      solvers_.push_back(
          py::isinstance<TrackingSpec>(p)
              ? make_tracking_solver(p.cast<const TrackingSpec&>(), settings, options)
              : make_compiled_solver(p.cast<const CompiledProblem<>&>(), settings, options));
    }
    problems_ = std::move(list);
    backend_ = options.backend;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const std::size_t m = static_cast<std::size_t>(m_);
    p_.assign(solvers_.size() * m, nan);
    grad_p_.assign(solvers_.size() * m, nan);
    last_.resize(solvers_.size());
    for (std::size_t i = 0; i < solvers_.size(); ++i) {
      last_[i] = {p_.data() + i * m,
                  grad_p_.data() + i * m,
                  nan,
                  nan,
                  nan,
                  nan,
                  nan,
                  0,
                  0,
                  static_cast<int>(SolverStatus::kMaxIterations)};
    }
    errors_.resize(solvers_.size());
    seen_.assign(solvers_.size(), 0);
    stale_.assign(solvers_.size(), 0);
    lines_.resize(solvers_.size());
    pool_ = std::make_unique<detail::ThreadPool>(pool);
    if (backend_ == "floor") {
      // Every robot's solver is a FloorSolver (make_solver refuses any other problem).
      for (int part = 0; part < pool; ++part) {
        replays_.push_back(
            std::make_unique<FloorReplay>(detail::FleetLanesOf<TrackingFloorSweep>::make(
                solvers_[0]->floor_solver()->sweep().scalar())));
      }
    }
  }

  std::size_t size() const { return solvers_.size(); }
  int threads() const { return pool_->threads(); }
  int state_dim() const { return n_; }
  int param_dim() const { return m_; }
  const std::string& backend() const { return backend_; }
  /// Robot i's problem, with the reference it follows now (a TrackingProblem whose reference
  /// set_line_references replaced is rebuilt here, once per change).
  py::object problem(py::ssize_t i) {
    const auto n = static_cast<py::ssize_t>(problems_.size());
    if (i < 0 || i >= n) {
      throw py::index_error("index = " + std::to_string(i) + ": expected 0 <= index < " +
                            std::to_string(n) + " (the number of robots)");
    }
    const auto k = static_cast<std::size_t>(i);
    EllipseReference current;
    bool changed = false;
    {
      py::gil_scoped_release release;
      std::lock_guard<std::mutex> lock(mutex_);
      if (stale_[k]) {
        current = *solvers_[k]->ellipse_reference();
        stale_[k] = 0;
        changed = true;
      }
    }
    if (changed) {
      const auto& spec = problems_[k].cast<const TrackingSpec&>();
      problems_[k] = py::cast(TrackingSpec(spec.robot(), spec.settings(), py::cast(current)));
    }
    return problems_[k];
  }

  /// set_line_references(anchors, velocities, omega, robots): robot i's reference becomes
  /// EllipseReference::line(anchors[i], velocities[i], omega), for the robots given (all when
  /// None). Everything is checked before any reference changes; nothing is allocated.
  void set_line_references(const py::handle& anchors, const py::handle& velocities, double omega,
                           const py::object& robots) {
    if (!(std::isfinite(omega) && omega > 0.0)) {
      detail::throw_invalid("omega", std::string(py::str(py::float_(omega))),
                            "a finite number > 0 (rad/s)");
    }
    const Rows a = pairs(anchors, "anchors"), v = pairs(velocities, "velocities");
    const Selection chosen = selection(robots);
    for (std::size_t j = 0; j < chosen.count; ++j) {
      const std::size_t i = chosen.robot(j);
      if (solvers_[i]->ellipse_reference() == nullptr) {
        throw std::invalid_argument(
            "set_line_references: robot " + std::to_string(i) + "'s problem is a " +
            describe(problems_[i]) +
            (py::isinstance<TrackingSpec>(problems_[i]) ? " with a callable reference" : "") +
            ": expected TrackingProblems with a built-in EllipseReference");
      }
    }
    std::string overflow;
    {
      py::gil_scoped_release release;
      std::lock_guard<std::mutex> lock(mutex_);
      for (std::size_t j = 0; j < chosen.count && overflow.empty(); ++j) {
        const std::size_t i = chosen.robot(j);
        const auto r = static_cast<py::ssize_t>(i);
        const EllipseReference e =
            EllipseReference::line(a.row(r)[0], a.row(r)[1], v.row(r)[0], v.row(r)[1], omega);
        if (!(std::isfinite(e.a) && std::isfinite(e.center_x) && std::isfinite(e.center_y))) {
          overflow = v.describe(r);
        }
        lines_[i] = e;
      }
      if (overflow.empty()) {
        for (std::size_t j = 0; j < chosen.count; ++j) {
          const std::size_t i = chosen.robot(j);
          solvers_[i]->set_ellipse_reference(lines_[i]);
          stale_[i] = 1;
        }
      }
    }
    if (!overflow.empty()) {
      throw std::invalid_argument(overflow +
                                  ": the circle's radius |velocity| / omega is not finite: "
                                  "expected a smaller velocity or a larger omega");
    }
  }

  /// The name the states go by in messages when given positionally: poses for a fleet of
  /// poses (x, y, θ), states otherwise.
  const char* positional_states() const { return n_ == 3 ? "poses" : "states"; }

  /// solve(poses, t0, l0, dt0, *, p0, robots): l0 is p0 of a problem of one parameter.
  FleetOutput solve_poses(const py::handle& poses, double t0, const py::object& l0,
                          const py::handle& dt0, const py::object& p0, const py::object& robots) {
    if (!l0.is_none() && !p0.is_none())
      throw std::invalid_argument("l0 and p0: give one of them (l0 is p0 when m = 1)");
    if (!l0.is_none() && m_ != 1) {
      throw std::invalid_argument("l0: the problems of this fleet have " +
                                  count_of(m_, "parameter") + ": give p0, of shape " + p_shapes() +
                                  " instead");
    }
    // Named as given; neither given: l0 (its default) when m = 1, else p0 (required).
    const bool by_l0 = !l0.is_none() || (p0.is_none() && m_ == 1);
    return solve(poses, positional_states(), t0, by_l0 ? l0 : p0, by_l0 ? "l0" : "p0", dt0, robots);
  }

  /// solve(*, states, t0, p0, dt0, robots).
  FleetOutput solve_states(const py::handle& states, double t0, const py::object& p0,
                           const py::handle& dt0, const py::object& robots) {
    return solve(states, "states", t0, p0, "p0", dt0, robots);
  }

  FleetOutput step(const py::handle& states, const char* states_name, double t0, int max_iterations,
                   const py::object& active) {
    const RealArray x = rows(states, states_name);
    detail::require_finite("t0", t0);
    if (max_iterations < 0)
      detail::throw_invalid("max_iterations", std::to_string(max_iterations), ">= 0");
    py::array_t<bool> mask;
    if (!active.is_none()) mask = bool_mask(active, "active");
    const bool* on = active.is_none() ? nullptr : mask.data();
    const Selection all = selection(py::none());
    FleetOutput out = new_output(all.count);
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(mutex_);
    if (!solved_) {
      throw std::runtime_error(
          "FleetSolver.step: no previous solve() to warm-start from; call solve() first");
    }
    const double* data = x.data();
    run(out, on, all, [&](std::size_t i) {
      solvers_[i]->step_tick(data + i * static_cast<std::size_t>(n_), t0, max_iterations, last_[i]);
    });
    py::gil_scoped_acquire gil;
    report(out, on, all);
    return out;
  }

 private:
  static std::string type_name(const py::handle& value) {
    return std::string(py::str(py::type::handle_of(value).attr("__name__")));
  }

  static std::pair<int, int> sizes(const py::object& p) {
    if (py::isinstance<TrackingSpec>(p)) return {3, 1};
    const auto& c = p.cast<const CompiledProblem<>&>();
    return {c.state_dim(), c.param_dim()};
  }

  static std::string describe(const py::object& p) {
    if (py::isinstance<TrackingSpec>(p)) return "TrackingProblem";
    return std::string("CompiledProblem '") + p.cast<const CompiledProblem<>&>().name() + "'";
  }

  FleetOutput solve(const py::handle& states, const char* states_name, double t0,
                    const py::object& p0, const char* p0_name, const py::handle& dt0,
                    const py::object& robots) {
    const RealArray x = rows(states, states_name);
    detail::require_finite("t0", t0);
    const RowMatrix p = start(p0, p0_name);
    const Eigen::VectorXd dt = broadcast(dt0, "dt0");
    const Selection chosen = selection(robots);
    FleetOutput out = new_output(chosen.count);
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(mutex_);  // Python threads sharing the fleet take turns
    const double* data = x.data();
    run(out, nullptr, chosen, [&](std::size_t i) {
      const auto r = static_cast<Eigen::Index>(i);
      solvers_[i]->solve_tick(data + i * static_cast<std::size_t>(n_), t0, p.row(r).data(), dt(r),
                              last_[i]);
    });
    solved_ = true;
    py::gil_scoped_acquire gil;
    report(out, nullptr, chosen);
    return out;
  }

  /// The robots a call is for: every robot in order, or the distinct indices given, copied
  /// once checked (the caller's array may change while the GIL is released; the copy cannot).
  struct Selection {
    std::vector<std::size_t> index;  ///< empty with all: every robot, in order
    bool all = true;
    std::size_t count = 0;
    std::size_t robot(std::size_t j) const { return all ? j : index[j]; }
  };

  // robots: None (all) or a 1-D integer array of distinct indices in [0, N) (a bool mask is
  // refused: it is not a list of robots).
  Selection selection(const py::object& robots) {
    Selection chosen;
    if (robots.is_none()) {
      chosen.count = size();
      return chosen;
    }
    // Built only for a message: a valid selection allocates nothing beyond its array.
    const auto expected = [this] {
      return ": expected a 1-D array of distinct robot indices in [0, " + std::to_string(size()) +
             ")";
    };
    py::array raw;
    try {
      raw = py::array::ensure(robots);
    } catch (const py::error_already_set&) {
      raw = {};
    }
    if (!raw) {
      PyErr_Clear();
      throw std::invalid_argument("robots" + expected());
    }
    const char kind = raw.dtype().kind();
    if (kind != 'i' && kind != 'u' && !(kind == 'f' && raw.size() == 0)) {
      throw std::invalid_argument("robots has dtype " + std::string(py::str(raw.dtype())) +
                                  expected() +
                                  (kind == 'b' ? " (for a mask use np.flatnonzero(mask))" : ""));
    }
    if (raw.ndim() != 1) {
      throw std::invalid_argument("shape of robots = " + shape_of(raw) + expected());
    }
    const auto given =
        py::array_t<py::ssize_t, py::array::c_style | py::array::forcecast>::ensure(raw);
    const py::ssize_t* index = given.data();
    const auto count = static_cast<std::size_t>(given.size());
    std::string problem;
    chosen.all = false;
    chosen.index.resize(std::min(count, size()));  // distinct and below N: at most N of them
    std::size_t stored = 0;
    for (std::size_t j = 0; j < count && problem.empty(); ++j) {
      const py::ssize_t i = index[j];
      if (i < 0 || static_cast<std::size_t>(i) >= size()) {
        problem = "robots[" + std::to_string(j) + "] = " + std::to_string(i);
      } else if (seen_[static_cast<std::size_t>(i)]) {
        problem = "robots[" + std::to_string(j) + "] = " + std::to_string(i) + " is repeated";
      } else {
        seen_[static_cast<std::size_t>(i)] = 1;
        chosen.index[stored++] = static_cast<std::size_t>(i);
      }
    }
    for (std::size_t k = 0; k < stored; ++k) seen_[chosen.index[k]] = 0;
    if (!problem.empty()) throw std::invalid_argument(problem + expected());
    chosen.count = stored;
    return chosen;
  }

  // (N, 2) finite values, one row per robot (anchors, velocities).
  Rows pairs(const py::handle& value, const char* name) const {
    Rows r = as_rows(value, 2, name);
    if (static_cast<std::size_t>(r.count) != size()) {
      throw std::invalid_argument(std::string(name) + ": expected shape (N, 2) with N = " +
                                  std::to_string(size()) + ", got " + shape_of(r.array));
    }
    return r;
  }

  // Runs tick(i) for every chosen robot i where on[i] (all when on is null) on the pool (the
  // chosen robots split in contiguous blocks), and writes each chosen robot's last values into
  // its row of out (no Python object is touched: the GIL is released). An exception of robot i
  // is caught on its thread and kept in errors_[i].
  template <class Tick>
  void run(FleetOutput& out, const bool* on, const Selection& chosen, const Tick& tick) {
    double *p = out.p.mutable_data(), *grad_p = out.grad_p.mutable_data(),
           *l = out.l.mutable_data(), *dt = out.dt.mutable_data(), *cost = out.cost.mutable_data(),
           *grad_l = out.grad_l.mutable_data(), *grad_dt = out.grad_dt.mutable_data(),
           *v = out.v.mutable_data(), *w = out.w.mutable_data();
    int *iterations = out.iterations.mutable_data(), *sweeps = out.sweeps.mutable_data(),
        *status = out.status.mutable_data();
    bool* updated = out.updated.mutable_data();
    const std::size_t n = chosen.count, m = static_cast<std::size_t>(m_),
                      parts = static_cast<std::size_t>(threads());
    // Robot i's tick, when on; an exception is caught here.
    auto advance = [&](std::size_t i) {
      if (on != nullptr && !on[i]) return;
      try {
        tick(i);
      } catch (...) {
        // The tick left t as it was (p and dt of the last result); the robot stops.
        AnySolver::TickOutput& t = last_[i];
        errors_[i] = std::current_exception();
        const double nan = std::numeric_limits<double>::quiet_NaN();
        std::fill(t.grad_p, t.grad_p + m, nan);
        t.cost = t.grad_dt = nan;
        t.v = t.w = 0.0;
        t.iterations = t.sweeps = 0;
        t.status = static_cast<int>(SolverStatus::kIntegrationFailed);
      }
    };
    auto task = [&](int part) {
      const std::size_t k = static_cast<std::size_t>(part);
      const std::size_t begin = k * n / parts, end = (k + 1) * n / parts;
      if (replays_.empty()) {
        for (std::size_t row = begin; row < end; ++row) advance(chosen.robot(row));
      } else {
        // The block's robots through the lanes, by replay (nidmpc::detail::LaneReplay).
        replays_[k]->run(
            static_cast<int>(end - begin),
            [&](int j) {
              return static_cast<int>(chosen.robot(begin + static_cast<std::size_t>(j)));
            },
            [&](int i) -> FloorSolver& {
              return *solvers_[static_cast<std::size_t>(i)]->floor_solver();
            },
            [&](int i) { advance(static_cast<std::size_t>(i)); });
      }
      for (std::size_t row = begin; row < end; ++row) {
        const std::size_t i = chosen.robot(row);
        const AnySolver::TickOutput& t = last_[i];
        const bool advanced = on == nullptr || on[i];
        std::copy(t.p, t.p + m, p + row * m);
        std::copy(t.grad_p, t.grad_p + m, grad_p + row * m);
        l[row] = t.p[0];
        dt[row] = t.dt;
        cost[row] = t.cost;
        grad_l[row] = t.grad_p[0];
        grad_dt[row] = t.grad_dt;
        v[row] = t.v;
        w[row] = t.w;
        iterations[row] = t.iterations;
        sweeps[row] = t.sweeps;
        status[row] = t.status;
        updated[row] = advanced;
      }
    };
    pool_->run(task);
  }

  // With the GIL: out.failures from the robots this call advanced (the solver's message, or
  // the text of the exception its problem's code threw). A KeyboardInterrupt or SystemExit
  // raised in a robot's Python code is re-raised once every robot has been reported.
  void report(FleetOutput& out, const bool* on, const Selection& chosen) {
    std::exception_ptr interrupt;
    for (std::size_t row = 0; row < chosen.count; ++row) {
      const std::size_t i = chosen.robot(row);
      if ((on != nullptr && !on[i]) || !failed(last_[i].status)) continue;
      const int key = static_cast<int>(i);
      if (!errors_[i]) {
        out.failures[key] = solvers_[i]->message();
        continue;
      }
      std::string text;
      try {
        std::rethrow_exception(errors_[i]);
      } catch (py::error_already_set& e) {
        if (!e.matches(PyExc_Exception) && !interrupt) interrupt = errors_[i];
        text = e.what();
      } catch (const std::exception& e) {
        text = e.what();
      } catch (...) {
        text = "an unknown exception";
      }
      errors_[i] = nullptr;
      out.failures[key] = "the problem's code raised: " + text;
    }
    if (interrupt) std::rethrow_exception(interrupt);
  }

  // A bool array of shape (N,); ints, strings or any other dtype are refused (NumPy would read
  // every non-empty string as True).
  py::array_t<bool> bool_mask(const py::object& value, const char* name) const {
    const std::string expected =
        ": expected a bool array of shape (" + std::to_string(size()) + ",)";
    py::array raw;
    try {
      raw = py::array::ensure(value);
    } catch (const py::error_already_set&) {
      raw = {};
    }
    if (!raw) {
      PyErr_Clear();
      throw std::invalid_argument(std::string(name) + expected);
    }
    if (raw.dtype().kind() != 'b') {
      throw std::invalid_argument(std::string(name) + " has dtype " +
                                  std::string(py::str(raw.dtype())) + expected);
    }
    if (raw.ndim() != 1 || static_cast<std::size_t>(raw.shape(0)) != size()) {
      throw std::invalid_argument(std::string("shape of ") + name + " = " + shape_of(raw) +
                                  expected);
    }
    return py::array_t<bool, py::array::c_style | py::array::forcecast>::ensure(raw);
  }

  std::string shape() const {
    return "(N, " + std::to_string(n_) + ") with N = " + std::to_string(size());
  }

  std::string p_shapes() const {
    if (m_ == 1) return "a scalar, (N,) or (N, 1) with N = " + std::to_string(size());
    return "(N, " + std::to_string(m_) + ") with N = " + std::to_string(size()) + ", or (" +
           std::to_string(m_) + ",) for every robot";
  }

  // The states, shape (N, n) (or (n,) when N = 1), as float64. Non-finite states are not
  // refused here: such a robot reports invalid_input on its own.
  RealArray rows(const py::handle& states, const char* name) const {
    RealArray x = as_real_array(states, name);
    const auto n = static_cast<py::ssize_t>(n_), count = static_cast<py::ssize_t>(size());
    const bool ok = (x.ndim() == 2 && x.shape(0) == count && x.shape(1) == n) ||
                    (count == 1 && x.ndim() == 1 && x.shape(0) == n);
    if (!ok) {
      throw std::invalid_argument(std::string(name) + ": expected shape " + shape() + ", got " +
                                  shape_of(x));
    }
    return x;
  }

  // The start parameters, one row per robot: (N, m), or (m,) for every robot; when m = 1 also
  // a scalar or (N,). None when m = 1: the default l0 = 0.078 m.
  RowMatrix start(const py::object& value, const char* name) const {
    const auto m = static_cast<Eigen::Index>(m_), count = static_cast<Eigen::Index>(size());
    RowMatrix p(count, m);
    if (value.is_none()) {
      if (m_ != 1) {
        throw std::invalid_argument(std::string(name) + ": required for problems of " +
                                    count_of(m_, "parameter") + ": the start parameters, of " +
                                    "shape " + p_shapes());
      }
      p.setConstant(0.078);
      return p;
    }
    const RealArray a = as_real_array(value, name);
    if (a.ndim() == 0 && m == 1) {
      p.setConstant(*a.data());
    } else if (a.ndim() == 1 && a.shape(0) == m) {
      p.rowwise() = Eigen::Map<const Eigen::RowVectorXd>(a.data(), m);
    } else if (a.ndim() == 1 && m == 1 && a.shape(0) == count) {
      p.col(0) = Eigen::Map<const Eigen::VectorXd>(a.data(), count);
    } else if (a.ndim() == 2 && a.shape(0) == count && a.shape(1) == m) {
      p = Eigen::Map<const RowMatrix>(a.data(), count, m);
    } else {
      throw std::invalid_argument(std::string(name) + ": expected shape " + p_shapes() + ", got " +
                                  shape_of(a));
    }
    detail::require_finite(name, p);
    return p;
  }

  Eigen::VectorXd broadcast(const py::handle& value, const char* name) const {
    Eigen::VectorXd v = as_vector(value, name);
    if (v.size() == 1) v = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(size()), v(0));
    if (static_cast<std::size_t>(v.size()) != size())
      throw std::invalid_argument(std::string(name) + " has " + std::to_string(v.size()) +
                                  " entries: expected 1 or " + std::to_string(size()));
    return v;
  }

  FleetOutput new_output(std::size_t rows) const {
    const auto n = static_cast<py::ssize_t>(rows), m = static_cast<py::ssize_t>(m_);
    return {py::array_t<double>({n, m}), py::array_t<double>({n, m}),
            py::array_t<double>(n),      py::array_t<double>(n),
            py::array_t<double>(n),      py::array_t<double>(n),
            py::array_t<double>(n),      py::array_t<double>(n),
            py::array_t<double>(n),      py::array_t<int>(n),
            py::array_t<int>(n),         py::array_t<int>(n),
            py::array_t<bool>(n),        {}};
  }

  std::vector<py::object> problems_;
  std::vector<std::unique_ptr<AnySolver>> solvers_;
  int n_ = 3, m_ = 1;                         // every robot's numbers of states and parameters
  std::vector<double> p_, grad_p_;            // (N, m): robot i's last p and ∂J/∂p, row i
  std::vector<AnySolver::TickOutput> last_;   // robot i's last values (into p_, grad_p_)
  std::vector<std::exception_ptr> errors_;    // robot i's exception in this call, if any
  std::unique_ptr<detail::ThreadPool> pool_;  // created once, in the constructor
  using FloorReplay = detail::FleetLaneReplay<TrackingFloorSweep>;  // the C++ fleet's loop
  std::vector<std::unique_ptr<FloorReplay>> replays_;  // one per pool thread, backend 'floor' only
  std::vector<char> seen_;               // scratch of selection(): all 0 between calls
  std::vector<char> stale_;              // robot i's reference was replaced since problem(i)
  std::vector<EllipseReference> lines_;  // scratch of set_line_references (under mutex_)
  std::string backend_;
  bool solved_ = false;
  std::mutex mutex_;
};

}  // namespace

void bind_solvers(py::module_& m) {
  py::enum_<SolverMethod>(m, "SolverMethod", "How the solver moves (p, Δt).")
      .value("gradient_descent", SolverMethod::kGradientDescent,
             "the paper's Alg. 1: fixed steps gamma_p, gamma_dt, projected onto the bounds")
      .value("projected_bfgs", SolverMethod::kProjectedBfgs,
             "projected quasi-Newton with Armijo backtracking on the same gradients");
  py::enum_<SolverStatus>(m, "SolverStatus", "Why the solver stopped.")
      .value("converged", SolverStatus::kConverged)
      .value("max_iterations", SolverStatus::kMaxIterations)
      .value("line_search_failed", SolverStatus::kLineSearchFailed)
      .value("sweep_limit", SolverStatus::kSweepLimit)
      .value("no_solution", SolverStatus::kNoSolution,
             "FleetSolver only (Solver raises RuntimeError): step() of a robot without a "
             "solution, its last solve() having failed")
      .value("invalid_input", SolverStatus::kInvalidInput,
             "FleetSolver only (Solver raises ValueError): the robot's pose or start was "
             "invalid (not finite, l0 or dt0 not positive)")
      .value("integration_failed", SolverStatus::kIntegrationFailed,
             "FleetSolver only (Solver raises nidmpc.IntegrationError): the sweep at the start "
             "failed (a CVODES flag, a non-finite J), or the problem's code raised");
  py::enum_<CvodesMethod>(m, "CvodesMethod", "CVODES linear multistep family.")
      .value("adams", CvodesMethod::kAdams)
      .value("bdf", CvodesMethod::kBdf);

  py::class_<SolverSettings>(m, "SolverSettings", "Settings of the PMPC solver.")
      .def(
          py::init([](SolverMethod method, double gamma_p, double gamma_dt, double tolerance,
                      int max_iterations, const py::object& p_lower, const py::object& p_upper,
                      double dt_lower, double dt_upper, int max_sweeps, bool extrapolate_warm_start,
                      double armijo, double backtrack, int max_backtracks, int max_expansions) {
            SolverSettings s;
            s.method = method;
            s.gamma_p = gamma_p;
            s.gamma_dt = gamma_dt;
            s.tolerance = tolerance;
            s.max_iterations = max_iterations;
            s.p_lower = optional_bounds(p_lower, "p_lower");
            s.p_upper = optional_bounds(p_upper, "p_upper");
            s.dt_lower = dt_lower;
            s.dt_upper = dt_upper;
            s.max_sweeps = max_sweeps;
            s.extrapolate_warm_start = extrapolate_warm_start;
            s.armijo = armijo;
            s.backtrack = backtrack;
            s.max_backtracks = max_backtracks;
            s.max_expansions = max_expansions;
            const int m = static_cast<int>(std::max(s.p_lower.size(), s.p_upper.size()));
            s.validate(m == 0 ? 1 : m);
            return s;
          }),
          py::kw_only(), py::arg("method") = SolverMethod::kProjectedBfgs,
          py::arg("gamma_p") = 1e-3, py::arg("gamma_dt") = 1e-2, py::arg("tolerance") = 1e-6,
          py::arg("max_iterations") = 500, py::arg("p_lower") = py::none(),
          py::arg("p_upper") = py::none(), py::arg("dt_lower") = 1e-3,
          py::arg("dt_upper") = std::numeric_limits<double>::infinity(), py::arg("max_sweeps") = 0,
          py::arg("extrapolate_warm_start") = false, py::arg("armijo") = SolverSettings().armijo,
          py::arg("backtrack") = SolverSettings().backtrack,
          py::arg("max_backtracks") = SolverSettings().max_backtracks,
          py::arg("max_expansions") = SolverSettings().max_expansions,
          "gamma_p, gamma_dt: Alg. 1's γ1, γ2; tolerance: ε on ||∂pJ|| + |∂ΔtJ|; bounds on p "
          "(None: unbounded; a TrackingProblem keeps l >= 1 mm in any case) and Δt (s); max_sweeps "
          "bounds the sweeps of one solve() or step() (0: no bound beyond max_iterations); "
          "extrapolate_warm_start: step() starts from the extrapolation in time of the last "
          "converged solutions (quadratic through three, linear through two) instead of the "
          "last solution. The BFGS line search: armijo in (0, 1), the sufficient-decrease "
          "constant; backtrack in (0, 1), the step's shrink factor; max_backtracks >= 1 trials "
          "per iteration; max_expansions >= 0 step doublings where J is not convex along the "
          "step.")
      .def_readonly("method", &SolverSettings::method)
      .def_readonly("gamma_p", &SolverSettings::gamma_p)
      .def_readonly("gamma_dt", &SolverSettings::gamma_dt)
      .def_readonly("tolerance", &SolverSettings::tolerance)
      .def_readonly("max_iterations", &SolverSettings::max_iterations)
      .def_readonly("p_lower", &SolverSettings::p_lower)
      .def_readonly("p_upper", &SolverSettings::p_upper)
      .def_readonly("dt_lower", &SolverSettings::dt_lower)
      .def_readonly("dt_upper", &SolverSettings::dt_upper)
      .def_readonly("max_sweeps", &SolverSettings::max_sweeps)
      .def_readonly("extrapolate_warm_start", &SolverSettings::extrapolate_warm_start)
      .def_readonly("armijo", &SolverSettings::armijo)
      .def_readonly("backtrack", &SolverSettings::backtrack)
      .def_readonly("max_backtracks", &SolverSettings::max_backtracks)
      .def_readonly("max_expansions", &SolverSettings::max_expansions)
      .def("__repr__", [](const SolverSettings& s) { return repr(s); });

  py::class_<SweepOutput>(m, "SweepResult", "J and its gradient from one forward/backward sweep.")
      .def_readonly("cost", &SweepOutput::cost, "J")
      .def_readonly("grad_p", &SweepOutput::grad_p, "∂J/∂p, shape (m,)")
      .def_readonly("grad_dt", &SweepOutput::grad_dt, "∂J/∂Δt")
      .def("__repr__", [](const SweepOutput& r) {
        std::ostringstream o;
        o.precision(12);
        o << "SweepResult(cost=" << r.cost << ", grad_p=" << format(r.grad_p)
          << ", grad_dt=" << r.grad_dt << ")";
        return o.str();
      });

  py::class_<SolveOutput>(m, "SolveResult",
                          "Result of solve() or step(); cost and gradients are at the last "
                          "evaluated point ((p, dt) itself when converged).")
      .def_readonly("p", &SolveOutput::p, "parameters, shape (m,)")
      .def_readonly("dt", &SolveOutput::dt, "horizon Δt (s)")
      .def_readonly("cost", &SolveOutput::cost)
      .def_readonly("grad_p", &SolveOutput::grad_p)
      .def_readonly("grad_dt", &SolveOutput::grad_dt)
      .def_readonly("gradient_norm", &SolveOutput::gradient_norm,
                    "projected ||∂pJ|| + |∂ΔtJ| at the last evaluated point")
      .def_readonly("iterations", &SolveOutput::iterations)
      .def_readonly("sweeps", &SolveOutput::sweeps)
      .def_readonly("active", &SolveOutput::active,
                    "per [p..., dt]: -1 at the lower bound, +1 at the upper, 0 free")
      .def_readonly("status", &SolveOutput::status)
      .def_property_readonly(
          "converged", [](const SolveOutput& r) { return r.status == SolverStatus::kConverged; })
      .def("__repr__", [](const SolveOutput& r) { return repr(r); });

  py::class_<PySolver>(m, "Solver", "PMPC solver: one problem, one sweep backend.")
      .def(py::init([](py::object problem, const SolverSettings& settings,
                       const std::string& backend, int rk4_steps, double rtol, double atol,
                       CvodesMethod cvodes_method, long max_steps) {
             return std::make_unique<PySolver>(
                 std::move(problem), settings,
                 backend_options(backend, rk4_steps, rtol, atol, cvodes_method, max_steps));
           }),
           py::arg("problem"), py::arg("settings") = SolverSettings(), py::kw_only(),
           py::arg("backend") = "rk4", py::arg("rk4_steps") = 50, py::arg("rtol") = 1e-6,
           py::arg("atol") = 1e-9, py::arg("cvodes_method") = CvodesMethod::kAdams,
           py::arg("max_steps") = 20000,
           "backend 'rk4' (the default: rk4_steps fixed steps, the exact gradient of the discrete "
           "cost, so any solver tolerance can be met; allocation-free) or 'cvodes' (adaptive, "
           "tolerances rtol/atol; its gradient is accurate to about 1e-5 at rtol = 1e-6, so a "
           "solver tolerance below that needs a tighter rtol) or 'floor' (only for a "
           "TrackingProblem with the built-in ellipse or an EllipseReference: the sweep built on "
           "that problem's closed form, rk4_steps RK4 steps on the heading alone, the exact "
           "gradient of its discrete cost; a value and gradient take about 0.8 of 'rk4''s on one "
           "robot, and a FleetSolver evaluates four robots' sweeps at once in SIMD lanes, about "
           "a quarter of that per robot).")
      .def(
          "evaluate",
          [](PySolver& s, const py::handle& x0, double t0, const py::handle& p, double dt) {
            const Eigen::VectorXd x = as_vector(x0, "x0"), pv = as_vector(p, "p");
            return s.locked([&](AnySolver& a) { return a.evaluate(x, t0, pv, dt); });
          },
          py::arg("x0"), py::arg("t0"), py::arg("p"), py::arg("dt"),
          "J, ∂J/∂p, ∂J/∂Δt (paper Prop. 1) at state x0 (n,), time t0 (s), parameters p, "
          "horizon dt (s).")
      .def(
          "evaluate_cost",
          [](PySolver& s, const py::handle& x0, double t0, const py::handle& p, double dt) {
            const Eigen::VectorXd x = as_vector(x0, "x0"), pv = as_vector(p, "p");
            return s.locked([&](AnySolver& a) { return a.evaluate_cost(x, t0, pv, dt); });
          },
          py::arg("x0"), py::arg("t0"), py::arg("p"), py::arg("dt"), "J only (forward sweep).")
      .def(
          "solve",
          [](PySolver& s, const py::handle& x0, double t0, const py::handle& p0, double dt0) {
            const Eigen::VectorXd x = as_vector(x0, "x0"), pv = as_vector(p0, "p0");
            return s.locked([&](AnySolver& a) { return a.solve(x, t0, pv, dt0); });
          },
          py::arg("x0"), py::arg("t0"), py::arg("p0"), py::arg("dt0"),
          "Solve from the initial guess (p0, dt0), at most settings.max_iterations steps.")
      .def(
          "step",
          [](PySolver& s, const py::handle& x0, double t0, int max_iterations) {
            const Eigen::VectorXd x = as_vector(x0, "x0");
            return s.locked([&](AnySolver& a) { return a.step(x, t0, max_iterations); });
          },
          py::arg("x0"), py::arg("t0"), py::arg("max_iterations") = 1,
          "Online mode: at most max_iterations steps warm-started from the previous solution "
          "for the new state and time (raises RuntimeError before any solve()).")
      .def(
          "solve_from",
          [](PySolver& s, PySolver& coarse, const py::handle& x0, double t0) {
            const Eigen::VectorXd x = as_vector(x0, "x0");
            return s.locked_with(
                coarse, [&](AnySolver& fine, AnySolver& c) { return fine.solve_from(c, x, t0); });
          },
          py::arg("coarse"), py::arg("x0"), py::arg("t0"),
          "Second level of a two-level cold solve: start from the solution and curvature "
          "estimate of `coarse`, a Solver of the same problem that has just solved for the same "
          "x0 and t0 on a cheaper sweep (rk4 with few steps, or cvodes at loose tolerances), and "
          "converge on this solver's sweep to its tolerance (raises RuntimeError when coarse has "
          "no solution, ValueError when it is for another kind of problem).")
      .def_property_readonly(
          "has_solution",
          [](PySolver& s) { return s.locked([](AnySolver& a) { return a.has_solution(); }); })
      .def(
          "reset", [](PySolver& s) { s.locked([](AnySolver& a) { a.reset(); }); },
          "Forget the warm start.")
      .def_property_readonly("settings", &PySolver::settings)
      .def_property_readonly("backend", [](const PySolver& s) { return s.options().backend; })
      .def_property_readonly("problem", &PySolver::problem)
      .def("__repr__", [](const PySolver& s) {
        return "Solver(backend='" + s.options().backend + "', " + repr(s.settings()) + ")";
      });

  py::class_<FleetOutput>(m, "FleetResult",
                          "Per-robot arrays of one fleet call: shape (N,), p and grad_p (N, m).")
      .def_readonly("p", &FleetOutput::p, "parameters p, shape (N, m)")
      .def_readonly("l", &FleetOutput::l, "p[:, 0]: for a TrackingProblem the NID distance l (m)")
      .def_readonly("dt", &FleetOutput::dt, "horizon Δt (s)")
      .def_readonly("cost", &FleetOutput::cost)
      .def_readonly("grad_p", &FleetOutput::grad_p, "∂J/∂p, shape (N, m)")
      .def_readonly("grad_l", &FleetOutput::grad_l, "grad_p[:, 0]")
      .def_readonly("grad_dt", &FleetOutput::grad_dt)
      .def_readonly("v", &FleetOutput::v,
                    "linear velocity of the tracking controller (m/s); NaN for a "
                    "CompiledProblem, which has no tracking controller")
      .def_readonly("w", &FleetOutput::w,
                    "angular velocity of the tracking controller (rad/s); NaN for a "
                    "CompiledProblem")
      .def_readonly("iterations", &FleetOutput::iterations)
      .def_readonly("sweeps", &FleetOutput::sweeps)
      .def_readonly("status", &FleetOutput::status, "SolverStatus values as int")
      .def_readonly("updated", &FleetOutput::updated, "False where the robot was skipped")
      .def_readonly("failures", &FleetOutput::failures,
                    "{robot index: why} for every robot this call advanced whose status is "
                    "no_solution, invalid_input or integration_failed (empty when none)")
      .def("__repr__", [](const FleetOutput& o) {
        return "FleetResult(N=" + std::to_string(o.l.size()) + ")";
      });

  py::class_<FleetSolver>(
      m, "FleetSolver",
      "Online PMPC of N robots (TrackingProblems, or CompiledProblems of any n states and m "
      "parameters, the same for every robot) advanced in one call, on a fixed pool of threads.")
      .def(py::init([](const py::object& problems, const SolverSettings& settings,
                       const py::object& count, int threads, const std::string& backend,
                       int rk4_steps, double rtol, double atol, CvodesMethod cvodes_method,
                       long max_steps) {
             return std::make_unique<FleetSolver>(
                 problems, settings,
                 backend_options(backend, rk4_steps, rtol, atol, cvodes_method, max_steps), count,
                 threads);
           }),
           py::arg("problems"), py::arg("settings") = SolverSettings(), py::kw_only(),
           py::arg("count") = py::none(), py::arg("threads") = 1, py::arg("backend") = "rk4",
           py::arg("rk4_steps") = 50, py::arg("rtol") = 1e-6, py::arg("atol") = 1e-9,
           py::arg("cvodes_method") = CvodesMethod::kAdams, py::arg("max_steps") = 20000,
           "problems: one TrackingProblem or CompiledProblem (with count) or a list, one per "
           "robot; all of them have the same n states and m parameters (a TrackingProblem: 3 "
           "and 1; a CompiledProblem: any; a CompiledProblem's (v, w) are NaN, as it has no "
           "tracking controller). threads: the robots are split across this many threads (0: "
           "one per core; never more than N), created once here and reused by every call, with "
           "the GIL released; the results are the same for any thread count, and robot by robot "
           "those of a Solver of its own. The default 1 runs them on the calling thread: waking "
           "a pool costs tens of microseconds, more than small fleets take, and a shared machine "
           "may have no core to spare. The backend options are Solver's.")
      .def("__len__", &FleetSolver::size)
      .def_property_readonly("threads", &FleetSolver::threads,
                             "The number of threads the robots are split across.")
      .def_property_readonly("state_dim", &FleetSolver::state_dim,
                             "n, the number of states of every robot's problem.")
      .def_property_readonly("param_dim", &FleetSolver::param_dim,
                             "m, the number of parameters of every robot's problem.")
      .def("__repr__",
           [](const FleetSolver& f) {
             return "FleetSolver(N=" + std::to_string(f.size()) + ", backend='" + f.backend() +
                    "', threads=" + std::to_string(f.threads()) + ")";
           })
      .def("problem", &FleetSolver::problem, py::arg("index"), "The problem of robot index.")
      .def("solve", &FleetSolver::solve_poses, py::arg("poses"), py::arg("t0"),
           py::arg("l0") = py::none(), py::arg("dt0") = 1.0, py::kw_only(),
           py::arg("p0") = py::none(), py::arg("robots") = py::none(),
           "Solve every robot from its start (p0, dt0) at its state and time t0. poses: the "
           "states, (N, n) (for TrackingProblems the poses (x, y, θ), (N, 3)); or give them as "
           "states=. The start: dt0 a scalar or (N,); p0 (N, m), or (m,) for every robot; l0 "
           "is p0 when m = 1 (a scalar or (N,); None: 0.078 m), as for TrackingProblems. A "
           "robot whose state is not finite, or whose solve fails, reports it in its status "
           "and in `failures`, with (v, w) = 0 and its previous p and dt; the others are not "
           "affected. robots: None (all) or distinct robot indices (a 1-D integer array, e.g. "
           "np.flatnonzero(mask)): only those are solved (the others keep their solution), and the "
           "result has one row per index, in their order, each that robot's solve of its own; "
           "`failures` keys robot indices.")
      .def("solve", &FleetSolver::solve_states, py::kw_only(), py::arg("states"), py::arg("t0"),
           py::arg("p0") = py::none(), py::arg("dt0") = 1.0, py::arg("robots") = py::none(),
           "solve() with the states (N, n) given by keyword.")
      .def("set_line_references", &FleetSolver::set_line_references, py::arg("anchors"),
           py::arg("velocities"), py::arg("omega") = 1e-6, py::kw_only(),
           py::arg("robots") = py::none(),
           "Give each robot (or each of `robots`, distinct indices as in solve()) the built-in "
           "reference that stands in for a straight line: the circle of radius |velocity| / "
           "omega run at omega (rad/s) through anchors[i] (m) at t = 0 with velocity exactly "
           "velocities[i] (m/s), as EllipseReference fields computed in C++ (the same values "
           "as nidmpc.robotarium.transformations.line_reference). anchors, velocities: (N, 2), "
           "finite; every robot given must have a TrackingProblem with an EllipseReference. "
           "Checked before any reference changes; the next solve()/step() follows them, and "
           "problem(i) returns the problem with its new reference. No allocation per robot.")
      .def(
          "step",
          [](FleetSolver& f, const py::handle& poses, double t0, int max_iterations,
             const py::object& active) {
            return f.step(poses, f.positional_states(), t0, max_iterations, active);
          },
          py::arg("poses"), py::arg("t0"), py::arg("max_iterations") = 1,
          py::arg("active") = py::none(),
          "Online tick for every robot whose `active` entry is True (default all), at its "
          "state (poses (N, n), or states=): at most max_iterations warm-started steps; "
          "skipped robots keep their last values. Failures are per robot, as in solve(); "
          "raises RuntimeError before any solve().")
      .def(
          "step",
          [](FleetSolver& f, const py::handle& states, double t0, int max_iterations,
             const py::object& active) {
            return f.step(states, "states", t0, max_iterations, active);
          },
          py::kw_only(), py::arg("states"), py::arg("t0"), py::arg("max_iterations") = 1,
          py::arg("active") = py::none(), "step() with the states (N, n) given by keyword.");
}

}  // namespace nidmpc::python
