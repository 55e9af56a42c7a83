"""The loop's clock (nidmpc.loop.clock)."""

from __future__ import annotations

import threading
import time

import pytest

from nidmpc.loop import (
    Deadlines,
)


@pytest.mark.timeout(10)
def test_deadlines_are_absolute_and_skip_missed_ticks() -> None:
    now = [100.0]
    clock = Deadlines(0.01, clock=lambda: now[0])
    clock.start()
    assert clock.deadline(5) == pytest.approx(100.05)
    now[0] = 100.0105  # tick 0's work ended just after tick 1's deadline
    assert clock.next_index(0, now[0]) == 2
    now[0] = 100.0001
    assert clock.next_index(0, now[0]) == 1
    stop = threading.Event()
    stop.set()
    waiting = Deadlines(10.0)
    waiting.start()
    began = time.monotonic()
    assert waiting.wait(1, stop) is None  # a set stop ends the wait at once
    assert time.monotonic() - began < 1.0
