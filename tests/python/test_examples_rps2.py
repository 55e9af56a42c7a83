"""The rps 2.1 scripts of ``examples/rps2``, judged by rps 2.1's own counters.

Skipped unless ``NIDMPC_RPS_PATH`` names a folder holding rps 2.1 (``make test`` sets it when
the library is found beside the checkout). Each script runs, shortened, through
``examples/rps2/compare.py --json`` (all scripts in one interpreter, each run in a fresh
namespace) with rps 2.1's ``Robotarium``, once with the script's own mapping and once with its
PMPC drop-in, and once more with nidmpc's ``Robotarium`` and the fixed mapping. Asserted: PMPC
has no more steps with robots too close (none where the fixed mapping has none), no more steps
outside the arena or over the actuator limits, and no larger task error than the fixed mapping
(up to 1 µm on these shortened runs), as rps 2.1 counts them; and nidmpc's ``Robotarium``
counts exactly what rps 2.1 counts for the same script.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
COMPARE = ROOT / "examples" / "rps2" / "compare.py"
RPS = os.environ.get("NIDMPC_RPS_PATH", "")
HAVE_RPS = bool(RPS) and (Path(RPS) / "rps" / "utilities" / "sensors.py").is_file()
SCRIPTS = sorted(p.stem for p in COMPARE.parent.glob("*.py") if p.stem != "compare")
ITERATIONS = 200
TASK_SLACK = 1e-6
"""Absolute tolerance (m) on the task error of the shortened runs, a thousandth of a millimetre:
the scripts' full runs meet "no larger" to rounding (1e-17 m; docs/robotarium.md), but midway
a path PMPC changed can trail by a little: ten robots jammed under the barrier (si_barriers) are
up to 1.1e-7 m further from their goals between steps 100 and 250 than with the fixed mapping,
and 1.2 mm closer at the end."""
pytestmark = pytest.mark.skipif(not HAVE_RPS, reason="NIDMPC_RPS_PATH does not name rps 2.1")


def test_the_set_covers_rps_2_1s_example_topics() -> None:
    topics = {
        "barrier certificates": "si_barriers",
        "consensus": "consensus",
        "data saving": "leader_follower_save_data",
        "formation control": "formation_control",
        "go to goal (point, single integrator and unicycle)": "go_to_point_uni",
        "go to goal (pose), plotting": "go_to_pose",
        "leader-follower": "leader_follower",
        "sensors": "distance_sensors",
        "state estimation": "dead_reckoning",
    }
    assert set(topics.values()) <= set(SCRIPTS) and len(SCRIPTS) >= 8


@pytest.fixture(scope="module")
def compared() -> list[dict[str, Any]]:
    """Every script three ways, in one interpreter (``compare.py`` runs each way of each script
    afresh: its own namespace, its own Robotarium)."""
    out = subprocess.run(
        [
            sys.executable,
            str(COMPARE),
            "--json",
            "--iterations",
            str(ITERATIONS),
            "--rps-path",
            RPS,
            "--ways",
            "rps:fixed,rps:pmpc,nidmpc:fixed",
            *SCRIPTS,
        ],
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    result: list[dict[str, Any]] = json.loads(out.stdout)
    return result


@pytest.mark.timeout(900)
@pytest.mark.parametrize("script", SCRIPTS)
def test_pmpc_is_no_worse_than_the_fixed_mapping_counted_by_rps(
    script: str, compared: list[dict[str, Any]]
) -> None:
    runs = {(x["robotarium"], x["mapping"]): x for x in compared if x["script"] == script}
    assert len(runs) == 3, f"{script}: {sorted(runs)}"
    fixed, pmpc = runs[("rps", "fixed")], runs[("rps", "pmpc")]
    assert fixed["iterations"] == pmpc["iterations"] == ITERATIONS + 1
    assert pmpc["robots_too_close"] <= fixed["robots_too_close"]
    if fixed["robots_too_close"] == 0:
        assert pmpc["robots_too_close"] == 0
    assert pmpc["robots_outside_boundaries"] <= fixed["robots_outside_boundaries"]
    assert pmpc["exceeded_actuator_limits"] <= fixed["exceeded_actuator_limits"]
    # Task error: no larger, up to TASK_SLACK (docs/robotarium.md gives the full runs' figures).
    assert pmpc["task_error"] <= fixed["task_error"] + TASK_SLACK
    ours = runs[("nidmpc", "fixed")]
    for key in ("robots_too_close", "robots_outside_boundaries", "exceeded_actuator_limits"):
        assert ours[key] == fixed[key], key
    if script != "distance_sensors":
        # Same path too (the encoder and IMU noise are drawn as rps 2.1 draws them; the distance
        # sensors' noise is drawn in another order, so that script's path differs slightly).
        assert abs(ours["task_error"] - fixed["task_error"]) < 1e-6
