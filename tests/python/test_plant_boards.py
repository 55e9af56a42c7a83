"""Serial boards as a command sink (nidmpc.plant.boards.BoardFleet), on the emulator's ptys."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pytest

from conftest import EmulatorFactory
from nidmpc.driver import GRITSBOT_X, Tracker
from nidmpc.plant.boards import BoardFleet


def assert_moving_then_stopped(tracker: Tracker, stop: Callable[[], list[str]]) -> None:
    """Every robot's wheels turn (the emulator's ground truth), ``stop()`` confirms every stop,
    and 0.3 s later every wheel is at rest: before a board's 0.5 s watchdog would stop it."""
    frame, _ = tracker.wait_for_frame(1.0)
    assert frame.wheels is not None
    assert np.all(np.abs(np.asarray(frame.wheels)) > 2.0), frame.wheels
    assert stop() == [""] * len(frame.wheels)
    later, _ = tracker.wait_for_frame(5.0, min_t=frame.t + 0.3)
    assert later.wheels is not None
    assert np.all(np.abs(np.asarray(later.wheels)) < 0.3), later.wheels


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
            fleet._pool.shutdown(wait=True)  # what interpreter exit does to the pool
            assert_moving_then_stopped(tracker, lambda: fleet.stop_all(0.5))
    finally:
        fleet.close()


@pytest.mark.timeout(20)
def test_commands_are_written_before_any_reply_and_a_stop_waits_for_owed_replies(
    emulator: EmulatorFactory,
) -> None:
    # Every board answers 50 ms late: a tick writes all its commands at once and returns with
    # their replies pending; a stop right after must still reach and stop every robot.
    count = 4
    emu = emulator(count, 1.0, ["--profile", GRITSBOT_X.name, "--reply-delay", "0.05"])
    fleet = BoardFleet.from_emulator(emu, profile=GRITSBOT_X)
    try:
        fleet.prepare()
        with emu.tracker() as tracker:
            wheels = np.tile([6.0, 8.0], (count, 1))
            mask = np.ones(count, dtype=bool)
            for _ in range(6):
                began = time.monotonic()
                states = fleet.send(wheels, mask, began + 0.12)
                first, last = fleet.writes
                assert states == ["ok"] * count
                assert began <= first <= last < began + 0.02  # before the first reply came
            states = fleet.send(wheels, mask, time.monotonic() + 0.005)
            assert states == ["pending"] * count
            assert fleet.send(wheels, mask, time.monotonic() + 0.005) == ["busy"] * count
            assert_moving_then_stopped(tracker, lambda: fleet.stop_all(1.5))
    finally:
        fleet.close()


@pytest.mark.timeout(20)
def test_a_reply_due_within_the_tick_fails_within_the_tick(emulator: EmulatorFactory) -> None:
    # The boards answer 50 ms late and their timeout is 20 ms: every command fails as a
    # LinkTimeout in the tick that sent it (not as a late "pending"), and a stop still works.
    count = 3
    emu = emulator(count, 1.0, ["--profile", GRITSBOT_X.name, "--reply-delay", "0.05"])
    fleet = BoardFleet.from_emulator(emu, profile=GRITSBOT_X)
    try:
        fleet.prepare()
        for board in fleet.boards:
            board.timeout = 0.02
        began = time.monotonic()
        states = fleet.send(np.tile([3.0, 3.0], (count, 1)), np.ones(count, bool), began + 0.1)
        assert states == ["LinkTimeout"] * count
        assert time.monotonic() - began < 0.06  # at the replies' own deadline, not the tick's
        assert all("no complete reply within 0.02 s" in fleet.last_error(i) for i in range(count))
        for board in fleet.boards:
            board.timeout = 0.2
        assert fleet.stop_all(1.5) == [""] * count
    finally:
        fleet.close()
