"""Go to a goal pose: the polar-coordinates law of Aicardi et al. (the Robotarium's pose
controller)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

import nidmpc
from nidmpc._types import BoolArray, FloatArray
from nidmpc.control.base import Controller, ControlOutput, as_poses

__all__ = ["GoToPose"]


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
        goal_array = as_poses(goals)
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
        array = as_poses(poses, self.count)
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
