"""``rps.robotarium_abc`` of rps 2.1: the abstract Robotarium, its constants and counters.

:class:`ARobotarium` holds rps 2.1's constants (GTernal: base length 0.11 m), the state a
script reads (poses, encoders, distance sensors, IMU), the wheel geometry as a
:class:`nidmpc.RobotProfile` for the loop's tick (which does rps's per-wheel thresholding) and
rps 2.1's validation: per step, ``robots_outside_boundaries`` (some robot outside the arena),
``robots_too_close`` (one count per pair whose collision centres, ``COLLISION_OFFSET`` ahead
of the axle, are at most ``COLLISION_DIAMETER`` apart) and ``exceeded_actuator_limits`` (some
commanded wheel speed above ``MAX_WHEEL_VELOCITY``), none of them while initialising.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

import nidmpc
from nidmpc.profiles import robot_profile

FloatArray = NDArray[np.float64]

__all__ = ["ARobotarium"]


class ARobotarium(ABC):
    """The Robotarium's state and rules; :class:`nidmpc.robotarium.robotarium.Robotarium` steps it.

    Keyword arguments as rps 2.1: ``number_of_robots`` (0 to 50), ``show_figure``,
    ``initial_conditions`` (3, N), ``use_distance_sensors``, ``obstacles`` (M, 2, 2) segments,
    ``show_obstacles``, ``show_arena_boundaries``, ``show_robot_patches``,
    ``show_distance_endpoints``, ``show_distance_rays``.
    """

    TIME_STEP = 0.033
    MAX_LINEAR_VELOCITY = 0.2
    ROBOT_DIAMETER = 0.11
    WHEEL_RADIUS = 0.016
    BASE_LENGTH = 0.11
    COLLISION_DIAMETER = 0.135
    COLLISION_OFFSET = 0.025
    BOUNDARIES = np.array([-1.6, 1.6, -1.0, 1.0])
    CENTER_OFFSET = 0.01

    DISTANCE_SENSOR_ERROR = 0.03
    DISTANCE_SENSOR_DROPOUT_PROB = 0.035
    DISTANCE_SENSOR_OUTLIER_PROB = 0.014
    DISTANCE_SENSOR_RANGE = 1.2
    DISTANCE_SENSORS_ORIENTATION = np.array(
        [
            [-0.04, 0.0, 0.04, 0.05, 0.04, 0.0, -0.04],
            [0.04, 0.06, 0.05, 0.0, -0.05, -0.06, -0.04],
            [math.pi, math.pi / 2, math.pi / 4, 0.0, -math.pi / 4, -math.pi / 2, -math.pi],
        ]
    )

    ENCODER_COUNTS_PER_REVOLUTION = 28
    MOTOR_GEAR_RATIO = 100.37
    IMU_ORIENTATION = np.array([0.0594 - 0.00319, 0.0344628 - 0.0475, 0.0])
    ENCODER_NOISE_STD = 0.25
    ACCELEROMETER_NOISE_STDS = np.array([0.012929, 0.012127, 0.052979])
    GYRO_NOISE_STDS = np.array([0.001663, 0.001216, 0.002372])
    MAGNETOMETER_NOISE_STDS = np.array([3.275843, 2.365798, 5.232685])
    MAGNETOMETER_Z_AVG = -39.8594
    MAGNETOMETER_XY_AVG = 6.0712
    ORIENTATION_NOISE_STD = 0.310830

    MAX_WHEEL_VELOCITY = MAX_LINEAR_VELOCITY / WHEEL_RADIUS
    MAX_ANGULAR_VELOCITY = (
        2.0 * (WHEEL_RADIUS / ROBOT_DIAMETER) * (MAX_LINEAR_VELOCITY / WHEEL_RADIUS)
    )

    def __init__(self, **kwargs: Any) -> None:
        n = kwargs.get("number_of_robots", 0)
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
            raise TypeError(f"number_of_robots = {n!r}: expected an int")
        if not 0 <= n <= 50:
            raise ValueError(f"number_of_robots = {n}: expected 0 to 50")
        self.number_of_robots = int(n)
        self._robot = robot_profile("gternal")
        """The GTernal's numbers (the constants above) for the loop's tick."""
        self._pairs = np.triu_indices(self.number_of_robots, 1)
        self.show_figure = bool(kwargs.get("show_figure", False))
        self.show_obstacles = kwargs.get("show_obstacles", True)
        self.show_arena_boundaries = kwargs.get("show_arena_boundaries", True)
        self.show_robot_patches = kwargs.get("show_robot_patches", True)
        self.show_distance_endpoints = kwargs.get("show_distance_endpoints", True)
        self.show_distance_rays = kwargs.get("show_distance_rays", False)
        initial = np.asarray(kwargs.get("initial_conditions", np.array([])), dtype=np.float64)
        self._velocities = np.zeros((2, n))
        self._velocities_old = np.zeros((2, n))
        self._poses = initial.copy() if initial.size else np.zeros((3, n))
        self._distances = np.full((7, n), np.nan)
        self._accelerations = np.zeros((3, n))
        self._orientations = np.zeros(n)
        self._magnetic_fields = np.zeros((3, n))
        self._gyros = np.zeros((3, n))
        self._initial_encoders = np.zeros((2, n))
        self._encoders = np.zeros((2, n))
        self._leds = np.zeros((3, n))
        self._distance_sensors_enabled = bool(kwargs.get("use_distance_sensors", False))
        self._distance_endpoints = np.full((2, 7, n), np.nan)
        obstacles = kwargs.get("obstacles")
        if obstacles is not None:
            obstacles = np.asarray(obstacles, dtype=np.float64)
            if obstacles.ndim != 3 or obstacles.shape[1:] != (2, 2):
                raise ValueError(
                    f"obstacles has shape {obstacles.shape}: expected (M, 2, 2) segments, "
                    "obstacles[k, 0] the start and obstacles[k, 1] the end (m)"
                )
        self.obstacles = obstacles
        self._fig: Any = None
        self._axes_handle: Any = None
        self._robot_handle: list[Any] = []
        if self.show_figure:
            self._initialize_visualization()
        self.initializing = True

    @abstractmethod
    def get_poses(self) -> FloatArray:
        """Poses (3, N) ``[x; y; theta]``, once per step."""

    @abstractmethod
    def initialize(self, initial_conditions: FloatArray) -> None:
        """Drive the robots to ``initial_conditions`` (3, N)."""

    @abstractmethod
    def step(self) -> None:
        """Advance every robot by ``TIME_STEP``."""

    @abstractmethod
    def debug(self) -> Any:
        """Print the run's verdict."""

    # ------------------------------------------------------------------ what scripts call

    def set_velocities(self, ids: ArrayLike, velocities: ArrayLike) -> None:
        """Command ``[v; w]`` (m/s, rad/s), ``velocities`` (2, len(ids)), to the robots ``ids``."""
        dxu = np.asarray(velocities, dtype=np.float64)
        if dxu.ndim != 2 or dxu.shape[0] != 2 or dxu.shape[1] > self.number_of_robots:
            raise ValueError(
                f"velocities has shape {dxu.shape}: expected (2, n) with n <= "
                f"{self.number_of_robots}, rows v (m/s) and w (rad/s)"
            )
        if not np.all(np.isfinite(dxu)):
            raise ValueError("velocities has NaN or inf entries")
        self._velocities[:, np.asarray(ids, dtype=np.intp)] = dxu

    def robot_colormap(self) -> Any:
        """matplotlib's ``tab20`` colour map, as rps colours its robots."""
        import matplotlib.pyplot as plt

        return plt.get_cmap("tab20")

    def get_distances(self) -> FloatArray:
        """The 7 distance sensors' readings (7, N), m; -1 where nothing is seen."""
        return self._distances.copy()

    def get_distance_endpoints(self) -> FloatArray:
        """World points (2, 7, N) the sensors see; NaN where nothing is seen."""
        return self._distance_endpoints.copy()

    def get_accelerations(self) -> FloatArray:
        """Accelerometer readings (3, N), m/s^2."""
        return self._accelerations.copy()

    def get_orientations(self) -> FloatArray:
        """Compass headings (N,), degrees in [0, 360)."""
        return self._orientations.copy()

    def get_magnetic_fields(self) -> FloatArray:
        """Magnetometer readings (3, N), uT."""
        return self._magnetic_fields.copy()

    def get_gyros(self) -> FloatArray:
        """Gyroscope readings (3, N), rad/s."""
        return self._gyros.copy()

    def get_encoders(self) -> NDArray[np.int32]:
        """Wheel encoder counts (2, N) ``[left; right]`` since the start."""
        counts: NDArray[np.int32] = self._encoders.astype(np.int32) - self._initial_encoders.astype(
            np.int32
        )
        return counts

    # ------------------------------------------------------------------ rules

    def _uni_to_diff(self, dxu: FloatArray) -> FloatArray:
        """Wheel speeds (2, N) ``[left; right]`` (rad/s) of ``[v; w]`` (2, N)."""
        return np.asarray(nidmpc.unicycle_to_wheels(dxu.T, self._robot)).T.copy()

    def _validate(self, errors: dict[str, int], exceeded: bool) -> dict[str, int]:
        """Count this step's errors on the poses it starts from; ``exceeded``: the loop's tick
        clipped some robot's command (a wheel over ``MAX_WHEEL_VELOCITY``)."""
        if self.initializing:
            return errors
        x, y, theta = self._poses
        b = self.BOUNDARIES
        if np.any((x < b[0]) | (x > b[1]) | (y < b[2]) | (y > b[3])):
            errors["robots_outside_boundaries"] = errors.get("robots_outside_boundaries", 0) + 1
        cx = x + self.COLLISION_OFFSET * np.cos(theta)
        cy = y + self.COLLISION_OFFSET * np.sin(theta)
        i, j = self._pairs
        close = int(
            np.count_nonzero(np.hypot(cx[i] - cx[j], cy[i] - cy[j]) <= self.COLLISION_DIAMETER)
        )
        if close:
            errors["robots_too_close"] = errors.get("robots_too_close", 0) + close
        if exceeded:
            errors["exceeded_actuator_limits"] = errors.get("exceeded_actuator_limits", 0) + 1
        return errors

    # ------------------------------------------------------------------ figure

    def _initialize_visualization(self) -> None:
        import matplotlib.patches as patches
        import matplotlib.pyplot as plt

        pad = 0.05
        b = self.BOUNDARIES
        scale = 2.5
        self._fig, self._axes_handle = plt.subplots(
            figsize=((b[1] - b[0] + 2 * pad) * scale, (b[3] - b[2] + 2 * pad) * scale)
        )
        ax = self._axes_handle
        ax.set_aspect("equal")
        ax.set_xlim(b[0] - pad, b[1] + pad)
        ax.set_ylim(b[2] - pad, b[3] + pad)
        ax.axis("off")
        if self.show_arena_boundaries:
            ax.add_patch(
                patches.Rectangle(
                    (b[0], b[2]), b[1] - b[0], b[3] - b[2], linewidth=2, edgecolor="k", fill=False
                )
            )
        self._robot_handle = []
        if self.show_robot_patches:
            for i in range(self.number_of_robots):
                body = patches.Circle(
                    tuple(self._poses[:2, i]),
                    0.5 * self.ROBOT_DIAMETER,
                    facecolor="#FFD700",
                    edgecolor="k",
                    zorder=2,
                )
                ax.add_patch(body)
                (nose,) = ax.plot([], [], "k-", linewidth=2, zorder=3)
                self._robot_handle.append((body, nose))
        if self.show_obstacles and self.obstacles is not None:
            for segment in self.obstacles:
                ax.plot(segment[:, 0], segment[:, 1], color="0.5", linewidth=4)
        self._endpoint_handle = None
        if self._distance_sensors_enabled and self.show_distance_endpoints:
            (self._endpoint_handle,) = ax.plot([], [], "r.", zorder=3)
        self._ray_handle = None
        if self._distance_sensors_enabled and self.show_distance_rays:
            (self._ray_handle,) = ax.plot([], [], "r-", linewidth=0.5, zorder=2)
        plt.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=0.99)
        if plt.get_backend().lower() != "agg":
            plt.ion()
            plt.show()

    def _draw_robots(self) -> None:
        for i, (body, nose) in enumerate(self._robot_handle):
            x, y, theta = self._poses[:, i]
            body.center = (x, y)
            tip = 0.5 * self.ROBOT_DIAMETER
            nose.set_data([x, x + tip * math.cos(theta)], [y, y + tip * math.sin(theta)])
        if self._fig is not None:
            self._fig.canvas.draw_idle()
            self._fig.canvas.flush_events()

    def _sensor_starts(self) -> FloatArray:
        """Each sensor's world position (2, 7, N) and heading (7, N) stacked: (3, 7, N)."""
        p = self._poses
        c, s = np.cos(p[2]), np.sin(p[2])
        o = self.DISTANCE_SENSORS_ORIENTATION
        x = p[0][None, :] + c[None, :] * o[0][:, None] - s[None, :] * o[1][:, None]
        y = p[1][None, :] + s[None, :] * o[0][:, None] + c[None, :] * o[1][:, None]
        return np.stack((x, y, p[2][None, :] + o[2][:, None]))

    def _calculate_endpoints(self, distances: FloatArray) -> FloatArray:
        starts = self._sensor_starts()
        seen = distances >= 0
        ends = np.full((2, 7, self.number_of_robots), np.nan)
        ends[0][seen] = (starts[0] + distances * np.cos(starts[2]))[seen]
        ends[1][seen] = (starts[1] + distances * np.sin(starts[2]))[seen]
        return ends

    def _draw_distance_rays(self, endpoints: FloatArray) -> None:
        if self._ray_handle is None:
            return
        starts = self._sensor_starts()
        xs: list[float] = []
        ys: list[float] = []
        for a, b, c, d in zip(
            starts[0].ravel(), endpoints[0].ravel(), starts[1].ravel(), endpoints[1].ravel()
        ):
            xs += [a, b, np.nan]
            ys += [c, d, np.nan]
        self._ray_handle.set_data(xs, ys)

    def _draw_distance_endpoints(self, endpoints: FloatArray) -> None:
        if self._endpoint_handle is not None:
            self._endpoint_handle.set_data(endpoints[0].ravel(), endpoints[1].ravel())
