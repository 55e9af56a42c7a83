"""PMPC against the fixed mapping on the rps 2.1 scripts of this folder, counted by rps 2.1.

Runs every script (or those named) four ways: with rps 2.1's own ``Robotarium`` and with
nidmpc's, each with the script's mapping (``create_si_to_uni_mapping`` or
``create_si_to_uni_dynamics``) and with its PMPC drop-in (``create_pmpc_si_to_uni_mapping``,
``create_pmpc_si_to_uni_dynamics``). With rps's ``Robotarium`` and the fixed mapping the script
is rps's own (every ``nidmpc.robotarium`` import swapped back to ``rps``); with PMPC only the
``Robotarium`` import is rps's. Runs are headless, not paced, from the scripts' initial
conditions (``skip_initialization=True``). rps 2.1 must be importable: on ``sys.path`` or in the
folder given by ``--rps-path`` (or ``NIDMPC_RPS_PATH``).

    .venv/bin/python examples/rps2/compare.py --markdown      # the table of docs/robotarium.md
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import json
import os
import re
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

os.environ.setdefault("MPLBACKEND", "Agg")

HERE = Path(__file__).resolve().parent
SCRIPTS = (
    "go_to_point_si",
    "go_to_point_uni",
    "go_to_pose",
    "si_barriers",
    "consensus",
    "formation_control",
    "leader_follower",
    "leader_follower_save_data",
    "dead_reckoning",
    "distance_sensors",
)
ROBOTARIUMS = ("rps", "nidmpc")
MAPPINGS = ("fixed", "pmpc")


@dataclass(frozen=True)
class Run:
    """One run's counts (as the ``Robotarium`` that ran it keeps them) and task error."""

    script: str
    robotarium: str
    mapping: str
    iterations: int
    robots_too_close: int
    robots_outside_boundaries: int
    exceeded_actuator_limits: int
    task_error: float
    seconds: float
    mean_l: float | None


def add_rps_path(path: str | None = None) -> bool:
    """Put the rps 2.1 folder on ``sys.path`` (``path``, else ``NIDMPC_RPS_PATH``); whether
    ``rps.robotarium_abc`` then imports."""
    folder = path or os.environ.get("NIDMPC_RPS_PATH")
    if folder and folder not in sys.path:
        sys.path.insert(0, folder)
    try:
        import rps.robotarium_abc
    except ImportError:
        return False
    # rps 2.1 (the GTernal's 0.11 m base length), not classic rps under the same name.
    return bool(getattr(rps.robotarium_abc.ARobotarium, "BASE_LENGTH", None) == 0.11)


def script_text(script: str, robotarium: str, mapping: str, iterations: int | None) -> str:
    """The script's source as run: imports and mapping swapped, headless, unpaced."""
    text = (HERE / f"{script}.py").read_text()
    if robotarium == "rps":
        text = text.replace(
            "import nidmpc.robotarium.robotarium as robotarium",
            "import rps.robotarium as robotarium",
        )
        if mapping == "fixed":
            text = text.replace("from nidmpc.robotarium.utilities.", "from rps.utilities.")
    if mapping == "pmpc":
        text = re.sub(r"\bcreate_si_to_uni_mapping\b", "create_pmpc_si_to_uni_mapping", text)
        text = re.sub(r"\bcreate_si_to_uni_dynamics\b", "create_pmpc_si_to_uni_dynamics", text)
    text = text.replace("show_figure=True", "show_figure=False")
    text = text.replace("sim_in_real_time=True", "sim_in_real_time=False")
    text = text.replace(
        "robotarium.Robotarium(", "robotarium.Robotarium(skip_initialization=True, "
    )
    if iterations is not None:
        text = re.sub(r"^iterations = \d+$", f"iterations = {iterations}", text, flags=re.M)
    return text


def run(script: str, robotarium: str, mapping: str, iterations: int | None = None) -> Run:
    """Run one script one way; its printed output is discarded."""
    text = script_text(script, robotarium, mapping, iterations)
    namespace: dict[str, Any] = {"__name__": "__main__", "__file__": str(HERE / f"{script}.py")}
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch, contextlib.chdir(scratch):
        with contextlib.redirect_stdout(io.StringIO()):
            exec(compile(text, f"{script}.py", "exec"), namespace)
    seconds = time.perf_counter() - start
    r = namespace["r"]
    errors = r._errors
    dyn = namespace.get("si_to_uni_dyn")
    mean_l = float(dyn.l.mean()) if mapping == "pmpc" and hasattr(dyn, "l") else None
    return Run(
        script,
        robotarium,
        mapping,
        int(r._iteration),
        int(errors.get("robots_too_close", 0)),
        int(errors.get("robots_outside_boundaries", 0)),
        int(errors.get("exceeded_actuator_limits", 0)),
        float(namespace["task_error"]),
        seconds,
        mean_l,
    )


def markdown(runs: list[Run]) -> str:
    """The table: per script, rps 2.1's counts for the fixed mapping and for PMPC."""
    by = {(x.script, x.robotarium, x.mapping): x for x in runs}
    ours = any(x.robotarium == "nidmpc" for x in runs)
    lines = [
        "| script | steps | too close fixed / PMPC | outside fixed / PMPC | actuator-limit steps "
        "fixed / PMPC | task error (m) fixed / PMPC |"
        + (" same counts with nidmpc's Robotarium |" if ours else ""),
        "| --- | ---: | ---: | ---: | ---: | ---: |" + (" --- |" if ours else ""),
    ]
    for script in dict.fromkeys(x.script for x in runs):
        f, p = by[(script, "rps", "fixed")], by[(script, "rps", "pmpc")]
        same = ""
        if (script, "nidmpc", "fixed") in by:
            ok = all(
                counts(by[(script, "nidmpc", m)]) == counts(by[(script, "rps", m)])
                for m in MAPPINGS
                if (script, "nidmpc", m) in by
            )
            same = (
                "yes"
                if ok
                else "no: "
                + "; ".join(f"{m} {counts(by[(script, 'nidmpc', m)])}" for m in MAPPINGS)
            )
        lines.append(
            f"| {script} | {f.iterations} | {f.robots_too_close} / {p.robots_too_close} | "
            f"{f.robots_outside_boundaries} / {p.robots_outside_boundaries} | "
            f"{f.exceeded_actuator_limits} / {p.exceeded_actuator_limits} | "
            f"{errors(f.task_error, p.task_error)} |" + (f" {same} |" if ours else "")
        )
    return "\n".join(lines)


def errors(fixed: float, pmpc: float) -> str:
    """``fixed / pmpc`` to 3 significant digits, more (up to 10) where 3 would hide a difference
    larger than rounding (1e-12 m, or 1e-9 relative)."""
    if abs(fixed - pmpc) <= max(1e-12, 1e-9 * max(abs(fixed), abs(pmpc))):
        return f"{fixed:.3g} / {pmpc:.3g}"
    for digits in range(3, 11):
        a, b = f"{fixed:.{digits}g}", f"{pmpc:.{digits}g}"
        if a != b:
            return f"{a} / {b}"
    return f"{fixed:.3g} / {pmpc:.3g}"


def counts(x: Run) -> tuple[int, int, int]:
    """(too close, outside, actuator-limit steps)."""
    return (x.robots_too_close, x.robots_outside_boundaries, x.exceeded_actuator_limits)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scripts", nargs="*", help=f"some of {', '.join(SCRIPTS)} (default all)")
    parser.add_argument("--rps-path", help="folder holding rps 2.1's 'rps' package")
    parser.add_argument("--iterations", type=int, help="override each script's iterations")
    parser.add_argument("--markdown", action="store_true", help="print the table only")
    parser.add_argument(
        "--ways",
        default="rps:fixed,rps:pmpc,nidmpc:fixed,nidmpc:pmpc",
        help="comma-separated ROBOTARIUM:MAPPING runs per script (default all four)",
    )
    parser.add_argument("--json", action="store_true", help="print the runs as JSON only")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.scripts) - set(SCRIPTS))
    if unknown:
        parser.error(f"unknown scripts {unknown}: expected some of {', '.join(SCRIPTS)}")
    scripts = args.scripts or list(SCRIPTS)
    ways = args.ways.split(",")
    valid = {f"{a}:{b}" for a in ROBOTARIUMS for b in MAPPINGS}
    if not set(ways) <= valid or not {"rps:fixed", "rps:pmpc"} <= set(ways):
        parser.error(
            f"--ways {args.ways!r}: expected rps:fixed, rps:pmpc and some of {sorted(valid)}"
        )
    if not add_rps_path(args.rps_path):
        parser.error("rps 2.1 is not importable: pass --rps-path or set NIDMPC_RPS_PATH")
    runs = []
    for script in scripts:
        for way in ways:
            robotarium, mapping = way.split(":")
            result = run(script, robotarium, mapping, args.iterations)
            runs.append(result)
            if not (args.markdown or args.json):
                print(result, flush=True)
    if args.json:
        print(json.dumps([dataclasses.asdict(x) for x in runs]))
    else:
        print(markdown(runs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
