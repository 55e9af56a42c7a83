"""The control loop: one tick every period, for N robots on serial boards, poses from a tracker.

Each tick (DESIGN.md, "The control loop"): read the newest tracker pose of each robot, skip the
robots whose pose is stale, advance the controller for all robots in one call, map ``(v, w)`` to
wheel speeds, saturate (direction-preserving by default), send every board its command in one
pass (each board's request runs on its own worker, so a board that stops answering delays no
other), and log the tick. The period is ``settings.period / settings.time_scale`` real seconds,
kept with absolute deadlines (:class:`nidmpc.loop.clock.Deadlines`). The loop stops every robot
when it ends: normally, on an exception, or on SIGINT/SIGTERM (handlers are installed while it
runs in the main thread).

:func:`simulate` runs the same controller and the same saturation and log in-process, on
:class:`nidmpc.sim.DifferentialDriveSim` plants, for comparisons with a run through the stack.
"""

from __future__ import annotations

import concurrent.futures
import functools
import json
import logging
import math
import signal
import sys
import threading
import time
import types
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Protocol, TextIO

import numpy as np
from numpy.typing import ArrayLike, NDArray

import nidmpc
from nidmpc.driver import Board, DriverError, Emulator, Tracker
from nidmpc.loop.clock import Deadlines
from nidmpc.loop.controllers import (
    BoolArray,
    Controller,
    ControllerGroups,
    ControlOutput,
    FloatArray,
    ReferenceTracker,
    nid_points,
)
from nidmpc.loop.log import (
    LOG_NAME,
    META_NAME,
    SUMMARY_NAME,
    TickLog,
    read_log,
    summarize,
)

__all__ = [
    "SATURATIONS",
    "BoardFleet",
    "CommandSink",
    "ControlLoop",
    "LoopResult",
    "LoopSettings",
    "PoseSample",
    "PoseSource",
    "ProgressLine",
    "TrackerPoses",
    "simulate",
    "wheel_commands",
]

logger = logging.getLogger(__name__)

SATURATIONS = ("scaled", "clipped", "none")
"""Host-side saturation of wheel speeds: ``scaled`` (direction-preserving, the default),
``clipped`` (per wheel, what the board does itself) or ``none``."""


# -- poses ---------------------------------------------------------------------------------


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


class TrackerPoses:
    """Poses of N robots from a :class:`nidmpc.driver.Tracker` feed.

    ``indices[i]`` is robot ``i``'s index in the feed's pose list (default ``0 .. N-1``).
    """

    def __init__(self, tracker: Tracker, count: int, indices: Sequence[int] | None = None) -> None:
        """Read robots ``indices`` (default the first ``count``) from ``tracker``."""
        self.tracker = tracker
        self.indices = np.asarray(list(range(count)) if indices is None else list(indices), int)
        if self.indices.shape != (count,):
            raise ValueError(f"indices {indices!r}: expected {count} entries")
        self._cache: tuple[int, float, PoseSample] | None = None

    def newest(self) -> PoseSample | None:
        """The newest frame's poses of the chosen robots (NaN rows for robots it lacks)."""
        got = self.tracker.newest()
        if got is None:
            return None
        frame, received = got
        if self._cache is not None and self._cache[0] == frame.seq and self._cache[1] == received:
            return self._cache[2]
        table = np.asarray(frame.poses, dtype=np.float64).reshape(-1, 3)
        poses = np.full((self.indices.size, 3), np.nan)
        present = self.indices < table.shape[0]
        poses[present] = table[self.indices[present]]
        wheels = None
        if frame.wheels is not None:
            wheel_table = np.asarray(frame.wheels, dtype=np.float64).reshape(-1, 2)
            wheels = np.full((self.indices.size, 2), np.nan)
            wheels[present] = wheel_table[self.indices[present]]
        sample_t = frame.raw.get("sample_t", frame.t)
        offset = float(frame.t) - float(sample_t) if isinstance(sample_t, (int, float)) else 0.0
        sample = PoseSample(poses, received, max(0.0, offset), wheels, frame.seq)
        self._cache = (frame.seq, received, sample)
        return sample


# -- commands ------------------------------------------------------------------------------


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


class BoardFleet:
    """The boards of N robots, driven in one pass per tick.

    Each board's request runs on a worker thread (one per board), so the round trips overlap and a
    board that stops answering holds up only itself: while its previous command is unanswered, its
    new commands are not queued behind it (the link state is ``busy``) and the others go on. A
    ``wheels`` write becomes ``motor`` on a board without the extensions (:class:`Board` does it).
    """

    def __init__(self, boards: Sequence[Board]) -> None:
        """Drive ``boards`` (robot ``i`` is ``boards[i]``); :meth:`close` closes them."""
        if not boards:
            raise ValueError("boards is empty: expected one per robot")
        self.boards = list(boards)
        self._pool = concurrent.futures.ThreadPoolExecutor(
            max_workers=len(self.boards), thread_name_prefix="nidmpc-board"
        )
        self._inflight: list[concurrent.futures.Future[None] | None] = [None] * len(self.boards)
        self._lock = threading.Lock()
        self._errors: list[str] = [""] * len(self.boards)
        self._unreported: list[str] = [""] * len(self.boards)
        self.error_counts = [0] * len(self.boards)

    @classmethod
    def open(
        cls,
        ports: Sequence[str],
        *,
        profile: Any = None,
        timeout: float = 0.1,
        baudrate: int = 500000,
        providers: Sequence[Callable[[], str] | None] | None = None,
    ) -> BoardFleet:
        """Open a board on every port (``profile`` a :class:`nidmpc.driver.Profile` for the
        ``motor`` fallback; ``providers`` port providers for reopening)."""
        boards: list[Board] = []
        try:
            for index, port in enumerate(ports):
                kwargs: dict[str, Any] = {"timeout": timeout}
                if profile is not None:
                    kwargs["profile"] = profile
                if providers is not None and providers[index] is not None:
                    kwargs["port_provider"] = providers[index]
                boards.append(Board(port, baudrate, **kwargs))
        except BaseException:
            for board in boards:
                board.close()
            raise
        return cls(boards)

    @classmethod
    def from_emulator(
        cls, emulator: Emulator, *, profile: Any = None, timeout: float = 0.1
    ) -> BoardFleet:
        """A board on every robot of a running emulator, following reopened links."""
        providers = [emulator.device_provider(i) for i in range(emulator.robots)]
        return cls.open(emulator.devices, profile=profile, timeout=timeout, providers=providers)

    def __len__(self) -> int:
        return len(self.boards)

    def prepare(self, timeout: float = 2.0) -> None:
        """Probe every board's extensions and stop it, in parallel; raise DriverError naming the
        boards that do not answer."""

        def hello(board: Board) -> None:
            board.supports_extensions()
            board.stop()

        futures = [self._pool.submit(hello, board) for board in self.boards]
        concurrent.futures.wait(futures, timeout=timeout)
        failed = []
        for index, future in enumerate(futures):
            if not future.done():
                failed.append(f"robot {index} ({self.boards[index].port}): no answer")
            elif future.exception() is not None:
                failed.append(f"robot {index} ({self.boards[index].port}): {future.exception()}")
        if failed:
            raise DriverError("boards not ready: " + "; ".join(failed))

    def _record(self, index: int, future: concurrent.futures.Future[None]) -> None:
        error = future.exception()
        if error is not None:
            with self._lock:
                self._errors[index] = f"{type(error).__name__}: {error}"
                self._unreported[index] = type(error).__name__
                self.error_counts[index] += 1

    def send(self, wheels: FloatArray, mask: BoolArray, deadline: float) -> list[str]:
        """See :meth:`CommandSink.send`."""
        count = len(self.boards)
        states = ["stale"] * count
        table = np.asarray(wheels, dtype=np.float64).reshape(count, 2).tolist()
        submitted: dict[int, concurrent.futures.Future[None]] = {}
        for index in range(count):
            if not mask[index]:
                continue
            previous = self._inflight[index]
            if previous is not None and not previous.done():
                states[index] = "busy"
                continue
            left, right = table[index]
            future = self._pool.submit(self.boards[index].set_wheels, left, right)
            future.add_done_callback(functools.partial(self._record, index))
            self._inflight[index] = future
            submitted[index] = future
        if submitted:
            remaining = max(0.0, deadline - time.monotonic())
            concurrent.futures.wait(list(submitted.values()), timeout=remaining)
        for index, future in submitted.items():
            if not future.done():
                states[index] = "pending"
                continue
            error = future.exception()
            states[index] = "ok" if error is None else type(error).__name__
        # A command that failed after its own tick was over is reported in this tick's state.
        with self._lock:
            for index in range(count):
                if self._unreported[index]:
                    states[index] = self._unreported[index]
                    self._unreported[index] = ""
        return states

    def last_error(self, index: int) -> str:
        """The last error text of robot ``index``."""
        with self._lock:
            return self._errors[index]

    def stop_all(self, timeout: float = 0.5) -> list[str]:
        """Send stop to every board at once (queued behind an unanswered command), retrying once
        within ``timeout``; ``""`` or the error text per robot."""
        end = time.monotonic() + timeout
        results = [""] * len(self.boards)
        todo = list(range(len(self.boards)))
        for _attempt in range(2):
            futures = {i: self._pool.submit(self.boards[i].stop) for i in todo}
            concurrent.futures.wait(
                list(futures.values()), timeout=max(0.0, end - time.monotonic())
            )
            todo = []
            for index, future in futures.items():
                if not future.done():
                    results[index] = "no answer to stop"
                    continue
                error = future.exception()
                results[index] = "" if error is None else f"{type(error).__name__}: {error}"
                if error is not None:
                    todo.append(index)
            if not todo or time.monotonic() >= end:
                break
        return results

    def close(self) -> None:
        """Close every board and the workers (without sending anything more)."""
        self._pool.shutdown(wait=False, cancel_futures=True)
        for board in self.boards:
            board.close()


def wheel_commands(
    out: ControlOutput, robot: nidmpc.RobotProfile, saturation: str = "scaled"
) -> tuple[FloatArray, FloatArray, BoolArray, BoolArray]:
    """Wheel speeds from a controller output: ``(commanded, sent, saturated, finite)``.

    ``commanded`` (N, 2) ``[left, right]`` (rad/s) realises ``(v, w)``; ``sent`` is it after
    ``saturation`` (:data:`SATURATIONS`); ``saturated`` marks rows the saturation changed;
    ``finite`` is False where the controller gave a non-finite input, whose row is zero (stop).
    """
    u = np.column_stack([out.v, out.w]).astype(np.float64)
    finite = np.all(np.isfinite(u), axis=1)
    u[~finite] = 0.0
    commanded = np.asarray(nidmpc.unicycle_to_wheels(u, robot), dtype=np.float64).reshape(-1, 2)
    limit = float(robot.wheel_speed_limit)
    if saturation == "scaled":
        sent = np.asarray(nidmpc.saturate_scaled(commanded, limit), dtype=np.float64)
    elif saturation == "clipped":
        sent = np.asarray(nidmpc.saturate_clipped(commanded, limit), dtype=np.float64)
    elif saturation == "none":
        sent = commanded.copy()
    else:
        raise ValueError(f"saturation = {saturation!r}: expected one of {list(SATURATIONS)}")
    saturated = np.any(sent != commanded, axis=1)
    return commanded, sent.reshape(-1, 2), saturated, finite


# -- the loop ------------------------------------------------------------------------------


@dataclass(frozen=True)
class LoopSettings:
    """How the loop runs.

    ``period`` (s, emulated/controller time; 0.033 the Robotarium's), ``time_scale`` how many times
    faster than real time the plant runs (the emulator's ``--time-scale``; real period
    ``period / time_scale``), ``duration`` (s, controller time), ``saturation`` (see
    :data:`SATURATIONS`), ``max_pose_age`` (s, controller time) beyond which a pose is stale,
    ``send_budget`` the fraction of a real period the loop waits for the boards' acknowledgements,
    ``stop_timeout`` (s, real) for the final stop, ``first_pose_timeout`` (s, real) to wait for the
    tracker's first frame, ``fsync`` force every tick to disk, ``progress`` a stream for the live
    progress line (None: none), ``progress_interval`` (s, real) between its updates.
    """

    period: float = 0.033
    time_scale: float = 1.0
    duration: float = 63.0
    saturation: str = "scaled"
    max_pose_age: float = 0.1
    send_budget: float = 0.6
    stop_timeout: float = 0.5
    first_pose_timeout: float = 5.0
    fsync: bool = False
    progress: TextIO | None = field(default=None, compare=False)
    progress_interval: float = 0.5

    def __post_init__(self) -> None:
        for name in ("period", "time_scale", "duration", "max_pose_age", "stop_timeout"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r}: expected a positive number")
        if not 0.0 < self.send_budget <= 1.0:
            raise ValueError(f"send_budget = {self.send_budget!r}: expected a value in (0, 1]")
        if self.saturation not in SATURATIONS:
            raise ValueError(f"saturation = {self.saturation!r}: expected one of {SATURATIONS}")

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
    """How a run ended: ``end`` (``completed``, ``SIGINT``, ``SIGTERM``, ``stopped`` or ``error:
    ...``), the ``summary`` (see :func:`nidmpc.loop.log.summarize`), the run ``folder``, and the
    per-robot result of the final stop (``""`` = stopped)."""

    end: str
    summary: dict[str, Any]
    folder: Path
    stops: list[str]


class ProgressLine:
    """A live progress line (tick, time, jitter, overruns, stale skips, link problems, worst
    error): redrawn in place on a terminal, one line per ``interval`` otherwise."""

    def __init__(self, stream: TextIO, total: int, interval: float = 0.5) -> None:
        """Report to ``stream`` for a run of ``total`` ticks."""
        self.stream = stream
        self.total = total
        self.interval = interval if getattr(stream, "isatty", lambda: False)() else 10 * interval
        self._tty = bool(getattr(stream, "isatty", lambda: False)())
        self._last = -math.inf

    def update(self, text: str, *, force: bool = False) -> None:
        """Show ``text`` if ``interval`` has passed (or ``force``)."""
        now = time.monotonic()
        if not force and now - self._last < self.interval:
            return
        self._last = now
        if self._tty:
            self.stream.write("\r\x1b[2K" + text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def finish(self) -> None:
        """End the line on a terminal."""
        if self._tty:
            self.stream.write("\n")
            self.stream.flush()


def _tracker_parts(controller: Controller) -> list[ReferenceTracker]:
    if isinstance(controller, ReferenceTracker):
        return [controller]
    if isinstance(controller, ControllerGroups):
        return [part for c, _ in controller.parts for part in _tracker_parts(c)]
    return []


def _reference_meta(controller: Controller) -> list[dict[str, Any]]:
    refs: list[dict[str, Any]] = [{"kind": "none"} for _ in range(controller.count)]
    parts: list[tuple[Controller, NDArray[np.intp]]]
    if isinstance(controller, ControllerGroups):
        parts = list(controller.parts)
    else:
        parts = [(controller, np.arange(controller.count))]
    for part, rows in parts:
        if isinstance(part, ReferenceTracker):
            for row, ref in zip(rows.tolist(), part.references.references):
                if isinstance(ref, nidmpc.EllipseReference):
                    refs[row] = {
                        "kind": "ellipse",
                        "a": ref.a,
                        "b": ref.b,
                        "omega": ref.omega,
                        "phase": ref.phase,
                        "center_x": ref.center_x,
                        "center_y": ref.center_y,
                    }
                else:
                    refs[row] = {"kind": "callable", "repr": repr(ref)}
        elif hasattr(part, "goals"):
            for row, goal in zip(rows.tolist(), np.asarray(part.goals).tolist()):
                refs[row] = {"kind": "goal", "pose": goal}
    return refs


def run_meta(
    controller: Controller,
    robot: nidmpc.RobotProfile,
    settings: LoopSettings,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """What ``run.json`` records about a run."""
    trackers = _tracker_parts(controller)
    meta: dict[str, Any] = {
        "robots": controller.count,
        "controllers": controller.robot_names(),
        "period": settings.period,
        "time_scale": settings.time_scale,
        "duration": settings.duration,
        "saturation": settings.saturation,
        "max_pose_age": settings.max_pose_age,
        "profile": {
            "wheel_radius": robot.wheel_radius,
            "base_length": robot.base_length,
            "max_speed": robot.max_speed,
            "wheel_speed_limit": robot.wheel_speed_limit,
        },
        "static_l": trackers[0].static_l if trackers else None,
        "l_bounds": list(trackers[0].l_bounds) if trackers else None,
        "dt_bounds": list(trackers[0].dt_bounds) if trackers else None,
        "references": _reference_meta(controller),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    if extra:
        meta.update(extra)
    return meta


def _tick_values(
    poses: FloatArray,
    age: FloatArray,
    fresh: NDArray[np.bool_],
    out: ControlOutput,
    derived: Mapping[str, FloatArray],
    commanded: FloatArray,
    sent: FloatArray,
    measured_wheels: FloatArray,
    saturated: NDArray[np.bool_],
    sent_mask: NDArray[np.bool_],
) -> dict[str, FloatArray]:
    """One tick's logged columns, one entry per robot; errors are NaN where the pose was stale."""
    return {
        "x": poses[:, 0],
        "y": poses[:, 1],
        "theta": poses[:, 2],
        "pose_age": age,
        "stale": (~fresh).astype(np.float64),
        "r_x": out.reference[:, 0],
        "r_y": out.reference[:, 1],
        "rdot_x": out.reference_rate[:, 0],
        "rdot_y": out.reference_rate[:, 1],
        "l": out.l,
        "dt": out.dt,
        "xsi_x": derived["xsi"][:, 0],
        "xsi_y": derived["xsi"][:, 1],
        "v": out.v,
        "w": out.w,
        "wheel_left_cmd": commanded[:, 0],
        "wheel_right_cmd": commanded[:, 1],
        "wheel_left": sent[:, 0],
        "wheel_right": sent[:, 1],
        "wheel_left_meas": measured_wheels[:, 0],
        "wheel_right_meas": measured_wheels[:, 1],
        "saturated": saturated.astype(np.float64),
        "sent": sent_mask.astype(np.float64),
        "body_error": np.where(fresh, derived["body_error"], np.nan),
        "nid_error": np.where(fresh, derived["nid_error"], np.nan),
        "iterations": out.iterations,
    }


def _derived(poses: FloatArray, out: ControlOutput) -> dict[str, FloatArray]:
    xsi = nid_points(poses, out.l)
    return {
        "xsi": xsi,
        "body_error": np.hypot(*(poses[:, :2] - out.reference).T),
        "nid_error": np.hypot(*(xsi - out.reference).T),
    }


def _write_json(path: Path, data: Mapping[str, Any]) -> None:
    path.write_text(json.dumps(data, indent=2, default=str) + "\n", encoding="utf-8")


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
        poses: PoseSource,
        sink: CommandSink,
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

    def _default_warn(self, text: str) -> None:
        stream = self.settings.progress if self.settings.progress is not None else sys.stderr
        stream.write(("\n" if getattr(stream, "isatty", lambda: False)() else "") + text + "\n")
        stream.flush()

    def request_stop(self, reason: str = "stopped") -> None:
        """Ask the loop to end after the current tick (thread- and signal-safe)."""
        self._reason = reason
        self._stop.set()

    def _on_signal(self, signum: int, frame: types.FrameType | None) -> None:
        name = signal.Signals(signum).name
        if signum == signal.SIGINT:
            self._sigint_count += 1
            if self._sigint_count > 1:
                raise KeyboardInterrupt
        self.request_stop(name)

    def _install_signals(self) -> dict[int, Any]:
        if threading.current_thread() is not threading.main_thread():
            return {}
        previous: dict[int, Any] = {}
        for signum in (signal.SIGINT, signal.SIGTERM):
            previous[signum] = signal.signal(signum, self._on_signal)
        return previous

    def _first_sample(self) -> PoseSample:
        deadline = time.monotonic() + self.settings.first_pose_timeout
        while True:
            sample = self.poses.newest()
            if sample is not None and np.all(np.isfinite(sample.poses)):
                return sample
            if time.monotonic() > deadline:
                raise DriverError(
                    f"no complete pose of all {self.controller.count} robots within "
                    f"{self.settings.first_pose_timeout:g} s"
                )
            if self._stop.wait(0.005):
                raise DriverError(f"stopped ({self._reason}) before the first pose")

    def run(self) -> LoopResult:
        """Run until the duration has passed, a signal, :meth:`request_stop` or an exception;
        stop every robot; write the summary. An exception is re-raised after that."""
        self.folder.mkdir(parents=True, exist_ok=True)
        _write_json(self.folder / META_NAME, self.meta)
        log = TickLog(
            self.folder / LOG_NAME, self.controller.robot_names(), fsync=self.settings.fsync
        )
        previous = self._install_signals()
        end = "completed"
        stops: list[str] = []
        progress = (
            ProgressLine(
                self.settings.progress, self.settings.ticks, self.settings.progress_interval
            )
            if self.settings.progress is not None
            else None
        )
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
            for signum, handler in previous.items():
                signal.signal(signum, handler)
            log.close()
            summary = summarize(
                read_log(self.folder / LOG_NAME),
                extra={"end": end, "stops": stops, "link_error_text": self._link_texts()},
            )
            _write_json(self.folder / SUMMARY_NAME, summary)
        return LoopResult(end, summary, self.folder, stops)

    def _link_texts(self) -> list[str]:
        return [self.sink.last_error(i) for i in range(self.controller.count)]

    def _loop(self, log: TickLog, progress: ProgressLine | None) -> None:
        settings = self.settings
        controller = self.controller
        count = controller.count
        scale = settings.time_scale
        first = self._first_sample()
        last_good = first.poses.copy()
        controller.start(first.poses, 0.0)
        clock = Deadlines(settings.real_period)
        start = clock.start()
        budget = settings.send_budget * settings.real_period
        was_problem = [False] * count
        stale_total = 0
        link_total = 0
        overruns = 0
        worst_lateness = 0.0
        k = 0
        total = settings.ticks
        while k < total:
            woke = clock.wait(k, self._stop)
            if woke is None:
                return
            deadline = clock.deadline(k)
            lateness = woke - deadline
            t = k * settings.period
            sample = self.poses.newest()
            now = time.monotonic()
            if sample is None:
                poses = np.full((count, 3), np.nan)
                age = np.full(count, np.inf)
                measured_wheels = np.full((count, 2), np.nan)
            else:
                poses = sample.poses
                age = np.full(count, (now - sample.received) * scale + sample.age_offset)
                measured_wheels = (
                    sample.wheels if sample.wheels is not None else np.full((count, 2), np.nan)
                )
            fresh = np.all(np.isfinite(poses), axis=1) & (age <= settings.max_pose_age)
            last_good[fresh] = poses[fresh]
            began = time.perf_counter()
            out = controller.compute(last_good.copy(), t, fresh)
            solve_time = time.perf_counter() - began
            commanded, sent, saturated, _finite = wheel_commands(
                out, self.robot, settings.saturation
            )
            states = self.sink.send(sent, fresh, max(now, deadline) + budget)
            acked = time.monotonic()
            latency = acked - sample.received if sample is not None else math.nan
            derived = _derived(last_good, out)
            overrun = time.monotonic() > clock.deadline(k + 1)
            sent_mask = np.array([s not in ("stale", "busy") for s in states])
            values = _tick_values(
                poses,
                age,
                fresh,
                out,
                derived,
                commanded,
                sent,
                measured_wheels,
                saturated,
                sent_mask,
            )
            log.write_tick(
                k, t, woke - start, values, states, solve_time, lateness, latency, overrun
            )
            # Report changes of each robot's state once, not every tick.
            for index, state in enumerate(states):
                # A late acknowledgement ("pending") is counted in the log, not announced.
                problem = state not in ("ok", "pending")
                if problem and not was_problem[index]:
                    detail = self.sink.last_error(index) if state not in ("stale",) else ""
                    what = (
                        f"pose stale ({age[index]:.3f} s old > {settings.max_pose_age:g} s); "
                        "not acting on it"
                        if state == "stale"
                        else f"link {state}" + (f" ({detail})" if detail else "")
                    )
                    self._warn(f"t={t:.2f} s robot {index}: {what}; the others keep running")
                elif not problem and was_problem[index]:
                    self._warn(f"t={t:.2f} s robot {index}: back to normal")
                was_problem[index] = problem
                if state == "stale":
                    stale_total += 1
                elif problem:
                    link_total += 1
            overruns += int(overrun)
            worst_lateness = max(worst_lateness, lateness)
            if progress is not None:
                errors = values["nid_error"]
                if not np.any(np.isfinite(errors)):
                    errors = values["body_error"]
                worst = float(np.nanmax(errors)) if np.any(np.isfinite(errors)) else math.nan
                progress.update(
                    f"tick {k + 1}/{total} t={t:6.2f} s  late max {1e3 * worst_lateness:6.2f} ms"
                    f"  solve {1e3 * solve_time:6.2f} ms  overruns {overruns}"
                    f"  stale {stale_total}  link {link_total}  worst err {worst:.4f} m",
                    force=k + 1 >= total,
                )
            k = clock.next_index(k, time.monotonic())


# -- in-process comparison -----------------------------------------------------------------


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
    """The same run in-process: ``controller``, saturation and log as :class:`ControlLoop`, on
    :class:`nidmpc.sim.DifferentialDriveSim` plants started at ``start_poses`` (N, 3), one tick per
    ``settings.period`` of simulated time, as fast as it computes. ``plant_saturation`` is the
    plant's own wheel limit (``clipped`` like a board); ``delay`` (s) an actuation delay."""
    from nidmpc.sim import DifferentialDriveSim, PlantProfile, Saturation, SimSettings

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    starts = np.asarray(start_poses, dtype=np.float64).reshape(controller.count, 3)
    profile = PlantProfile(
        float(robot.wheel_radius),
        float(robot.base_length),
        float(robot.max_speed),
        float(robot.wheel_speed_limit),
        settings.period,
    )
    plant = SimSettings(saturation=Saturation(plant_saturation), delay=delay)
    sims = [DifferentialDriveSim(profile, pose, plant) for pose in starts]
    info = dict(meta or {})
    info.setdefault("source", "simulation")
    _write_json(folder / META_NAME, run_meta(controller, robot, settings, info))
    fresh = np.ones(controller.count, dtype=bool)
    link = ["ok"] * controller.count
    with TickLog(folder / LOG_NAME, controller.robot_names()) as log:
        poses = np.array([sim.pose for sim in sims])
        controller.start(poses, 0.0)
        for k in range(settings.ticks):
            t = k * settings.period
            poses = np.array([sim.measure() for sim in sims])
            began = time.perf_counter()
            out = controller.compute(poses, t, fresh)
            solve_time = time.perf_counter() - began
            commanded, sent, saturated, _ = wheel_commands(out, robot, settings.saturation)
            applied = np.array([sim.step(wheels).applied for sim, wheels in zip(sims, sent)])
            derived = _derived(poses, out)
            values = _tick_values(
                poses,
                np.zeros(controller.count),
                fresh,
                out,
                derived,
                commanded,
                sent,
                applied,
                saturated,
                fresh,
            )
            log.write_tick(k, t, 0.0, values, link, solve_time, 0.0, 0.0, False)
    summary = summarize(read_log(folder / LOG_NAME), extra={"end": "completed"})
    _write_json(folder / SUMMARY_NAME, summary)
    return LoopResult("completed", summary, folder, [""] * controller.count)


def settings_dict(settings: LoopSettings) -> dict[str, Any]:
    """The settings as a JSON-ready dictionary (without the progress stream)."""
    return {f.name: getattr(settings, f.name) for f in fields(settings) if f.name != "progress"}
