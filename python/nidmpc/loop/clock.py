"""The loop's clock: absolute deadlines on ``time.monotonic`` and summary statistics of timings.

Tick ``k`` is due at ``start + k * period`` (real seconds). Deadlines never drift: a late tick does
not push the next one back. A tick whose work ends after the next deadline is an overrun; the
deadlines it covered are skipped (counted as missed), never run in a burst to catch up, so the
controller's time ``k * period`` stays tied to the wall clock.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterable

import numpy as np

__all__ = ["Deadlines", "describe"]


class Deadlines:
    """Absolute deadlines ``start + k * period`` (real seconds) on a monotonic clock.

    ``period`` is the real period (s, > 0); ``clock`` returns seconds (``time.monotonic`` unless a
    test gives another). :meth:`wait` sleeps until a deadline unless ``stop`` is set first.
    """

    def __init__(self, period: float, *, clock: Callable[[], float] = time.monotonic) -> None:
        """Make the schedule; nothing is due before :meth:`start`."""
        if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
            raise ValueError(f"period = {period!r}: expected a positive number of seconds")
        self.period = float(period)
        self._clock = clock
        self._start: float | None = None

    def start(self, at: float | None = None) -> float:
        """Set deadline 0 to ``at`` (default now) and return it."""
        self._start = self._clock() if at is None else float(at)
        return self._start

    @property
    def started(self) -> float:
        """Deadline 0 (monotonic seconds); raises if :meth:`start` was not called."""
        if self._start is None:
            raise RuntimeError("Deadlines.start() was not called")
        return self._start

    def deadline(self, index: int) -> float:
        """When tick ``index`` is due (monotonic seconds)."""
        return self.started + index * self.period

    def wait(self, index: int, stop: threading.Event | None = None) -> float | None:
        """Sleep until tick ``index`` is due; return the time of waking, or None if ``stop`` is set.

        Returns at once (late) if the deadline has passed. The sleep is an ``Event.wait``, so a
        signal handler that sets ``stop`` ends it early.
        """
        due = self.deadline(index)
        while True:
            if stop is not None and stop.is_set():
                return None
            remaining = due - self._clock()
            if remaining <= 0:
                return self._clock()
            if stop is not None:
                stop.wait(remaining)
            else:
                time.sleep(remaining)

    def next_index(self, index: int, now: float) -> int:
        """The first tick after ``index`` whose deadline is not yet past at ``now``."""
        elapsed = (now - self.started) / self.period
        return max(index + 1, math.ceil(elapsed - 1e-9))


def describe(values: Iterable[float], scale: float = 1.0) -> dict[str, float]:
    """``count``, ``mean``, ``p50``, ``p99``, ``max`` of the finite ``values`` times ``scale``.

    NaN for every statistic but ``count`` when there is no finite value.
    """
    array = np.asarray(list(values), dtype=np.float64)
    array = array[np.isfinite(array)] * scale
    if array.size == 0:
        nan = math.nan
        return {"count": 0.0, "mean": nan, "p50": nan, "p99": nan, "max": nan}
    return {
        "count": float(array.size),
        "mean": float(np.mean(array)),
        "p50": float(np.percentile(array, 50)),
        "p99": float(np.percentile(array, 99)),
        "max": float(np.max(array)),
    }
