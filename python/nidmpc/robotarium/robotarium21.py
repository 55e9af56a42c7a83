"""rps 2.1's ``Robotarium``: the simulator scripts written for rps 2.1 expect.

Import it as ``nidmpc.robotarium.robotarium.Robotarium`` (in place of
``rps.robotarium.Robotarium``). rps 2.1's semantics: keyword arguments only, ``show_figure``
off by default, ``sim_in_real_time`` paces every ``step()`` to ``TIME_STEP`` of wall time
(figure or not), random initial conditions 0.5 m apart when none are given, and a
drive-to-initial-conditions phase from the chargers (skipped with ``skip_initialization=True``)
whose steps are not validated. ``step()`` validates (see :mod:`nidmpc.robotarium.robotarium_abc`),
clips each wheel and advances by forward Euler in one tick of the loop that every front end runs
(:func:`nidmpc.loop.tick.tick`, through :class:`nidmpc.robotarium.hardware.LoopPlant` on
:class:`nidmpc.plant.euler.EulerPlant`), and simulates the encoders, distance sensors and
IMU. ``debug()`` prints rps 2.1's verdict and returns it: a run with robots too close or outside
the arena is rejected, actuator-limit steps only warned about.

``Robotarium(..., rps_version="0.0.0")`` gives the classic simulator instead
(:class:`nidmpc.robotarium.classic.ClassicRobotarium`: base length 0.105 m, ``w`` clipped in
the NID maps, ``call_at_scripts_end()``, nidmpc's plants).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

import nidmpc._core as core
from nidmpc.plant.euler import EulerPlant
from nidmpc.robotarium.classic import ClassicRobotarium
from nidmpc.robotarium.hardware import LoopPlant
from nidmpc.robotarium.robotarium_abc import ARobotarium
from nidmpc.robotarium.utilities.controllers import create_pose_controller_hybrid
from nidmpc.robotarium.utilities.misc import (
    create_at_pose,
    generate_initial_poses,
    generate_random_poses,
)

FloatArray = NDArray[np.float64]

__all__ = ["RPS_VERSIONS", "Robotarium", "Verdict"]

RPS_VERSIONS = ("2.1", "0.0.0")
"""``rps_version`` values: rps 2.1 (default) or the classic 0.0.0 simulator."""


@dataclass(frozen=True)
class Verdict:
    """What :meth:`Robotarium.debug` printed: counts as rps 2.1 keeps them.

    ``accepted``: no steps with robots too close or outside the arena (actuator-limit steps are
    warnings only).
    """

    iterations: int
    robots_too_close: int
    robots_outside_boundaries: int
    exceeded_actuator_limits: int

    @property
    def accepted(self) -> bool:
        """Whether rps 2.1 would run the script on the Robotarium."""
        return self.robots_too_close == 0 and self.robots_outside_boundaries == 0

    def lines(self) -> list[str]:
        """The verdict as printed, one string per line."""
        out = [
            f"Your simulation took approximately {self.iterations * ARobotarium.TIME_STEP:.2f} "
            "real seconds to execute."
        ]
        hard = self.robots_too_close + self.robots_outside_boundaries
        actuator = self.exceeded_actuator_limits
        if hard == 0 and actuator == 0:
            out.append(
                "No errors or warnings in your simulation!  Your script will run on the Robotarium!"
            )
        elif hard == 0:
            share = 100 * actuator / max(self.iterations, 1)
            out += [
                "No hard errors detected, your script will run on the Robotarium!",
                f"WARNING: {actuator} out of {self.iterations} (~{share:.0f}%) timesteps had "
                "velocity command(s) exceed actuator limits.",
                "         A large percentage of exceeded actuator commands will cause noticeable",
                "         differences between this simulation and the physical Robotarium.",
            ]
        else:
            out += ["Errors detected, your script will NOT run on the Robotarium!", "Errors:"]
            if self.robots_too_close:
                out.append(
                    f"\t Simulation had {self.robots_too_close} time steps where robots were "
                    "too close (potential collision)."
                )
            if self.robots_outside_boundaries:
                out.append(
                    f"\t Simulation had {self.robots_outside_boundaries} time steps where robots "
                    "were outside boundaries."
                )
            out.append(
                "Please fix the noted errors in your simulation; otherwise, your experiment "
                "will be rejected."
            )
        return out


def _barrier(
    dxi: FloatArray, points: FloatArray, radius: float, gain: float, limit: float
) -> FloatArray:
    """rps's SI barrier certificate's program, ``min |u - dxi|^2`` subject to
    ``-2 dp_ij.(u_i - u_j) <= gain (|dp_ij|^2 - radius^2)^3`` for every pair, solved by dual
    coordinate ascent (Hildreth); commands first scaled to at most ``limit`` (m/s)."""
    u0 = dxi.copy()
    norms = np.hypot(u0[0], u0[1])
    over = norms > limit
    u0[:, over] *= limit / norms[over]
    n = u0.shape[1]
    i, j = np.triu_indices(n, 1)
    if i.size == 0:
        return u0
    delta = points[:, i] - points[:, j]
    h = np.sum(delta**2, axis=0) - radius**2
    # A pair whose bound exceeds what commands of at most 2 limit can reach is never active.
    keep = gain * h**3 < 8.0 * limit * np.hypot(delta[0], delta[1])
    i, j, delta, h = i[keep], j[keep], delta[:, keep], h[keep]
    if i.size == 0:
        return u0
    rows = np.zeros((i.size, 2 * n))
    for k in range(i.size):
        rows[k, 2 * i[k] : 2 * i[k] + 2] = -2 * delta[:, k]
        rows[k, 2 * j[k] : 2 * j[k] + 2] = 2 * delta[:, k]
    bound = gain * h**3
    u = u0.T.reshape(-1).copy()
    lam = np.zeros(i.size)
    square = np.einsum("ij,ij->i", rows, rows)
    for _ in range(20):
        for k in range(i.size):
            step = (rows[k] @ u - bound[k]) / square[k]
            new = max(0.0, lam[k] + step)
            u -= (new - lam[k]) * rows[k]
            lam[k] = new
    return u.reshape(n, 2).T.copy()


class Robotarium(ARobotarium):
    """rps 2.1's simulator (see the module's text); keyword arguments as rps 2.1's plus
    ``rps_version`` (``"2.1"``, or ``"0.0.0"`` for :class:`ClassicRobotarium`, whose arguments
    it then takes)."""

    def __new__(cls, *args: Any, **kwargs: Any) -> Any:
        version = kwargs.get("rps_version", "2.1")
        if version not in RPS_VERSIONS:
            raise ValueError(f"rps_version = {version!r}: expected one of {RPS_VERSIONS}")
        if version == "0.0.0":
            kwargs.pop("rps_version")
            return ClassicRobotarium(*args, **kwargs)
        return super().__new__(cls)

    def __init__(self, **kwargs: Any) -> None:
        kwargs.pop("rps_version", None)
        known = {
            "number_of_robots",
            "show_figure",
            "initial_conditions",
            "use_distance_sensors",
            "obstacles",
            "sim_in_real_time",
            "skip_initialization",
            "show_arena_boundaries",
            "show_robot_patches",
            "show_distance_endpoints",
            "show_distance_rays",
            "show_obstacles",
        }
        unknown = sorted(set(kwargs) - known)
        if unknown:
            raise TypeError(
                f"unknown Robotarium arguments {unknown}: expected some of {sorted(known)}"
            )
        n: int = kwargs.get("number_of_robots", -1)
        for name, default in (
            ("show_figure", False),
            ("sim_in_real_time", True),
            ("use_distance_sensors", False),
            ("skip_initialization", False),
        ):
            if not isinstance(kwargs.get(name, default), bool):
                raise TypeError(f"{name} = {kwargs[name]!r}: expected a bool")
        initial = kwargs.get("initial_conditions", np.array([]))
        if not isinstance(initial, np.ndarray):
            raise TypeError(
                f"initial_conditions is a {type(initial).__name__}: expected a numpy ndarray"
            )
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 0 <= n <= 50:
            raise ValueError(f"number_of_robots = {n!r}: expected an int from 0 to 50")
        if initial.size:
            if initial.shape != (3, n):
                raise ValueError(
                    f"initial_conditions has shape {initial.shape}: expected (3, {n}), rows x, y, "
                    "theta, one column per robot"
                )
            if not np.all(np.isfinite(initial)):
                raise ValueError("initial_conditions has NaN or inf entries")
            initial = initial.astype(np.float64)
        skip = kwargs.get("skip_initialization", False)
        b = self.BOUNDARIES
        chargers = (
            generate_initial_poses(
                n,
                width=float(b[1] - b[0] - self.ROBOT_DIAMETER),
                height=float(b[3] - b[2] - self.ROBOT_DIAMETER),
            )
            if n
            else np.zeros((3, 0))
        )
        if initial.size == 0:
            initial = (
                generate_random_poses(n, spacing=0.5, width=2.75, height=1.75)
                if n
                else np.zeros((3, 0))
            )
        options = {
            k: v for k, v in kwargs.items() if k not in ("sim_in_real_time", "skip_initialization")
        }
        options["initial_conditions"] = chargers
        super().__init__(**options)
        self._sim_in_real_time = kwargs.get("sim_in_real_time", True)
        self._previous_render_time = time.monotonic()
        self._called_step_already = True
        self._checked_poses_already = False
        self._errors: dict[str, int] = {}
        self._iteration = 0
        if skip:
            self._poses = initial.copy()
        self._loop = (
            LoopPlant.simulate(EulerPlant(self._robot, self._poses.T), self._robot) if n else None
        )
        """rps 2.1's forward Euler through the loop's tick (None without robots)."""
        if not skip:
            self.initialize(initial)
        self.initializing = False

    def initialize(self, initial_conditions: FloatArray) -> None:
        """Drive from the chargers to ``initial_conditions`` (3, N) as rps 2.1 does: its hybrid
        pose controller (pi/3 rad/s), a barrier certificate on points 0.05 m ahead (0.15 m),
        a random waypoint for a robot that has not moved 0.1 m in 5 s. Not validated."""
        print(f"Initializing {self.number_of_robots} robots to initial conditions...")
        controller = create_pose_controller_hybrid(
            angular_velocity_limit=np.pi / 3.0,
            position_epsilon=0.03,
            position_error=0.05,
            rotation_error=0.1,
        )
        at_pose = create_at_pose(position_error=0.05, rotation_error=0.2)
        n = self.number_of_robots
        x = self.get_poses()
        step = 0
        timers = np.zeros(n, dtype=int)
        last = x.copy()
        waypointing = np.zeros(n, dtype=bool)
        waypoints = generate_random_poses(n, spacing=0.4, width=2.75, height=1.75) if n else x
        b = self.BOUNDARIES

        def random_waypoint(i: int) -> FloatArray:
            return np.array(
                [
                    np.random.uniform(min(x[0, i] + 0.25, b[1]), max(x[0, i] - 0.25, b[0])),
                    np.random.uniform(min(x[1, i] + 0.25, b[3]), max(x[1, i] - 0.25, b[2])),
                    np.random.uniform(-np.pi, np.pi),
                ]
            )

        self.step()
        while not at_pose(x, initial_conditions)[0]:
            x = self.get_poses()
            dxu = controller(x, initial_conditions)
            done = at_pose(x, initial_conditions)[1]
            for i in map(int, np.flatnonzero(~done)):
                moved = float(np.hypot(*(last[:2, i] - x[:2, i])))
                if waypointing[i]:
                    dxu[:, i] = controller(x[:, i : i + 1], waypoints[:, i : i + 1])[:, 0]
                    if moved > 0.1:
                        waypointing[i] = False
                    elif step - timers[i] > 150:
                        waypoints[:, i] = random_waypoint(i)
                        timers[i] = step
                elif step - timers[i] > 150 and moved < 0.1:
                    waypointing[i] = True
                    waypoints[:, i] = random_waypoint(i)
                    timers[i] = step
                elif (
                    moved > 0.1
                    or np.hypot(
                        *controller(x[:, i : i + 1], initial_conditions[:, i : i + 1])[:, 0]
                    )
                    <= 0.1
                ):
                    timers[i] = step
                    last[:, i] = x[:, i]
            step += 1
            safe = self._safe_unicycle(dxu, x)
            self.set_velocities(np.arange(n), safe)
            self.step()
        print("At initial conditions... Starting Experiment")

    def _safe_unicycle(self, dxu: FloatArray, x: FloatArray) -> FloatArray:
        """rps 2.1's barrier on the NID points (l = 0.05 m) of the poses ``x``, applied to the
        unicycle commands ``dxu`` of the drive to the initial conditions (the compiled maps)."""
        d = 0.05
        poses = np.ascontiguousarray(x.T)
        dxi = core.unicycle_to_si(poses, np.ascontiguousarray(dxu.T), d).T
        points = core.nid_point(poses, d).T
        safe = _barrier(dxi, points, 0.15, 100.0, 0.2)
        return np.ascontiguousarray(core.si_to_unicycle(poses, np.ascontiguousarray(safe.T), d).T)

    def get_poses(self) -> FloatArray:
        """The poses (3, N) ``[x; y; theta]`` (m, m, rad), a copy; once per :meth:`step`."""
        if self._checked_poses_already:
            raise RuntimeError("Can only call get_poses() once per call of step()!")
        self._called_step_already = False
        self._checked_poses_already = True
        return self._poses.copy()

    def step(self) -> None:
        """Validate, clip each wheel, advance ``TIME_STEP`` by forward Euler, simulate the
        sensors, redraw, and with ``sim_in_real_time`` wait until ``TIME_STEP`` has passed
        since the last step."""
        if self._called_step_already:
            raise RuntimeError("Make sure you call get_poses before calling step()!")
        self._called_step_already = True
        self._checked_poses_already = False
        if self._loop is not None:
            # One tick of the loop: wheel speeds, per-wheel clipping, rps 2.1's Euler step.
            record = self._loop.step(self._velocities)
            self._errors = self._validate(self._errors, bool(np.any(record.values["saturated"])))
            self._velocities = self._loop.applied(record)
            self._poses = self._loop.poses()
        self._iteration += 1
        self._velocities_old = self._velocities.copy()
        if self._distance_sensors_enabled:
            self._distances = self._simulate_distances()
            self._distance_endpoints = self._calculate_endpoints(self._distances)
        self._simulate_imu_and_encoders()
        if self.show_figure:
            self._draw_robots()
            if not self.initializing and self._distance_sensors_enabled:
                self._draw_distance_endpoints(self._distance_endpoints)
                self._draw_distance_rays(self._distance_endpoints)
        if self._sim_in_real_time:
            wait = self._previous_render_time + self.TIME_STEP - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            self._previous_render_time = time.monotonic()

    # ------------------------------------------------------------------ sensors

    def _simulate_distances(self) -> FloatArray:
        """rps 2.1's model: each sensor's ray (range 1.2 m) against the obstacle segments and
        the other robots (circles of ``ROBOT_DIAMETER`` centred ``CENTER_OFFSET`` ahead), then
        dropouts (-1), outliers (uniform) or 3 % Gaussian noise."""
        n = self.number_of_robots
        shifted = self._poses.copy()
        shifted[:2] += self.CENTER_OFFSET * np.vstack((np.cos(shifted[2]), np.sin(shifted[2])))
        saved, self._poses = self._poses, shifted
        starts = self._sensor_starts()
        self._poses = saved
        reach = self.DISTANCE_SENSOR_RANGE
        ux, uy = np.cos(starts[2]), np.sin(starts[2])
        best = np.full((7, n), reach)
        if self.obstacles is not None:
            for segment in self.obstacles:
                ox, oy = segment[1] - segment[0]
                cross = reach * (ux * oy - uy * ox)
                with np.errstate(divide="ignore", invalid="ignore"):
                    rx, ry = segment[0][0] - starts[0], segment[0][1] - starts[1]
                    t = (rx * oy - ry * ox) / cross
                    s = (rx * reach * uy - ry * reach * ux) / cross
                hit = (np.abs(cross) >= 1e-10) & (t >= 0) & (t <= 1) & (s >= 0) & (s <= 1)
                best = np.where(hit, np.minimum(best, t * reach), best)
        radius = 0.5 * self.ROBOT_DIAMETER
        for m in range(n):
            tx, ty = shifted[0, m] - starts[0], shifted[1, m] - starts[1]
            along = tx * ux + ty * uy
            across2 = tx**2 + ty**2 - along**2
            inside = (along >= 0) & (along <= reach) & (across2 <= radius**2)
            inside[:, m] = False
            distance = along - np.sqrt(np.maximum(radius**2 - across2, 0.0))
            best = np.where(inside & (distance >= 0), np.minimum(best, distance), best)
        seen = best < reach
        draw = np.random.rand(2, 7, n)
        dropout = draw[0] < self.DISTANCE_SENSOR_DROPOUT_PROB
        outlier = ~dropout & (draw[1] < self.DISTANCE_SENSOR_OUTLIER_PROB)
        noisy = np.clip(best + self.DISTANCE_SENSOR_ERROR * best * np.random.randn(7, n), 0, reach)
        value = np.where(outlier, np.random.uniform(0, reach, (7, n)), noisy)
        return np.where(seen & ~dropout, value, -1.0)

    def _simulate_imu_and_encoders(self) -> None:
        n, dt = self.number_of_robots, self.TIME_STEP
        counts = (
            self._uni_to_diff(self._velocities)
            * dt
            * (self.ENCODER_COUNTS_PER_REVOLUTION * self.MOTOR_GEAR_RATIO / (2 * np.pi))
        )
        noise = self.ENCODER_NOISE_STD * np.sqrt(np.maximum(np.abs(counts), 1.0))
        self._encoders += np.round(counts + noise * np.random.randn(2, n))
        v, w = self._velocities
        dv = (v - self._velocities_old[0]) / dt
        dw = (w - self._velocities_old[1]) / dt
        ix, iy = self.IMU_ORIENTATION[0], self.IMU_ORIENTATION[1]
        imu = np.array((dv - dw * iy - w**2 * ix, dw * ix - w**2 * iy, np.full(n, -9.81)))
        self._accelerations = imu + self.ACCELEROMETER_NOISE_STDS[:, None] * np.random.randn(3, n)
        gyro = np.zeros((3, n))
        gyro[2] = w
        self._gyros = gyro + self.GYRO_NOISE_STDS[:, None] * np.random.randn(3, n)
        theta = self._poses[2]
        field = np.array(
            (
                self.MAGNETOMETER_XY_AVG * np.cos(theta),
                -self.MAGNETOMETER_XY_AVG * np.sin(theta),
                np.full(n, self.MAGNETOMETER_Z_AVG),
            )
        )
        self._magnetic_fields = field + self.MAGNETOMETER_NOISE_STDS[:, None] * np.random.randn(
            3, n
        )
        degrees = np.degrees(theta) + self.ORIENTATION_NOISE_STD * np.random.randn(n)
        self._orientations = np.mod(degrees, 360.0)

    # ------------------------------------------------------------------ verdict

    @property
    def verdict(self) -> Verdict:
        """The counts so far as a :class:`Verdict` (nothing printed)."""
        return Verdict(
            iterations=self._iteration,
            robots_too_close=self._errors.get("robots_too_close", 0),
            robots_outside_boundaries=self._errors.get("robots_outside_boundaries", 0),
            exceeded_actuator_limits=self._errors.get("exceeded_actuator_limits", 0),
        )

    def debug(self) -> Verdict:
        """Print rps 2.1's verdict on the run and return it (:class:`Verdict`)."""
        verdict = self.verdict
        for line in verdict.lines():
            print(line)
        return verdict
