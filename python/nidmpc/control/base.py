"""What a controller is: poses ``(N, 3)``, time and an active mask in, :class:`ControlOutput` out.

Pure: a controller does no I/O and reads no clock; the loop (:mod:`nidmpc.loop`) paces it, sends
its output and logs it. A :class:`Controller` maps the robots' poses ``[x, y, theta]`` (m, m, rad)
and the time ``t`` (s) to unicycle inputs ``v`` (m/s), ``w`` (rad/s) per robot, plus what it chose
on the way (``l``, ``dt``, the reference) for the log. :class:`ControllerGroups` runs different
controllers on different robots of one fleet (static against PMPC side by side).

Every NID evaluation with one ``l`` per robot goes through :func:`nid_points` and
:func:`nid_to_unicycle`, which call the compiled maps (:func:`nidmpc.nid_point`,
:func:`nidmpc.si_to_unicycle`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from nidmpc import _core
from nidmpc._types import BoolArray, FloatArray

__all__ = [
    "ControlOutput",
    "Controller",
    "ControllerGroups",
    "as_poses",
    "nid_points",
    "nid_to_unicycle",
]


def as_poses(poses: ArrayLike, count: int | None = None) -> FloatArray:
    """``poses`` as a float64 array (N, 3) ``[x, y, theta]``; ValueError naming the shape."""
    array = np.asarray(poses, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"poses has shape {array.shape}: expected (N, 3) [x, y, theta]")
    if count is not None and array.shape[0] != count:
        raise ValueError(f"poses has {array.shape[0]} rows: expected {count}, one per robot")
    return array


def _per_robot(l: ArrayLike, count: int) -> FloatArray:
    ell: FloatArray = np.ascontiguousarray(
        np.broadcast_to(np.asarray(l, dtype=np.float64), (count,))
    )
    return ell


def nid_points(poses: ArrayLike, l: ArrayLike) -> FloatArray:
    """NID points ``x_si = [x, y] + l [cos theta, sin theta]`` (m, paper Eq. (4)), shape (N, 2).

    ``poses`` (N, 3); ``l`` a scalar or shape (N,) (m), one value per robot; a NaN ``l`` (a
    controller that uses no NID, such as go-to-pose) gives a NaN row.
    """
    array = as_poses(poses)
    ell = _per_robot(l, array.shape[0])
    points = np.full((array.shape[0], 2), np.nan)
    rows = np.isfinite(ell) & np.all(np.isfinite(array), axis=1)
    if np.any(rows):
        points[rows] = _core.nid_point(array[rows], ell[rows])
    return points


def nid_to_unicycle(
    poses: ArrayLike, u_si: ArrayLike, l: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """``(v, w) = R_l(theta)^-1 u_si`` (paper Eq. (9)) for every robot, each shape (N,).

    ``poses`` (N, 3), ``u_si`` (N, 2) (m/s), ``l`` scalar or (N,) (m, > 0).
    """
    array = as_poses(poses)
    u = np.asarray(u_si, dtype=np.float64).reshape(array.shape[0], 2)
    ell = _per_robot(l, array.shape[0])
    out = _core.si_to_unicycle(array, u, ell)
    return out[:, 0].copy(), out[:, 1].copy()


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
        as_poses(poses, self.count)

    @abstractmethod
    def compute(self, poses: FloatArray, t: float, active: BoolArray) -> ControlOutput:
        """Inputs for poses (N, 3) at time ``t`` (s); rows where ``active`` is False (a stale
        pose) are not sent, and the controller may leave them as they were. A robot the
        controller cannot serve this tick (its solver failed) gets a NaN ``v`` or ``w``: the loop
        stops that robot and runs the others."""

    def failure(self, index: int) -> str:
        """Why robot ``index`` last got no input (``""``: never, or not known)."""
        return ""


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
        array = as_poses(poses, self.count)
        for controller, rows in self.parts:
            controller.start(array[rows], t)

    def failure(self, index: int) -> str:
        """The failure of robot ``index`` as its part reports it."""
        for controller, rows in self.parts:
            hits = np.flatnonzero(rows == index)
            if hits.size:
                return controller.failure(int(hits[0]))
        return ""

    def compute(self, poses: FloatArray, t: float, active: BoolArray) -> ControlOutput:
        """Run every part on its robots and merge the outputs."""
        array = as_poses(poses, self.count)
        mask = np.asarray(active, dtype=bool)
        out = ControlOutput.blank(self.count)
        for controller, rows in self.parts:
            out.assign(rows, controller.compute(array[rows], t, mask[rows]))
        return out
