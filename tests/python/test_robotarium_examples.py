"""The example scripts run to the end with both mappings, and the comparison holds its claims."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def examples() -> dict[str, ModuleType]:
    sys.path.insert(0, str(EXAMPLES))
    try:
        import compare_mappings
        import formation
        import go_to_goal
    finally:
        sys.path.remove(str(EXAMPLES))
    return {"go_to_goal": go_to_goal, "formation": formation, "compare": compare_mappings}


@pytest.mark.parametrize("name", ["go_to_goal", "formation"])
@pytest.mark.parametrize("mapping", ["fixed", "pmpc"])
def test_example_runs_to_the_end(
    examples: dict[str, ModuleType], name: str, mapping: str, capsys: pytest.CaptureFixture[str]
) -> None:
    result = examples[name].run(mapping, iterations=60)
    assert result.summary.iterations == 60
    assert result.task_error.shape == (60,) and np.all(np.isfinite(result.task_error))
    assert result.l.shape == (60, 6)
    assert "##### DEBUG OUTPUT #####" in capsys.readouterr().out


@pytest.mark.timeout(60)
def test_example_script_runs_from_the_command_line() -> None:
    done = subprocess.run(
        [
            sys.executable,
            str(EXAMPLES / "go_to_goal.py"),
            "--mapping",
            "pmpc",
            "--iterations",
            "30",
        ],
        # The nidmpc this interpreter imports (installed, or PYTHONPATH in a developer tree).
        env={**os.environ, "MPLBACKEND": "Agg"},
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "pmpc: mean distance to goal" in done.stdout


@pytest.mark.timeout(60)
def test_pmpc_mapping_beats_the_fixed_one_on_both_examples(
    examples: dict[str, ModuleType], capsys: pytest.CaptureFixture[str]
) -> None:
    """What docs/robotarium.md reports: fewer actuator-limit hits, smaller final task error."""
    for name in ("go_to_goal", "formation"):
        fixed = examples[name].run("fixed")
        pmpc = examples[name].run("pmpc")
        assert pmpc.summary.actuator < fixed.summary.actuator / 3, name
        assert pmpc.task_error[-1] < 0.5 * fixed.task_error[-1], name
        assert pmpc.si_error.mean() <= fixed.si_error.mean(), name
        assert pmpc.summary.collision <= fixed.summary.collision, name
    capsys.readouterr()
    lines = examples["compare"].compare(iterations=30)
    assert len(lines) == 6
    assert all(line.count("|") == 11 for line in lines)
