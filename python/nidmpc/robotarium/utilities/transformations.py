"""``rps.utilities.transformations`` of rps 2.1, plus nidmpc's PMPC mappings.

Every public name of rps 2.1's module with its defaults and semantics (no clip on ``w`` in the
NID maps, unlike classic rps), and two factories of nidmpc's own:

- :func:`create_pmpc_si_to_uni_mapping`, in place of :func:`create_si_to_uni_mapping`: each
  robot's NID distance ``l`` chosen online by PMPC, kept at the fixed mapping's ``l`` near other
  robots (so a barrier certificate keeps its guarantee) and above the wheel-limit floor;
- :func:`create_pmpc_si_to_uni_dynamics`, in place of :func:`create_si_to_uni_dynamics` (and its
  backwards-motion variant): rps's heading map near other robots, the PMPC NID elsewhere.

Robot profile: rps 2.1's GTernal (``r_w`` 0.016 m, ``l_w`` 0.11 m, 0.2 m/s, 12.5 rad/s) unless
``robot=`` says otherwise. Arrays are column-major: ``dxi`` ``(2, N)``, ``states`` ``(3, N)``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

import nidmpc._core as core
from nidmpc.robotarium.safe_pmpc import SafePmpcMapping, SafePmpcSettings, nearest_distance
from nidmpc.robotarium.transformations import PmpcSiToUniDynamics, PmpcUniToSiStates

FloatArray = NDArray[np.float64]

__all__ = [
    "PmpcHeadingMap",
    "create_pmpc_si_to_uni_dynamics",
    "create_pmpc_si_to_uni_mapping",
    "create_si_to_uni_dynamics",
    "create_si_to_uni_dynamics_with_backwards_motion",
    "create_si_to_uni_mapping",
    "create_uni_to_si_mapping",
    "gternal",
]


def gternal() -> core.RobotProfile:
    """rps 2.1's robot, the GTernal: ``r_w`` 0.016 m, ``l_w`` 0.11 m, 0.2 m/s, 12.5 rad/s."""
    return core.RobotProfile(
        wheel_radius=0.016, base_length=0.11, max_speed=0.2, wheel_speed_limit=0.2 / 0.016
    )


def _number(name: str, value: object, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} = {value!r}: expected a number")
    number = float(value)
    if not (number >= 0.0 if allow_zero else number > 0.0) or np.isnan(number):
        raise ValueError(f"{name} = {value!r}: expected a number {'>=' if allow_zero else '>'} 0")
    return number


def _pair(dxi: ArrayLike, states: ArrayLike, first: str = "dxi") -> tuple[FloatArray, FloatArray]:
    u = np.asarray(dxi, dtype=np.float64)
    x = np.asarray(states, dtype=np.float64)
    if u.ndim != 2 or u.shape[0] != 2:
        raise ValueError(f"{first} has shape {u.shape}: expected (2, N)")
    if x.ndim != 2 or x.shape[0] != 3:
        raise ValueError(f"states has shape {x.shape}: expected (3, N)")
    if u.shape[1] != x.shape[1]:
        raise ValueError(f"{first} {u.shape} and states {x.shape}: expected the same N columns")
    return u, x


def _heading_map(u: FloatArray, x: FloatArray, gain: float, limit: float, back: bool) -> FloatArray:
    c, s = np.cos(x[2]), np.sin(x[2])
    along = c * u[0] + s * u[1]
    lateral = -s * u[0] + c * u[1]
    # Backwards: drive along the heading turned by pi when the command points behind (angle
    # outside (-pi/2, pi/2)); both components change sign, v does not.
    sign = np.where(back & ~(along > 0.0), -1.0, 1.0) if back else np.ones_like(along)
    v = gain * along
    angle = np.arctan2(sign * lateral, sign * (v if back else along))
    zero = (u[0] == 0.0) & (u[1] == 0.0)
    w = np.where(zero, 0.0, limit * angle / (0.5 * np.pi))
    return np.vstack((v, w))


def create_si_to_uni_dynamics(
    linear_velocity_gain: float = 1, angular_velocity_limit: float = np.pi
) -> Callable[[ArrayLike, ArrayLike], FloatArray]:
    """rps's heading map (not the NID): ``si_to_uni(dxi (2, N), states (3, N)) -> [v; w]``
    with ``v = gain e.dxi`` and ``w = limit atan2(n.dxi, e.dxi) / (pi/2)`` (``e``, ``n``: the
    heading and its left normal). A zero command gives ``[0; 0]``."""
    gain = _number("linear_velocity_gain", linear_velocity_gain)
    limit = _number("angular_velocity_limit", angular_velocity_limit, allow_zero=True)

    def si_to_uni(dxi: ArrayLike, states: ArrayLike) -> FloatArray:
        u, x = _pair(dxi, states)
        return _heading_map(u, x, gain, limit, back=False)

    return si_to_uni


def create_si_to_uni_dynamics_with_backwards_motion(
    linear_velocity_gain: float = 1, angular_velocity_limit: float = np.pi
) -> Callable[[ArrayLike, ArrayLike], FloatArray]:
    """As :func:`create_si_to_uni_dynamics`, but a robot whose heading is 90 degrees or more off
    the command drives backwards (turning towards the reversed heading)."""
    gain = _number("linear_velocity_gain", linear_velocity_gain)
    limit = _number("angular_velocity_limit", angular_velocity_limit, allow_zero=True)

    def si_to_uni(dxi: ArrayLike, states: ArrayLike) -> FloatArray:
        u, x = _pair(dxi, states)
        return _heading_map(u, x, gain, limit, back=True)

    return si_to_uni


def _nid_points(x: FloatArray, d: float) -> FloatArray:
    """NID points (2, N) of states (3, N) at distance ``d``, by the compiled map."""
    out: FloatArray = np.ascontiguousarray(core.nid_point(x.T, d).T)
    return out


def create_si_to_uni_mapping(
    projection_distance: float = 0.05,
) -> tuple[Callable[[ArrayLike, ArrayLike], FloatArray], Callable[[ArrayLike], FloatArray]]:
    """The NID with distance ``d`` (m): ``si_to_uni(dxi, states) -> [v; w]`` with
    ``v = e.dxi``, ``w = n.dxi / d`` (no clip), and ``uni_to_si_states(states) -> points``
    ``[x; y] + d [cos theta; sin theta]`` (2, N)."""
    d = _number("projection_distance", projection_distance)

    def si_to_uni(dxi: ArrayLike, states: ArrayLike) -> FloatArray:
        u, x = _pair(dxi, states)
        return np.ascontiguousarray(core.si_to_unicycle(x.T, u.T, d).T)

    def uni_to_si(states: ArrayLike) -> FloatArray:
        x = np.asarray(states, dtype=np.float64)
        if x.ndim != 2 or x.shape[0] != 3:
            raise ValueError(f"states has shape {x.shape}: expected (3, N)")
        return _nid_points(x, d)

    return si_to_uni, uni_to_si


def create_uni_to_si_mapping(
    projection_distance: float = 0.05,
) -> tuple[
    Callable[[ArrayLike, ArrayLike], FloatArray], Callable[[ArrayLike, ArrayLike], FloatArray]
]:
    """The inverse pair: ``uni_to_si(dxu (2, N), states (3, N)) -> dxi = R(theta) [v; d w]`` and
    ``si_to_uni(uni_states (3, N), si_states (2, N)) -> si_states - d [cos; sin]`` (2, N)."""
    d = _number("projection_distance", projection_distance)

    def uni_to_si(dxu: ArrayLike, states: ArrayLike) -> FloatArray:
        u, x = _pair(dxu, states, "dxu")
        return np.ascontiguousarray(core.unicycle_to_si(x.T, u.T, d).T)

    def si_to_uni(uni_states: ArrayLike, si_states: ArrayLike) -> FloatArray:
        p, x = _pair(si_states, uni_states, "si_states")
        offset = core.nid_point(np.ascontiguousarray(x.T), d).T - x[:2]  # d [cos; sin]
        return p - offset

    return uni_to_si, si_to_uni


def _settings(**overrides: Any) -> SafePmpcSettings:
    fields = set(SafePmpcSettings.__dataclass_fields__)
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise TypeError(f"unknown PMPC settings {unknown}: expected some of {sorted(fields)}")
    values: dict[str, Any] = {"angular_velocity_limit": np.inf}
    values.update(overrides)
    return SafePmpcSettings(**values)


def create_pmpc_si_to_uni_mapping(
    projection_distance: float = 0.05,
    *,
    robot: core.RobotProfile | None = None,
    number_of_robots: int | None = None,
    **settings: Any,
) -> tuple[PmpcSiToUniDynamics, PmpcUniToSiStates]:
    """:func:`create_si_to_uni_mapping` with each robot's ``l`` chosen online by PMPC.

    ``projection_distance`` (m): the fixed mapping it replaces; near other robots (body
    distance below ``safety_radius + 2 l_max + margin``, 0.15 + 0.2 + 0.05 m by default) the
    commands are exactly that mapping's, and ``l`` leaves it only gradually over
    ``guard_ramp`` (0.3 m) beyond. ``robot``: the profile (default :func:`gternal`);
    ``settings``: fields of :class:`nidmpc.robotarium.safe_pmpc.SafePmpcSettings`
    (``beta``, ``l_bounds``, ``safety_radius``, ...). Both returned functions expose ``.l`` (m,
    per robot) and ``.mapping`` (``last_guarded``, ``last_forced``, ``last_floor``).
    """
    d = _number("projection_distance", projection_distance)
    options: dict[str, Any] = {"initial_l": d, "fixed_l": d}
    options.update(settings)
    mapping = SafePmpcMapping(
        robot if robot is not None else gternal(), _settings(**options), number_of_robots
    )
    return PmpcSiToUniDynamics(mapping), PmpcUniToSiStates(mapping)


class PmpcHeadingMap:
    """``si_to_uni(dxi (2, N), states (3, N)) -> [v; w]``: rps's heading map wherever its
    command is within the wheel limit, for robots within the guard distance of another and for
    commands behind the robot; the NID with PMPC's ``l`` (and its wheel-limit floor) for the
    others (commands ahead of the robot that the heading map would saturate). ``.l``: each
    robot's ``l`` (m); ``.mapping``: the :class:`SafePmpcMapping`."""

    def __init__(
        self,
        heading_map: Callable[[ArrayLike, ArrayLike], FloatArray],
        mapping: SafePmpcMapping,
        gain: float = 1.0,
    ) -> None:
        self.heading_map = heading_map
        self.mapping = mapping
        self.gain = gain
        self.last_heading = np.zeros(0, dtype=bool)
        """Which robots got the heading map in the last call."""

    @property
    def l(self) -> FloatArray:
        """Each robot's NID distance (m), ``(N,)``."""
        return self.mapping.l

    def __call__(self, dxi: ArrayLike, states: ArrayLike) -> FloatArray:
        u, x = _pair(dxi, states)
        nid = self.mapping.si_to_uni_dyn(self.gain * u, x)
        heading = self.heading_map(u, x)
        robot = self.mapping.robot
        feasible = np.abs(heading[0]) + 0.5 * robot.base_length * np.abs(heading[1]) <= (
            robot.wheel_radius * robot.wheel_speed_limit
        )
        near = nearest_distance(x) < self.mapping.settings.inner_distance
        ahead = np.cos(x[2]) * u[0] + np.sin(x[2]) * u[1] > 0.0
        # For a command behind the robot the heading map turns it on the spot (its wheels
        # clipped by the robot) faster than the NID, which spends wheel speed backing up; with
        # backwards motion it drives the robot backwards, where the NID would turn it round.
        use_nid = ~(near | feasible) & ahead
        heading[:, use_nid] = nid[:, use_nid]
        self.last_heading = ~use_nid
        return heading


def create_pmpc_si_to_uni_dynamics(
    linear_velocity_gain: float = 1,
    angular_velocity_limit: float = np.pi,
    *,
    backwards: bool = False,
    robot: core.RobotProfile | None = None,
    **settings: Any,
) -> PmpcHeadingMap:
    """A PMPC drop-in for :func:`create_si_to_uni_dynamics` (``backwards=True``: for
    :func:`create_si_to_uni_dynamics_with_backwards_motion`): near other robots (body distance
    below the guard distance, 0.4 m by default), wherever its command is within the wheel
    limit and for commands behind the robot, exactly the heading map the script asked for;
    elsewhere (commands ahead that it would saturate) the NID ``[e.u; n.u / l]`` of
    ``u = linear_velocity_gain dxi`` with ``l`` chosen by PMPC above the wheel-limit floor.
    ``settings``: fields of ``SafePmpcSettings``."""
    gain = _number("linear_velocity_gain", linear_velocity_gain)
    factory = (
        create_si_to_uni_dynamics_with_backwards_motion if backwards else create_si_to_uni_dynamics
    )
    heading = factory(gain, angular_velocity_limit)
    # The heading map's script steers the body, not a point: nothing to keep continuous, so no
    # compensation and no band (the heading map itself is the near-robot behaviour).
    options: dict[str, Any] = {"compensate": False, "guard": False}
    options.update(settings)
    mapping = SafePmpcMapping(robot if robot is not None else gternal(), _settings(**options))

    return PmpcHeadingMap(heading, mapping, gain)
