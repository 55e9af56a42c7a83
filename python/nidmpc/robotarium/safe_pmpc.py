"""A PMPC mapping that keeps the safety a script's barrier certificate gave the fixed mapping.

A barrier certificate on the NID points keeps the points ``r_s`` apart; the bodies sit ``l``
behind them. With a fixed ``l`` every pair of bodies is at least ``r_s - 2 l`` apart. With an
``l`` chosen per robot and per tick, and the compensation that moves the body by ``-Δl``, that
margin is gone. :class:`SafePmpcMapping` restores it with a guard band: a robot whose body is
within ``guard_distance = safety_radius + 2 l_max + margin`` of another robot's body uses exactly
the fixed mapping (``l = fixed_l``, no compensation motion), and between ``guard_distance`` and
``guard_distance + guard_ramp`` its ``l`` may leave ``fixed_l`` only in proportion to the
distance. ``docs/robotarium.md`` derives why the barrier's guarantee then carries over.

Below ``fixed_l`` it lets ``l`` head only as the command fades (``stop_speed``): a smaller
``l`` never helps the wheels (``w = n.u / l`` grows); it lets the body stop closer to the point
that stops on the goal. While a robot moves, an ``l`` below the fixed mapping's would put its
body further forward than the fixed mapping puts it, which changes what scripts measure between
bodies (a leader ahead of followers that keep the fixed ``l``). The edge bounds where ``l``
heads, not ``l`` itself: a robot that starts again after a stop climbs back to ``fixed_l`` at
the rate limit.

It also keeps ``l`` above a feasibility floor: the smallest ``l`` for which the command maps to
wheel speeds within the robot's limit, ``l >= (l_w/2) |n(theta).u| / (r_w w_max - |e(theta).u|)``
(``e``, ``n``: heading and its normal; ``u``: the command), so that commands near full speed do
not saturate where some ``l`` in the bounds would not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

import nidmpc._core as core
from nidmpc.robotarium._arrays import FloatArray
from nidmpc.robotarium.transformations import (
    PmpcMapping,
    PmpcSettings,
    nid_si_to_uni,
)

__all__ = ["SafePmpcMapping", "SafePmpcSettings", "feasibility_floor", "nearest_distance"]


@dataclass(frozen=True)
class SafePmpcSettings(PmpcSettings):
    """:class:`PmpcSettings` plus the guard band and the feasibility floor.

    ``fixed_l`` (m): the fixed mapping whose safety is kept (rps's 0.05 m); ``safety_radius``
    (m): the script's barrier radius (rps's SI barrier: 0.15 m); ``margin`` (m);
    ``guard_distance`` (m, ``None``: ``safety_radius + 2 l_max + margin``): body distance below
    which the fixed mapping is used exactly; ``guard_ramp`` (m): over this much more distance
    ``l`` may leave ``fixed_l`` up to the bounds (``0``: none); ``guard``: apply the band at all;
    ``feasibility_floor``: keep ``l`` at or above the floor (it rises at once, without
    compensation, when the rate limit would not let it follow); ``stop_speed`` (m/s, ``None``:
    no such edge): for commands at least this fast ``l`` moves towards no less than
    ``fixed_l``; below it, that edge falls linearly to ``l_min`` as the command fades to zero.
    """

    fixed_l: float = 0.05
    safety_radius: float = 0.15
    margin: float = 0.05
    guard_distance: float | None = None
    guard_ramp: float = 0.3
    guard: bool = True
    feasibility_floor: bool = True
    stop_speed: float | None = 0.02

    def __post_init__(self) -> None:
        super().__post_init__()
        low, high = self.l_bounds
        if not low <= self.fixed_l <= high:
            raise ValueError(f"fixed_l = {self.fixed_l!r}: expected within l_bounds {low, high}")
        for name in ("safety_radius", "margin", "guard_ramp"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} = {value!r}: expected a finite number >= 0")
        if self.stop_speed is not None and not (
            np.isfinite(self.stop_speed) and self.stop_speed > 0.0
        ):
            raise ValueError(f"stop_speed = {self.stop_speed!r}: expected a number > 0 or None")
        if self.guard_distance is not None and not (
            np.isfinite(self.guard_distance) and self.guard_distance >= 0.0
        ):
            raise ValueError(f"guard_distance = {self.guard_distance!r}: expected >= 0")

    @property
    def inner_distance(self) -> float:
        """Body distance (m) below which the fixed mapping is used exactly."""
        if self.guard_distance is not None:
            return self.guard_distance
        return self.safety_radius + 2.0 * self.l_bounds[1] + self.margin


def nearest_distance(poses: FloatArray) -> FloatArray:
    """Each robot's distance (m) to the nearest other robot's centre, ``(N,)`` (inf alone):
    the least ``hypot`` over the others, to the last bit.

    The squared distances find the candidates; ``hypot`` is taken only of the pairs within
    rounding of each robot's least square (a relative ``1e-9``, far above the few ulps that
    the squares and ``hypot`` may each be off), not of all ``N^2``.
    """
    n = poses.shape[1]
    if n < 2:
        return np.full(n, np.inf)
    dx = poses[0][:, None] - poses[0][None, :]
    dy = poses[1][:, None] - poses[1][None, :]
    squared = dx * dx + dy * dy
    np.fill_diagonal(squared, np.inf)
    rows, cols = np.nonzero(squared <= squared.min(axis=1, keepdims=True) * (1.0 + 1e-9))
    out = np.full(n, np.inf)
    np.minimum.at(out, rows, np.hypot(dx[rows, cols], dy[rows, cols]))
    return out


def feasibility_floor(
    dxi: FloatArray, poses: FloatArray, robot: core.RobotProfile, bounds: tuple[float, float]
) -> FloatArray:
    """The smallest ``l`` in ``bounds`` (m) whose NID command keeps both wheels within
    ``robot.wheel_speed_limit``; the upper bound where none does. ``(N,)``.

    Wheels ``(v -+ w l_w/2) / r_w`` with ``v = e.u`` and ``w = n.u / l``: both within
    ``w_max`` iff ``|v| + |n.u| l_w / (2 l) <= r_w w_max``.
    """
    c, s = np.cos(poses[2]), np.sin(poses[2])
    along = np.abs(c * dxi[0] + s * dxi[1])
    lateral = np.abs(-s * dxi[0] + c * dxi[1])
    spare = robot.wheel_radius * robot.wheel_speed_limit - along
    with np.errstate(divide="ignore", invalid="ignore"):
        need = np.where(spare > 0.0, 0.5 * robot.base_length * lateral / spare, np.inf)
    return np.clip(np.where(lateral == 0.0, bounds[0], need), bounds[0], bounds[1])


class SafePmpcMapping(PmpcMapping):
    """:class:`PmpcMapping` with the guard band and the feasibility floor of the settings.

    ``last_guarded`` (N,) says which robots used the fixed mapping exactly in the last call,
    ``last_forced`` which had ``l`` set without compensation (entering the band, or rising to the
    floor), ``last_floor`` the floor (m).
    """

    settings: SafePmpcSettings

    def __init__(
        self,
        robot: core.RobotProfile,
        settings: SafePmpcSettings,
        number_of_robots: int | None = None,
    ) -> None:
        super().__init__(robot, settings, number_of_robots)
        self.last_guarded = np.zeros(0, dtype=bool)
        self.last_forced = np.zeros(0, dtype=bool)
        self.last_floor = np.zeros(0)
        self._start_fixed = True

    def _ensure(self, count: int) -> None:
        fresh = self._l.size == 0
        super()._ensure(count)
        if fresh:
            # Start on the fixed mapping: the first points are the fixed mapping's.
            self._l[:] = self.settings.fixed_l
            self._target = self._l.copy()

    def band(self, poses: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The interval ``[low, high]`` (m, each ``(N,)``) each robot's ``l`` must lie in."""
        st = self.settings
        low_bound, high_bound = st.l_bounds
        n = poses.shape[1]
        if not st.guard:
            return np.full(n, low_bound), np.full(n, high_bound)
        distance = nearest_distance(poses)
        if st.guard_ramp > 0.0:
            share = np.clip((distance - st.inner_distance) / st.guard_ramp, 0.0, 1.0)
        else:
            share = (distance >= st.inner_distance).astype(np.float64)
        reach = max(high_bound - st.fixed_l, st.fixed_l - low_bound)
        low = np.maximum(low_bound, st.fixed_l - share * reach)
        high = np.minimum(high_bound, st.fixed_l + share * reach)
        return low, high

    def stop_edge(self, dxi: FloatArray) -> FloatArray:
        """The lowest ``l`` (m, ``(N,)``) PMPC may move towards for the command ``dxi`` (2, N):
        ``fixed_l`` for ``|dxi| >= stop_speed``, falling linearly to ``l_min`` as ``|dxi|``
        falls to zero."""
        st = self.settings
        low_bound = st.l_bounds[0]
        if st.stop_speed is None:
            return np.full(dxi.shape[1], low_bound)
        fade = np.clip(1.0 - np.hypot(dxi[0], dxi[1]) / st.stop_speed, 0.0, 1.0)
        edge: FloatArray = st.fixed_l - fade * (st.fixed_l - low_bound)
        return edge

    def si_to_uni_dyn(self, dxi: ArrayLike, poses: ArrayLike) -> FloatArray:
        """Choose each robot's ``l`` by PMPC, inside the guard band and above the floor, then
        map ``dxi`` (2, N) by the NID; ``[v; w]`` (2, N)."""
        st = self.settings
        u, x, active, previous_l = self._plan(dxi, poses)
        low, high = self.band(x)
        floor = (
            feasibility_floor(u, x, self.robot, st.l_bounds)
            if st.feasibility_floor
            else np.full(x.shape[1], st.l_bounds[0])
        )
        self.last_floor = floor
        lowest = np.maximum(floor, self.stop_edge(u))
        target = np.clip(np.maximum(self._target, np.where(active, lowest, 0.0)), low, high)
        moved = self._move(previous_l, target, u, x)
        # Rise to the floor at once where the rate limit lags (no compensation: the point moves
        # forwards by the rise; the body does not move for it).
        rise = active & (moved < np.minimum(floor, high))
        moved = np.where(rise, np.minimum(floor, high), moved)
        inside = np.clip(moved, low, high)
        forced = rise | (inside != moved)
        self._l = inside
        guarded = high <= low
        self.last_forced = forced
        self.last_guarded = guarded
        dxu = nid_si_to_uni(u, x, self._l)
        if st.compensate:
            # Never inside the guard distance: there the commands are the fixed mapping's.
            step = np.where(forced | guarded, 0.0, self._l - previous_l)
            dxu[0] -= step / self.robot.period
        limit = st.angular_velocity_limit
        dxu[1] = np.clip(dxu[1], -limit, limit)
        return dxu
