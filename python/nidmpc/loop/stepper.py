"""The loop driven step by step by a script (an rps-style ``get_poses``/``step`` program).

A :class:`Stepper` is the loop turned inside out: instead of calling a controller every period,
it hands the script the poses (:meth:`Stepper.poses`), takes the script's unicycle inputs
(:meth:`Stepper.step`) and runs them through the same tick as every other front end
(:func:`nidmpc.loop.tick.tick`: wheel speeds, saturation, the plant, the log row). The plant is a
real-time one (:class:`nidmpc.plant.base.Plant`: boards and a tracker, a network) paced by
absolute deadlines, or a simulated one (:class:`nidmpc.plant.base.SteppedPlant`) advanced one
period per step. With a ``folder`` the steps are logged as a loop run (``run.json``,
``ticks.csv``, ``summary.json`` at :meth:`Stepper.close`).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

import nidmpc
from nidmpc._types import BoolArray, FloatArray
from nidmpc.control.base import ControlOutput
from nidmpc.driver.lifetime import Closing
from nidmpc.loop.clock import Deadlines
from nidmpc.loop.log import (
    LOG_NAME,
    META_NAME,
    SUMMARY_NAME,
    TickLog,
    write_json,
)
from nidmpc.loop.settings import LoopSettings
from nidmpc.loop.tick import LinkMonitor, Observation, Sent, TickRecord, first_sample, observe, tick
from nidmpc.plant.base import Plant, SteppedPlant, writes_of

__all__ = ["Stepper"]


def _per_robot(value: ArrayLike, count: int) -> FloatArray:
    """``value`` (a scalar or one per robot) as a new array (count,)."""
    array = np.asarray(value, dtype=np.float64)
    if array.shape == (count,):
        return array.copy()
    if array.ndim == 0:
        return np.full(count, float(array))
    return np.broadcast_to(array, (count,)).copy()


class Stepper(Closing):
    """Step ``count`` robots of ``plant`` on the script's inputs, one period per :meth:`step`.

    ``robot``: the :class:`nidmpc.RobotProfile` (wheel geometry and limit) of every robot;
    ``settings``: period, time scale, saturation, pose age and timeouts (``duration`` is unused:
    the script decides when to stop); ``folder``: where to log (None: no log); ``name``: the
    controller name logged for every robot. :meth:`close` stops every robot of a real-time
    plant and finishes the log; it is safe to call twice.
    """

    def __init__(
        self,
        robot: nidmpc.RobotProfile,
        plant: Plant | SteppedPlant,
        count: int,
        settings: LoopSettings | None = None,
        *,
        folder: Path | str | None = None,
        name: str = "script",
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        """Wait for the first complete poses of a real-time plant; open the log."""
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ValueError(f"count = {count!r}: expected a positive number of robots")
        self.robot = robot
        self.plant = plant
        self.count = count
        self.settings = settings if settings is not None else LoopSettings()
        self.tick_index = 0
        self.records: list[TickRecord] = []
        self.closed = False
        self.stops: list[str] = []
        self.overruns = 0
        """Steps that ended after the next deadline (the deadlines they covered are skipped)."""
        self.missed = 0
        """Deadlines skipped because of overruns."""
        self._stepped = not hasattr(plant, "newest")
        self._clock: Deadlines | None = None
        self._links: LinkMonitor | None = None
        self.folder = Path(folder) if folder is not None else None
        self._log: TickLog | None = None
        if self._stepped:
            self._last_good = self._simulated().true_poses()
        else:
            sample = first_sample(self._real(), count, self.settings.first_pose_timeout)
            self._last_good = np.asarray(sample.poses, dtype=np.float64).copy()
            self._links = LinkMonitor(self._real(), self.settings.max_pose_age, self._warn)
        self._seen = self._observe()
        self._due = False
        """A real-time plant's poses are read when the script asks for them (or steps), not at
        the deadline: the newest then, and read once per step."""
        if self.folder is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
            info: dict[str, Any] = {
                "robots": count,
                "controllers": [name] * count,
                "period": self.settings.period,
                "time_scale": self.settings.time_scale,
                "saturation": self.settings.saturation.value,
                "source": "stepper",
            }
            info.update(meta or {})
            write_json(self.folder / META_NAME, info)
            self._log = TickLog(
                self.folder / LOG_NAME, [name] * count, fsync=self.settings.fsync, meta=info
            )

    def _warn(self, text: str) -> None:
        sys.stderr.write(text + "\n")

    def _real(self) -> Plant:
        assert not self._stepped
        real: Plant = self.plant  # type: ignore[assignment]
        return real

    def _simulated(self) -> SteppedPlant:
        assert self._stepped
        stepped: SteppedPlant = self.plant  # type: ignore[assignment]
        return stepped

    def _observe(self) -> Observation:
        if self._stepped:
            plant = self._simulated()
            true = plant.true_poses()
            poses = plant.measure()
            return Observation(
                poses,
                poses,
                np.zeros(self.count),
                np.ones(self.count, dtype=bool),
                np.full((self.count, 2), np.nan),
                true,
            )
        return observe(self._real().newest(), self._last_good, self.settings)

    @property
    def t(self) -> float:
        """The controller time of the next step (s): ``tick_index * period``."""
        return self.tick_index * self.settings.period

    def poses(self) -> FloatArray:
        """The poses (N, 3) the next step acts on (the newest fresh pose of each robot)."""
        self._require_open()
        return self._view().controlled.copy()

    def fresh(self) -> BoolArray:
        """Which robots' poses are fresh (stale ones are not sent their command)."""
        return self._view().fresh.copy()

    @property
    def observation(self) -> Observation:
        """What the next step acts on: poses as reported, their age, which are fresh."""
        return self._view()

    @property
    def links(self) -> LinkMonitor | None:
        """The link states and counters of a real-time plant (None for a simulated one)."""
        return self._links

    def refresh(self, wait: float = 0.0) -> Observation:
        """Read the real-time plant's newest poses again (a script that spent time since the
        last step acts on them); while some robot's pose is stale, poll for a newer sample for at
        most ``wait`` real seconds. A simulated plant has nothing newer."""
        self._require_open()
        if self._stepped:
            return self._seen
        end = time.monotonic() + wait
        self._seen = self._observe()
        self._due = False
        while not bool(np.all(self._seen.fresh)) and time.monotonic() < end:
            time.sleep(0.002)
            self._seen = self._observe()
        return self._seen

    def step(self, v: ArrayLike, w: ArrayLike, l: ArrayLike = math.nan) -> TickRecord:
        """Send ``(v, w)`` (m/s, rad/s; shape (N,) each) through the tick, log it, then wait for
        the next deadline (real-time plant) or advance the plant one period (simulated)."""
        self._require_open()
        count = self.count
        out = ControlOutput(
            _per_robot(v, count),
            _per_robot(w, count),
            _per_robot(l, count),
            np.full(count, np.nan),
            np.full((count, 2), np.nan),
            np.full((count, 2), np.nan),
            np.zeros(count),
        )

        def decide(poses: FloatArray, t: float, active: BoolArray) -> ControlOutput:
            return out

        if self._stepped:
            plant = self._simulated()

            def send(wheels: FloatArray, mask: BoolArray) -> Sent:
                return Sent(["ok"] * self.count, plant.step(wheels))

        else:
            if self._clock is None:
                self._clock = Deadlines(self.settings.real_period)
                self._clock.start()
            budget = self.settings.send_budget * self._clock.period
            sink = self._real()

            def send(wheels: FloatArray, mask: BoolArray) -> Sent:
                states = sink.send(wheels, mask, time.monotonic() + budget)
                return Sent(states, writes=writes_of(sink))

        t = self.t
        began = time.monotonic()
        seen = self._view()
        record = tick(t, seen, decide, self.robot, self.settings.saturation, send)
        if self._links is not None:
            self._links.report(t, record.states, seen.age)
        if self._clock is not None:
            following = self._clock.next_index(self.tick_index, time.monotonic())
            overrun = following > self.tick_index + 1
            if overrun:
                self.overruns += 1
                self.missed += following - self.tick_index - 1
        else:
            following, overrun = self.tick_index + 1, False
        if self._log is not None:
            self._log.write_tick(
                self.tick_index,
                t,
                began - (self._clock.deadline(0) if self._clock is not None else began),
                record.values,
                record.states,
                record.solve_time,
                0.0,
                math.nan,
                overrun,
                record.stages,
            )
        if self._clock is not None:
            self._clock.wait(following)
        self.tick_index = following
        if self._stepped:
            self._seen = self._observe()
        else:
            self._due = True
        return record

    def _view(self) -> Observation:
        """The observation the next step acts on (read from a real-time plant when due)."""
        if self._due:
            self._seen = self._observe()
            self._due = False
        return self._seen

    def _require_open(self) -> None:
        if self.closed:
            raise RuntimeError("the stepper is closed: its robots were stopped")

    def close(self) -> None:
        """Stop every robot of a real-time plant, finish the log (once)."""
        if self.closed:
            return
        self.closed = True
        try:
            if not self._stepped:
                self.stops = self._real().stop_all(self.settings.stop_timeout)
        finally:
            if self._log is not None and self.folder is not None:
                self._log.close()
                summary = self._log.accumulator.summary(extra={"stops": self.stops})
                write_json(self.folder / SUMMARY_NAME, summary)
