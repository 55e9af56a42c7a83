"""Go-to-goal for single integrators, barrier-free, in the style of the Robotarium's examples.

Each robot drives its NID point to a goal with rps's proportional single-integrator controller;
the mapping to unicycle velocities is either the Robotarium's fixed ``l = 0.05 m``
(``--mapping fixed``) or nidmpc's PMPC choice of ``l`` per robot (``--mapping pmpc``). Apart from
the mapping the script is a classic Robotarium script: change the imports back to ``rps`` and the
fixed variant runs there unchanged.

Run: ``python examples/go_to_goal.py --mapping pmpc`` (``--show-figure`` to watch,
``--iterations N``). Prints the Robotarium's end-of-script report and the errors.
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
    at_position,
    create_si_position_controller,
)

NUMBER_OF_ROBOTS = 6
ITERATIONS = 900
# Start poses and goals: two groups swap sides of the arena in interleaved lanes 0.3 m apart, most
# robots starting sideways or facing away from their goal.
INITIAL_CONDITIONS = np.array(
    [
        [-1.2, -1.2, -1.2, 1.2, 1.2, 1.2],
        [0.75, 0.15, -0.45, 0.45, -0.15, -0.75],
        [np.pi, 0.5 * np.pi, 0.0, 0.0, -0.5 * np.pi, 0.75 * np.pi],
    ]
)
GOALS = np.array([[1.2, 1.2, 1.2, -1.2, -1.2, -1.2], [0.75, 0.15, -0.45, 0.45, -0.15, -0.75]])


@dataclass
class ExampleResult:
    """What one run measured.

    ``task_error``: per step, the mean distance (m) of the robots' centres from their goals;
    ``si_error``: per step, the mean distance (m) of the robots' centres from where ideal single
    integrators under the same controller (started at the centres) would be; ``l``: per step
    and robot, the projection distance used (m); ``solve_time``: wall time (s) of the mapping.
    """

    mapping: str
    task_error: np.ndarray
    si_error: np.ndarray
    l: np.ndarray
    summary: RunSummary
    solve_time: float
    converged_at: int | None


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
    si_position_controller = create_si_position_controller()

    ideal = INITIAL_CONDITIONS[:2].copy()  # ideal single integrators, for the SI error
    task_error, si_error, ls = [], [], []
    solve_time = 0.0
    converged_at = None
    for k in range(iterations):
        x = r.get_poses()
        x_si = uni_to_si_states(x)
        task_error.append(float(np.mean(np.hypot(*(x[:2] - GOALS)))))
        si_error.append(float(np.mean(np.hypot(*(x[:2] - ideal)))))
        if converged_at is None and np.size(at_position(x[:2], GOALS, 0.06)) == N:
            converged_at = k

        dxi = si_position_controller(x_si, GOALS)
        start = time.perf_counter()
        dxu = si_to_uni_dyn(dxi, x)
        solve_time += time.perf_counter() - start
        ls.append(si_to_uni_dyn.l if mapping == "pmpc" else np.full(N, 0.05))

        r.set_velocities(np.arange(N), dxu)
        r.step()
        ideal = ideal + r.time_step * si_position_controller(ideal, GOALS)

    summary = r.call_at_scripts_end()
    return ExampleResult(
        mapping,
        np.array(task_error),
        np.array(si_error),
        np.array(ls),
        summary,
        solve_time,
        converged_at,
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
        f"{result.mapping}: mean distance to goal {result.task_error.mean():.4f} m, final "
        f"{result.task_error[-1]:.4f} m; mean distance from the ideal single integrators "
        f"{result.si_error.mean():.4f} m; all within 6 cm of their goals at step "
        f"{result.converged_at}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
