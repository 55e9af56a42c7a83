"""Serial boards as a command sink (nidmpc.plant.boards.BoardFleet), on the emulator's ptys."""

from __future__ import annotations

import time

import numpy as np
import pytest

from conftest import EmulatorFactory
from nidmpc.driver import GRITSBOT_X
from nidmpc.plant.boards import BoardFleet


@pytest.mark.timeout(20)
def test_stop_all_still_stops_every_robot_once_the_worker_pool_is_gone(
    emulator: EmulatorFactory,
) -> None:
    # At interpreter exit concurrent.futures refuses new work before the exit handlers run (the
    # Robotarium's safety net stops the robots from one): stop_all must stop the boards anyway.
    emu = emulator(2, 4.0, ["--profile", GRITSBOT_X.name])
    fleet = BoardFleet.from_emulator(emu, profile=GRITSBOT_X)
    try:
        fleet.prepare()
        with emu.tracker() as tracker:
            wheels = np.array([[6.0, 8.0], [-7.0, 5.0]])
            for _ in range(20):
                fleet.send(wheels, np.ones(2, dtype=bool), time.monotonic() + 0.02)
                time.sleep(0.01)
            frame, _ = tracker.wait_for_frame(1.0)
            assert frame.wheels is not None
            assert np.all(np.abs(np.asarray(frame.wheels)) > 2.0), frame.wheels  # moving
            fleet._pool.shutdown(wait=True)  # what interpreter exit does to the pool
            assert fleet.stop_all(0.5) == ["", ""]
            later, _ = tracker.wait_for_frame(5.0, min_t=frame.t + 0.3)
            assert later.wheels is not None
            # Stopped before the board's 0.5 s watchdog would have done it.
            assert np.all(np.abs(np.asarray(later.wheels)) < 0.3), later.wheels
    finally:
        fleet.close()
