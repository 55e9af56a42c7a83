"""Which backend a default Solver should use: both, with default settings, on the test set.

For each problem (the paper's from its states A and B, a circle, the three systems of
examples/own_problem, the paper's written symbolically) a default ``nidmpc.Solver`` solves with
``backend="rk4"`` (50 steps) and with ``backend="cvodes"`` (rtol 1e-6, atol 1e-9, the other
defaults), and the status, sweeps and wall time of each solve are printed (the machine may be
shared: the times are for orientation, the statuses are the point).

Run: ``python bench/default_backend.py`` (needs CasADi and cc for the symbolic problems).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import nidmpc
from nidmpc.symbolic.paper import compile_tracking_problem

ROOT = Path(__file__).resolve().parents[1]


def cases(cache: Path) -> list[tuple[str, Any, np.ndarray, Any, float]]:
    sys.path.insert(0, str(ROOT / "examples" / "own_problem"))
    import double_integrator
    import unicycle_circle
    import vehicle

    paper = nidmpc.TrackingProblem()
    circle = nidmpc.TrackingProblem(reference=nidmpc.EllipseReference(a=0.3, b=0.3, omega=0.2))
    out: list[tuple[str, Any, np.ndarray, Any, float]] = [
        ("paper, state A", paper, np.array([0.4, 0.0, np.pi / 2]), 0.078, 1.0),
        ("paper, state B", paper, np.array([-0.1, 0.3, 0.0]), 0.078, 1.0),
        ("circle (TrackingProblem)", circle, np.array([0.35, 0.0, np.pi / 2]), 0.1, 1.0),
        (
            "paper, symbolic",
            compile_tracking_problem(cache=cache),
            np.array([0.4, 0.0, 1.57]),
            0.078,
            1.0,
        ),
    ]
    for name, ex in (
        ("double integrator", double_integrator),
        ("unicycle circle", unicycle_circle),
        ("vehicle (n = 6)", vehicle),
    ):
        out.append((name, ex.problem(cache), ex.X0, ex.P0, ex.DT0))
    return out


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        print(f"{'problem':28s} {'backend':8s} {'status':20s} {'sweeps':>6s} {'ms':>8s}  cost")
        for name, problem, x0, p0, dt0 in cases(Path(tmp)):
            for backend in ("rk4", "cvodes"):
                solver = nidmpc.Solver(problem, backend=backend)
                start = time.perf_counter()
                r = solver.solve(x0, 0.0, p0, dt0)
                ms = (time.perf_counter() - start) * 1e3
                print(
                    f"{name:28s} {backend:8s} {r.status.name:20s} {r.sweeps:6d} {ms:8.2f}  "
                    f"{r.cost:.10g}"
                )


if __name__ == "__main__":
    main()
