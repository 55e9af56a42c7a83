"""The demo's Robotarium table (``examples/robotarium_demo.py``, first part of ``make demo``):
on emulated boards PMPC ends closer to the goals with fewer actuator-limit steps and no
collisions, and the files are written."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType

import pytest

DEMO = Path(__file__).resolve().parents[2] / "examples" / "robotarium_demo.py"


def load() -> ModuleType:
    spec = importlib.util.spec_from_file_location("robotarium_demo", DEMO)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.timeout(400)
def test_demo_table_claims_hold_on_the_emulator(gritsbot_sim: str, tmp_path: Path) -> None:
    demo = load()
    # The demo as `make demo` runs it (its default time scale, twice real time).
    assert demo.main(["--output", str(tmp_path), "--steps", "600"]) == 0
    fixed, pmpc = json.loads((tmp_path / "table.json").read_text())
    assert (fixed["mapping"], pmpc["mapping"]) == ("fixed", "pmpc")
    assert pmpc["final_error"] < 0.5 * fixed["final_error"]
    assert pmpc["actuator_limit_steps"] < fixed["actuator_limit_steps"]
    assert fixed["collision_steps"] == pmpc["collision_steps"] == 0
    assert pmpc["boundary_steps"] == 0
    # docs/robotarium.md: l above 0.05 m for the sharp turns, back down as the robots stop.
    assert fixed["max_l"] == fixed["final_l"] == 0.05
    assert 0.05 < pmpc["max_l"] <= 0.1 and 0.01 <= pmpc["final_l"] < 0.05
    assert 0.01 <= pmpc["mean_l"] <= 0.1
    assert (tmp_path / "l.png").stat().st_size > 10_000
    assert "| pmpc | 600 |" in (tmp_path / "table.md").read_text()


def test_demo_rejects_a_bad_step_count() -> None:
    with pytest.raises(SystemExit):
        load().main(["--steps", "0"])
