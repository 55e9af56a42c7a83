"""Where poses come from and where wheel commands go: the protocols every plant implements.

A real-time plant is a :class:`PoseSource` (the tracker's newest poses) and a :class:`CommandSink`
(the boards, or a network): :class:`Plant` is both. The loop (:mod:`nidmpc.loop`) reads the one,
writes the other, and never needs to know which robots are behind them. A simulated plant that is
stepped by the loop instead of running on its own clock is a :class:`SteppedPlant`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from nidmpc._types import BoolArray, FloatArray

__all__ = [
    "CommandSink",
    "Plant",
    "PlantPair",
    "PoseSample",
    "PoseSource",
    "SteppedPlant",
    "writes_of",
]


@dataclass(frozen=True)
class PoseSample:
    """The newest poses: ``poses`` (N, 3) (m, m, rad; NaN rows for robots the tracker did not
    see), ``received`` the host's ``time.monotonic()`` at arrival, ``age_offset`` how old the poses
    already were then (s, emulated: the tracker's own latency), ``wheels`` (N, 2) true wheel speeds
    if the feed carries them (the emulator's does), ``seq`` the frame counter."""

    poses: FloatArray
    received: float
    age_offset: float = 0.0
    wheels: FloatArray | None = None
    seq: int = 0


class PoseSource(Protocol):
    """Where poses come from: :meth:`newest` returns the latest sample, or None before the first."""

    def newest(self) -> PoseSample | None:
        """The latest sample (raises if the feed has failed)."""
        ...


class CommandSink(Protocol):
    """Where wheel commands go, for all robots at once."""

    def send(self, wheels: FloatArray, mask: BoolArray, deadline: float) -> list[str]:
        """Send ``wheels[i]`` (rad/s, ``[left, right]``) to every robot ``i`` with ``mask[i]``;
        wait at most until ``deadline`` (monotonic) for the acknowledgements; return each robot's
        link state (``ok``, ``stale`` where not masked, ``busy``, ``pending`` or an error name)."""
        ...

    def stop_all(self, timeout: float) -> list[str]:
        """Stop every robot within ``timeout`` real seconds; ``""`` or an error text per robot."""
        ...

    def last_error(self, index: int) -> str:
        """The last error of robot ``index``'s link, as text (``""`` if none)."""
        ...


def writes_of(sink: CommandSink) -> tuple[float, float]:
    """When ``sink``'s last :meth:`~CommandSink.send` wrote its first and its last command
    (``time.monotonic()``): a sink that knows says so in a ``writes`` attribute; NaN otherwise."""
    writes = getattr(sink, "writes", None)
    if writes is None:
        return (math.nan, math.nan)
    first, last = writes
    return (float(first), float(last))


class Plant(PoseSource, CommandSink, Protocol):
    """A real-time plant: poses from :meth:`newest`, commands to :meth:`send`."""


class PlantPair:
    """A :class:`Plant` from a pose ``source`` and a command ``sink`` (a tracker feed and the
    boards, say)."""

    def __init__(self, source: PoseSource, sink: CommandSink) -> None:
        """Join ``source`` and ``sink``."""
        self.source = source
        self.sink = sink

    def newest(self) -> PoseSample | None:
        """See :meth:`PoseSource.newest`."""
        return self.source.newest()

    def send(self, wheels: FloatArray, mask: BoolArray, deadline: float) -> list[str]:
        """See :meth:`CommandSink.send`."""
        return self.sink.send(wheels, mask, deadline)

    @property
    def writes(self) -> tuple[float, float]:
        """The sink's :func:`writes_of`."""
        return writes_of(self.sink)

    def stop_all(self, timeout: float) -> list[str]:
        """See :meth:`CommandSink.stop_all`."""
        return self.sink.stop_all(timeout)

    def last_error(self, index: int) -> str:
        """See :meth:`CommandSink.last_error`."""
        return self.sink.last_error(index)


class SteppedPlant(Protocol):
    """A plant the loop advances itself, one control period per :meth:`step` (simulated time)."""

    @property
    def count(self) -> int:
        """Number of robots."""
        ...

    def true_poses(self) -> FloatArray:
        """The true poses (N, 3) ``[x, y, theta]`` (m, m, rad)."""
        ...

    def measure(self) -> FloatArray:
        """The poses (N, 3) as a tracker reports them (noise included)."""
        ...

    def step(self, wheels: FloatArray) -> FloatArray:
        """Apply wheel speeds (N, 2) ``[left, right]`` (rad/s) for one period; return the wheel
        speeds acting at its end (N, 2), after the plant's own saturation and delay."""
        ...
