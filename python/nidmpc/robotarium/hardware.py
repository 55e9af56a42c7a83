"""The ``Robotarium`` class's plant through :mod:`nidmpc.loop`: the emulator or real boards.

:class:`LoopPlant` holds what a loop run holds, from :mod:`nidmpc.loop` and :mod:`nidmpc.driver`:
a :class:`~nidmpc.plant.boards.BoardFleet` (one worker per board, ``wheels`` writes with the
driver's ``motor`` fallback), poses from :class:`~nidmpc.plant.boards.TrackerPoses` on a
:class:`~nidmpc.driver.Tracker`, and the loop's absolute-deadline clock
(:class:`~nidmpc.loop.clock.Deadlines`) at ``period / time_scale`` real seconds. With the emulator
it also owns a ``gritsbot-sim`` process (:class:`~nidmpc.driver.Emulator`) unless given one.

Its first-pose wait, pose age and link warnings are still its own copies of the loop's
(:func:`nidmpc.loop.tick.first_sample`, :func:`nidmpc.loop.tick.observe`,
:class:`nidmpc.loop.tick.LinkMonitor`); the script-driven loop that should replace this class is
:class:`nidmpc.loop.stepper.Stepper`.

:meth:`LoopPlant.close` stops every robot (in parallel, retried once) and then closes the boards,
the tracker and an owned emulator; it runs once, whether called, or at garbage collection, or at
interpreter exit (a :func:`weakref.finalize`).
"""

from __future__ import annotations

import logging
import time
import weakref
from collections.abc import Sequence

import numpy as np

from nidmpc.driver import (
    GRITSBOT_X,
    Board,
    DriverError,
    Emulator,
    LinkTimeout,
    Tracker,
    TrackerError,
)
from nidmpc.loop.clock import Deadlines
from nidmpc.plant.base import PoseSample
from nidmpc.plant.boards import BoardFleet, TrackerPoses
from nidmpc.robotarium._arrays import FloatArray

__all__ = ["LoopPlant", "StalePoseError", "emulator_pose_args", "parse_address"]

logger = logging.getLogger(__name__)


class StalePoseError(TrackerError):
    """The tracker has no pose of a robot younger than the plant's ``max_pose_age``."""


def emulator_pose_args(poses: FloatArray) -> list[str]:
    """``gritsbot-sim`` arguments placing robot ``i`` at ``poses[:, i]`` (3, N), GRITSbot X."""
    args = ["--profile", GRITSBOT_X.name]
    for x, y, theta in np.asarray(poses, dtype=np.float64).T.tolist():
        args += ["--pose", f"{x!r},{y!r},{theta!r}"]
    return args


def parse_address(address: str | tuple[str, int]) -> tuple[str, int]:
    """``(host, port)`` from ``"host:port"`` or a pair; ValueError otherwise."""
    if isinstance(address, tuple):
        if len(address) == 2 and isinstance(address[0], str) and isinstance(address[1], int):
            return address[0], address[1]
    elif isinstance(address, str) and ":" in address:
        host, _, port = address.rpartition(":")
        if host and port.isdigit():
            return host, int(port)
    raise ValueError(f"tracker = {address!r}: expected 'host:port' or (host, port)")


def _stop(board: Board, timeout: float) -> str:
    """Stop one board, retried once; ``""`` or the error text."""
    problem = ""
    for _attempt in range(2):
        try:
            board.stop(timeout=timeout)
            return ""
        except DriverError as error:
            problem = f"{type(error).__name__}: {error}"
    return problem


def _shutdown(
    fleet: BoardFleet, tracker: Tracker, emulator: Emulator | None, timeout: float, out: list[str]
) -> None:
    """Stop every robot, then close the boards, the tracker and ``emulator`` (if owned)."""
    try:
        try:
            out[:] = fleet.stop_all(timeout)
        except RuntimeError:
            # At interpreter exit the fleet's worker pool is already shut down (concurrent.futures
            # refuses new work before atexit handlers run): stop the boards one by one instead.
            out[:] = [_stop(board, timeout) for board in fleet.boards]
        for index, problem in enumerate(out):
            if problem:
                logger.warning(
                    "robot %d: stop not confirmed (%s); its board's watchdog stops it 0.5 s "
                    "after the last command",
                    index,
                    problem,
                )
    finally:
        try:
            fleet.close()
            tracker.close()
        finally:
            if emulator is not None:
                emulator.stop()


class LoopPlant:
    """N robots on boards with poses from a tracker, stepped once per real period.

    ``fleet`` and ``tracker`` are taken over (closed by :meth:`close`), and so is ``emulator``
    when given (the ``gritsbot-sim`` this plant started). ``period`` (s, emulated) over
    ``time_scale`` is the real period; ``max_pose_age`` (s, emulated) is the oldest pose
    :meth:`poses` returns (age: host receive time to now, times ``time_scale``, plus the tracker's
    own latency, as :class:`nidmpc.loop.ControlLoop` counts it).
    """

    def __init__(
        self,
        fleet: BoardFleet,
        tracker: Tracker,
        *,
        period: float,
        time_scale: float = 1.0,
        max_pose_age: float = 0.1,
        indices: Sequence[int] | None = None,
        emulator: Emulator | None = None,
        first_pose_timeout: float = 5.0,
        send_budget: float = 0.6,
        stop_timeout: float = 0.5,
    ) -> None:
        """Take over ``fleet``, ``tracker`` (and ``emulator``); wait for a complete pose."""
        self.count = len(fleet)
        self.fleet = fleet
        self.tracker = tracker
        self.emulator = emulator
        self.time_scale = float(time_scale)
        self.max_pose_age = float(max_pose_age)
        self.send_budget = float(send_budget)
        self.stops: list[str] = []
        """The final stop's result per robot (``""`` = confirmed), once closed."""
        self.link_states = ["ok"] * self.count
        """Each robot's link state after the last command (``ok``, ``pending``, ``busy``, or an
        error name; see :meth:`nidmpc.plant.base.CommandSink.send`)."""
        self.link_errors = np.zeros(self.count, dtype=np.int64)
        """Per robot, the commands whose link state was neither ``ok`` nor ``pending``."""
        self.overruns = 0
        """Steps that ended after the next deadline (the deadlines they covered are skipped)."""
        self.missed = 0
        """Deadlines skipped because of overruns."""
        self._finalizer = weakref.finalize(
            self, _shutdown, fleet, tracker, emulator, float(stop_timeout), self.stops
        )
        try:
            self._poses = TrackerPoses(tracker, self.count, indices)
            self.clock = Deadlines(float(period) / self.time_scale)
            self._tick = -1
            self._wait_first_pose(first_pose_timeout)
        except BaseException:
            self.close()
            raise

    # -- construction ------------------------------------------------------------------------

    @classmethod
    def start_emulator(
        cls,
        poses: FloatArray,
        *,
        period: float,
        time_scale: float,
        max_pose_age: float = 0.1,
        extra_args: Sequence[str] = (),
        emulator: Emulator | None = None,
    ) -> LoopPlant:
        """Start ``gritsbot-sim`` with one robot per column of ``poses`` (3, N) and drive it.

        With ``emulator`` (already started, e.g. with :func:`emulator_pose_args`), drive that one
        instead; it is left running by :meth:`close`.
        """
        owned = emulator is None
        emu = (
            Emulator(poses.shape[1], time_scale, [*emulator_pose_args(poses), *extra_args]).start()
            if emulator is None
            else emulator
        )
        try:
            if emu.robots != poses.shape[1]:
                raise ValueError(f"emulator serves {emu.robots} robots: expected {poses.shape[1]}")
            fleet = BoardFleet.from_emulator(emu, profile=GRITSBOT_X)
            try:
                fleet.prepare()
                tracker = emu.tracker()
            except BaseException:
                fleet.close()
                raise
        except BaseException:
            if owned:
                emu.stop()
            raise
        return cls(
            fleet,
            tracker,
            period=period,
            time_scale=emu.time_scale,
            max_pose_age=max_pose_age,
            emulator=emu if owned else None,
        )

    @classmethod
    def open_boards(
        cls,
        ports: Sequence[str],
        tracker: str | tuple[str, int],
        *,
        period: float,
        max_pose_age: float = 0.1,
        indices: Sequence[int] | None = None,
        board_timeout: float = 0.1,
    ) -> LoopPlant:
        """Open a board on every port (robot ``i`` on ``ports[i]``) and the tracker feed at
        ``tracker`` (``"host:port"``); ``indices[i]`` is robot ``i``'s entry in the feed."""
        host, port = parse_address(tracker)
        fleet = BoardFleet.open(list(ports), profile=GRITSBOT_X, timeout=board_timeout)
        try:
            fleet.prepare()
            feed = Tracker(host, port)
        except BaseException:
            fleet.close()
            raise
        return cls(fleet, feed, period=period, max_pose_age=max_pose_age, indices=indices)

    def _wait_first_pose(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while True:
            sample = self._poses.newest()
            if sample is not None and np.all(np.isfinite(sample.poses)):
                return
            if time.monotonic() > deadline:
                missing = (
                    list(range(self.count))
                    if sample is None
                    else np.flatnonzero(~np.all(np.isfinite(sample.poses), axis=1)).tolist()
                )
                raise TrackerError(
                    f"no tracker pose of robots {missing} within {timeout:g} s of start"
                )
            time.sleep(0.002)

    # -- one step ----------------------------------------------------------------------------

    def _age(self, sample: PoseSample) -> float:
        return (time.monotonic() - sample.received) * self.time_scale + sample.age_offset

    def poses(self) -> FloatArray:
        """The newest tracker poses (3, N) ``[x; y; theta]`` (m, m, rad).

        Waits at most ``max_pose_age`` (real seconds over the time scale) for a new frame when
        the newest is too old; raises :class:`StalePoseError` naming the robots and ages if it
        stays so, or if the tracker lacks a robot.
        """
        self._require_open()
        sample = self._poses.newest()
        if sample is None or self._age(sample) > self.max_pose_age:
            try:
                self.tracker.wait_for_frame(self.max_pose_age / self.time_scale)
            except LinkTimeout:
                pass
            sample = self._poses.newest()
        if sample is None:
            raise StalePoseError("the tracker has sent no frame")
        age = self._age(sample)
        if age > self.max_pose_age:
            raise StalePoseError(
                f"the newest tracker pose is {age:.3f} s old (emulated time), older than "
                f"max_pose_age = {self.max_pose_age:g} s: the tracker feed has stalled; the "
                "robots were stopped"
            )
        missing = np.flatnonzero(~np.all(np.isfinite(sample.poses), axis=1))
        if missing.size:
            raise StalePoseError(
                f"the tracker frame {sample.seq} has no pose of robots {missing.tolist()}; the "
                "robots were stopped"
            )
        return np.ascontiguousarray(sample.poses.T, dtype=np.float64)

    def send(self, wheels: FloatArray) -> list[str]:
        """Send robot ``i`` the wheel speeds ``wheels[:, i]`` ``[left; right]`` (rad/s), all in
        one pass, waiting for the acknowledgements up to ``send_budget`` of a real period."""
        self._require_open()
        if self._tick < 0:
            self.clock.start()
            self._tick = 0
        now = time.monotonic()
        budget = self.send_budget * self.clock.period
        states = self.fleet.send(
            np.ascontiguousarray(wheels.T), np.ones(self.count, dtype=bool), now + budget
        )
        for index, state in enumerate(states):
            # "busy": the previous command is still being acknowledged (a slow tick at a high
            # time scale), so this one was skipped; the link itself is fine.
            bad = state not in ("ok", "pending", "busy")
            if bad:
                self.link_errors[index] += 1
                if self.link_states[index] in ("ok", "pending"):
                    detail = self.fleet.last_error(index)
                    logger.warning(
                        "robot %d: link %s%s; the board's watchdog stops it 0.5 s after its "
                        "last command",
                        index,
                        state,
                        f" ({detail})" if detail else "",
                    )
        self.link_states = states
        return states

    def wait_next(self) -> None:
        """Sleep until the next deadline not yet past (skipping, and counting, overrun ones)."""
        self._require_open()
        now = time.monotonic()
        following = self.clock.next_index(self._tick, now)
        if following > self._tick + 1:
            self.overruns += 1
            self.missed += following - self._tick - 1
        self.clock.wait(following)
        self._tick = following

    # -- the end -----------------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run."""
        return not self._finalizer.alive

    def _require_open(self) -> None:
        if self.closed:
            raise DriverError("the robots were stopped and their links closed")

    def close(self) -> list[str]:
        """Stop every robot, close the links and an owned emulator (once); the stop results."""
        self._finalizer()
        return list(self.stops)

    def __repr__(self) -> str:
        """Show the robots, the period and the state."""
        state = "closed" if self.closed else "open"
        where = "emulator" if self.emulator is not None else "boards"
        return (
            f"LoopPlant({self.count} robots on {where}, real period {self.clock.period:g} s, "
            f"{state})"
        )
