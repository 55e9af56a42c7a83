"""Time of one ``si_to_uni_dyn`` call of the rps PMPC mappings (not a test).

For 20, 50 and 100 robots (``--robots`` to change) and both mappings, rps 2.1's default
(``nidmpc.robotarium.utilities.transformations.create_pmpc_si_to_uni_mapping()``, guarded) and
the classic one (``nidmpc.robotarium.create_pmpc_si_to_uni_mapping()``): robots on random poses
get commands of 0.15 m/s whose direction turns every tick (now and then one over the wheel
limit), and their poses advance by a unicycle step of the mapped command (0.033 s). After a
warm-up, ``--calls`` calls are timed; it prints the wall time per call p50/p99/max, the median
process CPU time per call (every thread's: robust to time-slicing on a shared machine, the
one-core cost with ``--threads 1``), the median split of the wall time into the solver
(``mapping.last_solve_time``: references, solve, results) and the rest (Python: checks, the
``l`` update, the map), the mean iterations and sweeps per solved robot, and, for 100 robots,
the target (p99 <= 1 ms): met, or missed by how much. ``--ab`` also runs, interleaved call by
call on the same commands, a copy that builds its problems and its ``FleetSolver`` anew every
call (the mapping's original path, on one thread) and checks that both give the same commands
and ``l`` bit for bit. ``--threads`` sets the mapping's threads and ``--backend`` its sweeps
(default: its settings'). Run::

    PYTHONPATH=python .venv/bin/python bench/rps_mapping.py [--calls 400] [--ab] [--threads 1]
        [--backend floor]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import nidmpc._core as core
import nidmpc.robotarium as classic
from nidmpc.robotarium import transformations as tr
from nidmpc.robotarium.utilities import transformations as rps21

PERIOD = 0.033
SPEED = 0.15
TARGET_ROBOTS = 100
TARGET_P99 = 1e-3  # s


class Rebuilt:
    """Mixin: the mapping's original solve, new problems and a new FleetSolver every call."""

    def _solve(self: Any, x: Any, u: Any, rows: Any, cold: bool) -> None:
        if rows.size == 0:
            return
        points = tr._nid_points(x, self._l)
        problems = [
            core.TrackingProblem(
                self.robot,
                beta=self.settings.beta,
                horizon_weight=self.settings.horizon_weight,
                gain=1e-9,
                reference=tr.line_reference(points[:, i], u[:, i]),
            )
            for i in rows
        ]
        fleet = core.FleetSolver(
            problems,
            self._cold if cold else self._online,
            backend=self.settings.backend,
            rk4_steps=self.settings.rk4_steps,
        )
        start = self.initial_l(cold)[rows]
        result = fleet.solve(np.ascontiguousarray(x[:, rows].T), 0.0, start, self._dt[rows])
        self.record(rows, result)


def make(
    kind: str, count: int, rebuilt: bool, threads: int | None, backend: str | None = None
) -> Any:
    """``si_to_uni_dyn`` of mapping ``kind`` (``rps2.1`` or ``classic``) for ``count`` robots."""
    options: dict[str, Any] = {} if threads is None else {"threads": threads}
    if backend is not None:
        options["backend"] = backend
    if kind == "rps2.1":
        dyn, _ = rps21.create_pmpc_si_to_uni_mapping(number_of_robots=count, **options)
    else:
        dyn, _ = classic.create_pmpc_si_to_uni_mapping(number_of_robots=count, **options)
    if rebuilt:
        base = type(dyn.mapping)
        dyn.mapping.__class__ = type("Rebuilt" + base.__name__, (Rebuilt, base), {})
    return dyn


def commands(count: int, calls: int, seed: int) -> list[np.ndarray]:
    """``calls`` commands (2, N): 0.15 m/s turning every tick, about 3 % of robots at 0.3 m/s."""
    rng = np.random.default_rng(seed)
    heading = rng.uniform(-np.pi, np.pi, count)
    out = []
    for _ in range(calls):
        heading = heading + rng.normal(0.0, 0.3, count)
        speed = np.where(rng.random(count) < 0.03, 2.0 * SPEED, SPEED)
        out.append(speed * np.vstack((np.cos(heading), np.sin(heading))))
    return out


def advance(poses: np.ndarray, dxu: np.ndarray) -> np.ndarray:
    """One unicycle (Euler) step of ``PERIOD``."""
    theta = poses[2]
    return poses + PERIOD * np.vstack((dxu[0] * np.cos(theta), dxu[0] * np.sin(theta), dxu[1]))


@dataclass
class Run:
    """Figures of one mapping over the timed calls."""

    wall: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    solver: list[float] = field(default_factory=list)
    iterations: list[float] = field(default_factory=list)
    sweeps: list[float] = field(default_factory=list)

    def record(self, dyn: Any, seconds: float, cpu: float) -> None:
        self.wall.append(seconds)
        self.cpu.append(cpu)
        self.solver.append(dyn.mapping.last_solve_time)
        result = dyn.mapping.last_result
        if result is not None and len(result.l):
            self.iterations.append(float(np.mean(result.iterations)))
            self.sweeps.append(float(np.mean(result.sweeps)))


def measure(
    kind: str,
    count: int,
    calls: int,
    warmup: int,
    ab: bool,
    threads: int | None,
    backend: str | None = None,
) -> tuple[Run, Run | None, bool]:
    """Runs ``warmup + calls`` calls; returns the figures (and the rebuilt copy's) and whether
    both gave the same commands and ``l`` bit for bit."""
    rng = np.random.default_rng(count)
    poses = np.vstack(
        (rng.uniform(-1.5, 1.5, count), rng.uniform(-1.0, 1.0, count), rng.uniform(-3, 3, count))
    )
    sequence = commands(count, warmup + calls, seed=count + 1)
    dyn = make(kind, count, rebuilt=False, threads=threads, backend=backend)
    other = make(kind, count, rebuilt=True, threads=threads, backend=backend) if ab else None
    new, old = Run(), Run() if ab else None
    same = True
    for k, dxi in enumerate(sequence):
        cpu, start = time.process_time(), time.perf_counter()
        dxu = dyn(dxi, poses)
        seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
        if k >= warmup:
            new.record(dyn, seconds, cpu)
        if other is not None and old is not None:
            cpu, start = time.process_time(), time.perf_counter()
            reference = other(dxi, poses)
            seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
            if k >= warmup:
                old.record(other, seconds, cpu)
            same = same and np.array_equal(dxu, reference) and np.array_equal(dyn.l, other.l)
        poses = advance(poses, dxu)
    return new, old, same


def ms(values: list[float], q: float) -> float:
    return float(np.quantile(values, q)) * 1e3


def line(kind: str, count: int, label: str, run: Run) -> str:
    python = [w - s for w, s in zip(run.wall, run.solver, strict=True)]
    verdict = ""
    if count == TARGET_ROBOTS:
        p99 = ms(run.wall, 0.99)
        limit = TARGET_P99 * 1e3
        verdict = "met" if p99 <= limit else f"missed by {p99 - limit:.2f} ms ({p99 / limit:.1f}x)"
    return (
        f"{kind:<8} {label:<8} {count:>5} {ms(run.wall, 0.5):>7.3f} {ms(run.wall, 0.99):>7.3f} "
        f"{ms(run.wall, 1.0):>7.3f} {ms(run.cpu, 0.5):>7.3f} {ms(run.solver, 0.5):>7.3f} "
        f"{ms(python, 0.5):>7.3f} "
        f"{np.mean(run.iterations):>6.2f} {np.mean(run.sweeps):>6.2f}  {verdict}"
    )


def main() -> None:
    """Print one line per mapping and fleet size (two with ``--ab``)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="20,50,100")
    parser.add_argument("--kinds", default="rps2.1,classic")
    parser.add_argument("--calls", type=int, default=400)
    parser.add_argument("--warmup", type=int, default=30)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--ab", action="store_true")
    parser.add_argument(
        "--backend", choices=("rk4", "cvodes", "floor"), default=None, help="default: the settings'"
    )
    args = parser.parse_args()
    print(
        f"si_to_uni_dyn per call (ms) over {args.calls} calls after {args.warmup}; "
        f"target at {TARGET_ROBOTS} robots: p99 <= {TARGET_P99 * 1e3:g} ms"
    )
    print(
        f"{'mapping':<8} {'path':<8} {'N':>5} {'p50':>7} {'p99':>7} {'max':>7} {'cpu':>7} "
        f"{'solver':>7} "
        f"{'python':>7} {'iter':>6} {'sweeps':>6}  target"
    )
    for kind in args.kinds.split(","):
        for count in (int(n) for n in args.robots.split(",")):
            new, old, same = measure(
                kind, count, args.calls, args.warmup, args.ab, args.threads, args.backend
            )
            print(line(kind, count, "fleet", new), flush=True)
            if old is not None:
                print(line(kind, count, "rebuilt", old))
                print(f"{'':<17} identical commands and l: {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
