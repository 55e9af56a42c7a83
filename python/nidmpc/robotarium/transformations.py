"""Drop-in replacements for ``rps.utilities.transformations``, plus an adaptive NID chosen by PMPC.

The factories have the call shapes of the Robotarium Python simulator (``rps``): arrays are
column-major, ``dxi`` is ``(2, N)`` single-integrator velocities (m/s), ``poses`` is ``(3, N)``
``[x; y; theta]`` (m, m, rad), ``dxu`` is ``(2, N)`` ``[v; w]`` (m/s, rad/s). Unlike ``rps``,
every function checks its arrays and raises :class:`ValueError` on wrong shapes, non-numeric
dtypes or non-finite values, and never writes into the caller's arrays.

The near-identity diffeomorphism (NID, paper Sec. II) with projection distance ``l``:
``x_si = [x, y] + l [cos theta, sin theta]``, ``v = cos(theta) dx + sin(theta) dy``,
``w = (-sin(theta) dx + cos(theta) dy) / l``, i.e. ``[v, w] = R_l(theta)^-1 dxi``.

:func:`create_pmpc_si_to_uni_mapping` returns the same pair of functions as
:func:`create_si_to_uni_mapping`, but every call chooses each robot's ``l`` (and PMPC horizon) by
nidmpc's :class:`nidmpc.FleetSolver`; ``docs/robotarium.md`` explains the formulation.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

import nidmpc._core as core
from nidmpc._types import BoolArray
from nidmpc.robotarium._arrays import FloatArray, as_columns, as_positive, require_same_count

__all__ = [
    "PmpcMapping",
    "PmpcSettings",
    "PmpcSiToUniDynamics",
    "PmpcUniToSiStates",
    "SiToUniDynamics",
    "SiToUniStates",
    "UniStates",
    "UniToSiDynamics",
    "create_pmpc_si_to_uni_mapping",
    "create_si_to_uni_dynamics",
    "create_si_to_uni_dynamics_with_backwards_motion",
    "create_si_to_uni_mapping",
    "create_uni_to_si_dynamics",
    "create_uni_to_si_mapping",
    "line_reference",
    "nid_si_to_uni",
]

IndexArray = NDArray[np.intp]

SiToUniDynamics = Callable[[ArrayLike, ArrayLike], FloatArray]
"""``si_to_uni_dyn(dxi (2, N), poses (3, N)) -> dxu (2, N)``."""
UniToSiDynamics = Callable[[ArrayLike, ArrayLike], FloatArray]
"""``uni_to_si_dyn(dxu (2, N), poses (3, N)) -> dxi (2, N)``."""
UniStates = Callable[[ArrayLike], FloatArray]
"""``uni_to_si_states(poses (3, N)) -> x_si (2, N)``."""
SiToUniStates = Callable[[ArrayLike, ArrayLike], FloatArray]
"""``si_to_uni_states(uni_states (3, N), si_states (2, N)) -> positions (2, N)``."""

POSES_ROWS = "x, y, theta (m, m, rad)"
DXI_ROWS = "x and y velocity of the single integrator (m/s)"
DXU_ROWS = "v (m/s) and w (rad/s)"
SI_ROWS = "x, y of the single-integrator point (m)"


def _poses(value: ArrayLike) -> FloatArray:
    return as_columns("poses", value, 3, POSES_ROWS)


def _limit(name: str, value: float) -> float:
    number = float(value)
    if math.isnan(number) or number <= 0.0:
        raise ValueError(f"{name} = {value!r}: expected a number > 0 (inf for no limit)")
    return number


def nid_si_to_uni(dxi: FloatArray, poses: FloatArray, l: FloatArray | float) -> FloatArray:
    """``[v; w] = R_l(theta)^-1 dxi`` column by column (paper Eq. (9)); ``l`` scalar or ``(N,)``.

    ``dxi`` ``(2, N)`` (m/s), ``poses`` ``(3, N)``; the column-major face of
    :func:`nidmpc.control.base.nid_to_unicycle` (the same compiled map, called directly: this
    is on the PMPC mapping's path), without validation (internal building block).
    """
    out: FloatArray = np.ascontiguousarray(core.si_to_unicycle(poses.T, dxi.T, l).T)
    return out


def _nid_points(poses: FloatArray, l: FloatArray | float) -> FloatArray:
    """NID points ``(2, N)`` of finite poses ``(3, N)`` and finite ``l`` (the compiled map of
    :func:`nidmpc.control.base.nid_points`, called directly)."""
    points: FloatArray = core.nid_point(poses.T, l).T
    return points


def create_si_to_uni_dynamics(
    linear_velocity_gain: float = 1.0, angular_velocity_limit: float = np.pi
) -> SiToUniDynamics:
    """rps's heading-based map from single-integrator to unicycle velocities (not the NID).

    ``v = gain * (component of dxi along the heading)``,
    ``w = limit * atan2(lateral component, v) / (pi/2)``, so ``|w| <= limit``
    (rad/s, finite). Returns ``si_to_uni_dyn(dxi (2, N), poses (3, N)) -> dxu (2, N)``.
    """
    gain = as_positive("linear_velocity_gain", linear_velocity_gain)
    limit = as_positive("angular_velocity_limit", angular_velocity_limit)

    def si_to_uni_dyn(dxi: ArrayLike, poses: ArrayLike) -> FloatArray:
        u = as_columns("dxi", dxi, 2, DXI_ROWS)
        x = _poses(poses)
        require_same_count("dxi", u, "poses", x)
        c, s = np.cos(x[2]), np.sin(x[2])
        along = c * u[0] + s * u[1]
        lateral = -s * u[0] + c * u[1]
        v = gain * along
        w = limit * np.arctan2(lateral, v) / (0.5 * np.pi)
        return np.vstack((v, w))

    return si_to_uni_dyn


def create_si_to_uni_dynamics_with_backwards_motion(
    linear_velocity_gain: float = 1.0, angular_velocity_limit: float = np.pi
) -> SiToUniDynamics:
    """As :func:`create_si_to_uni_dynamics`, but a robot whose heading is more than 90 degrees
    off ``dxi`` drives backwards (the rps v2 behaviour; classic rps ignored the flag).

    """
    gain = as_positive("linear_velocity_gain", linear_velocity_gain)
    limit = as_positive("angular_velocity_limit", angular_velocity_limit)

    def si_to_uni_dyn(dxi: ArrayLike, poses: ArrayLike) -> FloatArray:
        u = as_columns("dxi", dxi, 2, DXI_ROWS)
        x = _poses(poses)
        require_same_count("dxi", u, "poses", x)
        c, s = np.cos(x[2]), np.sin(x[2])
        along = c * u[0] + s * u[1]
        lateral = -s * u[0] + c * u[1]
        # Driving backwards is driving forwards with the heading turned by pi: both components
        # change sign, the turning rate does not.
        sign = np.where(along < 0.0, -1.0, 1.0)
        v = gain * along
        w = limit * np.arctan2(sign * lateral, sign * v) / (0.5 * np.pi)
        return np.vstack((v, w))

    return si_to_uni_dyn


def create_si_to_uni_mapping(
    projection_distance: float = 0.05, angular_velocity_limit: float = np.pi
) -> tuple[SiToUniDynamics, UniStates]:
    """The NID with a fixed projection distance ``l`` (m), as rps's function of the same name.

    Returns ``(si_to_uni_dyn, uni_to_si_states)``: ``si_to_uni_dyn(dxi (2, N), poses (3, N))``
    gives ``[v; w] = R_l(theta)^-1 dxi`` with ``w`` clipped to ``+-angular_velocity_limit``
    (rad/s; classic rps clips at pi, pass ``np.inf`` for the plain NID as in rps v2);
    ``uni_to_si_states(poses (3, N))`` gives the NID points ``[x, y] + l [cos theta, sin theta]``.
    """
    l = as_positive("projection_distance", projection_distance)
    limit = _limit("angular_velocity_limit", angular_velocity_limit)

    def si_to_uni_dyn(dxi: ArrayLike, poses: ArrayLike) -> FloatArray:
        u = as_columns("dxi", dxi, 2, DXI_ROWS)
        x = _poses(poses)
        require_same_count("dxi", u, "poses", x)
        dxu = np.ascontiguousarray(core.si_to_unicycle(x.T, u.T, l).T)
        dxu[1] = np.clip(dxu[1], -limit, limit)
        return dxu

    def uni_to_si_states(poses: ArrayLike) -> FloatArray:
        x = _poses(poses)
        return np.ascontiguousarray(core.nid_point(x.T, l).T)

    return si_to_uni_dyn, uni_to_si_states


def create_uni_to_si_dynamics(projection_distance: float = 0.05) -> UniToSiDynamics:
    """The inverse NID velocity map ``dxi = R_l(theta) [v; w]`` (classic rps).

    Returns ``uni_to_si_dyn(dxu (2, N), poses (3, N)) -> dxi (2, N)`` with
    ``dx = v cos(theta) - l w sin(theta)``, ``dy = v sin(theta) + l w cos(theta)``.
    """
    l = as_positive("projection_distance", projection_distance)

    def uni_to_si_dyn(dxu: ArrayLike, poses: ArrayLike) -> FloatArray:
        u = as_columns("dxu", dxu, 2, DXU_ROWS)
        x = _poses(poses)
        require_same_count("dxu", u, "poses", x)
        return np.ascontiguousarray(core.unicycle_to_si(x.T, u.T, l).T)

    return uni_to_si_dyn


def create_uni_to_si_mapping(
    projection_distance: float = 0.05,
) -> tuple[UniToSiDynamics, SiToUniStates]:
    """rps v2's pair ``(uni_to_si_dyn, si_to_uni_states)`` for the NID with distance ``l`` (m).

    ``uni_to_si_dyn`` is :func:`create_uni_to_si_dynamics`'s function;
    ``si_to_uni_states(uni_states (3, N), si_states (2, N))`` returns the robot positions
    ``si - l [cos theta, sin theta]`` (2, N) that put their NID points at ``si_states``.
    """
    l = as_positive("projection_distance", projection_distance)
    uni_to_si_dyn = create_uni_to_si_dynamics(l)

    def si_to_uni_states(uni_states: ArrayLike, si_states: ArrayLike) -> FloatArray:
        x = as_columns("uni_states", uni_states, 3, POSES_ROWS)
        p = as_columns("si_states", si_states, 2, SI_ROWS)
        require_same_count("uni_states", x, "si_states", p)
        return p - (_nid_points(x, l) - x[:2])

    return uni_to_si_dyn, si_to_uni_states


# --------------------------------------------------------------------------------------------
# PMPC mapping


LINE_OMEGA = 1e-6
"""Angular rate (rad/s) of the circle that stands in for a straight-line reference."""


def line_reference(anchor: ArrayLike, velocity: ArrayLike, omega: float = LINE_OMEGA) -> object:
    """A built-in reference that moves from ``anchor`` (m) with constant ``velocity`` (m/s).

    nidmpc's compiled references are ellipses; a circle of radius ``|velocity| / omega`` run at
    ``omega`` passes through ``anchor`` at ``t = 0`` with velocity exactly ``velocity``. Over a
    horizon ``T`` its velocity turns by ``omega T`` (1e-5 rad for 10 s at the default), which
    keeps the prediction in C++ (no Python call per integration step).
    """
    a = np.asarray(anchor, dtype=np.float64).reshape(2)
    u = np.asarray(velocity, dtype=np.float64).reshape(2)
    speed = float(np.hypot(u[0], u[1]))
    if speed == 0.0:
        return core.EllipseReference(
            a=0.0, b=0.0, omega=omega, center_x=float(a[0]), center_y=float(a[1])
        )
    # rdot(0) = radius * omega * [-sin(phase), cos(phase)] = velocity.
    phase = math.atan2(-float(u[0]), float(u[1]))
    radius = speed / omega
    return core.EllipseReference(
        a=radius,
        b=radius,
        omega=omega,
        phase=phase,
        center_x=float(a[0]) - radius * math.cos(phase),
        center_y=float(a[1]) - radius * math.sin(phase),
    )


@dataclass(frozen=True)
class PmpcSettings:
    """Settings of :func:`create_pmpc_si_to_uni_mapping`.

    ``beta``: the paper's weight in ``L = (1 - beta) ((l_w/r_w) w)^2 + beta l^2``;
    ``horizon_weight``: ``c`` in ``C(dt) = c / dt``; ``l_bounds`` (m) and ``dt_bounds`` (s): the box
    the solver projects onto; ``initial_l`` (m), ``initial_dt`` (s): the values before (and the
    warm start of) the first solve; ``iterations_per_tick``: solver steps per call once a robot has
    been solved (``None``: solve to ``tolerance`` every call, at most ``max_iterations``);
    ``min_speed`` (m/s): a robot commanded slower than this keeps its ``l`` (nothing to
    predict); ``max_l_rate`` (m/s, ``None``: no limit): how fast ``l`` may follow the solver's
    optimum; ``compensate``: drive the body by ``-(l - l_prev)`` along its heading over the tick
    so the NID point does not jump when ``l`` changes, and change ``l`` only as fast as the
    wheel-speed headroom allows (``docs/robotarium.md``); ``angular_velocity_limit`` (rad/s):
    clip on ``w`` as in rps classic (``inf``: none); ``method``, ``backend``, ``rk4_steps``: the
    solver and its sweeps; ``threads``: the solver's threads (default 1; 0: one per core, for a
    machine with cores to spare, since a second thread that waits for a core lengthens the
    call; the results do not depend on it; a mapping keeps its threads, so make it after any
    ``os.fork``).
    """

    beta: float = 0.9
    horizon_weight: float = 1.0
    l_bounds: tuple[float, float] = (0.01, 0.1)
    dt_bounds: tuple[float, float] = (0.05, 5.0)
    initial_l: float = 0.05
    initial_dt: float = 1.0
    iterations_per_tick: int | None = None
    max_iterations: int = 100
    tolerance: float = 1e-6
    min_speed: float = 1e-4
    max_l_rate: float | None = 0.05
    compensate: bool = True
    angular_velocity_limit: float = np.pi
    method: core.SolverMethod = core.SolverMethod.projected_bfgs
    backend: str = "rk4"
    rk4_steps: int = 50
    threads: int = 1

    def __post_init__(self) -> None:
        if not (0.0 < self.beta < 1.0):
            raise ValueError(f"beta = {self.beta!r}: expected 0 < beta < 1")
        as_positive("horizon_weight", self.horizon_weight)
        for name, (low, high) in (("l_bounds", self.l_bounds), ("dt_bounds", self.dt_bounds)):
            if not (math.isfinite(low) and math.isfinite(high) and 0.0 < low <= high):
                raise ValueError(
                    f"{name} = {(low, high)!r}: expected finite bounds 0 < lower <= upper"
                )
        if not (self.l_bounds[0] <= self.initial_l <= self.l_bounds[1]):
            raise ValueError(f"initial_l = {self.initial_l!r}: expected within l_bounds")
        if not (self.dt_bounds[0] <= self.initial_dt <= self.dt_bounds[1]):
            raise ValueError(f"initial_dt = {self.initial_dt!r}: expected within dt_bounds")
        if self.iterations_per_tick is not None and self.iterations_per_tick < 1:
            raise ValueError(
                f"iterations_per_tick = {self.iterations_per_tick!r}: expected >= 1 or None"
            )
        if self.max_iterations < 1:
            raise ValueError(f"max_iterations = {self.max_iterations!r}: expected >= 1")
        as_positive("tolerance", self.tolerance)
        if self.max_l_rate is not None:
            as_positive("max_l_rate", self.max_l_rate)
        if not (math.isfinite(self.min_speed) and self.min_speed >= 0.0):
            raise ValueError(f"min_speed = {self.min_speed!r}: expected a finite value >= 0")
        _limit("angular_velocity_limit", self.angular_velocity_limit)
        if self.backend not in ("rk4", "cvodes", "floor"):
            raise ValueError(f"backend = {self.backend!r}: expected 'rk4', 'cvodes' or 'floor'")
        if self.rk4_steps < 1:
            raise ValueError(f"rk4_steps = {self.rk4_steps!r}: expected >= 1")
        if isinstance(self.threads, bool) or not isinstance(self.threads, int) or self.threads < 0:
            raise ValueError(f"threads = {self.threads!r}: expected an int >= 0 (0: one per core)")

    def solver_settings(self, max_iterations: int) -> core.SolverSettings:
        """The :class:`nidmpc.SolverSettings` for one call with at most ``max_iterations``."""
        return core.SolverSettings(
            method=self.method,
            tolerance=self.tolerance,
            max_iterations=max_iterations,
            p_lower=[self.l_bounds[0]],
            p_upper=[self.l_bounds[1]],
            dt_lower=self.dt_bounds[0],
            dt_upper=self.dt_bounds[1],
        )


class PmpcMapping:
    """The state behind the two functions of :func:`create_pmpc_si_to_uni_mapping`.

    Holds each robot's current ``l`` (m) and horizon ``dt`` (s). The number of robots ``N`` is
    fixed by the first call (or by ``number_of_robots``); later calls must pass ``N`` columns.
    """

    def __init__(
        self,
        robot: core.RobotProfile,
        settings: PmpcSettings,
        number_of_robots: int | None = None,
    ) -> None:
        robot.validate()
        self.robot = robot
        self.settings = settings
        self._online = settings.solver_settings(
            settings.max_iterations
            if settings.iterations_per_tick is None
            else settings.iterations_per_tick
        )
        self._cold = settings.solver_settings(settings.max_iterations)
        # One FleetSolver per kind of solve (one when both take the same settings), made once N
        # is known: each call only replaces the robots' references and solves the moving ones.
        self._fleets: dict[bool, core.FleetSolver] = {}
        self._l = np.zeros(0)
        self._dt = np.zeros(0)
        self._solved = np.zeros(0, dtype=bool)
        self._target = np.zeros(0)
        self._warm = np.zeros(0)
        self.calls = 0
        """Number of ``si_to_uni_dyn`` calls."""
        self.failures = 0
        """Calls where a robot's solve failed (those robots kept their previous ``l``)."""
        self.failed_solves = 0
        """Robot solves that failed, over all calls (the result's status says why)."""
        self.last_result: core.FleetResult | None = None
        """The :class:`nidmpc.FleetResult` of the last solve (active robots only), or ``None``."""
        self.last_active = np.zeros(0, dtype=bool)
        """Which robots the last call solved for (command faster than ``min_speed``)."""
        self.last_solve_time = 0.0
        """Wall time (s) of the solver in the last call."""
        if number_of_robots is not None:
            self._ensure(int(number_of_robots))

    @property
    def number_of_robots(self) -> int | None:
        """``N`` once known, else ``None``."""
        return self._l.size if self._l.size else None

    @property
    def l(self) -> FloatArray:
        """Each robot's projection distance ``l`` (m), shape ``(N,)``: the one the last command
        was mapped with (``initial_l`` before any command). A copy."""
        return self._l.copy()

    @property
    def dt(self) -> FloatArray:
        """Each robot's PMPC horizon (s), shape ``(N,)``. A copy."""
        return self._dt.copy()

    @property
    def optimal_l(self) -> FloatArray:
        """The solver's ``l`` (m) of the last call, before the rate and wheel-headroom limits
        (``l`` follows it), shape ``(N,)``. A copy."""
        return self._target.copy()

    def _ensure(self, count: int) -> None:
        if count < 1:
            raise ValueError(f"number of robots = {count}: expected >= 1")
        if self._l.size == 0:
            self._l = np.full(count, self.settings.initial_l)
            self._dt = np.full(count, self.settings.initial_dt)
            self._solved = np.zeros(count, dtype=bool)
            self._target = self._l.copy()
            self._warm = self._l.copy()
            self.last_active = np.zeros(count, dtype=bool)
            self._fleets = self._make_fleets(count)
        elif self._l.size != count:
            raise ValueError(
                f"got {count} robots: this mapping was set up for {self._l.size} "
                "(create one mapping per Robotarium)"
            )

    def uni_to_si_states(self, poses: ArrayLike) -> FloatArray:
        """NID points ``[x, y] + l_i [cos theta, sin theta]`` (2, N) with each robot's ``l``."""
        x = _poses(poses)
        self._ensure(x.shape[1])
        return _nid_points(x, self._l)

    def _make_fleets(self, count: int) -> dict[bool, core.FleetSolver]:
        """The solvers of ``count`` robots: ``{cold: fleet}`` (one object for both kinds when
        they share their settings). Each robot's reference is replaced before every solve."""
        problem = core.TrackingProblem(
            self.robot,
            beta=self.settings.beta,
            horizon_weight=self.settings.horizon_weight,
            # The moving reference starts on the NID point, so r - x_si = 0 along the whole
            # prediction and the feedback gain only has to be positive; a tiny one keeps
            # u_si = dxi exactly even for a candidate l different from the current one.
            gain=1e-9,
            reference=line_reference([0.0, 0.0], [0.0, 0.0]),
        )

        def fleet(settings: core.SolverSettings) -> core.FleetSolver:
            return core.FleetSolver(
                problem,
                settings,
                count=count,
                threads=self.settings.threads,
                backend=self.settings.backend,
                rk4_steps=self.settings.rk4_steps,
            )

        cold = fleet(self._cold)
        same = self.settings.iterations_per_tick in (None, self.settings.max_iterations)
        return {True: cold, False: cold if same else fleet(self._online)}

    def _solve(self, x: FloatArray, u: FloatArray, rows: IndexArray, cold: bool) -> None:
        """Solve robots ``rows`` from their ``l`` and ``dt``, each against the line from its
        NID point with velocity ``dxi`` (:func:`line_reference`, built in C++), on the
        mapping's fleet: the result of each robot is that of a solver of its own."""
        if rows.size == 0:
            return
        index = rows
        fleet = self._fleets[cold]
        fleet.set_line_references(_nid_points(x, self._l).T, u.T, LINE_OMEGA, robots=index)
        result = fleet.solve(x.T, 0.0, self.initial_l(cold), self._dt, robots=index)
        self.record(index, result)

    def initial_l(self, cold: bool) -> FloatArray:
        """Where each robot's solve starts, ``(N,)`` (m): a robot solved before starts from its
        last optimum (the ``l`` it was mapped with may be held back from it by the rate, the
        wheel headroom or a guard band); a cold one from its ``l``."""
        return self._l if cold else self._warm

    def record(self, index: IndexArray, result: core.FleetResult) -> None:
        """Keep the result of robots ``index``' solve: the optimum ``l`` (the target and the
        next start) and ``dt``; a robot whose solve failed (its status says why) keeps both."""
        ok = np.asarray(result.status) < int(core.SolverStatus.no_solution)
        solved = np.asarray(result.l, dtype=np.float64)[ok]
        self._target[index[ok]] = solved
        self._warm[index[ok]] = solved
        self._dt[index[ok]] = np.asarray(result.dt, dtype=np.float64)[ok]
        self._solved[index[ok]] = True
        self.failed_solves += int(np.count_nonzero(~ok))
        self.last_result = result

    def _move(
        self, previous: FloatArray, target: FloatArray, u: FloatArray, x: FloatArray
    ) -> FloatArray:
        """The new l: from ``previous`` towards the solver's ``target``, at most ``max_l_rate``
        per second and, when compensating, only as fast as the spare wheel speed allows."""
        period = self.robot.period
        low = np.full_like(previous, -np.inf)
        high = np.full_like(previous, np.inf)
        if self.settings.max_l_rate is not None:
            low[:] = -self.settings.max_l_rate * period
            high[:] = self.settings.max_l_rate * period
        if self.settings.compensate:
            # |v| + |w| l_w / 2 <= r_w * limit keeps both wheels within the limit; |w| is largest
            # at the smaller of the two l, so the budget holds for any l between them.
            v0, w_worst = nid_si_to_uni(u, x, np.minimum(previous, target))
            w_worst = np.minimum(np.abs(w_worst), self.settings.angular_velocity_limit)
            speed = self.robot.wheel_radius * self.robot.wheel_speed_limit
            budget = np.maximum(speed - 0.5 * self.robot.base_length * w_worst, np.abs(v0))
            # v = v0 - dl / period must stay within [-budget, budget].
            low = np.maximum(low, (v0 - budget) * period)
            high = np.minimum(high, (v0 + budget) * period)
        return previous + np.clip(target - previous, low, high)

    def _plan(
        self, dxi: ArrayLike, poses: ArrayLike
    ) -> tuple[FloatArray, FloatArray, BoolArray, FloatArray]:
        """Validate ``dxi`` (2, N) and ``poses`` (3, N) and solve every moving robot's PMPC:
        its optimum goes to ``self._target`` (the current ``l`` where a solve failed). Returns
        ``(u, x, active, previous_l)``: the arrays, the robots that move, the ``l`` before."""
        u = as_columns("dxi", dxi, 2, DXI_ROWS)
        x = _poses(poses)
        require_same_count("dxi", u, "poses", x)
        self._ensure(x.shape[1])
        self.calls += 1
        active = np.hypot(u[0], u[1]) > self.settings.min_speed
        self.last_active = active
        previous_l = self._l.copy()
        self._target = self._l.copy()
        start = time.perf_counter()
        failed_before = self.failed_solves
        self._solve(x, u, np.flatnonzero(active & self._solved), cold=False)
        self._solve(x, u, np.flatnonzero(active & ~self._solved), cold=True)
        if self.failed_solves > failed_before:
            self.failures += 1
        self.last_solve_time = time.perf_counter() - start
        return u, x, active, previous_l

    def si_to_uni_dyn(self, dxi: ArrayLike, poses: ArrayLike) -> FloatArray:
        """Choose each robot's ``l`` by PMPC for the command ``dxi`` (2, N), then map it.

        Returns ``[v; w] = R_l(theta)^-1 dxi`` (2, N) with ``w`` clipped as in the settings.
        """
        u, x, _, previous_l = self._plan(dxi, poses)
        self._l = self._move(previous_l, self._target, u, x)
        dxu = nid_si_to_uni(u, x, self._l)
        if self.settings.compensate:
            # Keep the NID point continuous: the controller computed dxi for the point at the
            # previous l; moving the body by -(l - l_prev) along its heading puts the point at
            # the new l where the old one would be after the tick (to first order in the tick).
            dxu[0] -= (self._l - previous_l) / self.robot.period
        limit = self.settings.angular_velocity_limit
        dxu[1] = np.clip(dxu[1], -limit, limit)
        return dxu


class PmpcSiToUniDynamics:
    """``si_to_uni_dyn(dxi (2, N), poses (3, N)) -> dxu (2, N)`` with ``l`` chosen by PMPC.

    ``.l`` and ``.dt`` give each robot's current ``l`` (m) and horizon (s); ``.mapping`` is the
    shared :class:`PmpcMapping`.
    """

    def __init__(self, mapping: PmpcMapping) -> None:
        self.mapping = mapping

    def __call__(self, dxi: ArrayLike, poses: ArrayLike) -> FloatArray:
        return self.mapping.si_to_uni_dyn(dxi, poses)

    @property
    def l(self) -> FloatArray:
        """Each robot's ``l`` (m), shape ``(N,)``."""
        return self.mapping.l

    @property
    def dt(self) -> FloatArray:
        """Each robot's PMPC horizon (s), shape ``(N,)``."""
        return self.mapping.dt


class PmpcUniToSiStates:
    """``uni_to_si_states(poses (3, N)) -> x_si (2, N)`` with the ``l`` of the last command."""

    def __init__(self, mapping: PmpcMapping) -> None:
        self.mapping = mapping

    def __call__(self, poses: ArrayLike) -> FloatArray:
        return self.mapping.uni_to_si_states(poses)

    @property
    def l(self) -> FloatArray:
        """Each robot's ``l`` (m), shape ``(N,)``."""
        return self.mapping.l


def create_pmpc_si_to_uni_mapping(
    robot: core.RobotProfile | None = None,
    *,
    settings: PmpcSettings | None = None,
    number_of_robots: int | None = None,
    **overrides: object,
) -> tuple[PmpcSiToUniDynamics, PmpcUniToSiStates]:
    """Like :func:`create_si_to_uni_mapping`, with each robot's ``l`` chosen online by PMPC.

    ``robot``: the robot profile (default the GRITSbot X, as the Robotarium);
    ``settings``: a :class:`PmpcSettings`; keyword ``overrides`` replace single fields of it
    (``create_pmpc_si_to_uni_mapping(beta=0.95, l_bounds=(0.02, 0.1))``).

    Every ``si_to_uni_dyn(dxi, poses)`` call takes the command as the velocity of a reference
    that starts on each robot's NID point, predicts with ``u_si = dxi`` held over the horizon, and
    solves the paper's program (Sec. V) for ``l`` and ``dt`` for all robots in one
    :class:`nidmpc.FleetSolver` call. ``uni_to_si_states`` uses the ``l`` of the last command.
    Both returned functions expose ``.l`` (and ``.dt``) per robot.
    """
    base = settings if settings is not None else PmpcSettings()
    if overrides:
        fields = set(PmpcSettings.__dataclass_fields__)
        unknown = sorted(set(overrides) - fields)
        if unknown:
            raise TypeError(f"unknown PMPC settings {unknown}: expected some of {sorted(fields)}")
        values = {name: getattr(base, name) for name in fields}
        values.update(overrides)
        base = PmpcSettings(**values)
    mapping = PmpcMapping(
        robot if robot is not None else core.RobotProfile.gritsbot_x(), base, number_of_robots
    )
    return PmpcSiToUniDynamics(mapping), PmpcUniToSiStates(mapping)
