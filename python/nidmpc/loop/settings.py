"""How the loop runs (:class:`LoopSettings`), how a run ended (:class:`LoopResult`), and the one
:class:`Saturation` of wheel speeds (the loop's before it sends, and a simulated plant's own)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from nidmpc.plant.sim import Saturation

__all__ = ["LoopResult", "LoopSettings", "Saturation"]


@dataclass(frozen=True)
class LoopSettings:
    """How the loop runs; times in controller (emulated) seconds unless said otherwise."""

    period: float = 0.033
    """Control period (s); 0.033 is the Robotarium's."""
    time_scale: float = 1.0
    """How many times faster than real time the plant runs (the emulator's ``--time-scale``);
    the real period is ``period / time_scale``."""
    duration: float = 63.0
    """Run time (s)."""
    saturation: Saturation = Saturation.SCALED
    """The loop's wheel saturation before it sends (direction-preserving by default); a string
    (``"scaled"``, ``"clipped"``, ``"none"``) is accepted."""
    max_pose_age: float = 0.1
    """A pose older than this (s) is stale: the robot is not acted on."""
    send_budget: float = 0.6
    """Fraction of a real period the loop waits for the boards' acknowledgements."""
    stop_timeout: float = 1.5
    """Real seconds for the final stop: the acknowledged zero and, on boards with the
    extensions, the wheel speeds read back at rest (up to ``driver.board.STOP_SETTLE``)."""
    first_pose_timeout: float = 5.0
    """Real seconds to wait for the tracker's first complete frame."""
    fsync: bool = False
    """Force every tick to disk."""
    progress: TextIO | None = field(default=None, compare=False)
    """Stream for the live progress display (None: none)."""
    progress_interval: float = 0.5
    """Real seconds between progress updates on a terminal."""

    def __post_init__(self) -> None:
        for name in ("period", "time_scale", "duration", "max_pose_age", "stop_timeout"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r}: expected a positive number")
        if not 0.0 < self.send_budget <= 1.0:
            raise ValueError(f"send_budget = {self.send_budget!r}: expected a value in (0, 1]")
        try:
            object.__setattr__(self, "saturation", Saturation(self.saturation))
        except ValueError:
            raise ValueError(
                f"saturation = {self.saturation!r}: expected one of {[s.value for s in Saturation]}"
            ) from None

    @property
    def real_period(self) -> float:
        """The period in real seconds: ``period / time_scale``."""
        return self.period / self.time_scale

    @property
    def ticks(self) -> int:
        """Ticks of a full run: ``ceil(duration / period)``."""
        return math.ceil(self.duration / self.period - 1e-9)


@dataclass
class LoopResult:
    """How a run ended."""

    end: str
    """``completed``, ``SIGINT``, ``SIGTERM``, ``stopped`` or ``error: ...``."""
    summary: dict[str, Any]
    """See :func:`nidmpc.loop.log.summarize`."""
    folder: Path
    """The run folder."""
    stops: list[str]
    """Per robot, the result of the final stop (``""`` = stopped)."""
