"""Python-side benchmarks of nidmpc's bindings on the paper's problem.

* one FleetSolver.step call advancing 1000 robots one online tick each (the paper's one step per
  tick, and steps until converged), against the 0.033 s control period;
* the same call for N = 1 to 10000 robots;
* one converged tick of 1000 and 10 000 robots on one thread and on two (FleetSolver's
  `threads`), in wall time, against the targets 4 ms and 33 ms;
* single-robot call overhead: Solver.evaluate and Solver.step from Python, to be set against the
  C++ figures of the same run (bench/run.py takes the difference); and, in this process, the
  Python call of one robot's online step against the same step made by C++ (FleetSolver's loop,
  per robot), in alternating rounds, so that both see the same phase of a noisy machine.

Run: PYTHONPATH=python python bench/python_bindings.py [--out bench/out/python_bindings.json]
     [--quick] [--threads-only]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from timing import median_ns

HERE = Path(__file__).resolve().parent
TICK = 0.033


def settings(nidmpc: Any, extrapolate: bool = False) -> Any:
    return nidmpc.SolverSettings(
        extrapolate_warm_start=extrapolate,
        method=nidmpc.SolverMethod.projected_bfgs,
        tolerance=1e-6,
        max_iterations=500,
        p_lower=[0.01],
        p_upper=[0.5],
        dt_lower=0.05,
        dt_upper=5.0,
    )


def fleet_poses(n: int) -> np.ndarray:
    """N poses spread around the reference ellipse, heading along it."""
    a = 2 * np.pi * np.arange(n) / n
    return np.column_stack([0.4 * np.cos(a) + 0.05, 0.2 * np.sin(a), a + np.pi / 2])


def advance(poses: np.ndarray, v: np.ndarray, w: np.ndarray, span: float) -> np.ndarray:
    """Exact unicycle motion over span with (v, w) held (arcs; straight where w ~ 0)."""
    th = poses[:, 2]
    dth = w * span
    small = np.abs(dth) < 1e-9
    safe_w = np.where(small, 1.0, w)
    dx = np.where(small, v * span * np.cos(th), v / safe_w * (np.sin(th + dth) - np.sin(th)))
    dy = np.where(small, v * span * np.sin(th), -v / safe_w * (np.cos(th + dth) - np.cos(th)))
    return np.column_stack([poses[:, 0] + dx, poses[:, 1] + dy, th + dth])


def fleet_tick_ns(
    nidmpc: Any,
    n: int,
    max_iterations: int,
    ticks: int,
    extrapolate: bool = False,
    threads: int = 1,
    backend: str = "rk4",
) -> dict[str, float]:
    """Median time of one FleetSolver.step over a closed loop of `ticks` ticks."""
    problem = nidmpc.TrackingProblem(nidmpc.RobotProfile.gritsbot(), beta=0.01)
    fleet = nidmpc.FleetSolver(
        problem,
        settings(nidmpc, extrapolate),
        count=n,
        threads=threads,
        backend=backend,
        rk4_steps=50,
    )
    poses = fleet_poses(n)
    res = fleet.solve(poses, 0.0, l0=0.1, dt0=1.0)
    samples, walls, processes, iters, conv = [], [], [], [], []
    for k in range(1, ticks + 1):
        poses = advance(poses, np.asarray(res.v), np.asarray(res.w), TICK)
        c0, w0, p0 = time.thread_time_ns(), time.perf_counter_ns(), time.process_time_ns()
        res = fleet.step(poses, k * TICK, max_iterations=max_iterations)
        walls.append(time.perf_counter_ns() - w0)
        samples.append(time.thread_time_ns() - c0)
        processes.append(time.process_time_ns() - p0)
        iters.append(float(np.mean(res.iterations)))
        conv.append(float(np.mean(np.asarray(res.status) == 0)))
    return {
        "median_ns": statistics.median(samples[2:] if len(samples) > 4 else samples),
        "median_wall_ns": statistics.median(walls[2:] if len(walls) > 4 else walls),
        # CPU of every thread of the process (the pool's workers too).
        "median_process_ns": statistics.median(processes[2:] if len(processes) > 4 else processes),
        # The critical path on a quiet machine: the slower of the calling thread's share and the
        # workers' (per tick, then the median).
        "median_critical_ns": statistics.median(
            max(c, p - c) for c, p in zip(samples[2:] or samples, processes[2:] or processes)
        ),
        "mean_iterations": statistics.mean(iters),
        "converged_fraction": statistics.mean(conv),
        "threads": fleet.threads,
    }


# Targets for one converged tick of the whole fleet from Python on the 2-core machine.
THREAD_TARGETS_MS = {1000: 4.0, 10000: 33.0}


def fleet_threads(nidmpc: Any, ticks: int) -> dict[str, dict[str, float]]:
    """One converged tick (steps until converged, at most 50) of 1000 and 10 000 robots on one
    thread and on two. With two threads the calling thread's CPU time is only its share, and on a
    machine shared with other work wall time also counts waits for a core; so the figure judged
    against the target is the critical path, the larger of the calling thread's CPU time and the
    other threads' (the process's CPU time less the calling thread's): the wall time of the call
    on a machine with a core free for each thread, less the pool's wake-up. Wall is printed too.
    With backend 'rk4' (RK4-50 on the three states), and 'floor' (the structural sweep, RK4-50
    on the heading, four robots per call in SIMD lanes; keys ending in _floor) from the last
    solution and from extrapolated warm starts (SolverSettings.extrapolate_warm_start; keys
    ending in _floor_extrapolated)."""
    out: dict[str, dict[str, float]] = {}
    runs = (("rk4", False, ""), ("floor", False, "_floor"), ("floor", True, "_floor_extrapolated"))
    for backend, extrapolate, suffix in runs:
        for n, target_ms in THREAD_TARGETS_MS.items():
            for threads in (1, 2):
                k = max(5, ticks // (n // 1000))
                r = fleet_tick_ns(nidmpc, n, 50, k, extrapolate, threads, backend)
                out[f"{n}_threads_{threads}{suffix}"] = r
                name = backend + (", extrapolated warm starts" if extrapolate else "")
                print_fleet_tick(n, threads, name, target_ms, r)
    return out


def print_fleet_tick(
    n: int, threads: int, backend: str, target_ms: float, r: dict[str, float]
) -> None:
    """One line of fleet_threads."""
    ms = r["median_critical_ns"] / 1e6
    verdict = "met" if ms <= target_ms else f"missed by {ms / target_ms:.1f}x"
    print(
        f"fleet of {n}, backend {backend}, one converged tick, threads={threads}: {ms:.2f} ms"
        f" on the critical path (CPU: calling thread {r['median_ns'] / 1e6:.2f} ms, whole process"
        f" {r['median_process_ns'] / 1e6:.2f} ms; wall {r['median_wall_ns'] / 1e6:.2f} ms)"
        f" ({r['mean_iterations']:.2f} iterations per robot,"
        f" {100 * r['converged_fraction']:.1f} % converged); target <= {target_ms:g} ms:"
        f" {verdict}"
    )


def overhead_rounds(nidmpc: Any, rounds: int, reps: int, robots: int = 100) -> dict[str, Any]:
    """What a call from Python adds to the C++ call, both in this process, in alternating rounds:
    Solver.step(max_iterations=0) of one robot from Python (one RK4-50 value and gradient at its
    last solution), and the same step of each of `robots` identical robots inside one
    FleetSolver.step, whose loop over the robots is C++ (its time divided by `robots`). The
    overhead is the median over rounds of each round's difference."""
    problem = nidmpc.TrackingProblem(nidmpc.RobotProfile.gritsbot(), beta=0.01)
    x_a = np.array([0.4, 0.0, math.pi / 2])
    solver = nidmpc.Solver(problem, settings(nidmpc), backend="rk4", rk4_steps=50)
    solver.solve(x_a, 0.0, 0.1, 1.0)
    fleet = nidmpc.FleetSolver(problem, settings(nidmpc), count=robots, backend="rk4", rk4_steps=50)
    poses = np.tile(x_a, (robots, 1))
    fleet.solve(poses, 0.0, l0=0.1, dt0=1.0)
    python_ns, cpp_ns = [], []
    for _ in range(rounds):
        python_ns.append(median_ns(lambda: solver.step(x_a, 0.0, max_iterations=0), reps, 20).cpu)
        fleet_ns = median_ns(lambda: fleet.step(poses, 0.0, max_iterations=0), reps // 10, 1).cpu
        cpp_ns.append(fleet_ns / robots)
    return {
        "python_ns": statistics.median(python_ns),
        "cpp_ns": statistics.median(cpp_ns),
        "overhead_ns": statistics.median(p - c for p, c in zip(python_ns, cpp_ns)),
        "overhead_range_ns": [
            min(p - c for p, c in zip(python_ns, cpp_ns)),
            max(p - c for p, c in zip(python_ns, cpp_ns)),
        ],
        "rounds": rounds,
        "robots": robots,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "out" / "python_bindings.json")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument(
        "--threads-only", action="store_true", help="only the fleet on one and two threads"
    )
    args = parser.parse_args()
    import nidmpc

    if args.threads_only:
        fleet_threads(nidmpc, 10 if args.quick else 30)
        return 0

    reps = 50 if args.quick else 200
    out: dict[str, Any] = {"nidmpc_version": nidmpc.__version__, "module": nidmpc._core.__file__}
    problem = nidmpc.TrackingProblem(nidmpc.RobotProfile.gritsbot(), beta=0.01)
    x_a = np.array([0.4, 0.0, math.pi / 2])
    single: dict[str, float] = {}
    single_wall: dict[str, float] = {}
    for backend in ("rk4", "cvodes"):
        solver = nidmpc.Solver(
            problem, settings(nidmpc), backend=backend, rk4_steps=50, rtol=1e-6, atol=1e-9
        )
        batch = 20 if backend == "rk4" else 2
        single[f"{backend}_evaluate"], single_wall[f"{backend}_evaluate"] = median_ns(
            lambda s=solver: s.evaluate(x_a, 0.0, 0.1, 1.0), reps, batch
        )
        solver.solve(x_a, 0.0, 0.1, 1.0)
        # max_iterations=0: the warm step evaluates once at the last solution and returns.
        single[f"{backend}_step0"], single_wall[f"{backend}_step0"] = median_ns(
            lambda s=solver: s.step(x_a, 0.0, max_iterations=0), reps, batch
        )
        cold_reps = max(10, reps // 10)
        single[f"{backend}_cold_solve"], single_wall[f"{backend}_cold_solve"] = median_ns(
            lambda s=solver: s.solve(x_a, 0.0, 0.1, 1.0), cold_reps, 1
        )
    out["single_ns"] = single
    out["single_wall_ns"] = single_wall
    out["overhead"] = overhead_rounds(nidmpc, 3 if args.quick else 9, reps)
    print(
        "Python step against the same step from C++, alternating rounds (median):",
        f"{out['overhead']['python_ns'] / 1e3:.2f} us against"
        f" {out['overhead']['cpp_ns'] / 1e3:.2f} us per robot,"
        f" +{out['overhead']['overhead_ns'] / 1e3:.2f} us",
    )
    print("single robot from Python (median):", {k: f"{v / 1e3:.2f} us" for k, v in single.items()})

    ticks = 10 if args.quick else 30
    fleet = {
        "1000_one_step": fleet_tick_ns(nidmpc, 1000, 1, ticks),
        "1000_converged": fleet_tick_ns(nidmpc, 1000, 50, ticks),
        "1000_converged_extrapolated": fleet_tick_ns(nidmpc, 1000, 50, ticks, extrapolate=True),
    }
    extrapolated = fleet["1000_converged_extrapolated"]
    print(
        f"fleet of 1000, one tick: one step {fleet['1000_one_step']['median_ns'] / 1e6:.2f} ms,"
        f" converged {fleet['1000_converged']['median_ns'] / 1e6:.2f} ms "
        f"({fleet['1000_converged']['mean_iterations']:.1f} iterations on average), converged"
        f" from extrapolated warm starts {extrapolated['median_ns'] / 1e6:.2f} ms"
        f" ({extrapolated['mean_iterations']:.2f} iterations)"
    )
    growth = {}
    for n in (1, 10, 100, 1000, 10000):
        growth[str(n)] = fleet_tick_ns(nidmpc, n, 1, max(5, ticks // (1 + n // 1000)))
    out["fleet"] = fleet
    out["fleet_vs_n_one_step"] = growth
    out["fleet_threads"] = fleet_threads(nidmpc, ticks)
    print(
        "fleet one-step tick vs N:",
        {k: f"{v['median_ns'] / 1e6:.3f} ms" for k, v in growth.items()},
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2))
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
