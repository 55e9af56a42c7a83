"""In-process differential-drive plant for experiments and fast tests (no serial link).

The plant is deliberately written from first principles and stays independent of the controller
side of nidmpc on purpose: its kinematics, saturation and wheel map use neither ``nidmpc._core``
nor the NID helpers of :mod:`nidmpc.control`, so a bug in the controller's model shows up as a
tracking error here instead of being mirrored by the plant. It takes only the robots' numbers
from :mod:`nidmpc.profiles`.

Kinematics (paper Sec. II, eq. "differential-drive"): wheel speeds ``[left, right]`` (rad/s) give
``v = r_w/2 (w_r + w_l)`` and ``w = r_w/l_w (w_r - w_l)``; the pose ``[x, y, theta]`` (m, m, rad)
follows the unicycle ``x' = v cos(theta)``, ``y' = v sin(theta)``, ``theta' = w``. Between ticks the
applied wheel speeds are piecewise constant, so the pose moves along circular arcs. The default
integrator uses the closed form of each arc; an RK4 integrator with sub-steps is kept beside it so
the two can be checked against each other and against a geometric closed form.

``theta`` is not wrapped: it is continuous over a run, which keeps plots and differences clean.
"""

from __future__ import annotations

import collections
import enum
import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from nidmpc._types import FloatArray
from nidmpc.profiles import preset

__all__ = [
    "ActuationSample",
    "DifferentialDriveSim",
    "PlantProfile",
    "ProfileLike",
    "Saturation",
    "SimPlant",
    "SimSettings",
    "arc_step",
    "clip_wheels",
    "rk4_step",
    "scale_wheels",
    "unicycle_from_wheel_rows",
    "unicycle_from_wheels",
    "wheels_from_unicycle",
]


class ProfileLike(Protocol):
    """Anything that describes a robot: ``nidmpc.RobotProfile``, :class:`PlantProfile`, ...

    Attributes: wheel radius ``r_w`` (m), base length ``l_w`` (m), maximum forward speed ``v_bar``
    (m/s), wheel-speed limit (rad/s) and control period (s).
    """

    @property
    def wheel_radius(self) -> float: ...
    @property
    def base_length(self) -> float: ...
    @property
    def max_speed(self) -> float: ...
    @property
    def wheel_speed_limit(self) -> float: ...
    @property
    def period(self) -> float: ...


@dataclass(frozen=True)
class PlantProfile:
    """A plain robot description usable without the compiled module.

    ``wheel_radius`` r_w (m), ``base_length`` l_w (m), ``max_speed`` v_bar (m/s),
    ``wheel_speed_limit`` (rad/s), ``period`` control tick (s).
    """

    wheel_radius: float
    base_length: float
    max_speed: float
    wheel_speed_limit: float
    period: float = 0.033

    def __post_init__(self) -> None:
        for name in ("wheel_radius", "base_length", "max_speed", "wheel_speed_limit", "period"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} = {value!r}: expected a finite positive number")

    @classmethod
    def named(cls, name: str) -> PlantProfile:
        """The preset ``name`` of :data:`nidmpc.profiles.PRESETS` (``gritsbot``, ...)."""
        return cls.of(preset(name))

    @classmethod
    def gritsbot(cls) -> PlantProfile:
        """The paper's GRITSbot (Sec. V): r_w = 0.005 m, l_w = 0.03 m, v_bar = 0.1 m/s, 20 rad/s."""
        return cls.named("gritsbot")

    @classmethod
    def gritsbot_x(cls) -> PlantProfile:
        """The GRITSbot X: r_w = 0.016 m, l_w = 0.105 m, v_bar = 0.2 m/s, 12.5 rad/s."""
        return cls.named("gritsbot-x")

    @classmethod
    def of(cls, profile: ProfileLike, period: float | None = None) -> PlantProfile:
        """Copy any profile-like object (duck-typed) into a :class:`PlantProfile`, with another
        control ``period`` (s) if given."""
        return cls(
            float(profile.wheel_radius),
            float(profile.base_length),
            float(profile.max_speed),
            float(profile.wheel_speed_limit),
            float(profile.period if period is None else period),
        )


class Saturation(str, enum.Enum):
    """How wheel speeds are limited: by a plant's actuators, or by the loop before it sends
    (:data:`nidmpc.loop.settings.Saturation` is this enum)."""

    NONE = "none"
    """No limit: the commanded wheel speeds are applied as they are."""
    SCALED = "scaled"
    """Direction-preserving: both wheels scaled by one factor so the faster one meets the limit
    (the ratio ``w/v``, hence the path curvature, is kept)."""
    CLIPPED = "clipped"
    """Each wheel clipped to ``[-limit, limit]`` on its own (what the Robotarium simulator does);
    this changes the curvature of the commanded motion."""


def _as_wheels(wheels: ArrayLike) -> FloatArray:
    array = np.asarray(wheels, dtype=np.float64)
    if array.shape != (2,):
        raise ValueError(f"wheels has shape {array.shape}: expected (2,) [left, right] (rad/s)")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"wheels = {array.tolist()}: expected finite values (rad/s)")
    return array


def scale_wheels(wheels: ArrayLike, limit: float) -> FloatArray:
    """Direction-preserving saturation of ``[left, right]`` (rad/s) to ``|w_i| <= limit``."""
    array = _as_wheels(wheels)
    peak = float(np.max(np.abs(array)))
    if peak <= limit:
        return array.copy()
    return array * (limit / peak)


def clip_wheels(wheels: ArrayLike, limit: float) -> FloatArray:
    """Per-wheel saturation of ``[left, right]`` (rad/s) to ``[-limit, limit]``."""
    return np.clip(_as_wheels(wheels), -limit, limit)


def _unicycle(left: FloatArray, right: FloatArray, profile: ProfileLike) -> FloatArray:
    """``[v, w]`` stacked on a new first axis from ``left`` and ``right`` wheel speeds."""
    r_w = float(profile.wheel_radius)
    return np.array((0.5 * r_w * (right + left), r_w / float(profile.base_length) * (right - left)))


def unicycle_from_wheels(wheels: ArrayLike, profile: ProfileLike) -> tuple[float, float]:
    """``(v, w)`` (m/s, rad/s) from wheel speeds ``[left, right]`` (rad/s), Sec. II."""
    array = _as_wheels(wheels)
    v, w = _unicycle(array[0], array[1], profile)
    return float(v), float(w)


def unicycle_from_wheel_rows(wheels: ArrayLike, profile: ProfileLike) -> FloatArray:
    """``[v, w]`` (2, N) (m/s, rad/s) from wheel speeds (N, 2), one row ``[left, right]`` (rad/s)
    per robot: :func:`unicycle_from_wheels` for all robots at once."""
    table = np.asarray(wheels, dtype=np.float64)
    if table.ndim != 2 or table.shape[1] != 2:
        raise ValueError(f"wheels has shape {table.shape}: expected (N, 2) [left, right] (rad/s)")
    return _unicycle(table[:, 0], table[:, 1], profile)


def wheels_from_unicycle(v: float, w: float, profile: ProfileLike) -> FloatArray:
    """Wheel speeds ``[left, right]`` (rad/s) that realise ``(v, w)`` (m/s, rad/s)."""
    r_w = float(profile.wheel_radius)
    half_base = 0.5 * float(profile.base_length)
    return np.array([(v - half_base * w) / r_w, (v + half_base * w) / r_w], dtype=np.float64)


def _sinc(a: float) -> float:
    """``sin(a)/a`` with its Taylor series near zero."""
    if abs(a) < 1e-4:
        return 1.0 - a * a / 6.0
    return math.sin(a) / a


def arc_step(pose: ArrayLike, v: float, w: float, duration: float) -> FloatArray:
    """Exact unicycle motion for constant ``(v, w)`` over ``duration`` (s).

    The chord of the arc has length ``v T sinc(w T / 2)`` and points along ``theta + w T / 2``,
    which is exact for any ``w`` including ``w = 0``.
    """
    x, y, theta = np.asarray(pose, dtype=np.float64)
    half = 0.5 * w * duration
    chord = v * duration * _sinc(half)
    mid = theta + half
    return np.array(
        [x + chord * math.cos(mid), y + chord * math.sin(mid), theta + w * duration],
        dtype=np.float64,
    )


def rk4_step(pose: ArrayLike, v: float, w: float, duration: float, substeps: int) -> FloatArray:
    """Unicycle motion for constant ``(v, w)`` by ``substeps`` classical RK4 steps."""
    if substeps < 1:
        raise ValueError(f"substeps = {substeps}: expected >= 1")
    state = np.asarray(pose, dtype=np.float64).copy()
    h = duration / substeps

    def rate(s: FloatArray) -> FloatArray:
        return np.array([v * math.cos(s[2]), v * math.sin(s[2]), w], dtype=np.float64)

    for _ in range(substeps):
        k1 = rate(state)
        k2 = rate(state + 0.5 * h * k1)
        k3 = rate(state + 0.5 * h * k2)
        k4 = rate(state + h * k3)
        state = state + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return state


@dataclass(frozen=True)
class SimSettings:
    """Options of the plant.

    ``saturation``: how the wheel actuators limit speed (``profile.wheel_speed_limit``).
    ``pose_noise_std``: standard deviation of zero-mean Gaussian noise on the measured pose
    ``[x, y, theta]`` (m, m, rad); the true pose is never noisy.
    ``delay``: actuation delay (s, >= 0, any value, not only whole ticks): a command sent at time
    ``t`` acts on the wheels from ``t + delay`` on; before the first command acts, wheels are still.
    ``integrator``: ``"arc"`` (closed form, default) or ``"rk4"`` with ``rk4_substeps`` per segment.
    ``seed``: seed of the noise generator, so runs repeat exactly.
    """

    saturation: Saturation = Saturation.NONE
    pose_noise_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    delay: float = 0.0
    integrator: str = "arc"
    rk4_substeps: int = 8
    seed: int | None = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.delay) and self.delay >= 0.0):
            raise ValueError(f"delay = {self.delay!r}: expected a finite value >= 0 (s)")
        if len(self.pose_noise_std) != 3 or any(
            not (math.isfinite(s) and s >= 0.0) for s in self.pose_noise_std
        ):
            raise ValueError(
                f"pose_noise_std = {self.pose_noise_std!r}: expected three finite values >= 0"
            )
        if self.integrator not in ("arc", "rk4"):
            raise ValueError(f"integrator = {self.integrator!r}: expected 'arc' or 'rk4'")
        if self.rk4_substeps < 1:
            raise ValueError(f"rk4_substeps = {self.rk4_substeps}: expected >= 1")


@dataclass(frozen=True)
class ActuationSample:
    """What the wheels did during one tick.

    ``commanded``: wheel speeds sent this tick, ``[left, right]`` (rad/s) before saturation;
    ``applied``: the saturated speeds acting at the end of the tick (after any delay);
    ``saturated``: whether saturation changed this tick's command.
    """

    commanded: FloatArray
    applied: FloatArray
    saturated: bool


@dataclass
class _Command:
    start: float
    wheels: FloatArray = field(repr=False)


class DifferentialDriveSim:
    """A differential-drive robot advanced one control period at a time.

    ``profile``: any :class:`ProfileLike`; ``pose``: start pose ``[x, y, theta]`` (m, m, rad);
    ``settings``: :class:`SimSettings`. ``time`` starts at ``t0`` (s).
    """

    def __init__(
        self,
        profile: ProfileLike,
        pose: ArrayLike,
        settings: SimSettings | None = None,
        t0: float = 0.0,
    ) -> None:
        self.profile = PlantProfile.of(profile)
        self.settings = settings if settings is not None else SimSettings()
        start = np.asarray(pose, dtype=np.float64)
        if start.shape != (3,) or not np.all(np.isfinite(start)):
            raise ValueError(f"pose = {start!r}: expected three finite values [x, y, theta]")
        self._pose = start.copy()
        self._time = float(t0)
        self._rng = np.random.default_rng(self.settings.seed)
        # Commands waiting for (or in) effect, ordered by start time; the first one acts now.
        self._queue: collections.deque[_Command] = collections.deque(
            [_Command(-math.inf, np.zeros(2))]
        )

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return self._time

    @property
    def pose(self) -> FloatArray:
        """True pose ``[x, y, theta]`` (m, m, rad), a copy."""
        return self._pose.copy()

    def measure(self) -> FloatArray:
        """The pose as a tracker reports it: true pose plus the configured Gaussian noise."""
        std = np.asarray(self.settings.pose_noise_std, dtype=np.float64)
        if not np.any(std > 0.0):
            return self._pose.copy()
        return self._pose + self._rng.normal(0.0, 1.0, 3) * std

    def saturate(self, wheels: ArrayLike) -> FloatArray:
        """Apply this plant's saturation to wheel speeds ``[left, right]`` (rad/s)."""
        limit = self.profile.wheel_speed_limit
        if self.settings.saturation is Saturation.SCALED:
            return scale_wheels(wheels, limit)
        if self.settings.saturation is Saturation.CLIPPED:
            return clip_wheels(wheels, limit)
        return _as_wheels(wheels).copy()

    def _advance(self, v: float, w: float, duration: float) -> None:
        if duration <= 0.0:
            return
        if self.settings.integrator == "rk4":
            self._pose = rk4_step(self._pose, v, w, duration, self.settings.rk4_substeps)
        else:
            self._pose = arc_step(self._pose, v, w, duration)

    def step(self, wheels: ArrayLike, duration: float | None = None) -> ActuationSample:
        """Send wheel speeds ``[left, right]`` (rad/s) now and advance by one period (s).

        ``duration`` defaults to ``profile.period``. With a delay, earlier commands keep acting
        until this one takes effect; the motion is integrated segment by segment.
        """
        commanded = _as_wheels(wheels)
        applied_now = self.saturate(commanded)
        span = self.profile.period if duration is None else float(duration)
        if not (math.isfinite(span) and span > 0.0):
            raise ValueError(f"duration = {duration!r}: expected a finite positive time (s)")
        self._queue.append(_Command(self._time + self.settings.delay, applied_now))
        end = self._time + span
        now = self._time
        while True:
            current = self._queue[0]
            following = self._queue[1] if len(self._queue) > 1 else None
            segment_end = end if following is None else min(end, following.start)
            v, w = unicycle_from_wheels(current.wheels, self.profile)
            self._advance(v, w, segment_end - now)
            now = segment_end
            if following is not None and following.start <= now:
                self._queue.popleft()
                continue
            if now >= end:
                break
        self._time = end
        return ActuationSample(
            commanded=commanded,
            applied=self._queue[0].wheels.copy(),
            saturated=bool(np.any(applied_now != commanded)),
        )

    def step_unicycle(self, v: float, w: float, duration: float | None = None) -> ActuationSample:
        """Send ``(v, w)`` (m/s, rad/s), converted to wheel speeds with the plant's geometry."""
        return self.step(wheels_from_unicycle(v, w, self.profile), duration)


class SimPlant:
    """N :class:`DifferentialDriveSim` robots advanced together, one period per :meth:`step`.

    ``poses`` (N, 3) the start poses; ``settings`` one :class:`SimSettings` for all robots or one
    per robot. Each robot has its own noise generator, seeded by its settings' ``seed`` (so robot
    ``i`` of a plant measures exactly what a one-robot plant with the same settings measures).
    """

    def __init__(
        self,
        profile: ProfileLike,
        poses: ArrayLike,
        settings: SimSettings | list[SimSettings] | None = None,
    ) -> None:
        """Place the robots; ValueError for a bad pose table or settings list."""
        starts = np.asarray(poses, dtype=np.float64)
        if starts.ndim != 2 or starts.shape[1] != 3 or starts.shape[0] < 1:
            raise ValueError(f"poses has shape {starts.shape}: expected (N, 3) [x, y, theta]")
        each = settings if isinstance(settings, list) else [settings or SimSettings()] * len(starts)
        if len(each) != len(starts):
            raise ValueError(f"{len(each)} settings for {len(starts)} robots: expected one each")
        self.robots = [DifferentialDriveSim(profile, p, s) for p, s in zip(starts, each)]
        self.profile = self.robots[0].profile

    @property
    def count(self) -> int:
        """Number of robots."""
        return len(self.robots)

    def true_poses(self) -> FloatArray:
        """True poses (N, 3) (m, m, rad)."""
        return np.array([robot.pose for robot in self.robots])

    def measure(self) -> FloatArray:
        """Poses (N, 3) as a tracker reports them: the true poses plus each robot's noise."""
        return np.array([robot.measure() for robot in self.robots])

    def step(self, wheels: FloatArray) -> FloatArray:
        """Send wheel speeds (N, 2) and advance one period; the applied speeds (N, 2)."""
        table = np.asarray(wheels, dtype=np.float64).reshape(self.count, 2)
        return np.array([robot.step(w).applied for robot, w in zip(self.robots, table)])
