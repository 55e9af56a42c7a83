// SPDX-License-Identifier: MIT
// Eigen checks its own heap use in this binary: any malloc while disallowed asserts.
#define EIGEN_RUNTIME_NO_MALLOC
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <vector>

#include "nidmpc/nidmpc.hpp"
#include "test_problems.hpp"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  ++g_allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
#if NIDMPC_HAS_EXCEPTIONS
  throw std::bad_alloc();
#else
  std::abort();
#endif
}
void* operator new[](std::size_t size) { return operator new(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  ++g_allocations;
  return std::malloc(size ? size : 1);
}
#if NIDMPC_WITH_CVODES && defined(__GLIBC__)
// SUNDIALS allocates with malloc: counted through glibc's own entry points.
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void __libc_free(void*);
}
namespace {
std::atomic<long> g_mallocs{0};
}  // namespace
extern "C" void* malloc(std::size_t n) {
  ++g_mallocs;
  return __libc_malloc(n);
}
extern "C" void* calloc(std::size_t a, std::size_t b) {
  ++g_mallocs;
  return __libc_calloc(a, b);
}
extern "C" void* realloc(void* p, std::size_t n) {
  ++g_mallocs;
  return __libc_realloc(p, n);
}
extern "C" void free(void* p) { __libc_free(p); }
#define NIDMPC_COUNT_MALLOC 1
#endif

void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace {

using nidmpc::Rk4Gradient;
using nidmpc::Rk4Sweep;
using Paper = nidmpc::TrackingProblem<>;
using nidmpc::testing::param;

constexpr Rk4Gradient kModes[] = {Rk4Gradient::kAdjoint, Rk4Gradient::kTangent};

TEST(Rk4Sweep, MakesNoHeapAllocationPerCall) {
  const Paper problem(nidmpc::RobotProfile::gritsbot(), {});
  for (Rk4Gradient mode : kModes) {
    Rk4Sweep<Paper> sweep(problem, 50, mode);
    sweep.evaluate(nidmpc::testing::kPoseA, 0.0, param(0.1), 1.0);  // warm-up
    const long before = g_allocations.load();
    double sink = 0.0;
    Eigen::internal::set_is_malloc_allowed(false);
    for (int i = 0; i < 100; ++i) {
      sink += sweep.evaluate(nidmpc::testing::kPoseB, 0.01 * i, param(0.1 + 0.001 * i), 1.0).cost;
      sink += sweep.evaluate_cost(nidmpc::testing::kPoseA, 0.0, param(0.2), 2.0);
    }
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(g_allocations.load() - before, 0) << "mode " << static_cast<int>(mode);
    EXPECT_GT(sink, 0.0);
  }
}

// Dynamic sizes (as a problem of any dimension has): the sweep's work vectors are then the
// members sized in its constructor. DecayProblem has no stage_tangent, so kTangent runs on its
// full derivatives.
using DynamicDecay = nidmpc::testing::DecayProblem<Eigen::Dynamic, Eigen::Dynamic>;

TEST(Rk4Sweep, MakesNoHeapAllocationPerCallWithDynamicSizes) {
  const DynamicDecay problem;
  for (Rk4Gradient mode : kModes) {
    Rk4Sweep<DynamicDecay> sweep(problem, 20, mode);
    const Eigen::VectorXd x0 = Eigen::VectorXd::LinSpaced(5, 0.1, 0.5);
    const Eigen::VectorXd p = Eigen::VectorXd::Constant(1, 0.3);
    const auto first = sweep.evaluate(x0, 0.0, p, 1.0);  // warm-up (a copy)
    const long before = g_allocations.load();
    double sink = 0.0;
    Eigen::internal::set_is_malloc_allowed(false);
    for (int i = 0; i < 100; ++i) {
      const auto& r = sweep.evaluate(x0, 0.0, p, 1.0);
      sink += r.cost + r.grad_p(0) + r.grad_dt;
      sink += sweep.evaluate_cost(x0, 0.0, p, 2.0);
    }
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(g_allocations.load() - before, 0) << "mode " << static_cast<int>(mode);
    // The same values as the first call: the work vectors are reused, not stale.
    const auto& again = sweep.evaluate(x0, 0.0, p, 1.0);
    EXPECT_EQ(again.cost, first.cost);
    EXPECT_EQ(again.grad_p(0), first.grad_p(0));
    EXPECT_EQ(again.grad_dt, first.grad_dt);
    EXPECT_GT(sink, 0.0);
  }
}

// f = -x + B p cos t and L = x.x + p.p with n = 300 states and m = 16 parameters, dynamic sizes:
// large enough that an Eigen blocked product of the n x n Jacobian with the n x (m + 1) tangents
// would take its workspace from the heap.
struct WideLinearProblem {
  static constexpr int kStateDim = Eigen::Dynamic;
  static constexpr int kParamDim = Eigen::Dynamic;
  using Types = nidmpc::ProblemTypes<Eigen::Dynamic, Eigen::Dynamic>;
  static constexpr int kN = 300, kM = 16;
  Eigen::MatrixXd b = Eigen::MatrixXd::Constant(kN, kM, 0.01);
  int state_dim() const { return kN; }
  int param_dim() const { return kM; }
  void check_parameters(const Eigen::VectorXd&) const {}
  void dynamics(const Eigen::VectorXd& x, const Eigen::VectorXd& p, double t, Eigen::VectorXd& f,
                double& cost) const {
    f.noalias() = b * p;
    f *= std::cos(t);
    f -= x;
    cost = x.squaredNorm() + p.squaredNorm();
  }
  void derivatives(const Eigen::VectorXd& x, const Eigen::VectorXd& p, double t,
                   Types::Derivs& d) const {
    dynamics(x, p, t, d.f, d.running_cost);
    d.df_dx.setZero();
    d.df_dx.diagonal().setConstant(-1.0);
    d.df_dp = std::cos(t) * b;
    d.df_dt.noalias() = b * p;
    d.df_dt *= -std::sin(t);
    d.dcost_dx = 2.0 * x;
    d.dcost_dp = 2.0 * p;
    d.dcost_dt = 0.0;
  }
  double horizon_cost(double dt) const { return 1.0 / dt; }
  double horizon_cost_derivative(double dt) const { return -1.0 / (dt * dt); }
};

TEST(Rk4Sweep, TangentFromFullDerivativesMakesNoHeapAllocationAtLargeSizes) {
  const WideLinearProblem problem;
  Rk4Sweep<WideLinearProblem> sweep(problem, 4, Rk4Gradient::kTangent);
  const Eigen::VectorXd x0 = Eigen::VectorXd::LinSpaced(WideLinearProblem::kN, -1.0, 1.0);
  const Eigen::VectorXd p = Eigen::VectorXd::LinSpaced(WideLinearProblem::kM, 0.1, 0.4);
  sweep.evaluate(x0, 0.0, p, 1.0);  // warm-up
  const long before = g_allocations.load();
  Eigen::internal::set_is_malloc_allowed(false);
  const auto& r = sweep.evaluate(x0, 0.5, p, 1.0);
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_TRUE(r.grad_p.allFinite());
}

TEST(Solver, OnlineStepWithRk4MakesNoHeapAllocation) {
  const Paper problem(nidmpc::RobotProfile::gritsbot(), {});
  for (auto method :
       {nidmpc::SolverMethod::kGradientDescent, nidmpc::SolverMethod::kProjectedBfgs}) {
    for (bool extrapolate : {false, true}) {
      auto settings = nidmpc::testing::paper_bounds(method);
      settings.extrapolate_warm_start = extrapolate;
      nidmpc::Solver<Rk4Sweep<Paper>> solver(settings, problem, 50);
      solver.solve(nidmpc::testing::kPoseA, 0.0, param(0.078), 1.0);
      const long before = g_allocations.load();
      Eigen::internal::set_is_malloc_allowed(false);
      for (int i = 1; i <= 50; ++i) {
        solver.step(Eigen::Vector3d(0.4, 0.001 * i, M_PI / 2), 0.033 * i, 3);
      }
      Eigen::internal::set_is_malloc_allowed(true);
      EXPECT_EQ(g_allocations.load() - before, 0) << "extrapolate " << extrapolate;
    }
  }
}

TEST(Solver, FailedStepsReportTheirStatusWithoutHeapAllocation) {
  const Paper problem(nidmpc::RobotProfile::gritsbot(), {});
  nidmpc::Solver<Rk4Sweep<Paper>> solver(
      nidmpc::testing::paper_bounds(nidmpc::SolverMethod::kProjectedBfgs), problem, 50);
  solver.solve(nidmpc::testing::kPoseA, 0.0, param(0.078), 1.0);
  const double nan = std::nan("");
  const long before = g_allocations.load();
  Eigen::internal::set_is_malloc_allowed(false);
  int invalid = 0;
  for (int i = 1; i <= 20; ++i) {
    const Eigen::Vector3d pose(0.4, i % 2 ? nan : 0.001 * i, M_PI / 2);
    invalid += solver.step(pose, 0.033 * i, 3).status == nidmpc::SolverStatus::kInvalidInput;
  }
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_EQ(invalid, 10);
}

#if defined(NIDMPC_COUNT_MALLOC)
// CVODES keeps its vectors in the sweep's pool: after the first sweeps, what is left is the
// checkpoint record CVodeF mallocs for each checkpoint (one per sweep on this horizon).
TEST(Solver, OnlineStepWithCvodesMallocsOnlyItsCheckpointRecords) {
  const Paper problem(nidmpc::RobotProfile::gritsbot(), {});
  nidmpc::Solver<nidmpc::CvodesSweep<Paper>> solver(
      nidmpc::testing::paper_bounds(nidmpc::SolverMethod::kProjectedBfgs), problem);
  solver.solve(nidmpc::testing::kPoseA, 0.0, param(0.078), 1.0);
  for (int i = 1; i <= 10; ++i) solver.step(Eigen::Vector3d(0.4, 0.001 * i, M_PI / 2), 0.033 * i);
  const long news = g_allocations.load(), mallocs = g_mallocs.load();
  long sweeps = 0;
  for (int i = 11; i <= 60; ++i) {
    sweeps += solver.step(Eigen::Vector3d(0.4, 0.001 * i, M_PI / 2), 0.033 * i).sweeps;
  }
  EXPECT_EQ(g_allocations.load() - news, 0);
  EXPECT_GE(sweeps, 50);
  EXPECT_LE(g_mallocs.load() - mallocs, sweeps);  // 13 per sweep without the pool
}
#endif

// FleetSolver and TrackingFloorSweep report failures by exceptions (not yet by statuses).
#if defined(__cpp_exceptions)
TEST(TrackingFloorSweep, MakesNoHeapAllocationPerCall) {
  const Paper problem(nidmpc::RobotProfile::gritsbot(), {});
  nidmpc::TrackingFloorSweep sweep(problem, 50);
  sweep.evaluate(nidmpc::testing::kPoseA, 0.0, param(0.1), 1.0);
  const long before = g_allocations.load();
  double sink = 0.0;
  Eigen::internal::set_is_malloc_allowed(false);
  for (int i = 0; i < 100; ++i) {
    sink += sweep.evaluate(nidmpc::testing::kPoseB, 0.01 * i, param(0.1 + 0.001 * i), 1.0).cost;
    sink += sweep.evaluate_cost(nidmpc::testing::kPoseA, 0.0, param(0.2), 2.0);
  }
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_GT(sink, 0.0);
}

// The counter is global, so allocations on the pool's worker threads are counted too.
TEST(FleetSolver, TickMakesNoHeapAllocationOnAnyThread) {
  const Paper problem(nidmpc::RobotProfile::gritsbot(), {});
  constexpr int kRobots = 6;
  nidmpc::FleetSolver<Rk4Sweep<Paper>> fleet(
      kRobots, 3, nidmpc::testing::paper_bounds(nidmpc::SolverMethod::kProjectedBfgs), problem, 50);
  std::vector<Eigen::Vector3d> x(kRobots);
  for (int i = 0; i < kRobots; ++i) x[i] = Eigen::Vector3d(0.4, 0.05 * i, M_PI / 2);
  fleet.solve(x.data(), 0.0, param(0.078), 1.0);
  const long before = g_allocations.load();
  Eigen::internal::set_is_malloc_allowed(false);
  for (int tick = 1; tick <= 30; ++tick) {
    for (int i = 0; i < kRobots; ++i) x[i](1) += 0.001;
    fleet.step(x.data(), 0.033 * tick, 3);
  }
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(g_allocations.load() - before, 0);
  for (int i = 0; i < kRobots; ++i) EXPECT_GT(fleet.result(i).sweeps, 0);
}

// The lanes path (TrackingFloorSweep): checkpoints, replay caches and lanes are made in the
// constructor; converged ticks, cold solves and failing robots allocate nothing.
TEST(FleetSolver, LanesTickMakesNoHeapAllocationOnAnyThread) {
  const Paper problem(nidmpc::RobotProfile::gritsbot(), {});
  constexpr int kRobots = 11;
  nidmpc::SolverSettings s = nidmpc::testing::paper_bounds(nidmpc::SolverMethod::kProjectedBfgs);
  s.extrapolate_warm_start = true;
  nidmpc::FleetSolver<nidmpc::TrackingFloorSweep> fleet(kRobots, 2, s, problem, 50);
  static_assert(decltype(fleet)::kUsesLanes, "the lanes path");
  std::vector<Eigen::Vector3d> x(kRobots);
  for (int i = 0; i < kRobots; ++i) x[i] = Eigen::Vector3d(0.4, 0.05 * i, M_PI / 2 + 0.1 * i);
  fleet.solve(x.data(), 0.0, param(0.078), 1.0);
  fleet.step(x.data(), 0.033, 50);
  const long before = g_allocations.load();
  Eigen::internal::set_is_malloc_allowed(false);
  for (int tick = 2; tick <= 30; ++tick) {
    for (int i = 0; i < kRobots; ++i) x[i](1) += 0.001;
    std::vector<Eigen::Vector3d>& given = x;
    const double saved = given[3](0);
    if (tick % 7 == 0) given[3](0) = NAN;  // an invalid pose: that robot's status
    fleet.step(given.data(), 0.033 * tick, 50);
    given[3](0) = saved;
  }
  fleet.solve(x.data(), 1.0, param(0.078), 1.0);
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(g_allocations.load() - before, 0);
  for (int i = 0; i < kRobots; ++i) {
    EXPECT_EQ(fleet.result(i).status, nidmpc::SolverStatus::kConverged);
    EXPECT_GT(fleet.result(i).sweeps, 0);
  }
}
#endif

TEST(AllocationCounter, EigenGuardIsActiveInThisBinary) {
  // set_is_malloc_allowed only checks when eigen_assert is compiled in (see CMakeLists.txt).
  EXPECT_DEATH(
      {
        Eigen::internal::set_is_malloc_allowed(false);
        Eigen::VectorXd v(100);
        v.setZero();
      },
      "");
}

TEST(AllocationCounter, CountsAnAllocation) {
  const long before = g_allocations.load();
  auto* p = new int(3);
  EXPECT_EQ(g_allocations.load() - before, 1);
  delete p;
}

}  // namespace
