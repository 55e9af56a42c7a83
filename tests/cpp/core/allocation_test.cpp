// SPDX-License-Identifier: MIT
// Eigen checks its own heap use in this binary: any malloc while disallowed asserts.
#define EIGEN_RUNTIME_NO_MALLOC
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "nidmpc/nidmpc.hpp"
#include "test_problems.hpp"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  ++g_allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  ++g_allocations;
  return std::malloc(size ? size : 1);
}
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
