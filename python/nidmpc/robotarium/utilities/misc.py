"""``rps.utilities.misc`` of rps 2.1: poses, checks and file names for Robotarium scripts.

Every public name of rps 2.1's module, with its defaults and its use of NumPy's global random
state (``np.random.seed`` makes a script repeatable, as with rps). (The module keeps rps's name
``misc`` so that a script changes only the package of its import.)
"""

from __future__ import annotations

import random
from collections.abc import Callable
from datetime import datetime
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = [
    "create_at_pose",
    "create_at_position",
    "determine_font_size",
    "generate_initial_poses",
    "generate_random_poses",
    "generate_random_positions",
    "rotation_matrix",
    "unique_filename",
]

#: Rejection-sampling attempts of :func:`generate_random_poses` (as rps 2.1).
MAX_ATTEMPTS = 10000


def determine_font_size(robotarium_instance: Any, font_height_meters: float) -> float:
    """Font size (points) whose height on the Robotarium's figure is ``font_height_meters``."""
    figure = robotarium_instance._fig
    figure.canvas.draw()
    height_px = figure.get_size_inches()[1] * figure.dpi
    bounds = robotarium_instance.BOUNDARIES
    return float(height_px * font_height_meters / (bounds[3] - bounds[2]))


def generate_initial_poses(N: int, width: float = 3.0, height: float = 1.0) -> FloatArray:
    """N of the 22 charger poses (3, N): 11 x positions across ``width`` (m) on the lower and
    upper edge ``+-height/2`` (m), facing into the arena; a random choice (Python's ``random``)."""
    xs = np.linspace(-0.5 * width, 0.5 * width, 11)
    chargers = [
        [x, y, np.pi / 2 if y < 0 else -np.pi / 2]
        for x in xs
        for y in (-0.5 * height, 0.5 * height)
    ]
    if not 0 <= N <= len(chargers):
        raise ValueError(f"N = {N}: expected 0 to {len(chargers)} robots (one per charger)")
    return np.array(random.sample(chargers, N), dtype=np.float64).reshape(N, 3).T.copy()


def _spaced_points(N: int, spacing: float, width: float, height: float, what: str) -> FloatArray:
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N <= 0:
        raise ValueError(f"N = {N!r}: expected a positive integer")
    if not spacing > 0:
        raise ValueError(f"spacing = {spacing!r}: expected > 0")
    if not (width > 0 and height > 0):
        raise ValueError(f"width, height = {width!r}, {height!r}: expected both > 0")
    most = int(np.floor(width * height / spacing**2))
    if N > most:
        raise ValueError(
            f"cannot fit {N} {what} with spacing {spacing:.2f} m into a {width:.2f} x "
            f"{height:.2f} m area: at most about {most}"
        )
    accepted: list[FloatArray] = []
    for _ in range(MAX_ATTEMPTS):
        if len(accepted) == N:
            break
        candidate = np.array([(np.random.rand() - 0.5) * width, (np.random.rand() - 0.5) * height])
        if not accepted or np.all(np.hypot(*(np.array(accepted) - candidate).T) >= spacing):
            accepted.append(candidate)
    if len(accepted) != N:
        raise ValueError(
            f"could not place {N} {what} with spacing {spacing:.2f} m after {MAX_ATTEMPTS} "
            "attempts: reduce N or spacing"
        )
    return np.array(accepted).T.copy()


def generate_random_poses(
    N: int, spacing: float = 0.5, width: float = 3.0, height: float = 1.8
) -> FloatArray:
    """N poses (3, N) uniform in a centred ``width`` x ``height`` rectangle (m), at least
    ``spacing`` (m) apart, headings uniform in ``[-pi, pi)``."""
    points = _spaced_points(N, spacing, width, height, "poses")
    poses = np.zeros((3, N))
    poses[:2] = points
    poses[2] = np.random.rand(N) * 2 * np.pi - np.pi
    return poses


def generate_random_positions(
    N: int, spacing: float = 0.5, width: float = 3.0, height: float = 1.8
) -> FloatArray:
    """As :func:`generate_random_poses` without the headings: positions (2, N)."""
    return _spaced_points(N, spacing, width, height, "positions")


def create_at_pose(
    position_error: float = 0.05, rotation_error: float = 0.2
) -> Callable[[ArrayLike, ArrayLike], tuple[bool, NDArray[np.bool_]]]:
    """``check(states (3, N), poses (3, N)) -> (all_done, done (N,))``: within
    ``position_error`` (m) and ``rotation_error`` (rad, wrapped) of the poses."""

    def check_at_pose(states: ArrayLike, poses: ArrayLike) -> tuple[bool, NDArray[np.bool_]]:
        x = np.asarray(states, dtype=np.float64)
        p = np.asarray(poses, dtype=np.float64)
        if x.ndim != 2 or x.shape[0] != 3 or p.shape != x.shape:
            raise ValueError(f"states {x.shape} and poses {p.shape}: expected both (3, N)")
        near = np.hypot(*(x[:2] - p[:2])) <= position_error
        turn = x[2] - p[2]
        aligned = np.abs(np.arctan2(np.sin(turn), np.cos(turn))) <= rotation_error
        done = near & aligned
        return bool(np.all(done)), done

    return check_at_pose


def create_at_position(
    position_error: float = 0.05,
) -> Callable[[ArrayLike, ArrayLike], tuple[bool, NDArray[np.bool_]]]:
    """``check(states (>=2, N), positions (2, N)) -> (all_done, done (N,))``: within
    ``position_error`` (m), headings ignored."""

    def check_at_position(
        states: ArrayLike, positions: ArrayLike
    ) -> tuple[bool, NDArray[np.bool_]]:
        x = np.asarray(states, dtype=np.float64)
        p = np.asarray(positions, dtype=np.float64)
        if x.ndim != 2 or x.shape[0] < 2 or p.shape != (2, x.shape[1]):
            raise ValueError(f"states {x.shape}, positions {p.shape}: expected (>=2, N), (2, N)")
        done = np.hypot(*(x[:2] - p)) <= position_error
        return bool(np.all(done)), done

    return check_at_position


def rotation_matrix(theta: ArrayLike) -> FloatArray:
    """Planar rotations as homogeneous 3 x 3 matrices, one per angle: shape (3, 3, N)."""
    angles = np.atleast_1d(np.asarray(theta, dtype=np.float64)).ravel()
    c, s = np.cos(angles), np.sin(angles)
    out = np.zeros((3, 3, angles.size))
    out[0, 0], out[0, 1], out[1, 0], out[1, 1], out[2, 2] = c, -s, s, c, 1.0
    return out


def unique_filename(file_name: str) -> str:
    """``file_name`` with the local time appended and ``.npy``: ``name_YYYY_MM_DD_HH_MM_SS.npy``."""
    return f"{file_name}_{datetime.now().strftime('%Y_%m_%d_%H_%M_%S')}.npy"
