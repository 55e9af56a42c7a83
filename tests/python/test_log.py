"""The loop's log (nidmpc.loop.log): written tick by tick, read back after a crash."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import nidmpc
from nidmpc.control import (
    ReferenceTracker,
)
from nidmpc.loop import (
    LoopResult,
    LoopSettings,
    read_log,
    run_simulated,
)
from nidmpc.plant.sim import PlantProfile, Saturation, SimPlant, SimSettings


def simulate(
    controller: Any, robot: nidmpc.RobotProfile, starts: Any, settings: LoopSettings, folder: Path
) -> LoopResult:
    """The loop on a simulated plant started at ``starts`` whose wheels clip like a board."""
    profile = PlantProfile.of(robot)
    plant = SimPlant(
        PlantProfile(
            profile.wheel_radius,
            profile.base_length,
            profile.max_speed,
            profile.wheel_speed_limit,
            settings.period,
        ),
        np.asarray(starts, dtype=np.float64).reshape(controller.count, 3),
        SimSettings(saturation=Saturation.CLIPPED),
    )
    return run_simulated(controller, robot, plant, settings, folder)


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
