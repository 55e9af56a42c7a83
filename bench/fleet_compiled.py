"""A fleet of a researcher's own system: the 6-state vehicle of examples/own_problem.

Compiles the vehicle (nidmpc.symbolic, n = 6, m = 2), converges N robots from spread states,
then times one online tick of all of them (the states moved a little, one warm-started step per
robot) two ways in alternating rounds in one process: one FleetSolver.step call (threads=1) and
N Solver.step calls from Python. Both make the same sweeps (the fleet's results are bit-identical
to the solvers'), so the difference is the Python call per robot. Prints the medians per robot
(thread CPU time; the minimum over rounds is the figure least disturbed by other load).

Run: ``PYTHONPATH=python python bench/fleet_compiled.py [--robots N] [--rounds N] [--reps N]``
(needs CasADi and cc).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

import nidmpc
from timing import median_ns

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "own_problem"


def run(
    problem: nidmpc.CompiledProblem, vehicle: Any, backend: str, n: int, rounds: int, reps: int
) -> None:
    # Lateral offsets of 0.5 to 1.5 m and headings within 0.05 rad of the lane, at speed.
    states = np.tile(vehicle.X0, (n, 1))
    states[:, 1] = np.linspace(0.5, 1.5, n)
    states[:, 2] = np.linspace(-0.05, 0.05, n)[::-1]
    fleet = nidmpc.FleetSolver(problem, count=n, backend=backend)
    solvers = [nidmpc.Solver(problem, backend=backend) for _ in range(n)]
    first = fleet.solve(states, 0.0, p0=vehicle.P0, dt0=vehicle.DT0)
    for i, s in enumerate(solvers):
        s.solve(states[i], 0.0, vehicle.P0, vehicle.DT0)
    moved = states + 0.001
    if fleet.step(moved, 0.033).failures:
        raise SystemExit(f"{backend}: a robot failed; choose other states")

    def by_fleet() -> None:
        fleet.step(moved, 0.033)

    def by_solvers() -> None:
        for i, s in enumerate(solvers):
            s.step(moved[i], 0.033)

    fleet_ns, solvers_ns = [], []
    for _ in range(rounds):
        fleet_ns.append(median_ns(by_fleet, reps).cpu / n)
        solvers_ns.append(median_ns(by_solvers, reps).cpu / n)
    converged = int((first.status == int(nidmpc.SolverStatus.converged)).sum())
    print(
        f"vehicle (n = 6, m = 2), {backend}, {n} robots ({converged} converged cold), one "
        f"online step each, per robot: FleetSolver.step {min(fleet_ns) / 1e3:.1f} us "
        f"(median of rounds {np.median(fleet_ns) / 1e3:.1f}), Solver.step "
        f"{min(solvers_ns) / 1e3:.1f} us (median {np.median(solvers_ns) / 1e3:.1f}), "
        f"minimum over {rounds} alternating rounds of {reps} calls"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=100, help="robots on rk4")
    parser.add_argument("--cvodes-robots", type=int, default=10, help="robots on cvodes")
    parser.add_argument("--rounds", type=int, default=9)
    parser.add_argument("--reps", type=int, default=20, help="calls per round (cvodes: a quarter)")
    args = parser.parse_args()
    sys.path.insert(0, str(EXAMPLES))
    import vehicle

    with tempfile.TemporaryDirectory() as cache:
        problem = vehicle.problem(cache)
    run(problem, vehicle, "rk4", args.robots, args.rounds, args.reps)
    run(problem, vehicle, "cvodes", args.cvodes_robots, args.rounds, max(1, args.reps // 4))


if __name__ == "__main__":
    main()
