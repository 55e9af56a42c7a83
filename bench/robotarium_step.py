"""Time of one ``step()`` of the rps façades (not a test): 20 robots, headless, not paced.

A user script calls ``get_poses()``, ``set_velocities()`` and ``step()`` once per 0.033 s; this
prints the median wall and CPU time of ``step()`` alone and timeit's best time of the three calls
together, for rps 2.1's ``Robotarium`` and for the classic one on its in-process plants
(``euler``, ``sim``). The
commands change every step and exceed the wheel limit now and then, as a script's do. Run::

    PYTHONPATH=python .venv/bin/python bench/robotarium_step.py [--robots 20] [--steps 2000]
"""

from __future__ import annotations

import argparse
import statistics
import time
import timeit
from collections.abc import Callable
from typing import Any

import numpy as np

from nidmpc.robotarium.robotarium import Robotarium


def grid(count: int) -> np.ndarray:
    """Start poses (3, N) 0.3 m apart inside the arena, headings spread."""
    columns = 6
    i = np.arange(count)
    return np.vstack(
        (-0.9 + 0.3 * (i % columns), -0.6 + 0.3 * (i // columns), np.linspace(-3.0, 3.0, count))
    )


def make(kind: str, count: int) -> Any:
    """A façade of ``kind`` (``rps2.1``, ``euler``, ``sim``) with ``count`` robots."""
    poses = grid(count)
    if kind == "rps2.1":
        return Robotarium(
            number_of_robots=count,
            show_figure=False,
            sim_in_real_time=False,
            initial_conditions=poses,
            skip_initialization=True,
        )
    return Robotarium(
        number_of_robots=count,
        show_figure=False,
        sim_in_real_time=False,
        initial_conditions=poses,
        rps_version="0.0.0",
        plant=kind,
    )


def measure(kind: str, count: int, steps: int) -> dict[str, float]:
    """Times (µs) over ``steps`` steps: median of ``step()`` alone (wall, thread CPU), and
    timeit's best mean of a whole script step (``get_poses``, ``set_velocities``, ``step``)
    over 7 rounds."""
    r = make(kind, count)
    rng = np.random.default_rng(0)
    commands = [
        np.vstack((rng.uniform(-0.2, 0.2, count), rng.uniform(-3.0, 3.0, count)))
        * rng.uniform(0.2, 1.0)
        for _ in range(64)
    ]
    ids = np.arange(count)
    cpu: list[float] = []
    wall: list[float] = []
    clock: Callable[[], int] = time.thread_time_ns
    for k in range(steps + 10):
        r.get_poses()
        r.set_velocities(ids, commands[k % 64])
        c1, w1 = clock(), time.perf_counter_ns()
        r.step()
        c2, w2 = clock(), time.perf_counter_ns()
        if k >= 10:  # warm-up
            cpu.append((c2 - c1) / 1e3)
            wall.append((w2 - w1) / 1e3)
    index = iter(range(1 << 62))

    def script_step() -> None:
        r.get_poses()
        r.set_velocities(ids, commands[next(index) % 64])
        r.step()

    per_round = max(steps // 7, 1)
    best = min(timeit.repeat(script_step, repeat=7, number=per_round)) / per_round
    return {
        "step_wall": statistics.median(wall),
        "step_cpu": statistics.median(cpu),
        "script_step_timeit": best * 1e6,
    }


def main() -> None:
    """Print one line per façade."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=20)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--kinds", default="rps2.1,euler,sim")
    args = parser.parse_args()
    print(f"{args.robots} robots, median of {args.steps} steps (µs)")
    print(f"{'façade':<10} {'step wall':>10} {'step cpu':>10} {'script step (timeit)':>21}")
    for kind in args.kinds.split(","):
        t = measure(kind, args.robots, args.steps)
        print(
            f"{kind:<10} {t['step_wall']:>10.1f} {t['step_cpu']:>10.1f} "
            f"{t['script_step_timeit']:>21.1f}"
        )


if __name__ == "__main__":
    main()
