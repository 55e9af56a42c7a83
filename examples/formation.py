"""Formation control by consensus for single integrators, in the style of the Robotarium's examples.

Six robots run displacement-based consensus on a complete graph,
``dxi_i = k sum_j ((x_j - x_i) - (d_j - d_i))``, which brings their NID points into a hexagon of
radius 0.5 m (the offsets ``d``) wherever the group happens to meet; each command is clipped to
0.15 m/s. The mapping to unicycle velocities is the Robotarium's fixed ``l = 0.05 m``
(``--mapping fixed``) or nidmpc's PMPC choice of ``l`` per robot (``--mapping pmpc``).

Run: ``python examples/formation.py --mapping pmpc`` (``--show-figure``, ``--iterations N``).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass

import numpy as np
from mappings import make_mapping

from nidmpc.robotarium import (
    ClassicRobotarium as Robotarium,
)
from nidmpc.robotarium import (
    RunSummary,
)

NUMBER_OF_ROBOTS = 6
ITERATIONS = 900
GAIN = 0.6
SPEED_LIMIT = 0.15
RADIUS = 0.5
# Formation offsets: a regular hexagon, robot i at angle i * 60 degrees.
OFFSETS = RADIUS * np.vstack(
    (
        np.cos(np.arange(NUMBER_OF_ROBOTS) * np.pi / 3),
        np.sin(np.arange(NUMBER_OF_ROBOTS) * np.pi / 3),
    )
)
# Start scattered across the arena with mixed headings; the hexagon slots are far from where
# each robot starts, so most of them must turn first.
INITIAL_CONDITIONS = np.array(
    [
        [-1.3, 0.9, 0.3, -0.4, 1.3, -1.0],
        [-0.7, 0.7, -0.8, 0.8, -0.2, 0.2],
        [0.0, np.pi, 0.5 * np.pi, -0.5 * np.pi, 0.25 * np.pi, -0.75 * np.pi],
    ]
)


@dataclass
class ExampleResult:
    """What one run measured.

    ``task_error``: per step, the RMS distance (m) of the robots' centres from their slots in the
    hexagon placed on the centres' centroid; ``si_error``: per step, the mean distance (m) of the
    centres from ideal single integrators under the same controller (started at the centres);
    ``l``: per step and robot, the projection distance (m); ``solve_time``: wall time (s) spent
    in the mapping.
    """

    mapping: str
    task_error: np.ndarray
    si_error: np.ndarray
    l: np.ndarray
    summary: RunSummary
    solve_time: float


def formation_controller(x_si: np.ndarray) -> np.ndarray:
    """Consensus on the displacements from the offsets, each column clipped to SPEED_LIMIT."""
    shifted = x_si - OFFSETS
    dxi = GAIN * (shifted.sum(axis=1, keepdims=True) - NUMBER_OF_ROBOTS * shifted)
    norms = np.hypot(dxi[0], dxi[1])
    return dxi * np.minimum(1.0, SPEED_LIMIT / np.maximum(norms, 1e-12))


def formation_error(points: np.ndarray) -> float:
    """RMS distance (m) of ``points`` (2, N) from the hexagon centred on their centroid."""
    centred = points - points.mean(axis=1, keepdims=True)
    return float(np.sqrt(np.mean(np.sum((centred - OFFSETS) ** 2, axis=0))))


def run(
    mapping: str = "fixed", iterations: int = ITERATIONS, show_figure: bool = False
) -> ExampleResult:
    """Run the script for ``iterations`` steps with the given mapping and return what it saw."""
    N = NUMBER_OF_ROBOTS
    r = Robotarium(
        number_of_robots=N,
        show_figure=show_figure,
        initial_conditions=INITIAL_CONDITIONS.copy(),
        sim_in_real_time=show_figure,
    )
    si_to_uni_dyn, uni_to_si_states = make_mapping(mapping)

    ideal = INITIAL_CONDITIONS[:2].copy()
    task_error, si_error, ls = [], [], []
    solve_time = 0.0
    for _ in range(iterations):
        x = r.get_poses()
        x_si = uni_to_si_states(x)
        task_error.append(formation_error(x[:2]))
        si_error.append(float(np.mean(np.hypot(*(x[:2] - ideal)))))

        dxi = formation_controller(x_si)
        start = time.perf_counter()
        dxu = si_to_uni_dyn(dxi, x)
        solve_time += time.perf_counter() - start
        ls.append(si_to_uni_dyn.l if mapping == "pmpc" else np.full(N, 0.05))

        r.set_velocities(np.arange(N), dxu)
        r.step()
        ideal = ideal + r.time_step * formation_controller(ideal)

    summary = r.call_at_scripts_end()
    return ExampleResult(
        mapping, np.array(task_error), np.array(si_error), np.array(ls), summary, solve_time
    )


def main(argv: list[str] | None = None) -> int:
    """Command line: ``--mapping fixed|pmpc``, ``--iterations N``, ``--show-figure``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mapping", choices=("fixed", "pmpc"), default="fixed")
    parser.add_argument("--iterations", type=int, default=ITERATIONS)
    parser.add_argument("--show-figure", action="store_true")
    args = parser.parse_args(argv)
    result = run(args.mapping, args.iterations, args.show_figure)
    print(
        f"{result.mapping}: formation error mean {result.task_error.mean():.4f} m, final "
        f"{result.task_error[-1]:.4f} m; mean distance from the ideal single integrators "
        f"{result.si_error.mean():.4f} m"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
