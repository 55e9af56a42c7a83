"""The loop: the one tick (:mod:`nidmpc.loop.tick`) every period, in real time or as fast as it
computes.

:class:`ControlLoop` runs a controller against a real-time plant: each tick it reads the newest
pose of each robot (:class:`nidmpc.plant.base.PoseSource`), skips the robots whose pose is stale,
advances the controller for all robots in one call, maps ``(v, w)`` to wheel speeds, saturates
(direction-preserving by default), sends every robot its command in one pass
(:class:`nidmpc.plant.base.CommandSink`; a board that stops answering delays no other) and logs
the tick. The period is ``settings.period / settings.time_scale`` real seconds, kept with absolute
deadlines (:class:`nidmpc.loop.clock.Deadlines`). The loop stops every robot when it ends:
normally, on an exception, or on SIGINT/SIGTERM (handlers are installed while it runs in the main
thread).

:func:`run_simulated` runs the same tick on a simulated plant (:class:`nidmpc.plant.sim.SimPlant`)
one period of simulated time after the other, as fast as it computes; it writes the same files.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
import types
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

import nidmpc
from nidmpc import _signals as signals
from nidmpc._deprecated import moved
from nidmpc._types import BoolArray, FloatArray
from nidmpc.control.base import Controller
from nidmpc.loop.clock import Deadlines
from nidmpc.loop.collector import PacedCollector
from nidmpc.loop.log import (
    LOG_NAME,
    META_NAME,
    SUMMARY_NAME,
    TickLog,
    run_meta,
    write_json,
)
from nidmpc.loop.progress import Progress
from nidmpc.loop.settings import LoopResult, LoopSettings
from nidmpc.loop.tick import LinkMonitor, Observation, Sent, first_sample, observe, tick
from nidmpc.plant import base as plant_base
from nidmpc.plant.base import writes_of
from nidmpc.plant.sim import PlantProfile, Saturation, SimPlant, SimSettings

__all__ = ["ControlLoop", "run_simulated"]


def _progress(settings: LoopSettings) -> Progress | None:
    if settings.progress is None:
        return None
    return Progress(settings.progress, settings.ticks, settings.progress_interval)


def _worst_error(values: Mapping[str, FloatArray]) -> float:
    errors = values["nid_error"]
    if not np.any(np.isfinite(errors)):
        errors = values["body_error"]
    return float(np.nanmax(errors)) if np.any(np.isfinite(errors)) else math.nan


class ControlLoop:
    """Runs ``controller`` on N robots: poses from ``poses``, commands to ``sink``.

    ``robot`` is the :class:`nidmpc.RobotProfile` (wheel geometry and limit) of every robot;
    ``folder`` receives ``run.json``, ``ticks.csv`` and ``summary.json``; ``meta`` adds entries to
    ``run.json``. Call :meth:`run` once.
    """

    def __init__(
        self,
        controller: Controller,
        robot: nidmpc.RobotProfile,
        poses: plant_base.PoseSource,
        sink: plant_base.CommandSink,
        settings: LoopSettings,
        folder: Path | str,
        *,
        meta: Mapping[str, Any] | None = None,
        warn: Callable[[str], None] | None = None,
    ) -> None:
        """Set the loop up; nothing runs until :meth:`run`."""
        self.controller = controller
        self.robot = robot
        self.poses = poses
        self.sink = sink
        self.settings = settings
        self.folder = Path(folder)
        self.meta = run_meta(controller, robot, settings, meta)
        self._warn = warn if warn is not None else self._default_warn
        self._stop = threading.Event()
        self._reason = "stopped"
        self._sigint_count = 0
        self._links: LinkMonitor | None = None
        self._collector = PacedCollector(settings.real_period)

    def _default_warn(self, text: str) -> None:
        stream = self.settings.progress if self.settings.progress is not None else sys.stderr
        stream.write(("\n" if getattr(stream, "isatty", lambda: False)() else "") + text + "\n")
        stream.flush()

    def request_stop(self, reason: str = "stopped") -> None:
        """Ask the loop to end after the current tick (thread-safe; the loop's signal handler
        calls it through :func:`nidmpc._signals.in_thread`)."""
        self._reason = reason
        self._stop.set()

    def _on_signal(self, signum: int, frame: types.FrameType | None) -> None:
        name = signal.Signals(signum).name
        if signum == signal.SIGINT:
            self._sigint_count += 1
            if self._sigint_count > 1:
                raise KeyboardInterrupt
        # Not here: the main thread may hold the stop Event's lock (inside its wait).
        signals.in_thread(lambda: self.request_stop(name))

    def _install_signals(self) -> dict[int, Any]:
        if threading.current_thread() is not threading.main_thread():
            return {}
        previous: dict[int, Any] = {}
        for signum in (signal.SIGINT, signal.SIGTERM):
            previous[signum] = signal.signal(signum, self._on_signal)
        return previous

    def _first_sample(self) -> plant_base.PoseSample:
        return first_sample(
            self.poses, self.controller.count, self.settings.first_pose_timeout, self._stop
        )

    def run(self) -> LoopResult:
        """Run until the duration has passed, a signal, :meth:`request_stop` or an exception;
        stop every robot; write the summary. An exception is re-raised after that."""
        self.folder.mkdir(parents=True, exist_ok=True)
        write_json(self.folder / META_NAME, self.meta)
        log = TickLog(
            self.folder / LOG_NAME,
            self.controller.robot_names(),
            fsync=self.settings.fsync,
            meta=self.meta,
        )
        previous = self._install_signals()
        end = "completed"
        stops: list[str] = []
        progress = _progress(self.settings)
        try:
            try:
                self._loop(log, progress)
                if self._stop.is_set():
                    end = self._reason
            except KeyboardInterrupt:
                end = "SIGINT"
            except BaseException as error:
                end = f"error: {type(error).__name__}: {error}"
                raise
            finally:
                stops = self.sink.stop_all(self.settings.stop_timeout)
                if progress is not None:
                    progress.finish()
                for index, problem in enumerate(stops):
                    if problem:
                        self._warn(
                            f"robot {index}: stop not confirmed ({problem}); its board's "
                            "watchdog stops it 0.5 s after the last command"
                        )
        finally:
            signals.restore(previous)
            log.close()
            summary = log.accumulator.summary(
                extra={
                    "end": end,
                    "stops": stops,
                    "link_error_text": self._link_texts(),
                    "controller_errors": [
                        self.controller.failure(i) for i in range(self.controller.count)
                    ],
                    "idle_longest": self._idle_longest(),
                    "gc_collections": list(self._collector.collections),
                    "gc_forced": self._collector.forced,
                    "gc_longest_ms": 1e3 * self._collector.longest,
                },
            )
            write_json(self.folder / SUMMARY_NAME, summary)
        return LoopResult(end, summary, self.folder, stops)

    def _idle_longest(self) -> list[float]:
        links = self._links
        longest = {} if links is None else links.idle_longest
        return [longest.get(i, 0.0) for i in range(self.controller.count)]

    def _link_texts(self) -> list[str]:
        return [self.sink.last_error(i) for i in range(self.controller.count)]

    def _loop(self, log: TickLog, progress: Progress | None) -> None:
        settings = self.settings
        controller = self.controller
        with self._collector:  # automatic garbage collection off until the run ends
            first = self._first_sample()
            last_good = first.poses.copy()
            controller.start(first.poses, 0.0)
            clock = Deadlines(settings.real_period)
            start = clock.start()
            budget = settings.send_budget * settings.real_period
            links = self._links = LinkMonitor(self.sink, settings.max_pose_age, self._warn)
            total = settings.ticks
            self._last_k = 0
            try:
                self._ticks(log, progress, clock, start, budget, links, last_good, total)
            finally:
                links.finish(min(self._last_k, total - 1) * settings.period)

    def _ticks(
        self,
        log: TickLog,
        progress: Progress | None,
        clock: Deadlines,
        start: float,
        budget: float,
        links: LinkMonitor,
        last_good: FloatArray,
        total: int,
    ) -> None:
        settings = self.settings
        controller = self.controller
        overruns = 0
        worst_lateness = 0.0
        k = 0
        while k < total:
            self._last_k = k
            woke = clock.wait(k, self._stop)
            if woke is None:
                return
            deadline = clock.deadline(k)
            lateness = woke - deadline
            t = k * settings.period
            sample = self.poses.newest()
            seen = observe(sample, last_good, settings)
            now = time.monotonic()

            def send(
                wheels: FloatArray, mask: BoolArray, until: float = max(now, deadline) + budget
            ) -> Sent:
                return Sent(self.sink.send(wheels, mask, until), writes=writes_of(self.sink))

            record = tick(t, seen, controller.compute, self.robot, settings.saturation, send)
            latency = time.monotonic() - sample.received if sample is not None else math.nan
            links.report(t, record.states, seen.age)
            worst_lateness = max(worst_lateness, lateness)
            if progress is not None:
                progress.update(
                    k + 1,
                    f"t={t:6.2f} s  late max {1e3 * worst_lateness:6.2f} ms"
                    f"  solve {1e3 * record.solve_time:6.2f} ms  overruns {overruns}"
                    f"  stale {links.stale_total}  link {links.link_total}"
                    f"  worst err {_worst_error(record.values):.4f} m",
                    force=k + 1 >= total,
                )
            # The tick's work is done but for the write: if it ran past the next deadline, this
            # tick is an overrun and the deadlines it covered are skipped. A slow write makes the
            # next tick late (its lateness), never a deadline skipped without an overrun.
            following = clock.next_index(k, time.monotonic())
            overrun = following > k + 1
            overruns += int(overrun)
            log.write_tick(
                k,
                t,
                woke - start,
                record.values,
                record.states,
                record.solve_time,
                lateness,
                latency,
                overrun,
                record.stages,
            )
            # Python's garbage collection in the slack before the next deadline (collector.py).
            self._collector.idle(clock.deadline(following) - time.monotonic())
            k = following


def run_simulated(
    controller: Controller,
    robot: nidmpc.RobotProfile,
    plant: plant_base.SteppedPlant,
    settings: LoopSettings,
    folder: Path | str,
    *,
    meta: Mapping[str, Any] | None = None,
) -> LoopResult:
    """The loop on a simulated ``plant``, one tick per ``settings.period`` of simulated time, as
    fast as it computes: the same tick, saturation and log as :class:`ControlLoop`, plus the
    plant's true poses. Writes ``run.json``, ``ticks.csv`` and ``summary.json`` into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if plant.count != controller.count:
        raise ValueError(f"plant has {plant.count} robots: expected {controller.count}")
    info = dict(meta or {})
    info.setdefault("source", "simulation")
    count = controller.count
    fresh = np.ones(count, dtype=bool)
    no_age = np.zeros(count)
    no_wheels = np.full((count, 2), np.nan)
    progress = _progress(settings)

    def send(wheels: FloatArray, mask: BoolArray) -> Sent:
        return Sent(["ok"] * count, plant.step(wheels))

    meta_json = run_meta(controller, robot, settings, info)
    write_json(folder / META_NAME, meta_json)
    with TickLog(folder / LOG_NAME, controller.robot_names(), meta=meta_json) as log:
        controller.start(plant.true_poses(), 0.0)
        total = settings.ticks
        for k in range(total):
            t = k * settings.period
            true = plant.true_poses()
            poses = plant.measure()
            seen = Observation(poses, poses, no_age, fresh, no_wheels, true)
            record = tick(t, seen, controller.compute, robot, settings.saturation, send)
            log.write_tick(
                k,
                t,
                0.0,
                record.values,
                record.states,
                record.solve_time,
                0,
                0,
                False,
                record.stages,
            )
            if progress is not None:
                progress.update(k + 1, f"t={t:6.2f} s", force=k + 1 >= total)
    if progress is not None:
        progress.finish()
    summary = log.accumulator.summary(extra={"end": "completed"})
    write_json(folder / SUMMARY_NAME, summary)
    return LoopResult("completed", summary, folder, [""] * count)


def simulate(
    controller: Controller,
    robot: nidmpc.RobotProfile,
    start_poses: ArrayLike,
    settings: LoopSettings,
    folder: Path | str,
    *,
    plant_saturation: str = "clipped",
    delay: float = 0.0,
    meta: Mapping[str, Any] | None = None,
) -> LoopResult:
    """Deprecated: :func:`run_simulated` on a :class:`nidmpc.plant.sim.SimPlant`."""
    warnings.warn(
        "nidmpc.loop.simulate is deprecated: use nidmpc.loop.run_simulated with a "
        "nidmpc.plant.sim.SimPlant",
        DeprecationWarning,
        stacklevel=2,
    )
    plant = SimPlant(
        PlantProfile.of(robot, settings.period),
        np.asarray(start_poses, dtype=np.float64).reshape(controller.count, 3),
        SimSettings(saturation=Saturation(plant_saturation), delay=delay),
    )
    return run_simulated(controller, robot, plant, settings, folder, meta=meta)


_MOVED = {
    "BoardFleet": "nidmpc.plant.boards",
    "CommandSink": "nidmpc.plant.base",
    "PoseSample": "nidmpc.plant.base",
    "PoseSource": "nidmpc.plant.base",
    "TrackerPoses": "nidmpc.plant.boards",
    "wheel_commands": "nidmpc.loop.tick",
}


__getattr__ = moved(
    __name__,
    _MOVED,
    {"ProgressLine": "use nidmpc.loop.progress.Progress (update(done, text))"},
    values={"SATURATIONS": ("nidmpc.loop.settings.Saturation", ("scaled", "clipped", "none"))},
)
