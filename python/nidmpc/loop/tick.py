"""The one tick of every front end: poses -> controller -> wheel speeds -> saturation -> plant,
and the tick's log row.

:func:`tick` is called once per control period by the real-time loop
(:class:`nidmpc.loop.runner.ControlLoop`), by the as-fast-as-possible loop
(:func:`nidmpc.loop.runner.run_simulated`, which ``nidmpc paper`` and ``nidmpc run --simulate``
use) and by the script-driven :class:`nidmpc.loop.stepper.Stepper`. What differs between them is
only where poses come from and where the wheel speeds go: the caller passes the
:class:`Observation` and a ``send`` function.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

import nidmpc
from nidmpc._types import BoolArray, FloatArray
from nidmpc.control.base import ControlOutput, nid_points
from nidmpc.driver.errors import DriverError
from nidmpc.loop.settings import LoopSettings, Saturation
from nidmpc.plant.base import CommandSink, PoseSample, PoseSource

__all__ = [
    "MAX_POSE_COORDINATE",
    "MAX_POSE_HEADING",
    "NO_INPUT",
    "NO_STAGES",
    "STAGE_COLUMNS",
    "LinkMonitor",
    "Observation",
    "Sent",
    "Stages",
    "TickRecord",
    "first_sample",
    "observe",
    "tick",
    "wheel_commands",
]


#: Link state of a robot the controller gave no finite input (its solver failed): it was sent a
#: stop, and the others ran on.
NO_INPUT = "no_input"

#: Largest plausible |x| and |y| of a tracked pose (m). A pose beyond it (a corrupted or forged
#: frame, x = 1e300) is treated like a missing one: that robot is stale, the others run on.
MAX_POSE_COORDINATE = 1.0e3
#: Largest plausible |theta| of a tracked pose (rad); a tracker may unwrap the heading.
MAX_POSE_HEADING = 1.0e3


def plausible(poses: FloatArray) -> BoolArray:
    """(N,) True where a pose row is finite and within :data:`MAX_POSE_COORDINATE` and
    :data:`MAX_POSE_HEADING`."""
    within: BoolArray = np.all(np.abs(poses[:, :2]) <= MAX_POSE_COORDINATE, axis=1) & (
        np.abs(poses[:, 2]) <= MAX_POSE_HEADING
    )
    return within


def wheel_commands(
    out: ControlOutput, robot: nidmpc.RobotProfile, saturation: Saturation | str = "scaled"
) -> tuple[FloatArray, FloatArray, BoolArray, BoolArray]:
    """Wheel speeds from a controller output: ``(commanded, sent, saturated, finite)``.

    ``commanded`` (N, 2) ``[left, right]`` (rad/s) realises ``(v, w)``; ``sent`` is it after
    ``saturation``; ``saturated`` marks rows the saturation changed; ``finite`` is False where
    the controller gave a non-finite input, whose row is zero (stop).
    """
    try:
        mode = Saturation(saturation)
    except ValueError:
        raise ValueError(
            f"saturation = {saturation!r}: expected one of {[s.value for s in Saturation]}"
        ) from None
    u = np.column_stack((out.v, out.w)).astype(np.float64, copy=False)  # a new array
    finite = np.all(np.isfinite(u), axis=1)
    if not finite.all():
        u[~finite] = 0.0
    commanded = np.asarray(nidmpc.unicycle_to_wheels(u, robot), dtype=np.float64).reshape(-1, 2)
    limit = float(robot.wheel_speed_limit)
    if mode is Saturation.SCALED:
        sent = np.asarray(nidmpc.saturate_scaled(commanded, limit), dtype=np.float64)
    elif mode is Saturation.CLIPPED:
        sent = np.asarray(nidmpc.saturate_clipped(commanded, limit), dtype=np.float64)
    else:
        sent = commanded.copy()
    saturated = np.any(sent != commanded, axis=1)
    return commanded, sent.reshape(-1, 2), saturated, finite


@dataclass(frozen=True)
class Observation:
    """What the plant reported at a tick, one row per robot."""

    poses: FloatArray
    """(N, 3) poses as the tracker reported them (NaN rows for robots it lacks)."""
    controlled: FloatArray
    """(N, 3) poses the controller acts on: the newest fresh pose of each robot."""
    age: FloatArray
    """(N,) age of each pose (s, controller time)."""
    fresh: BoolArray
    """(N,) True where the pose is fresh enough to act on."""
    wheels: FloatArray
    """(N, 2) measured wheel speeds (rad/s; NaN where the plant does not report them)."""
    true_poses: FloatArray | None = None
    """(N, 3) true poses of a simulated plant (None for real robots)."""
    received: float = math.nan
    """When the poses arrived (``time.monotonic()``; NaN for a simulated plant)."""


@dataclass(frozen=True)
class Sent:
    """What became of the tick's commands: each robot's link ``states`` (``ok``, ``stale``,
    ``busy``, ...; see :meth:`nidmpc.plant.base.CommandSink.send`) and, for a simulated plant,
    the wheel speeds ``applied`` (N, 2) at the end of the tick."""

    states: list[str]
    applied: FloatArray | None = None
    writes: tuple[float, float] = (math.nan, math.nan)
    """When the first and the last command were written (``time.monotonic()``; NaN where the
    sink does not say)."""


#: The per-tick stage columns of the loop's log, in order (see :class:`Stages`).
STAGE_COLUMNS = ("pose_read", "wheel_map", "send", "ack")


class Stages(NamedTuple):
    """A tick's latency from the newest pose to the last acknowledgement, by stage (s, real);
    the controller's own stage is :attr:`TickRecord.solve_time`. NaN where the stage has no
    meaning: all of them on a simulated plant, ``pose_read`` before the first pose, ``send`` and
    ``ack`` where the sink does not report its writes."""

    pose_read: float
    """From the pose's arrival to the controller's start."""
    wheel_map: float
    """From the controller's end to the first write (wheel speeds, saturation); to the send's
    start where the sink does not report its writes."""
    send: float
    """From the first write to the last."""
    ack: float
    """From the last write to the send's return: the wait for the acknowledgements."""

    def to_last_write(self, control: float) -> float:
        """Pose to the last write: the stages before the acknowledgement, ``control`` (s) the
        controller's time."""
        return self.pose_read + control + self.wheel_map + self.send


NO_STAGES = Stages(math.nan, math.nan, math.nan, math.nan)


@dataclass(frozen=True)
class TickRecord:
    """One tick done: the controller's output, the log row's per-robot values, the link states,
    the controller's wall time (s)."""

    out: ControlOutput
    values: dict[str, FloatArray]
    states: list[str]
    solve_time: float
    stages: Stages = NO_STAGES


def tick(
    t: float,
    seen: Observation,
    decide: Callable[[FloatArray, float, BoolArray], ControlOutput],
    robot: nidmpc.RobotProfile,
    saturation: Saturation | str,
    send: Callable[[FloatArray, BoolArray], Sent],
) -> TickRecord:
    """Run one tick at controller time ``t`` (s): ``decide(poses, t, fresh)`` (a controller's
    :meth:`~nidmpc.control.base.Controller.compute`), wheel speeds and saturation, ``send(sent,
    fresh)``, and the log row (:data:`nidmpc.loop.log.LOG_COLUMNS`) with the latency's
    :class:`Stages`."""
    started = time.monotonic()
    began = time.perf_counter()
    out = decide(seen.controlled.copy(), t, seen.fresh)
    solve_time = time.perf_counter() - began
    decided = time.monotonic()
    commanded, sent, saturated, finite = wheel_commands(out, robot, saturation)
    sending = time.monotonic()
    result = send(sent, seen.fresh)
    returned = time.monotonic()
    first, last = result.writes
    if result.applied is not None:  # a simulated plant: no latency to measure
        stages = NO_STAGES
    elif math.isnan(first):  # the sink does not say when it wrote
        stages = Stages(started - seen.received, sending - decided, math.nan, math.nan)
    else:
        stages = Stages(started - seen.received, first - decided, last - first, returned - last)
    count = len(result.states)
    for index in np.flatnonzero(seen.fresh & ~finite).tolist():
        if result.states[index] in ("ok", "pending"):
            result.states[index] = NO_INPUT  # sent a stop: the controller had nothing for it
    sent_mask = np.array([s not in ("stale", "busy") for s in result.states], dtype=bool)
    measured = seen.wheels if result.applied is None else result.applied
    fresh = seen.fresh
    if np.isfinite(out.l).any():
        xsi = nid_points(seen.controlled, out.l)
        nid_error = np.where(fresh, np.hypot(*(xsi - out.reference).T), np.nan)
    else:  # no NID (an rps script, go-to-pose): NaN l, NaN points and errors, no NID call
        xsi = np.full((count, 2), np.nan)
        nid_error = np.full(count, np.nan)
    true = seen.true_poses if seen.true_poses is not None else np.full((count, 3), np.nan)
    values = {
        "x": seen.poses[:, 0],
        "y": seen.poses[:, 1],
        "theta": seen.poses[:, 2],
        "pose_age": seen.age,
        "stale": (~fresh).astype(np.float64),
        "r_x": out.reference[:, 0],
        "r_y": out.reference[:, 1],
        "rdot_x": out.reference_rate[:, 0],
        "rdot_y": out.reference_rate[:, 1],
        "l": out.l,
        "dt": out.dt,
        "xsi_x": xsi[:, 0],
        "xsi_y": xsi[:, 1],
        "v": out.v,
        "w": out.w,
        "wheel_left_cmd": commanded[:, 0],
        "wheel_right_cmd": commanded[:, 1],
        "wheel_left": sent[:, 0],
        "wheel_right": sent[:, 1],
        "wheel_left_meas": measured[:, 0],
        "wheel_right_meas": measured[:, 1],
        "saturated": saturated.astype(np.float64),
        "sent": sent_mask.astype(np.float64),
        "body_error": np.where(
            fresh, np.hypot(*(seen.controlled[:, :2] - out.reference).T), np.nan
        ),
        "nid_error": nid_error,
        "iterations": out.iterations,
        "x_true": true[:, 0],
        "y_true": true[:, 1],
        "theta_true": true[:, 2],
    }
    return TickRecord(out, values, result.states, solve_time, stages)


def first_sample(
    source: PoseSource, count: int, timeout: float, stop: threading.Event | None = None
) -> PoseSample:
    """Wait (at most ``timeout`` real seconds) for a sample with a plausible pose of every robot;
    DriverError naming the robots that have none, or if ``stop`` is set first."""
    deadline = time.monotonic() + timeout
    while True:
        sample = source.newest()
        if sample is not None and np.all(plausible(sample.poses)):
            return sample
        if time.monotonic() > deadline:
            missing = (
                list(range(count))
                if sample is None
                else np.flatnonzero(~plausible(sample.poses)).tolist()
            )
            raise DriverError(
                f"no complete pose of all {count} robots within {timeout:g} s "
                f"(none of robots {missing})"
            )
        if stop is not None and stop.wait(0.005):
            raise DriverError("stopped before the first pose")
        if stop is None:
            time.sleep(0.002)


def observe(
    sample: PoseSample | None, last_good: FloatArray, settings: LoopSettings
) -> Observation:
    """The tick's view of a real-time plant's newest ``sample``: each pose's age (receive time to
    now, times the time scale, plus the tracker's own latency), which poses are fresh (younger
    than ``settings.max_pose_age``, finite and :func:`plausible`), and ``last_good`` (updated in
    place) for the controller."""
    count = last_good.shape[0]
    if sample is None:
        poses = np.full((count, 3), np.nan)
        age = np.full(count, np.inf)
        wheels = np.full((count, 2), np.nan)
    else:
        poses = sample.poses
        age = np.full(
            count, (time.monotonic() - sample.received) * settings.time_scale + sample.age_offset
        )
        wheels = sample.wheels if sample.wheels is not None else np.full((count, 2), np.nan)
    fresh = plausible(poses) & (age <= settings.max_pose_age)
    last_good[fresh] = poses[fresh]
    received = math.nan if sample is None else sample.received
    return Observation(poses, last_good.copy(), age, fresh, wheels, received=received)


class LinkMonitor:
    """Reports each robot's change of state (stale pose, link problem, back to normal) through
    ``warn``, at most once per ``min_interval`` seconds (controller time) per robot, and counts
    stale skips and link problems.

    A robot whose state flips every tick (a link that answers every other tick) so gives one line
    per ``min_interval``, which says how many changes it did not show; the robot's current state
    is always announced once the interval has passed.
    """

    def __init__(
        self,
        sink: CommandSink,
        max_pose_age: float,
        warn: Callable[[str], None],
        min_interval: float = 5.0,
    ) -> None:
        """Watch the links of ``sink``."""
        self.sink = sink
        self.max_pose_age = max_pose_age
        self.warn = warn
        self.min_interval = min_interval
        self.stale_total = 0
        self.link_total = 0
        self.states: list[str] = []
        """Each robot's link state at the last reported tick."""
        self.link_errors: dict[int, int] = {}
        """Per robot index, the ticks whose link state was an error (neither ``ok``, ``pending``,
        ``busy`` nor ``stale``)."""
        self.idle_longest: dict[int, float] = {}
        """Per robot index, the longest run of ticks in which it was sent no command (a stale
        pose, a busy or failed link; s, controller time, from the first such tick to the next
        one with a command)."""
        self._idle_since: dict[int, float] = {}
        self.no_input: dict[int, int] = {}
        """Per robot index, the ticks it got no input from the controller (stopped)."""
        self._was_problem: dict[int, bool] = {}
        self._announced: dict[int, bool] = {}
        self._announced_at: dict[int, float] = {}
        self._unshown: dict[int, int] = {}
        self._ages: list[float] = []

    def _describe(self, index: int, state: str, age: float) -> str:
        if state == NO_INPUT:
            return "no input from the controller (its solver failed); stopped"
        if state != "stale":
            detail = self.sink.last_error(index)
            return f"link {state}" + (f" ({detail})" if detail else "")
        if age > self.max_pose_age:
            return f"pose stale ({age:.3f} s old > {self.max_pose_age:g} s); not acting on it"
        return "pose missing or implausible; not acting on it"

    def report(self, t: float, states: list[str], age: FloatArray) -> None:
        """Look at one tick's link ``states`` at time ``t`` (s) with the poses' ``age``."""
        for index, state in enumerate(states):
            # A late acknowledgement ("pending") is counted in the log, not announced.
            problem = state not in ("ok", "pending")
            if problem != self._was_problem.get(index, False):
                self._unshown[index] = self._unshown.get(index, 0) + 1
            self._was_problem[index] = problem
            announced = self._announced.get(index, False)
            last = self._announced_at.get(index, -math.inf)
            if problem != announced and t - last >= self.min_interval:
                self._announce(index, t, state, float(age[index]), problem)
            self._stretch(index, t, state not in ("ok", "pending", NO_INPUT))
            if state == "stale":
                self.stale_total += 1
            elif state == NO_INPUT:
                self.no_input[index] = self.no_input.get(index, 0) + 1
            elif problem:
                self.link_total += 1
                if state != "busy":  # "busy": the previous command still awaited; link fine
                    self.link_errors[index] = self.link_errors.get(index, 0) + 1
        self.states = list(states)
        self._ages = [float(a) for a in age]

    def _stretch(self, index: int, t: float, idle: bool) -> None:
        """Keep the longest run of ticks without a command of robot ``index``."""
        if idle:
            since = self._idle_since.setdefault(index, t)
        else:
            since = self._idle_since.pop(index, t)
        self.idle_longest[index] = max(self.idle_longest.get(index, 0.0), t - since)

    def finish(self, t: float) -> None:
        """At the end of a run (time ``t``, s): announce every robot whose state changed since
        its last line, so a run never ends on a problem that had already cleared, or the
        reverse."""
        for index, state in enumerate(self.states):
            problem = self._was_problem.get(index, False)
            if problem != self._announced.get(index, False):
                self._announce(index, t, state, self._ages[index], problem)

    def _announce(self, index: int, t: float, state: str, age: float, problem: bool) -> None:
        what = self._describe(index, state, age) if problem else ""
        unshown = self._unshown.get(index, 0) - 1
        note = (
            f" ({unshown} more changes in the last {self.min_interval:g} s not shown)"
            if unshown > 0
            else ""
        )
        if problem:
            self.warn(f"t={t:.2f} s robot {index}: {what}; the others keep running{note}")
        else:
            self.warn(f"t={t:.2f} s robot {index}: back to normal{note}")
        self._announced[index] = problem
        self._announced_at[index] = t
        self._unshown[index] = 0
