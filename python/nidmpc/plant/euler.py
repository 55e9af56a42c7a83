"""The Robotarium simulators' plant: one forward-Euler step of the unicycle per control period.

rps (classic and 2.1) moves its robots so: the wheel speeds give ``(v, w)`` (Sec. II,
:func:`nidmpc.plant.sim.unicycle_from_wheel_rows`), then ``x += T v cos(theta)``,
``y += T v sin(theta)``, ``theta += T w``, and ``theta`` is wrapped to ``(-pi, pi]`` with
``atan2``. The plant applies the wheel speeds it is given (the loop's tick has saturated them, as
rps does before it integrates) and reports exact poses. Like :mod:`nidmpc.plant.sim` it uses
neither ``nidmpc._core`` nor the controller's maps.

rps 2.1 rounds ``(T v) cos(theta)``, classic rps ``(T cos(theta)) v``; ``heading_first`` picks
classic's, so that each façade moves its robots to the last bit as the library it stands for.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from nidmpc._types import FloatArray
from nidmpc.plant.sim import PlantProfile, ProfileLike, unicycle_from_wheel_rows

__all__ = ["EulerPlant"]


class EulerPlant:
    """N robots moved by forward Euler, one ``profile.period`` per :meth:`step` (a
    :class:`nidmpc.plant.base.SteppedPlant`).

    ``poses`` (N, 3) the start poses ``[x, y, theta]`` (m, m, rad), kept as given until the first
    step; ``heading_first``: round as classic rps (see the module's text).
    """

    def __init__(
        self, profile: ProfileLike, poses: ArrayLike, *, heading_first: bool = False
    ) -> None:
        """Place the robots; ValueError for a bad pose table."""
        starts = np.array(poses, dtype=np.float64)
        if starts.ndim != 2 or starts.shape[1] != 3 or starts.shape[0] < 1:
            raise ValueError(f"poses has shape {starts.shape}: expected (N, 3) [x, y, theta]")
        if not np.all(np.isfinite(starts)):
            raise ValueError("poses has NaN or inf entries: expected finite [x, y, theta]")
        self.profile = PlantProfile.of(profile)
        self.heading_first = bool(heading_first)
        self._poses = starts.T.copy()  # (3, N): the rows the step works on

    @property
    def count(self) -> int:
        """Number of robots."""
        return int(self._poses.shape[1])

    def true_poses(self) -> FloatArray:
        """The poses (N, 3) (m, m, rad), a copy."""
        return self._poses.T.copy()

    def measure(self) -> FloatArray:
        """The poses (N, 3) as the tracker reports them: exact, as rps's."""
        return self.true_poses()

    def step(self, wheels: FloatArray) -> FloatArray:
        """Apply wheel speeds (N, 2) ``[left, right]`` (rad/s) for one period; return them."""
        table = np.asarray(wheels, dtype=np.float64)
        if table.shape != (self.count, 2) or not np.all(np.isfinite(table)):
            raise ValueError(
                f"wheels has shape {table.shape}: expected finite (N, 2) [left, right] (rad/s) "
                f"with N = {self.count}"
            )
        v, w = unicycle_from_wheel_rows(table, self.profile)
        period = self.profile.period
        p = self._poses
        if self.heading_first:
            p[0] += period * np.cos(p[2]) * v
            p[1] += period * np.sin(p[2]) * v
        else:
            distance = period * v
            p[0] += distance * np.cos(p[2])
            p[1] += distance * np.sin(p[2])
        p[2] += period * w
        p[2] = np.arctan2(np.sin(p[2]), np.cos(p[2]))
        return table.copy()
