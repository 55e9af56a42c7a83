"""The paper's Sec. V tracker through the NID, with a static ``l`` or the PMPC choosing it online.

``u_si = k (r - x_si) + rdot``, ``(v, w) = R_l(theta)^-1 u_si``. Three modes
(:data:`TRACKER_MODES`):

- ``static``: ``l`` is the one-time selection ``l*`` of Sec. IV-C (Prop. 4) for ``alpha``;
- ``pmpc_paper``: the PMPC as the paper runs it: converged once at :meth:`ReferenceTracker.start`,
  then ``steps_per_tick`` steps of Alg. 1 (projected gradient descent with the fixed steps
  ``gamma``) per tick, warm-started. The start runs projected BFGS to convergence and then Alg. 1
  to its own termination from there: the same optimum as Alg. 1 alone from ``(l0, dt0)``, in far
  fewer sweeps (docs/paper-reproduction.md gives the figures);
- ``pmpc_converged``: projected BFGS to convergence (at most ``converged_iterations``) every tick.

All robots of a tracker are advanced by one :class:`nidmpc.FleetSolver` call per tick, which also
returns the tracking law's ``(v, w)`` (``FleetResult.v``, ``.w``).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

import nidmpc
from nidmpc._types import BoolArray, FloatArray
from nidmpc.control.base import Controller, ControlOutput, as_poses, nid_points, nid_to_unicycle
from nidmpc.control.references import Reference, ReferenceSet

__all__ = ["TRACKER_MODES", "ReferenceTracker", "tracker_mode"]

TRACKER_MODES = ("static", "pmpc_paper", "pmpc_converged")
"""Modes of :class:`ReferenceTracker`: the static ``l*``; PMPC as the paper runs it (converged at
the start, then one gradient step per tick); PMPC converged by projected BFGS every tick."""

_DEPRECATED_MODES = {"pmpc": "pmpc_paper"}


def tracker_mode(mode: str) -> str:
    """``mode`` checked against :data:`TRACKER_MODES`; ``pmpc`` is accepted, with a
    DeprecationWarning, as the old name of ``pmpc_paper``."""
    if mode in _DEPRECATED_MODES:
        new = _DEPRECATED_MODES[mode]
        warnings.warn(
            f"tracker mode {mode!r} is deprecated: use {new!r}", DeprecationWarning, stacklevel=3
        )
        return new
    if mode not in TRACKER_MODES:
        raise ValueError(f"mode = {mode!r}: expected one of {list(TRACKER_MODES)}")
    return mode


def _bounds(name: str, bounds: tuple[float, float]) -> tuple[float, float]:
    low, high = float(bounds[0]), float(bounds[1])
    if not (math.isfinite(low) and math.isfinite(high) and 0.0 < low < high):
        raise ValueError(f"{name} = {bounds!r}: expected 0 < lower < upper")
    return low, high


class ReferenceTracker(Controller):
    """The paper's tracker ``u_si = k (r - x_si) + rdot``, ``(v, w) = R_l(theta)^-1 u_si``.

    ``mode``: one of :data:`TRACKER_MODES` (see the module docstring). ``robot``:
    :class:`nidmpc.RobotProfile`; ``references``: one per robot; bounds on ``l`` (m) and ``dt``
    (s); ``beta`` the cost weight; ``gamma`` Alg. 1's fixed steps on ``l`` and ``dt``;
    ``tolerance`` Alg. 1's ``epsilon``; ``initial_iterations`` Alg. 1's iteration limit at the
    start; ``backend`` ``"rk4"`` or ``"cvodes"``. After :meth:`start`, :attr:`initial` holds the
    start's :class:`nidmpc.FleetResult` (None for ``static``).
    """

    def __init__(
        self,
        robot: nidmpc.RobotProfile,
        references: Sequence[Reference],
        *,
        mode: str = "pmpc_paper",
        beta: float = 0.01,
        alpha: float = 0.99,
        static_l: float | None = None,
        l_bounds: tuple[float, float] = (0.01, 0.5),
        dt_bounds: tuple[float, float] = (0.05, 5.0),
        gamma: tuple[float, float] = (0.001, 0.01),
        tolerance: float = 1e-4,
        steps_per_tick: int = 1,
        initial_iterations: int = 200_000,
        converged_iterations: int = 100,
        converged_tolerance: float = 1e-6,
        l0: float | None = None,
        dt0: float = 1.0,
        gain: float = 1.0,
        backend: str = "rk4",
        rk4_steps: int = 50,
        name: str | None = None,
    ) -> None:
        """Configure the tracker (see the class docstring); ValueError for a bad setting."""
        mode = tracker_mode(mode)
        super().__init__(mode if name is None else name, len(references))
        if steps_per_tick < 1 or converged_iterations < 1 or initial_iterations < 1:
            raise ValueError(
                "steps_per_tick, initial_iterations and converged_iterations must be >= 1"
            )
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
        self.initial: nidmpc.FleetResult | None = None
        self._online: nidmpc.FleetSolver | None = None
        self._result: nidmpc.FleetResult | None = None
        self._failures = [""] * self.count
        self._initial: nidmpc.FleetSolver | None = None
        self._l = np.full(self.count, self.static_l if mode == "static" else self.l0)
        self._dt = np.full(self.count, np.nan)
        if mode == "static":
            return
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
        solver: dict[str, Any] = {"backend": backend, "rk4_steps": rk4_steps}
        bfgs = nidmpc.SolverSettings(
            method=nidmpc.SolverMethod.projected_bfgs,
            tolerance=converged_tolerance,
            max_iterations=self.converged_iterations,
            **common,
        )
        self._initial = nidmpc.FleetSolver(problems, bfgs, **solver)
        if mode == "pmpc_converged":
            self._online = self._initial
            return

        def descent(iterations: int) -> nidmpc.SolverSettings:
            return nidmpc.SolverSettings(
                method=nidmpc.SolverMethod.gradient_descent,
                gamma_p=gamma[0],
                gamma_dt=gamma[1],
                tolerance=tolerance,
                max_iterations=iterations,
                **common,
            )

        self._online = nidmpc.FleetSolver(problems, descent(initial_iterations), **solver)

    def start(self, poses: FloatArray, t: float) -> None:
        """Converge the PMPC of every robot from ``(l0, dt0)`` at the first poses."""
        array = as_poses(poses, self.count)
        if self._initial is None or self._online is None:
            return
        first = self._initial.solve(array, t, l0=self.l0, dt0=self.dt0)
        if self._online is not self._initial:
            # Alg. 1 to its termination from BFGS's optimum; it warm-starts the online steps.
            first = self._online.solve(array, t, l0=np.asarray(first.l), dt0=np.asarray(first.dt))
        self.initial = first
        self._result = first
        self._l = np.asarray(first.l, dtype=np.float64).copy()
        self._dt = np.asarray(first.dt, dtype=np.float64).copy()

    def failure(self, index: int) -> str:
        """The last solver failure of robot ``index`` (``""`` if none so far)."""
        return self._failures[index]

    def _step(self, poses: FloatArray, t: float, iterations: int, active: BoolArray) -> BoolArray:
        """One fleet step of the ``active`` robots into :attr:`_result`; returns the mask of the
        robots whose solver failed this tick (the fleet reports them in ``failures`` and steps
        the others all the same), and keeps each one's reason for :meth:`failure`."""
        assert self._online is not None
        self._result = self._online.step(poses, t, max_iterations=iterations, active=active)
        failed = np.zeros(self.count, dtype=bool)
        status = self._result.status
        for index, reason in self._result.failures.items():
            failed[index] = True
            self._failures[index] = f"{nidmpc.SolverStatus(int(status[index])).name}: {reason}"
        return failed

    def compute(self, poses: FloatArray, t: float, active: BoolArray) -> ControlOutput:
        """One tick: the PMPC step for the active robots (with its ``(v, w)``), or the static
        NID map."""
        array = as_poses(poses, self.count)
        r, rdot = self.references.evaluate(t)
        out = ControlOutput.blank(self.count)
        out.reference, out.reference_rate = r, rdot
        if self._online is None:
            u_si = self.gain * (r - nid_points(array, self._l)) + rdot
            out.v, out.w = nid_to_unicycle(array, u_si, self._l)
        else:
            iterations = (
                self.steps_per_tick if self.mode == "pmpc_paper" else self.converged_iterations
            )
            mask = np.asarray(active, dtype=bool)
            failed = self._step(array, t, iterations, mask)
            result = self._result
            assert result is not None
            self._l = np.asarray(result.l, dtype=np.float64).copy()
            self._dt = np.asarray(result.dt, dtype=np.float64).copy()
            out.iterations = np.asarray(result.iterations, dtype=np.float64).copy()
            out.v = np.asarray(result.v, dtype=np.float64).copy()
            out.w = np.asarray(result.w, dtype=np.float64).copy()
            # A robot whose solver failed this tick gets no input: the loop stops it.
            out.v[failed] = np.nan
            out.w[failed] = np.nan
        out.l = self._l.copy()
        out.dt = self._dt.copy()
        return out
