"""Compare the Robotarium's fixed NID (l = 0.05 m) with nidmpc's PMPC mapping on both examples.

Runs ``go_to_goal.py`` and ``formation.py`` with each mapping on the Robotarium-shaped simulator
(forward Euler, per-wheel clipping at 12.5 rad/s) and prints one Markdown table:

- task error: go-to-goal, mean distance of the robots' centres from their goals; formation, RMS
  distance of the centres from their hexagon slots (mean over the run and at the end, m);
- SI deviation: mean distance of the centres from ideal single integrators driven by the same
  controller from the same start (m), i.e. how far the robots are from the abstraction;
- actuator-limit hits: the Robotarium's count of steps where some robot's command exceeded the
  wheel limit, and the robot-steps that did;
- collisions (largest per-robot count of steps, as the Robotarium reports them), mean ``l`` and
  the mapping's wall time per step.

Run: ``python examples/compare_mappings.py`` (``--iterations N`` to shorten).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import formation
import go_to_goal

HEADER = (
    "| example | mapping | task error mean (m) | task error final (m) | SI deviation mean (m) "
    "| actuator-limit steps | robot-steps over limit | collision steps | mean l (m) "
    "| mapping time per step (ms) |"
)


def row(example: str, result: Any) -> str:
    """One table row for an example's result."""
    steps = len(result.task_error)
    return (
        f"| {example} | {result.mapping} | {result.task_error.mean():.4f} "
        f"| {result.task_error[-1]:.4f} | {result.si_error.mean():.4f} "
        f"| {result.summary.actuator} | {int(result.summary.actuator_per_robot.sum())} "
        f"| {result.summary.collision} | {result.l.mean():.4f} "
        f"| {1e3 * result.solve_time / steps:.3f} |"
    )


def compare(iterations: int | None = None) -> list[str]:
    """Run every example with both mappings; return the table's lines."""
    lines = [HEADER, "| --- | --- |" + " ---: |" * 8]
    for name, module in (("go_to_goal", go_to_goal), ("formation", formation)):
        for mapping in ("fixed", "pmpc"):
            steps = iterations if iterations is not None else module.ITERATIONS
            with contextlib.redirect_stdout(io.StringIO()):
                result = module.run(mapping, steps, show_figure=False)
            lines.append(row(name, result))
    return lines


def main(argv: list[str] | None = None) -> int:
    """Command line: ``--iterations N`` (default: each example's own length)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=None)
    args = parser.parse_args(argv)
    for line in compare(args.iterations):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
