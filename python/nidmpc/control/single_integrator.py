"""Any single-integrator controller (consensus, formation, ...) run through the NID with a
static l."""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

import nidmpc
from nidmpc._types import BoolArray, FloatArray
from nidmpc.control.base import Controller, ControlOutput, as_poses, nid_points, nid_to_unicycle

__all__ = ["SingleIntegratorController", "VelocityField", "consensus"]

#: A single-integrator controller: ``velocities(points (N, 2), t) -> (N, 2)`` (m, s -> m/s); a
#: function of the points alone is accepted too.
VelocityField = Callable[..., ArrayLike]


def consensus(points: FloatArray, t: float = 0.0) -> FloatArray:
    """The consensus law on the complete graph, ``u_i = sum_j (x_j - x_i)`` (m/s), shape (N, 2).

    An example of a controller written for single integrators; ``t`` is unused.
    """
    pts = np.asarray(points, dtype=np.float64)
    result: FloatArray = pts.sum(axis=0, keepdims=True) - pts.shape[0] * pts
    return result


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
        array = as_poses(poses, self.count)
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
