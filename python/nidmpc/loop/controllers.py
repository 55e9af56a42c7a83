"""Controllers the loop can run, all vectorised over the N robots of a fleet.

A :class:`Controller` maps the robots' poses ``(N, 3)`` ``[x, y, theta]`` (m, m, rad) and the time
``t`` (s) to unicycle inputs ``v`` (m/s), ``w`` (rad/s) per robot, plus what it chose on the way
(``l``, ``dt``, the reference) for the log. Provided:

- :class:`ReferenceTracker`: the paper's Sec. V tracker ``u_si = k (r - x_si) + rdot`` through the
  NID, with a static ``l`` (the one-time selection ``l*`` of Sec. IV-C) or the PMPC choosing ``l``
  and ``dt`` online for every robot in one :class:`nidmpc.FleetSolver` call per tick;
- :class:`GoToPose`: drive each robot to a goal pose (the polar-coordinates law of Aicardi et al.,
  the one the Robotarium's pose controller uses);
- :class:`SingleIntegratorController`: any function from NID-point positions ``(N, 2)`` to
  single-integrator velocities ``(N, 2)`` (a consensus or formation controller written for single
  integrators), mapped through the NID with a static ``l``;
- :class:`ControllerGroups`: different controllers on different robots of one fleet (for example
  static against PMPC side by side).
"""

from __future__ import annotations

import inspect
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

import nidmpc

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: A reference: an :class:`nidmpc.EllipseReference` (evaluated vectorised) or a callable
#: ``t -> (r, rdot)`` with arrays of shape (2,) (m, m/s).
Reference = Union["nidmpc.EllipseReference", Callable[[float], Any]]

#: A single-integrator controller: ``velocities(points (N, 2), t) -> (N, 2)`` (m, s -> m/s); a
#: function of the points alone is accepted too.
VelocityField = Callable[..., ArrayLike]

__all__ = [
    "TRACKER_MODES",
    "ControlOutput",
    "Controller",
    "ControllerGroups",
    "GoToPose",
    "Reference",
    "ReferenceSet",
    "ReferenceTracker",
    "SingleIntegratorController",
    "VelocityField",
    "consensus",
    "nid_points",
    "nid_to_unicycle",
]

TRACKER_MODES = ("static", "pmpc", "pmpc_converged")
"""Modes of :class:`ReferenceTracker`: the static ``l*``; PMPC as the paper runs it (converged at
the start, then one gradient step per tick); PMPC converged by projected BFGS every tick."""


def _poses(poses: ArrayLike, count: int | None = None) -> FloatArray:
    array = np.asarray(poses, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"poses has shape {array.shape}: expected (N, 3) [x, y, theta]")
    if count is not None and array.shape[0] != count:
        raise ValueError(f"poses has {array.shape[0]} rows: expected {count}, one per robot")
    return array


def nid_points(poses: ArrayLike, l: ArrayLike) -> FloatArray:
    """NID points ``x_si = [x, y] + l [cos theta, sin theta]`` (m), shape (N, 2).

    ``poses`` (N, 3); ``l`` a scalar or shape (N,) (m), one value per robot.
    """
    array = _poses(poses)
    ell = np.broadcast_to(np.asarray(l, dtype=np.float64), (array.shape[0],))
    theta = array[:, 2]
    return np.column_stack(
        [array[:, 0] + ell * np.cos(theta), array[:, 1] + ell * np.sin(theta)]
    ).astype(np.float64)


def nid_to_unicycle(
    poses: ArrayLike, u_si: ArrayLike, l: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """``(v, w) = R_l(theta)^-1 u_si`` (paper Eq. (9)) for every robot, each shape (N,).

    ``poses`` (N, 3), ``u_si`` (N, 2) (m/s), ``l`` scalar or (N,) (m, > 0). The same map as
    :func:`nidmpc.si_to_unicycle`, but with one ``l`` per robot.
    """
    array = _poses(poses)
    u = np.asarray(u_si, dtype=np.float64).reshape(array.shape[0], 2)
    ell = np.broadcast_to(np.asarray(l, dtype=np.float64), (array.shape[0],))
    c, s = np.cos(array[:, 2]), np.sin(array[:, 2])
    v = c * u[:, 0] + s * u[:, 1]
    w = (-s * u[:, 0] + c * u[:, 1]) / ell
    return v.astype(np.float64), w.astype(np.float64)


def consensus(points: FloatArray, t: float = 0.0) -> FloatArray:
    """The consensus law on the complete graph, ``u_i = sum_j (x_j - x_i)`` (m/s), shape (N, 2).

    An example of a controller written for single integrators; ``t`` is unused.
    """
    pts = np.asarray(points, dtype=np.float64)
    result: FloatArray = pts.sum(axis=0, keepdims=True) - pts.shape[0] * pts
    return result


@dataclass
class ControlOutput:
    """What a controller decided at one tick for its N robots, each array one entry per robot.

    ``v`` (m/s), ``w`` (rad/s): the unicycle inputs; ``l`` (m): the NID distance (NaN if none);
    ``dt`` (s): the PMPC horizon (NaN if none); ``reference``, ``reference_rate`` (N, 2) (m, m/s):
    the reference (the goal for go-to-pose; NaN if none); ``iterations``: solver iterations.
    """

    v: FloatArray
    w: FloatArray
    l: FloatArray
    dt: FloatArray
    reference: FloatArray
    reference_rate: FloatArray
    iterations: FloatArray

    @classmethod
    def blank(cls, count: int) -> ControlOutput:
        """Zero ``v``, ``w`` and iterations, NaN everywhere else, for ``count`` robots."""
        nan = np.full(count, np.nan)
        return cls(
            np.zeros(count),
            np.zeros(count),
            nan.copy(),
            nan.copy(),
            np.full((count, 2), np.nan),
            np.full((count, 2), np.nan),
            np.zeros(count),
        )

    def __len__(self) -> int:
        return int(self.v.shape[0])

    def assign(self, indices: NDArray[np.intp], part: ControlOutput) -> None:
        """Copy ``part`` (one entry per index) into the rows ``indices``."""
        for name in ("v", "w", "l", "dt", "reference", "reference_rate", "iterations"):
            getattr(self, name)[indices] = getattr(part, name)


class Controller(ABC):
    """Maps the poses of ``count`` robots and the time to unicycle inputs, once per tick."""

    def __init__(self, name: str, count: int) -> None:
        """Name the controller (used in logs and figures) and fix its number of robots."""
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ValueError(f"count = {count!r}: expected a positive number of robots")
        self.name = str(name)
        self.count = count

    def robot_names(self) -> list[str]:
        """The controller's name for each robot (a group gives each part's name)."""
        return [self.name] * self.count

    def start(self, poses: FloatArray, t: float) -> None:
        """Prepare from the first poses (N, 3) at time ``t`` (s); the PMPC converges here."""
        _poses(poses, self.count)

    @abstractmethod
    def compute(self, poses: FloatArray, t: float, active: BoolArray) -> ControlOutput:
        """Inputs for poses (N, 3) at time ``t`` (s); rows where ``active`` is False (a stale
        pose) are not sent, and the controller may leave them as they were."""


class ReferenceSet:
    """The references of N robots, evaluated at once.

    Ellipses are evaluated with NumPy over all robots; callables are called one by one.
    """

    def __init__(self, references: Sequence[Reference]) -> None:
        """Take one reference per robot."""
        if len(references) == 0:
            raise ValueError("references is empty: expected one per robot")
        self.references = list(references)
        ellipse = [isinstance(r, nidmpc.EllipseReference) for r in self.references]
        self._ellipse_rows = np.flatnonzero(ellipse)
        self._call_rows = np.flatnonzero(np.logical_not(ellipse))
        for index in self._call_rows:
            if not callable(self.references[index]):
                raise ValueError(
                    f"references[{index}] = {self.references[index]!r}: expected an "
                    "EllipseReference or a callable t -> (r, rdot)"
                )
        params = [
            (r.a, r.b, r.omega, r.phase, r.center_x, r.center_y)
            for r in self.references
            if isinstance(r, nidmpc.EllipseReference)
        ]
        table = np.asarray(params, dtype=np.float64).reshape(-1, 6)
        self._a, self._b, self._omega, self._phase, self._cx, self._cy = table.T

    def __len__(self) -> int:
        return len(self.references)

    def evaluate(self, t: float) -> tuple[FloatArray, FloatArray]:
        """``(r, rdot)`` at time ``t`` (s), each shape (N, 2) (m, m/s)."""
        n = len(self.references)
        r = np.empty((n, 2))
        rdot = np.empty((n, 2))
        if self._ellipse_rows.size:
            angle = self._omega * t + self._phase
            c, s = np.cos(angle), np.sin(angle)
            r[self._ellipse_rows, 0] = self._cx + self._a * c
            r[self._ellipse_rows, 1] = self._cy + self._b * s
            rdot[self._ellipse_rows, 0] = -self._a * self._omega * s
            rdot[self._ellipse_rows, 1] = self._b * self._omega * c
        for index in self._call_rows:
            value = self.references[index](t)
            r[index] = np.asarray(value[0], dtype=np.float64).reshape(2)
            rdot[index] = np.asarray(value[1], dtype=np.float64).reshape(2)
        return r, rdot


def _bounds(name: str, bounds: tuple[float, float]) -> tuple[float, float]:
    low, high = float(bounds[0]), float(bounds[1])
    if not (math.isfinite(low) and math.isfinite(high) and 0.0 < low < high):
        raise ValueError(f"{name} = {bounds!r}: expected 0 < lower < upper")
    return low, high


class ReferenceTracker(Controller):
    """The paper's tracker ``u_si = k (r - x_si) + rdot``, ``(v, w) = R_l(theta)^-1 u_si``.

    ``mode``: ``"static"`` uses ``l = static_l`` (default the one-time selection ``l*`` for
    ``alpha``, Prop. 4); ``"pmpc"`` is the paper's online PMPC: converged once at :meth:`start`
    (projected BFGS, which reaches Alg. 1's optimum in far fewer sweeps), then ``steps_per_tick``
    steps of Alg. 1 (projected gradient descent with ``gamma``) per tick, warm-started;
    ``"pmpc_converged"`` runs projected BFGS to convergence (at most ``converged_iterations``)
    every tick. All robots are advanced by one :class:`nidmpc.FleetSolver` call per tick.
    ``robot``: :class:`nidmpc.RobotProfile`; ``references``: one per robot; bounds on ``l`` (m)
    and ``dt`` (s); ``beta`` the cost weight; ``backend`` ``"rk4"`` or ``"cvodes"``.
    """

    def __init__(
        self,
        robot: nidmpc.RobotProfile,
        references: Sequence[Reference],
        *,
        mode: str = "pmpc",
        beta: float = 0.01,
        alpha: float = 0.99,
        static_l: float | None = None,
        l_bounds: tuple[float, float] = (0.01, 0.5),
        dt_bounds: tuple[float, float] = (0.05, 5.0),
        gamma: tuple[float, float] = (0.001, 0.01),
        tolerance: float = 1e-4,
        steps_per_tick: int = 1,
        converged_iterations: int = 100,
        l0: float | None = None,
        dt0: float = 1.0,
        gain: float = 1.0,
        backend: str = "rk4",
        rk4_steps: int = 50,
        name: str | None = None,
    ) -> None:
        """Configure the tracker (see the class docstring); ValueError for a bad setting."""
        if mode not in TRACKER_MODES:
            raise ValueError(f"mode = {mode!r}: expected one of {list(TRACKER_MODES)}")
        super().__init__(mode if name is None else name, len(references))
        if steps_per_tick < 1 or converged_iterations < 1:
            raise ValueError("steps_per_tick and converged_iterations must be >= 1")
        self.robot = robot
        self.mode = mode
        self.references = ReferenceSet(references)
        self.gain = float(gain)
        self.l_bounds = _bounds("l_bounds", l_bounds)
        self.dt_bounds = _bounds("dt_bounds", dt_bounds)
        self.static_l = (
            float(nidmpc.optimal_static_l(alpha, robot)) if static_l is None else float(static_l)
        )
        if not (math.isfinite(self.static_l) and self.static_l > 0):
            raise ValueError(f"static_l = {static_l!r}: expected a positive length (m)")
        self.steps_per_tick = int(steps_per_tick)
        self.converged_iterations = int(converged_iterations)
        self.l0 = min(
            max(self.static_l if l0 is None else float(l0), self.l_bounds[0]), self.l_bounds[1]
        )
        self.dt0 = min(max(float(dt0), self.dt_bounds[0]), self.dt_bounds[1])
        self._online: nidmpc.FleetSolver | None = None
        self._initial: nidmpc.FleetSolver | None = None
        self._l = np.full(self.count, self.static_l if mode == "static" else self.l0)
        self._dt = np.full(self.count, np.nan)
        if mode != "static":
            problems = [
                nidmpc.TrackingProblem(robot, beta=beta, gain=gain, reference=reference)
                for reference in self.references.references
            ]
            common: dict[str, Any] = {
                "p_lower": [self.l_bounds[0]],
                "p_upper": [self.l_bounds[1]],
                "dt_lower": self.dt_bounds[0],
                "dt_upper": self.dt_bounds[1],
            }
            bfgs = nidmpc.SolverSettings(
                method=nidmpc.SolverMethod.projected_bfgs,
                tolerance=1e-6,
                max_iterations=self.converged_iterations,
                **common,
            )
            self._initial = nidmpc.FleetSolver(problems, bfgs, backend=backend, rk4_steps=rk4_steps)
            if mode == "pmpc":
                descent = nidmpc.SolverSettings(
                    method=nidmpc.SolverMethod.gradient_descent,
                    gamma_p=gamma[0],
                    gamma_dt=gamma[1],
                    tolerance=tolerance,
                    max_iterations=2000,
                    **common,
                )
                self._online = nidmpc.FleetSolver(
                    problems, descent, backend=backend, rk4_steps=rk4_steps
                )
            else:
                self._online = self._initial

    def start(self, poses: FloatArray, t: float) -> None:
        """Converge the PMPC of every robot from ``(l0, dt0)`` at the first poses."""
        array = _poses(poses, self.count)
        if self._initial is None or self._online is None:
            return
        first = self._initial.solve(array, t, l0=self.l0, dt0=self.dt0)
        if self._online is not self._initial:
            first = self._online.solve(array, t, l0=np.asarray(first.l), dt0=np.asarray(first.dt))
        self._l = np.asarray(first.l, dtype=np.float64).copy()
        self._dt = np.asarray(first.dt, dtype=np.float64).copy()

    def compute(self, poses: FloatArray, t: float, active: BoolArray) -> ControlOutput:
        """One tick: the PMPC step for the active robots, then the NID map for all."""
        array = _poses(poses, self.count)
        r, rdot = self.references.evaluate(t)
        out = ControlOutput.blank(self.count)
        out.reference, out.reference_rate = r, rdot
        if self._online is not None:
            iterations = self.steps_per_tick if self.mode == "pmpc" else self.converged_iterations
            result = self._online.step(
                array, t, max_iterations=iterations, active=np.asarray(active, dtype=bool)
            )
            self._l = np.asarray(result.l, dtype=np.float64).copy()
            self._dt = np.asarray(result.dt, dtype=np.float64).copy()
            out.iterations = np.asarray(result.iterations, dtype=np.float64).copy()
        x_si = nid_points(array, self._l)
        u_si = self.gain * (r - x_si) + rdot
        out.v, out.w = nid_to_unicycle(array, u_si, self._l)
        out.l = self._l.copy()
        out.dt = self._dt.copy()
        return out


class GoToPose(Controller):
    """Drive each robot to its goal pose ``[x, y, theta]`` (m, m, rad), shape (N, 3).

    The Lyapunov law of Aicardi et al. (1995), as in the Robotarium's pose controller: with the
    distance ``e``, the bearing ``theta_a`` of the goal seen from the robot (goal frame) and the
    heading error ``alpha = theta_a - phi``, ``v = gamma e cos(alpha)`` and
    ``w = k alpha + gamma cos(alpha) sin(alpha)/alpha (alpha + h theta_a)``. ``v`` is limited
    to ``robot.max_speed``; a robot within ``position_tolerance`` (m) and ``angle_tolerance``
    (rad) of its goal is held still. The reference logged is the goal's position.
    """

    def __init__(
        self,
        robot: nidmpc.RobotProfile,
        goals: ArrayLike,
        *,
        approach_gain: float = 1.0,
        angle_gain: float = 2.7,
        heading_gain: float = 1.0,
        position_tolerance: float = 0.01,
        angle_tolerance: float = 0.05,
        name: str = "goto",
    ) -> None:
        """Set the goals (N, 3) and gains."""
        goal_array = _poses(goals)
        super().__init__(name, goal_array.shape[0])
        self.robot = robot
        self.goals = goal_array.copy()
        self.approach_gain = float(approach_gain)
        self.angle_gain = float(angle_gain)
        self.heading_gain = float(heading_gain)
        self.position_tolerance = float(position_tolerance)
        self.angle_tolerance = float(angle_tolerance)

    def compute(self, poses: FloatArray, t: float, active: BoolArray) -> ControlOutput:
        """The pose-control law for every robot."""
        array = _poses(poses, self.count)
        goal = self.goals
        cg, sg = np.cos(goal[:, 2]), np.sin(goal[:, 2])
        dx, dy = array[:, 0] - goal[:, 0], array[:, 1] - goal[:, 1]
        # Robot position and heading in the goal frame.
        gx, gy = cg * dx + sg * dy, -sg * dx + cg * dy
        phi = np.angle(np.exp(1j * (array[:, 2] - goal[:, 2])))
        e = np.hypot(gx, gy)
        bearing = np.arctan2(-gy, -gx)
        alpha = np.angle(np.exp(1j * (bearing - phi)))
        ca = np.cos(alpha)
        sinc = np.sinc(alpha / np.pi)  # sin(alpha)/alpha
        v = self.approach_gain * e * ca
        w = self.angle_gain * alpha + self.approach_gain * ca * sinc * (
            alpha + self.heading_gain * bearing
        )
        v = np.clip(v, -self.robot.max_speed, self.robot.max_speed)
        arrived = (e < self.position_tolerance) & (np.abs(phi) < self.angle_tolerance)
        out = ControlOutput.blank(self.count)
        out.v = np.where(arrived, 0.0, v)
        out.w = np.where(arrived, 0.0, w)
        out.reference = goal[:, :2].copy()
        out.reference_rate = np.zeros((self.count, 2))
        return out


def _takes_time(function: VelocityField) -> bool:
    try:
        parameters = inspect.signature(function).parameters.values()
    except (TypeError, ValueError):
        return True
    positional = [
        p
        for p in parameters
        if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD, p.VAR_POSITIONAL)
    ]
    return len(positional) >= 2 or any(p.kind == p.VAR_POSITIONAL for p in positional)


class SingleIntegratorController(Controller):
    """Any single-integrator controller, run on differential-drive robots through the NID.

    ``velocities(points, t)`` (or ``velocities(points)``) maps the NID points ``x_si`` of all
    robots, shape (N, 2) (m), to single-integrator velocities ``u_si``, shape (N, 2) (m/s). The NID
    with ``l`` (default ``l*`` for ``alpha``) turns them into ``(v, w)``; the NID point then moves
    exactly with ``u_si`` (until the wheels saturate).
    """

    def __init__(
        self,
        robot: nidmpc.RobotProfile,
        count: int,
        velocities: VelocityField,
        *,
        l: float | None = None,
        alpha: float = 0.99,
        name: str | None = None,
    ) -> None:
        """Wrap ``velocities`` for ``count`` robots."""
        if not callable(velocities):
            raise ValueError(f"velocities = {velocities!r}: expected a callable")
        label = name if name is not None else getattr(velocities, "__name__", "single_integrator")
        super().__init__(label, count)
        self.robot = robot
        self.velocities = velocities
        self._with_time = _takes_time(velocities)
        self.l = float(nidmpc.optimal_static_l(alpha, robot)) if l is None else float(l)
        if not (math.isfinite(self.l) and self.l > 0):
            raise ValueError(f"l = {l!r}: expected a positive length (m)")

    def compute(self, poses: FloatArray, t: float, active: BoolArray) -> ControlOutput:
        """Evaluate the velocity field at the NID points and map it through the NID."""
        array = _poses(poses, self.count)
        points = nid_points(array, self.l)
        raw = self.velocities(points, t) if self._with_time else self.velocities(points)
        u_si = np.asarray(raw, dtype=np.float64)
        if u_si.shape != (self.count, 2):
            raise ValueError(
                f"{self.name} returned shape {u_si.shape}: expected ({self.count}, 2) (m/s)"
            )
        out = ControlOutput.blank(self.count)
        out.v, out.w = nid_to_unicycle(array, u_si, self.l)
        out.l = np.full(self.count, self.l)
        return out


class ControllerGroups(Controller):
    """Several controllers on disjoint sets of robots of one fleet, run as one controller.

    ``parts`` holds ``(controller, robot indices)`` pairs covering ``0 .. N-1`` exactly once.
    """

    def __init__(self, parts: Sequence[tuple[Controller, Sequence[int]]]) -> None:
        """Check that the parts cover every robot exactly once."""
        indices = [np.asarray(list(rows), dtype=np.intp) for _, rows in parts]
        every = np.concatenate(indices) if indices else np.zeros(0, dtype=np.intp)
        count = int(every.size)
        if count == 0 or sorted(every.tolist()) != list(range(count)):
            raise ValueError(
                f"parts cover robots {sorted(every.tolist())}: expected each of 0..N-1 once"
            )
        for (controller, _), rows in zip(parts, indices):
            if controller.count != rows.size:
                raise ValueError(
                    f"{controller.name} has {controller.count} robots but {rows.size} indices"
                )
        super().__init__("+".join(c.name for c, _ in parts), count)
        self.parts = [(controller, rows) for (controller, _), rows in zip(parts, indices)]

    def robot_names(self) -> list[str]:
        """Each robot's controller name."""
        names = [""] * self.count
        for controller, rows in self.parts:
            for row, name in zip(rows.tolist(), controller.robot_names()):
                names[row] = name
        return names

    def start(self, poses: FloatArray, t: float) -> None:
        """Start every part on its robots."""
        array = _poses(poses, self.count)
        for controller, rows in self.parts:
            controller.start(array[rows], t)

    def compute(self, poses: FloatArray, t: float, active: BoolArray) -> ControlOutput:
        """Run every part on its robots and merge the outputs."""
        array = _poses(poses, self.count)
        mask = np.asarray(active, dtype=bool)
        out = ControlOutput.blank(self.count)
        for controller, rows in self.parts:
            out.assign(rows, controller.compute(array[rows], t, mask[rows]))
        return out
