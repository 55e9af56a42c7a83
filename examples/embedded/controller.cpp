// SPDX-License-Identifier: MIT
// An on-robot PMPC controller (docs/embedded.md): the paper's tracking problem on the RK4
// backend, fixed-size types, everything allocated before the loop, one warm-started solver step
// per 30 Hz tick with a bounded number of sweeps, and the wheels stopped whenever a tick fails.
//
// Here the robot is simulated (a unicycle driven by the saturated wheel speeds), so the program
// runs anywhere, also under qemu; on a robot, read_pose() and drive() talk to its board, and
// --realtime sleeps to each tick's deadline. Prints one line per tick (hexadecimal floats, so
// that two builds can be compared bit for bit) and the heap allocations made inside the loop.
//
//   controller [ticks] [--realtime] [--print-marker]
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <nidmpc/nidmpc.hpp>
#include <thread>

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

// Counts every heap allocation, to show that the loop makes none.
void* operator new(std::size_t size) {
  ++g_allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  std::abort();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

// Called at the start of every tick; bench/qemu_instructions.py splits its count of executed
// instructions at this function.
extern "C" __attribute__((noinline)) void nidmpc_tick_begin(int tick) {
  asm volatile("" : : "r"(tick) : "memory");
}

namespace {

using Problem = nidmpc::TrackingProblem<>;  // n = 3, m = 1: every vector has a fixed size
using Solver = nidmpc::Solver<nidmpc::Rk4Sweep<Problem>>;

constexpr double kPeriod = 1.0 / 30.0;  // s: the 30 Hz loop
constexpr int kRk4Steps = 50;           // RK4 steps over the horizon

// The simulated robot: a unicycle moved by wheel speeds for one period.
struct Plant {
  Eigen::Vector3d pose{0.4, 0.0, M_PI / 2};  // on the paper's ellipse at t = 0
  void drive(const Eigen::Vector2d& wheels, const nidmpc::RobotProfile& robot, double dt) {
    const Eigen::Vector2d u = nidmpc::wheels_to_unicycle(wheels, robot);
    pose(0) += dt * u(0) * std::cos(pose(2));
    pose(1) += dt * u(0) * std::sin(pose(2));
    pose(2) += dt * u(1);
  }
};

nidmpc::SolverSettings bounded_settings() {
  nidmpc::SolverSettings s;  // projected BFGS
  // l in [0.01, 0.5] m: ω grows as 1/l (below 1 cm the wheels saturate on every turn), and
  // beyond the robot's scale the controlled point leaves the robot: unbounded, l ran to 1.38 m.
  s.p_lower = Eigen::VectorXd::Constant(1, 0.01);
  s.p_upper = Eigen::VectorXd::Constant(1, 0.5);
  // Δt in [0.05, 5] s: a horizon shorter than a tick or two predicts nothing; past 5 s the
  // 50 RK4 steps are 0.1 s apart, coarse for this reference.
  s.dt_lower = 0.05;
  s.dt_upper = 5.0;
  // At most 4 sweeps (J and gradient) per tick: a hard bound on a tick's work.
  s.max_sweeps = 4;
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  int ticks = 90;
  bool realtime = false;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--realtime") == 0) {
      realtime = true;
    } else if (std::strcmp(argv[i], "--print-marker") == 0) {
      // For bench/qemu_instructions.py: where nidmpc_tick_begin was loaded.
      std::fprintf(stderr, "marker %p\n", reinterpret_cast<void*>(&nidmpc_tick_begin));
    } else {
      ticks = std::atoi(argv[i]);
    }
  }
  // Construction: validation may throw here (std::invalid_argument), never in the loop.
  const nidmpc::RobotProfile robot = nidmpc::RobotProfile::gritsbot();
  const Problem problem(robot, {});
  Solver solver(bounded_settings(), problem, kRk4Steps);
  Plant plant;
  const Problem::Param l0 = Problem::Param::Constant(0.078);  // the paper's static l*
  // The cold solve, before the loop: max_sweeps bounds each call, so it goes on with step()
  // at the same pose and time until it converges.
  solver.solve(plant.pose, 0.0, l0, 1.0);
  for (int i = 0; i < 100 && solver.result().status != nidmpc::SolverStatus::kConverged; ++i) {
    solver.step(plant.pose, 0.0, 1);
  }
  const auto& cold = solver.result();
  std::printf("cold: status %s l %a dt %a cost %a sweeps %d\n", nidmpc::to_string(cold.status),
              cold.p(0), cold.dt, cold.cost, cold.sweeps);

  const long allocations_before = g_allocations.load();
  auto deadline = std::chrono::steady_clock::now();
  int failed = 0;
  for (int k = 1; k <= ticks; ++k) {
    nidmpc_tick_begin(k);
    const double t = k * kPeriod;
    const Eigen::Vector3d pose = plant.pose;  // read_pose() on a robot
    const auto& r = solver.step(pose, t);     // one warm-started iteration, <= 4 sweeps
    Eigen::Vector2d wheels = Eigen::Vector2d::Zero();
    if (r.status == nidmpc::SolverStatus::kInvalidInput ||
        r.status == nidmpc::SolverStatus::kIntegrationFailed) {
      ++failed;  // solver.message() says why; the wheels stay stopped this tick
    } else {
      const Eigen::Vector2d u = problem.control(pose, r.p(0), t);
      wheels =
          nidmpc::saturate_scaled(nidmpc::unicycle_to_wheels(u, robot), robot.wheel_speed_limit);
    }
    plant.drive(wheels, robot, kPeriod);  // drive() on a robot
    std::printf("tick %d: l %a dt %a wheels %a %a sweeps %d\n", k, r.p(0), r.dt, wheels(0),
                wheels(1), r.sweeps);
    if (realtime) {
      deadline += std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(kPeriod));
      std::this_thread::sleep_until(deadline);
    }
  }
  nidmpc_tick_begin(0);
  const long loop_allocations = g_allocations.load() - allocations_before;
  std::printf("final pose %a %a %a\n", plant.pose(0), plant.pose(1), plant.pose(2));
  std::printf("loop: %d ticks, %d failed, %ld heap allocations\n", ticks, failed, loop_allocations);
  return loop_allocations == 0 && failed == 0 ? 0 : 1;
}
