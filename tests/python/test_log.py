"""The loop's log (nidmpc.loop.log): written tick by tick, read back after a crash."""

from __future__ import annotations

from pathlib import Path

import pytest

import nidmpc
from conftest import simulate
from nidmpc.control import (
    ReferenceTracker,
)
from nidmpc.loop import (
    LoopSettings,
    read_log,
)

ROBOT = nidmpc.RobotProfile.gritsbot()


@pytest.mark.timeout(10)
def test_log_reader_drops_a_truncated_line_and_an_incomplete_tick(tmp_path: Path) -> None:
    tracker = ReferenceTracker(ROBOT, [nidmpc.EllipseReference()] * 2, mode="static")
    simulate(tracker, ROBOT, [[0.4, 0.0, 1.5]] * 2, LoopSettings(duration=0.33), tmp_path)
    path = tmp_path / "ticks.csv"
    text = path.read_text()
    lines = text.splitlines(keepends=True)
    assert len(lines) == 1 + 2 * 10
    path.write_text("".join(lines[:-1]) + lines[-1][:40])  # half of the last tick's last row
    log = read_log(tmp_path)
    assert log.ticks == 9 and log.dropped == 2
    assert log.per_tick("tick").tolist() == list(range(9))
