"""``rps.utilities.controllers`` of rps 2.1: position and pose controllers for Robotarium scripts.

Every public name of rps 2.1's module, with its defaults. Arrays are column-major: states
``(3, N)`` poses or ``(2, N)`` positions, outputs ``(2, N)`` (``dxi`` in m/s, or ``[v; w]`` in
m/s, rad/s). As in rps, ``from ...controllers import *`` also brings the transformations.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

import nidmpc._core as core
from nidmpc.robotarium.utilities.transformations import (
    create_pmpc_si_to_uni_dynamics,
    create_pmpc_si_to_uni_mapping,
    create_si_to_uni_dynamics,
    create_si_to_uni_dynamics_with_backwards_motion,
    create_si_to_uni_mapping,
    create_uni_to_si_mapping,
)

FloatArray = NDArray[np.float64]

__all__ = [
    "create_pmpc_si_to_uni_dynamics",
    "create_pmpc_si_to_uni_mapping",
    "create_pose_controller_clf",
    "create_pose_controller_hybrid",
    "create_pose_parking_controller_clf",
    "create_pose_parking_controller_hybrid",
    "create_si_position_controller",
    "create_si_to_uni_dynamics",
    "create_si_to_uni_dynamics_with_backwards_motion",
    "create_si_to_uni_mapping",
    "create_uni_position_controller",
    "create_uni_to_si_mapping",
]


def _positive(name: str, value: float, allow_zero: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"{name} = {value!r}: expected a number")
    if not (value >= 0 if allow_zero else value > 0):
        raise ValueError(f"{name} = {value!r}: expected a number {'>=' if allow_zero else '>'} 0")


def _wrap(angle: Any) -> Any:
    return np.arctan2(np.sin(angle), np.cos(angle))


def _columns(name: str, value: ArrayLike, rows: int) -> FloatArray:
    array = np.asarray(value, dtype=np.float64)
    if array.ndim != 2 or array.shape[0] != rows:
        raise ValueError(f"{name} has shape {array.shape}: expected ({rows}, N)")
    return array


def create_si_position_controller(
    x_velocity_gain: float = 0.8,
    y_velocity_gain: float = 0.8,
    velocity_magnitude_limit: float = 0.15,
) -> Callable[[ArrayLike, ArrayLike], FloatArray]:
    """``controller(states (2, N), poses (2, N)) -> dxi (2, N)``: ``diag(gains) (poses -
    states)``, each column scaled down to ``velocity_magnitude_limit`` (m/s) if longer."""
    _positive("x_velocity_gain", x_velocity_gain)
    _positive("y_velocity_gain", y_velocity_gain)
    _positive("velocity_magnitude_limit", velocity_magnitude_limit, allow_zero=True)
    gains = np.array([[x_velocity_gain], [y_velocity_gain]], dtype=np.float64)

    def position_controller_si(states: ArrayLike, poses: ArrayLike) -> FloatArray:
        x = _columns("states", states, 2)
        p = _columns("poses", poses, 2)
        if p.shape[1] != x.shape[1]:
            raise ValueError(f"states {x.shape} and poses {p.shape}: expected the same N")
        dx = gains * (p - x)
        norms = np.hypot(dx[0], dx[1])
        over = norms > velocity_magnitude_limit
        dx[:, over] *= velocity_magnitude_limit / norms[over]
        return dx

    return position_controller_si


def create_uni_position_controller(
    x_velocity_gain: float = 0.8,
    y_velocity_gain: float = 0.8,
    velocity_magnitude_limit: float = 0.15,
    projection_distance: float = 0.03,
) -> Callable[[ArrayLike, ArrayLike], FloatArray]:
    """``controller(states (3, N), poses (2, N)) -> [v; w] (2, N)``: the SI controller on the
    NID points at ``projection_distance`` (m), mapped back by the NID."""
    si_controller = create_si_position_controller(
        x_velocity_gain, y_velocity_gain, velocity_magnitude_limit
    )
    si_to_uni_dyn, uni_to_si_states = create_si_to_uni_mapping(projection_distance)

    def position_controller_uni(states: ArrayLike, poses: ArrayLike) -> FloatArray:
        x = _columns("states", states, 3)
        p = _columns("poses", poses, 2)
        if p.shape[1] != x.shape[1]:
            raise ValueError(f"states {x.shape} and poses {p.shape}: expected the same N")
        return si_to_uni_dyn(si_controller(uni_to_si_states(x), p), x)

    return position_controller_uni


def create_pose_controller_clf(
    approach_angle_gain: float = 1,
    desired_angle_gain: float = 2.7,
    rotation_error_gain: float = 1,
    wheel_velocity_limit: float = 10.0,
    wheel_radius: float = 0.016,
    base_length: float = 0.105,
) -> Callable[[ArrayLike, ArrayLike], FloatArray]:
    """``controller(states (3, N), poses (3, N)) -> [v; w] (2, N)``: the control-Lyapunov pose
    controller in the goal's frame (distance ``e``, bearing ``theta``, ``alpha = theta -
    heading error``): ``v = gamma e cos(alpha)``, ``w = k alpha + gamma cos(alpha) sinc(alpha)
    (alpha + h theta)``, each robot scaled down so neither wheel exceeds
    ``wheel_velocity_limit`` (rad/s)."""
    gamma, k, h = approach_angle_gain, desired_angle_gain, rotation_error_gain
    robot = core.RobotProfile(
        wheel_radius=wheel_radius,
        base_length=base_length,
        max_speed=wheel_radius * wheel_velocity_limit,
        wheel_speed_limit=wheel_velocity_limit,
    )

    def controller_clf(states: ArrayLike, poses: ArrayLike) -> FloatArray:
        x = _columns("states", states, 3)
        p = _columns("poses", poses, 3)
        if p.shape != x.shape:
            raise ValueError(f"states {x.shape} and poses {p.shape}: expected the same N")
        c, s = np.cos(-p[2]), np.sin(-p[2])
        dx, dy = p[0] - x[0], p[1] - x[1]
        ex, ey = c * dx - s * dy, s * dx + c * dy
        e = np.hypot(ex, ey)
        theta = np.arctan2(ey, ex)
        alpha = _wrap(theta - (x[2] - p[2]))
        safe = np.where(np.abs(alpha) < 1e-6, 1.0, alpha)
        sinc = np.where(np.abs(alpha) < 1e-6, 1.0, np.sin(alpha) / safe)
        v = gamma * e * np.cos(alpha)
        w = k * alpha + gamma * np.cos(alpha) * sinc * (alpha + h * theta)
        # The larger wheel speed of [v; w], by the compiled wheel map.
        largest = np.abs(core.unicycle_to_wheels(np.column_stack((v, w)), robot)).max(axis=1)
        scale = np.where(largest > wheel_velocity_limit, wheel_velocity_limit / largest, 1.0)
        return np.vstack((v * scale, w * scale))

    return controller_clf


def create_pose_controller_hybrid(
    linear_velocity_gain: float = 0.8,
    angular_velocity_limit: float = np.pi,
    velocity_magnitude_limit: float = 0.15,
    position_error: float = 0.03,
    position_epsilon: float = 0.01,
    rotation_error: float = 0.05,
) -> Callable[..., Any]:
    """``controller(states (3, N), poses (3, N)[, approach_state (N,)])``: approach the position
    with rps's heading map (command ``poses - states`` capped at ``velocity_magnitude_limit``),
    then turn in place (``w = 2 heading error``) until within ``rotation_error`` (rad), as
    rps 2.1. Each robot's phase persists between calls (reset when N changes); with an
    ``approach_state`` array that array is used and updated instead, and ``(dxu,
    approach_state)`` is returned."""
    si_to_uni = create_si_to_uni_dynamics(linear_velocity_gain, angular_velocity_limit)
    memory: dict[str, NDArray[np.float64]] = {"approach": np.zeros(0)}

    def controller_hybrid(
        states: ArrayLike, poses: ArrayLike, in_approach_state: Any = None
    ) -> Any:
        x = _columns("states", states, 3)
        p = _columns("poses", poses, 3)
        n = x.shape[1]
        if in_approach_state is not None:
            approach = in_approach_state
        else:
            if memory["approach"].shape[0] != n:
                memory["approach"] = np.ones(n)
            approach = memory["approach"]
        dxu = np.zeros((2, n))
        for i in range(n):
            offset = p[:2, i] - x[:2, i]
            distance = float(np.hypot(offset[0], offset[1]))
            turn = float(_wrap(p[2, i] - x[2, i]))
            if approach[i] and distance > position_error - position_epsilon:
                if distance > velocity_magnitude_limit:
                    offset = velocity_magnitude_limit * offset / distance
                dxu[:, i] = si_to_uni(offset.reshape(2, 1), x[:, i : i + 1])[:, 0]
            elif abs(turn) > rotation_error:
                approach[i] = 1 if distance > position_error else 0
                dxu[1, i] = 2 * turn
        if in_approach_state is not None:
            return dxu, approach
        return dxu

    return controller_hybrid


def _parked(x: FloatArray, p: FloatArray, position_error: float, rotation_error: float) -> Any:
    near = np.hypot(*(x[:2] - p[:2])) < position_error
    return near & (np.abs(_wrap(x[2] - p[2])) < rotation_error)


def create_pose_parking_controller_clf(
    approach_angle_gain: float = 1,
    desired_angle_gain: float = 2.7,
    rotation_error_gain: float = 1,
    wheel_velocity_limit: float = 10.0,
    wheel_radius: float = 0.016,
    base_length: float = 0.105,
    position_error: float = 0.05,
    rotation_error: float = 0.2,
) -> Callable[[ArrayLike, ArrayLike], FloatArray]:
    """:func:`create_pose_controller_clf` with zero commands for robots already within
    ``position_error`` (m) and ``rotation_error`` (rad) of their poses."""
    clf = create_pose_controller_clf(
        approach_angle_gain,
        desired_angle_gain,
        rotation_error_gain,
        wheel_velocity_limit,
        wheel_radius,
        base_length,
    )

    def controller_clf_parking(states: ArrayLike, poses: ArrayLike) -> FloatArray:
        dxu = clf(states, poses)
        x, p = _columns("states", states, 3), _columns("poses", poses, 3)
        dxu[:, _parked(x, p, position_error, rotation_error)] = 0.0
        return dxu

    return controller_clf_parking


def create_pose_parking_controller_hybrid(
    linear_velocity_gain: float = 0.8,
    angular_velocity_limit: float = np.pi,
    velocity_magnitude_limit: float = 0.15,
    position_error: float = 0.05,
    position_epsilon: float = 0.01,
    rotation_error: float = 0.2,
) -> Callable[[ArrayLike, ArrayLike], FloatArray]:
    """:func:`create_pose_controller_hybrid` with zero commands for robots already within
    ``position_error`` (m) and ``rotation_error`` (rad) of their poses."""
    hybrid = create_pose_controller_hybrid(
        linear_velocity_gain,
        angular_velocity_limit,
        velocity_magnitude_limit,
        position_error,
        position_epsilon,
        rotation_error,
    )

    def controller_hybrid_parking(states: ArrayLike, poses: ArrayLike) -> FloatArray:
        dxu: FloatArray = hybrid(states, poses)
        x, p = _columns("states", states, 3), _columns("poses", poses, 3)
        dxu[:, _parked(x, p, position_error, rotation_error)] = 0.0
        return dxu

    return controller_hybrid_parking
