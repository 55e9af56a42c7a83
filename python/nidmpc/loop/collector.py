"""Python's garbage collector run between ticks instead of inside them.

CPython collects when allocations cross a threshold, in whichever thread allocates: inside a
tick's solve, inside the plant's ``send`` (N payloads and publishes) or in a network thread while
the loop waits for the GIL. A full collection of a loop process with NumPy, the bindings and
paho loaded takes about 25 ms of CPU on a 2-core machine, the middle generation up to 14 ms:
most of a 33 ms period, at an instant no one chose. :class:`PacedCollector` moves every
collection into the slack after a tick's log write:

- on entry it freezes every object there is (``gc.freeze``: the set-up's objects, which the run
  does not free, are never scanned again; whatever garbage is among them waits for the end of
  the run) and turns automatic collection off. It does not collect first: a full collection of
  a loop process takes about 25 ms (above), which would delay the loop's start behind a
  plant that is already running;
- after each tick (:meth:`idle`) it collects the young generation if at least ``min_slack`` of
  the period is left before the next deadline, the middle generation every ``middle_every``-th
  time and all of them every ``old_every``-th time (objects allocated since the freeze only);
- when ``max_skips`` ticks in a row had no slack it collects anyway, on the same schedule (a
  forced collection counts towards the middle and full ones), so that an overloaded loop still
  frees its cyclic garbage, old or young, and memory stays bounded;
- on exit it restores automatic collection as it was and unfreezes what it froze. If objects
  were frozen already when it started (a pre-fork server's ``gc.freeze()``), it neither freezes
  nor unfreezes: the caller's freeze is left as it was.
"""

from __future__ import annotations

import gc
import time
import types

__all__ = ["PacedCollector"]


class PacedCollector:
    """Collections between ticks (see the module). Use as a context manager around the ticks
    and call :meth:`idle` after each tick. ``collections`` counts them per generation,
    ``forced`` those run without slack, ``longest`` is the longest one (s)."""

    def __init__(
        self,
        period: float,
        *,
        min_slack: float = 0.4,
        middle_every: int = 10,
        old_every: int = 300,
        max_skips: int = 30,
    ) -> None:
        if not period > 0.0:
            raise ValueError(f"period = {period!r}: expected > 0")
        if not 0.0 <= min_slack < 1.0:
            raise ValueError(f"min_slack = {min_slack!r}: expected in [0, 1)")
        for name, value in (
            ("middle_every", middle_every),
            ("old_every", old_every),
            ("max_skips", max_skips),
        ):
            if value < 1:
                raise ValueError(f"{name} = {value!r}: expected >= 1")
        self.period = period
        self.min_slack = min_slack
        self.middle_every = middle_every
        self.old_every = old_every
        self.max_skips = max_skips
        self.collections = [0, 0, 0]
        self.forced = 0
        self.longest = 0.0
        self._calls = 0
        self._skips = 0
        self._was_enabled = True
        self._froze = False

    def __enter__(self) -> PacedCollector:
        self._was_enabled = gc.isenabled()
        self._froze = gc.get_freeze_count() == 0
        if self._froze:
            gc.freeze()
        gc.disable()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: types.TracebackType | None,
    ) -> None:
        if self._froze:
            gc.unfreeze()
        if self._was_enabled:
            gc.enable()

    def idle(self, slack: float) -> int | None:
        """After a tick, with ``slack`` seconds left before the next deadline: collect if there
        is room (or ``max_skips`` ticks had none), the generation by the schedule. Returns the
        generation collected, or ``None``."""
        if slack < self.min_slack * self.period:
            self._skips += 1
            if self._skips < self.max_skips:
                return None
            self.forced += 1
        self._skips = 0
        self._calls += 1
        if self._calls % self.old_every == 0:
            generation = 2
        elif self._calls % self.middle_every == 0:
            generation = 1
        else:
            generation = 0
        began = time.perf_counter()
        gc.collect(generation)
        self.longest = max(self.longest, time.perf_counter() - began)
        self.collections[generation] += 1
        return generation
