"""Helpers with the call shapes of ``rps.utilities.misc`` and ``rps.utilities.controllers``.

Enough of them for the classic Robotarium scripts (go-to-point, formations) to run on
:mod:`nidmpc.robotarium` by changing imports only. Arrays are column-major as in ``rps``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from nidmpc.robotarium._arrays import FloatArray, as_columns, as_positive, require_same_count

__all__ = [
    "at_pose",
    "at_position",
    "create_si_position_controller",
    "generate_initial_conditions",
]


def generate_initial_conditions(
    number_of_robots: int,
    spacing: float = 0.3,
    width: float = 3.0,
    height: float = 1.8,
    seed: int | None = None,
) -> FloatArray:
    """Random poses (3, N) on a grid of pitch ``spacing`` (m) inside a centred ``width`` x
    ``height`` rectangle (m), headings uniform in ``[-pi, pi)``; ``seed`` makes it repeatable.

    Raises :class:`ValueError` when the rectangle holds fewer than ``number_of_robots`` points.
    """
    if isinstance(number_of_robots, bool) or not isinstance(number_of_robots, (int, np.integer)):
        raise TypeError(f"number_of_robots = {number_of_robots!r}: expected an int")
    pitch = as_positive("spacing", spacing)
    xs = np.arange(-0.5 * width + 0.5 * pitch, 0.5 * width, pitch)
    ys = np.arange(-0.5 * height + 0.5 * pitch, 0.5 * height, pitch)
    if xs.size * ys.size < number_of_robots:
        raise ValueError(
            f"a {width} x {height} m area at spacing {spacing} m holds {xs.size * ys.size} "
            f"robots: {number_of_robots} requested"
        )
    rng = np.random.default_rng(seed)
    cells = rng.choice(xs.size * ys.size, size=int(number_of_robots), replace=False)
    poses = np.empty((3, int(number_of_robots)))
    poses[0] = xs[cells % xs.size]
    poses[1] = ys[cells // xs.size]
    poses[2] = rng.uniform(-np.pi, np.pi, int(number_of_robots))
    return poses


def at_position(
    states: ArrayLike, points: ArrayLike, position_error: float = 0.02
) -> NDArray[np.intp]:
    """Indices of the robots whose position (rows 0-1 of ``states``, 2 or 3 rows) is within
    ``position_error`` (m) of ``points`` (2, N). Returns an integer array, as ``np.nonzero``."""
    s = np.asarray(states)
    rows = 3 if s.ndim == 2 and s.shape[0] == 3 else 2
    x = as_columns("states", s, rows, "x, y (m) [and theta]")
    p = as_columns("points", points, 2, "x, y (m)")
    require_same_count("states", x, "points", p)
    close = np.hypot(*(x[:2] - p)) <= position_error
    return np.flatnonzero(close)


def at_pose(
    states: ArrayLike,
    poses: ArrayLike,
    position_error: float = 0.05,
    rotation_error: float = 0.2,
) -> NDArray[np.intp]:
    """Indices of the robots within ``position_error`` (m) and ``rotation_error`` (rad) of
    ``poses`` (3, N)."""
    x = as_columns("states", states, 3, "x, y, theta (m, m, rad)")
    p = as_columns("poses", poses, 3, "x, y, theta (m, m, rad)")
    require_same_count("states", x, "poses", p)
    angle = np.abs(np.arctan2(np.sin(x[2] - p[2]), np.cos(x[2] - p[2])))
    close = (np.hypot(*(x[:2] - p[:2])) <= position_error) & (angle <= rotation_error)
    return np.flatnonzero(close)


def create_si_position_controller(
    x_velocity_gain: float = 1.0,
    y_velocity_gain: float = 1.0,
    velocity_magnitude_limit: float = 0.15,
) -> Callable[[ArrayLike, ArrayLike], FloatArray]:
    """``si_position_controller(xi (2, N), positions (2, N)) -> dxi (2, N)``: proportional to
    ``positions - xi`` per axis, each column's norm clipped to ``velocity_magnitude_limit`` (m/s).
    """
    gains = np.array(
        [
            [as_positive("x_velocity_gain", x_velocity_gain)],
            [as_positive("y_velocity_gain", y_velocity_gain)],
        ]
    )
    limit = as_positive("velocity_magnitude_limit", velocity_magnitude_limit)

    def si_position_controller(xi: ArrayLike, positions: ArrayLike) -> FloatArray:
        x = as_columns("xi", xi, 2, "x, y of the single integrators (m)")
        p = as_columns("positions", positions, 2, "x, y of the goals (m)")
        require_same_count("xi", x, "positions", p)
        dxi = gains * (p - x)
        norms = np.hypot(dxi[0], dxi[1])
        scale = np.where(norms > limit, limit / np.maximum(norms, 1e-300), 1.0)
        return dxi * scale

    return si_position_controller
