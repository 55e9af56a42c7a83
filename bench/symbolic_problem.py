"""A symbolic problem against the hand-written one: the paper's problem, RK4-50 sweeps.

Compiles the paper's problem written in CasADi (nidmpc.symbolic.paper), builds
bench/symbolic_sweep.cpp against the headers, and times one RK4-50 sweep (J and gradient, from the
paper's state A) of the hand-written TrackingProblem and of the compiled problem in alternating
rounds in one process (the minimum over rounds is the figure least disturbed by other load on the
machine). Also times Solver.evaluate from Python for both, in alternating rounds.

Run: ``python bench/symbolic_problem.py [--rounds N] [--reps N]`` (needs CasADi, cc and c++).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import nidmpc
from nidmpc.symbolic.paper import compile_tracking_problem

ROOT = Path(__file__).resolve().parents[1]


def build_harness(directory: Path) -> Path:
    """bench/symbolic_sweep.cpp compiled as the Python module is (-O3 -DNDEBUG)."""
    exe = directory / "symbolic_sweep"
    cxx = os.environ.get("CXX", "c++")
    command = [
        cxx,
        "-std=c++17",
        "-O3",
        "-DNDEBUG",
        f"-I{ROOT / 'cpp' / 'include'}",
        "-I/usr/include/eigen3",
        str(ROOT / "bench" / "symbolic_sweep.cpp"),
        "-o",
        str(exe),
    ]
    subprocess.run(command, check=True)
    return exe


def python_rounds(problem: object, rounds: int, reps: int) -> tuple[float, float]:
    """Minimum µs per Solver.evaluate from Python, hand-written and symbolic, alternating."""
    x = np.array([0.4, 0.0, np.pi / 2])
    solvers = [nidmpc.Solver(nidmpc.TrackingProblem()), nidmpc.Solver(problem)]
    best = [np.inf, np.inf]
    for _ in range(rounds):
        for i, solver in enumerate(solvers):
            start = time.perf_counter()
            for k in range(reps):
                solver.evaluate(x, 0.0, 0.078, 1.0 + 1e-9 * k)
            best[i] = min(best[i], (time.perf_counter() - start) / reps * 1e6)
    return best[0], best[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=200)
    parser.add_argument("--reps", type=int, default=200)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        problem = compile_tracking_problem(cache=Path(tmp) / "cache")
        print(f"generated and compiled the symbolic problem in {time.perf_counter() - start:.2f} s")
        start = time.perf_counter()
        compile_tracking_problem(cache=Path(tmp) / "cache")
        print(f"loaded it again from the cache in {(time.perf_counter() - start) * 1e3:.1f} ms")
        so = next((Path(tmp) / "cache").glob("*.so"))
        exe = build_harness(Path(tmp))
        sys.stdout.flush()
        subprocess.run([str(exe), str(so), str(args.rounds), str(args.reps)], check=True)
        hand, symbolic = python_rounds(problem, max(args.rounds // 4, 10), args.reps)
        print(
            f"Solver.evaluate from Python (RK4-50, min over rounds): hand-written {hand:.3f} us, "
            f"symbolic {symbolic:.3f} us, ratio {symbolic / hand:.2f}"
        )


if __name__ == "__main__":
    main()
