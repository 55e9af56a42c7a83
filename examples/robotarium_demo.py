"""The demo's first part: a Robotarium-style script of six robots, fixed NID against PMPC.

Six robots swap sides of the arena in interleaved lanes, most starting sideways or facing away
from their goals, under rps's proportional controller at 0.15 m/s; run once with the fixed
mapping (``l = 0.05`` m) and once with the PMPC mapping, by default on emulated GRITSbot X
boards (``gritsbot-sim`` on ptys, the JSON protocol, the tracker feed) through
``Robotarium(rps_version="0.0.0", plant="emulator")``. Writes ``table.md`` (final error,
actuator-limit steps, collision steps, mean ``l``), ``table.json`` and ``l.png`` (each robot's
``l`` over time) to ``--output``.

    .venv/bin/python examples/robotarium_demo.py --output out/robotarium
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

import nidmpc._core as core
import nidmpc.robotarium.robotarium as robotarium
from nidmpc.robotarium.utilities.controllers import create_si_position_controller
from nidmpc.robotarium.utilities.transformations import (
    create_pmpc_si_to_uni_mapping,
    create_si_to_uni_mapping,
)

N = 6
START = np.array(
    [
        [-1.2, -1.2, -1.2, 1.2, 1.2, 1.2],
        [0.75, 0.15, -0.45, 0.45, -0.15, -0.75],
        [np.pi, 0.5 * np.pi, 0.0, 0.0, -0.5 * np.pi, 0.75 * np.pi],
    ]
)
GOALS = np.array([[1.2, 1.2, 1.2, -1.2, -1.2, -1.2], [0.75, 0.15, -0.45, 0.45, -0.15, -0.75]])


def run(mapping: str, steps: int, plant: str, time_scale: float) -> dict[str, Any]:
    """One run; the counts of nidmpc's Robotarium, the final error and ``l`` per step."""
    options: dict[str, Any] = {"plant": plant}
    if plant == "emulator":
        # Poses up to 0.3 s (emulated) old are accepted: a loaded host may delay the feed.
        options.update(time_scale=time_scale, max_pose_age=0.3)
    r = robotarium.Robotarium(
        number_of_robots=N,
        show_figure=False,
        sim_in_real_time=False,
        initial_conditions=START.copy(),
        rps_version="0.0.0",
        **options,
    )
    gritsbot_x = core.RobotProfile.gritsbot_x()
    if mapping == "pmpc":
        si_to_uni, points = create_pmpc_si_to_uni_mapping(robot=gritsbot_x)
    else:
        si_to_uni, points = create_si_to_uni_mapping()
    controller = create_si_position_controller()
    ls = []
    with r:
        for _ in range(steps):
            x = r.get_poses()
            dxu = si_to_uni(controller(points(x), GOALS), x)
            ls.append(si_to_uni.l if mapping == "pmpc" else np.full(N, 0.05))  # type: ignore[union-attr]
            r.set_velocities(np.arange(N), dxu)
            r.step()
        x = r.get_poses()
        summary = r.summary()
    return {
        "mapping": mapping,
        "steps": steps,
        "final_error": float(np.mean(np.hypot(*(x[:2] - GOALS)))),
        "actuator_limit_steps": int(summary.actuator),
        "collision_steps": int(r.collisions.max()),
        "boundary_steps": int(r.boundary_violations.max()),
        "mean_l": float(np.mean(ls)),
        "max_l": float(np.max(ls)),
        "final_l": float(np.max(ls[-1])),  # the largest at the last step
        "l": np.array(ls).tolist(),
    }


def table(runs: list[dict[str, Any]]) -> str:
    """The markdown table of the runs."""
    lines = [
        "| mapping | steps | final error (m) | actuator-limit steps | collision steps | mean l (m) |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for x in runs:
        lines.append(
            f"| {x['mapping']} | {x['steps']} | {x['final_error']:.4f} | "
            f"{x['actuator_limit_steps']} | {x['collision_steps']} | {x['mean_l']:.4f} |"
        )
    return "\n".join(lines)


def figure(runs: list[dict[str, Any]], path: Path) -> None:
    """Each robot's ``l`` over time, both mappings."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    for x in runs:
        l = np.array(x["l"])
        t = 0.033 * np.arange(l.shape[0])
        for i in range(l.shape[1]):
            ax.plot(
                t,
                l[:, i],
                "--" if x["mapping"] == "fixed" else "-",
                linewidth=1,
                label=f"{x['mapping']} robot {i}",
            )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("l (m)")
    ax.set_title("NID distance per robot: fixed (dashed) and PMPC")
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", type=Path, default=Path("out/robotarium"))
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--plant", choices=("emulator", "euler", "sim"), default="emulator")
    parser.add_argument("--time-scale", type=float, default=2.0)
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error(f"--steps {args.steps}: expected >= 1")
    runs = [run(m, args.steps, args.plant, args.time_scale) for m in ("fixed", "pmpc")]
    args.output.mkdir(parents=True, exist_ok=True)
    text = table(runs)
    (args.output / "table.md").write_text(text + "\n")
    (args.output / "table.json").write_text(
        json.dumps([{k: v for k, v in x.items() if k != "l"} for x in runs], indent=1)
    )
    figure(runs, args.output / "l.png")
    print(text)
    print(f"wrote {args.output}/table.md, table.json, l.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
