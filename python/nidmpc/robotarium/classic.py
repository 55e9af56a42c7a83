"""``ClassicRobotarium``: the API of classic ``rps`` (0.0.0), on nidmpc's plant; what
``nidmpc.robotarium.robotarium.Robotarium(..., rps_version="0.0.0")`` returns.

Same constructor, methods and constants as classic ``rps`` (GRITSbot X): ``get_poses()`` once per
``step()``, ``set_velocities(ids, dxu)``, ``step()``, ``call_at_scripts_end()``. ``step()`` does
what ``rps`` does (reference notes, Sec. 2.2): count boundary, collision and actuator-limit
violations on the commanded (unsaturated) velocities, clip each wheel to ``max_wheel_velocity``,
advance the unicycle one ``time_step`` by forward Euler, wrap ``theta``. On every plant the
wheel speeds, the clipping and the plant's step are one tick of the script-driven loop
(:class:`nidmpc.loop.stepper.Stepper`, adapted in :mod:`nidmpc.robotarium.hardware`), the tick
every front end runs (:func:`nidmpc.loop.tick.tick`). ``plant="euler"`` is rps's forward Euler
(:class:`nidmpc.plant.euler.EulerPlant`); ``plant="sim"`` advances each robot with
:class:`nidmpc.plant.sim.DifferentialDriveSim` instead (exact arcs, optional pose noise and
actuation delay). ``plant="emulator"``, ``plant="boards"`` and ``plant="mqtt"`` take the poses
from the tracker, send each robot's clipped wheel speeds to its board (or its ``(v, w)`` over
MQTT), pace each step to ``time_step`` over the time scale with absolute deadlines, and stop
every robot at the end, on an error and at interpreter exit.

Where ``rps`` misbehaves silently this class raises: integer or non-finite
``initial_conditions``, wrong shapes, unknown robot ids, calling ``step()`` without
``get_poses()``. Differences that scripts may notice: ``get_poses()`` returns a copy (as rps v2),
``set_velocities`` honours ``ids`` (as rps v2) and never modifies the caller's array.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

import nidmpc
from nidmpc.driver.lifetime import Closing
from nidmpc.loop.tick import TickRecord
from nidmpc.plant.euler import EulerPlant
from nidmpc.plant.sim import PlantProfile, SimPlant, SimSettings
from nidmpc.profiles import robot_profile
from nidmpc.robotarium._arrays import FloatArray, as_columns
from nidmpc.robotarium.hardware import LoopPlant
from nidmpc.robotarium.misc import generate_initial_conditions

if TYPE_CHECKING:
    from nidmpc.driver import Emulator

__all__ = ["PLANTS", "ClassicRobotarium", "RunSummary"]

logger = logging.getLogger(__name__)

PLANTS = ("euler", "sim", "emulator", "boards", "mqtt")
"""``euler`` (rps's step), ``sim`` (:mod:`nidmpc.plant.sim`), ``emulator`` (``gritsbot-sim`` through
:mod:`nidmpc.loop`), ``boards`` (real boards and a tracker feed through :mod:`nidmpc.loop`),
``mqtt`` (a fleet behind an MQTT broker, :mod:`nidmpc.plant.mqtt`, through :mod:`nidmpc.loop`)."""

LOOP_PLANTS = ("emulator", "boards", "mqtt")
"""The plants stepped by the loop in real time."""

#: How far (m, rad) measured start poses may be from ``initial_conditions`` on real boards
#: before a warning says so (nothing drives the robots there).
START_TOLERANCE = (0.05, 0.2)

BOUNDARY_MESSAGE = "iteration(s) robots were outside the boundaries."
COLLISION_MESSAGE = "iteration(s) where robots collided."
ACTUATOR_MESSAGE = (
    "iteration(s) where the actuator limits of at least one robot were exceeded and "
    "thresholded to their maximum rotational velocity."
)


@dataclass(frozen=True)
class RunSummary:
    """What :meth:`Robotarium.call_at_scripts_end` reports.

    ``iterations``: steps taken; ``estimated_time``: ``iterations * time_step`` (s) rounded up, the
    run time on the testbed; ``boundary``/``collision``: the largest per-robot count of steps
    outside the arena / in collision; ``actuator``: steps where at least one robot's command
    exceeded the wheel limit; the per-robot arrays hold every robot's count.
    """

    iterations: int
    estimated_time: int
    boundary: int
    collision: int
    actuator: int
    boundary_per_robot: NDArray[np.int64] = field(repr=False)
    collision_per_robot: NDArray[np.int64] = field(repr=False)
    actuator_per_robot: NDArray[np.int64] = field(repr=False)

    @property
    def ok(self) -> bool:
        """No boundary, collision or actuator errors."""
        return self.boundary == 0 and self.collision == 0 and self.actuator == 0

    def lines(self) -> list[str]:
        """The report as printed, one string per line."""
        out = [
            "##### DEBUG OUTPUT #####",
            f"Your simulation will take approximately {self.estimated_time} real seconds when "
            "deployed on the Robotarium.",
        ]
        if self.ok:
            out.append("No errors in your simulation! Acceptance of your experiment is likely!")
            return out
        if self.boundary:
            out.append(f"\t Simulation had {self.boundary} {BOUNDARY_MESSAGE}")
        if self.collision:
            out.append(f"\t Simulation had {self.collision} {COLLISION_MESSAGE}")
        if self.actuator:
            out.append(f"\t Simulation had {self.actuator} {ACTUATOR_MESSAGE}")
        return out


def _require_bool(name: str, value: object) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} = {value!r}: expected a bool")
    return bool(value)


class ClassicRobotarium(Closing):
    """Classic rps (0.0.0)'s Robotarium on nidmpc's plants (``Robotarium(rps_version="0.0.0")``).

    ``number_of_robots``: N in [0, 50]; ``show_figure``: draw the arena with matplotlib (with
    ``False`` nothing graphical is imported); ``sim_in_real_time``: with a figure, pace ``step()``
    to ``time_step`` of wall time (as rps; headless runs are never paced);
    ``initial_conditions``: float poses (3, N) ``[x; y; theta]``, or empty/None for random ones
    (``seed``). Keyword-only: ``plant`` one of :data:`PLANTS`, ``"euler"`` (rps's forward
    Euler, default), ``"sim"`` (:mod:`nidmpc.plant.sim`, exact arcs; ``sim_settings`` for noise and
    delay), ``"emulator"`` (``gritsbot-sim`` started at ``initial_conditions``, ``time_scale``
    times faster than real time, extra flags ``emulator_args``; or a running ``emulator``, left
    running) or ``"boards"`` (one serial port per robot in ``ports``, poses from the tracker feed
    at ``tracker`` ``"host:port"``, robot ``i`` being entry ``tracker_indices[i]`` of the feed)
    or ``"mqtt"`` (robot ``i`` is ``robot_ids[i]`` of the fleet behind the broker at ``broker``
    ``"host:port"``; ``broker_options``: authentication and TLS, the further fields of
    :class:`nidmpc.network.client.BrokerOptions`; ``time_scale`` that of an emulated fleet). On
    those three, ``get_poses()`` refuses poses older than ``max_pose_age`` (s, emulated),
    ``log_folder`` logs every step as a loop run (``run.json``, ``ticks.csv``,
    ``summary.json``), and :meth:`close` (also :meth:`call_at_scripts_end`, leaving a ``with``
    block, an error inside the class, interpreter exit) stops every robot.
    """

    # rps v2 spells the constants as upper-case class attributes; classic rps as lower-case
    # instance attributes (set in __init__). nidmpc models the GRITSbot X of classic rps:
    # BASE_LENGTH is 0.105 m (v2 changed it to 0.11 m).
    TIME_STEP: ClassVar[float] = 0.033
    ROBOT_DIAMETER: ClassVar[float] = 0.11
    WHEEL_RADIUS: ClassVar[float] = 0.016
    BASE_LENGTH: ClassVar[float] = 0.105
    MAX_LINEAR_VELOCITY: ClassVar[float] = 0.2
    MAX_WHEEL_VELOCITY: ClassVar[float] = 0.2 / 0.016
    MAX_ANGULAR_VELOCITY: ClassVar[float] = 2.0 * (0.016 / 0.11) * (0.2 / 0.016)
    COLLISION_DIAMETER: ClassVar[float] = 0.135
    COLLISION_OFFSET: ClassVar[float] = 0.025
    BOUNDARIES: ClassVar[tuple[float, float, float, float]] = (-1.6, 1.6, -1.0, 1.0)
    MAX_ROBOTS: ClassVar[int] = 50

    def __init__(
        self,
        number_of_robots: int = -1,
        show_figure: bool = True,
        sim_in_real_time: bool = True,
        initial_conditions: ArrayLike | None = None,
        *,
        plant: str = "euler",
        sim_settings: SimSettings | None = None,
        seed: int | None = None,
        time_scale: float = 1.0,
        emulator: Emulator | None = None,
        emulator_args: Sequence[str] = (),
        ports: Sequence[str] | None = None,
        tracker: str | tuple[str, int] | None = None,
        tracker_indices: Sequence[int] | None = None,
        max_pose_age: float = 0.1,
        broker: str | tuple[str, int] | None = None,
        robot_ids: Sequence[str | int] | None = None,
        broker_options: Mapping[str, Any] | None = None,
        log_folder: Path | str | None = None,
    ) -> None:
        if isinstance(number_of_robots, bool) or not isinstance(
            number_of_robots, (int, np.integer)
        ):
            raise TypeError(f"number_of_robots = {number_of_robots!r}: expected an int")
        if not 0 <= number_of_robots <= self.MAX_ROBOTS:
            raise ValueError(
                f"number_of_robots = {number_of_robots}: expected 0 to {self.MAX_ROBOTS}"
            )
        self.number_of_robots = int(number_of_robots)
        self.show_figure = _require_bool("show_figure", show_figure)
        self.sim_in_real_time = _require_bool("sim_in_real_time", sim_in_real_time)
        if plant not in PLANTS:
            raise ValueError(f"plant = {plant!r}: expected one of {', '.join(PLANTS)}")
        if sim_settings is not None and plant != "sim":
            raise ValueError("sim_settings is only used with plant='sim'")
        self._check_loop_options(
            plant,
            time_scale,
            emulator,
            emulator_args,
            ports,
            tracker,
            tracker_indices,
            broker,
            robot_ids,
            broker_options,
            log_folder,
        )
        self.plant = plant
        self._loop: LoopPlant | None = None
        """Every plant's loop (None without robots); real-time for :data:`LOOP_PLANTS`."""
        self._realtime = plant in LOOP_PLANTS

        # Classic rps constants (instance attributes, lower case).
        self.time_step = self.TIME_STEP
        self.robot_diameter = self.ROBOT_DIAMETER
        self.robot_radius = 0.5 * self.ROBOT_DIAMETER
        self.wheel_radius = self.WHEEL_RADIUS
        self.base_length = self.BASE_LENGTH
        self.max_linear_velocity = self.MAX_LINEAR_VELOCITY
        self.max_wheel_velocity = self.MAX_WHEEL_VELOCITY
        self.max_angular_velocity = self.MAX_ANGULAR_VELOCITY
        self.collision_diameter = self.COLLISION_DIAMETER
        self.collision_offset = self.COLLISION_OFFSET
        x_min, x_max, y_min, y_max = self.BOUNDARIES
        self.boundaries = [x_min, y_min, x_max - x_min, y_max - y_min]
        """Lower-left corner, width, height (m), as classic rps."""
        self.profile = PlantProfile(
            wheel_radius=self.wheel_radius,
            base_length=self.base_length,
            max_speed=self.max_linear_velocity,
            wheel_speed_limit=self.max_wheel_velocity,
            period=self.time_step,
        )
        self.robot = robot_profile("gritsbot-x")
        """The GRITSbot X's numbers (the constants above) for the loop's tick."""

        self.initial_conditions = self._initial_conditions(initial_conditions, seed)
        self.poses = self.initial_conditions.copy()
        """True poses (3, N) ``[x; y; theta]``, ``theta`` wrapped to ``(-pi, pi]``."""
        self.velocities = np.zeros((2, self.number_of_robots))
        """The commanded (unsaturated) ``[v; w]`` (2, N) that the next step applies."""
        self.applied_velocities = np.zeros((2, self.number_of_robots))
        """``[v; w]`` (2, N) after per-wheel clipping, as applied by the last step."""
        self._measured = self.poses.copy()

        self._iterations = 0
        self._boundary = np.zeros(self.number_of_robots, dtype=np.int64)
        self._collision = np.zeros(self.number_of_robots, dtype=np.int64)
        self._actuator_robot = np.zeros(self.number_of_robots, dtype=np.int64)
        self._actuator_iterations = 0
        self._called_step_already = True
        self._checked_poses_already = False
        self._previous_render_time = time.monotonic()

        if self.number_of_robots and not self._realtime:
            rows = self.poses.T
            stepped = (
                EulerPlant(self.profile, rows, heading_first=True)
                if plant == "euler"
                else SimPlant(self.profile, rows, sim_settings)
            )
            self._loop = LoopPlant.simulate(stepped, self.robot)
            self._measured = self._loop.poses()
        if self._realtime:
            self._loop = self._start_loop(
                initial_conditions is None or np.asarray(initial_conditions).size == 0,
                time_scale=time_scale,
                emulator=emulator,
                emulator_args=emulator_args,
                ports=ports,
                tracker=tracker,
                tracker_indices=tracker_indices,
                max_pose_age=max_pose_age,
                broker=broker,
                robot_ids=robot_ids,
                broker_options=broker_options,
                log_folder=log_folder,
            )

        self.figure: Any = None
        self.axes: Any = None
        self._chassis: list[Any] = []
        self._headings: list[Any] = []
        if self.show_figure:
            self._init_figure()

    # ------------------------------------------------------------------ set-up

    def _check_loop_options(
        self,
        plant: str,
        time_scale: float,
        emulator: Emulator | None,
        emulator_args: Sequence[str],
        ports: Sequence[str] | None,
        tracker: str | tuple[str, int] | None,
        tracker_indices: Sequence[int] | None,
        broker: str | tuple[str, int] | None,
        robot_ids: Sequence[str | int] | None,
        broker_options: Mapping[str, Any] | None,
        log_folder: Path | str | None,
    ) -> None:
        networked = (
            ("broker", broker is not None),
            ("robot_ids", robot_ids is not None),
            ("broker_options", broker_options is not None),
        )
        if plant not in LOOP_PLANTS:
            given = [
                name
                for name, value in (
                    ("time_scale", time_scale != 1.0),
                    ("emulator", emulator is not None),
                    ("emulator_args", bool(emulator_args)),
                    ("ports", ports is not None),
                    ("tracker", tracker is not None),
                    ("tracker_indices", tracker_indices is not None),
                    ("log_folder", log_folder is not None),
                    *networked,
                )
                if value
            ]
            if given:
                raise ValueError(
                    f"{', '.join(given)}: only used with plant='emulator' or 'boards' or 'mqtt'"
                )
            return
        if plant != "mqtt":
            given = [name for name, value in networked if value]
            if given:
                raise ValueError(f"{', '.join(given)}: only used with plant='mqtt'")
        if self.number_of_robots == 0:
            raise ValueError(f"plant = {plant!r} needs number_of_robots >= 1")
        if (
            isinstance(time_scale, bool)
            or not isinstance(time_scale, (int, float))
            or not math.isfinite(time_scale)
            or time_scale <= 0
        ):
            raise ValueError(f"time_scale = {time_scale!r}: expected a positive number")
        if plant == "mqtt":
            if emulator is not None or emulator_args:
                raise ValueError("emulator and emulator_args are for plant='emulator'")
            if ports is not None or tracker is not None or tracker_indices is not None:
                raise ValueError(
                    "ports, tracker and tracker_indices are for plant='boards'; over MQTT the "
                    "poses come from the broker"
                )
            if broker is None:
                raise ValueError("plant='mqtt' needs broker='host:port'")
            if (
                robot_ids is None
                or isinstance(robot_ids, (str, bytes))
                or len(robot_ids) != self.number_of_robots
            ):
                raise ValueError(
                    f"robot_ids = {robot_ids!r}: expected a sequence of {self.number_of_robots} "
                    "robot ids, one per robot"
                )
            return
        if plant == "emulator":
            if ports is not None or tracker is not None or tracker_indices is not None:
                raise ValueError(
                    "ports, tracker and tracker_indices are for plant='boards'; the emulator "
                    "provides its own"
                )
            if emulator is not None and emulator_args:
                raise ValueError("emulator_args are for an emulator this class starts")
            return
        if emulator is not None or emulator_args:
            raise ValueError("emulator and emulator_args are for plant='emulator'")
        if time_scale != 1.0:
            raise ValueError(f"time_scale = {time_scale!r}: real boards run at time_scale 1")
        if ports is None or isinstance(ports, str) or len(ports) != self.number_of_robots:
            raise ValueError(
                f"ports = {ports!r}: expected a sequence of {self.number_of_robots} serial "
                "ports, one per robot"
            )
        if tracker is None:
            raise ValueError("plant='boards' needs tracker='host:port' (the pose feed)")

    def _start_loop(self, unplaced: bool, **options: Any) -> LoopPlant:
        if self.plant == "emulator":
            loop = LoopPlant.start_emulator(
                self.initial_conditions,
                period=self.time_step,
                time_scale=float(options["time_scale"]),
                max_pose_age=float(options["max_pose_age"]),
                extra_args=list(options["emulator_args"]),
                emulator=options["emulator"],
                folder=options["log_folder"],
            )
        elif self.plant == "boards":
            loop = LoopPlant.open_boards(
                list(options["ports"]),
                options["tracker"],
                period=self.time_step,
                max_pose_age=float(options["max_pose_age"]),
                indices=options["tracker_indices"],
                folder=options["log_folder"],
            )
        else:
            loop = LoopPlant.connect_mqtt(
                options["broker"],
                list(options["robot_ids"]),
                period=self.time_step,
                time_scale=float(options["time_scale"]),
                max_pose_age=float(options["max_pose_age"]),
                broker_options=options["broker_options"],
                folder=options["log_folder"],
            )
        try:
            measured = loop.poses()
        except BaseException:
            loop.close()
            raise
        if self.plant != "emulator":
            if unplaced:
                self.initial_conditions = measured.copy()
            else:
                offset = np.hypot(*(measured[:2] - self.initial_conditions[:2]))
                turn = np.abs(np.angle(np.exp(1j * (measured[2] - self.initial_conditions[2]))))
                far = np.flatnonzero((offset > START_TOLERANCE[0]) | (turn > START_TOLERANCE[1]))
                if far.size:
                    logger.warning(
                        "robots %s stand %s m / %s rad from initial_conditions; nothing drives "
                        "them there on plant=%r",
                        far.tolist(),
                        np.round(offset[far], 3).tolist(),
                        np.round(turn[far], 3).tolist(),
                        self.plant,
                    )
        self.poses = measured.copy()
        self._measured = measured
        return loop

    def _initial_conditions(self, value: ArrayLike | None, seed: int | None) -> FloatArray:
        n = self.number_of_robots
        if value is None or np.asarray(value).size == 0:
            if n == 0:
                return np.zeros((3, 0))
            return generate_initial_conditions(n, spacing=0.2, width=2.5, height=1.5, seed=seed)
        array = np.asarray(value)
        if np.issubdtype(array.dtype, np.integer) or array.dtype == np.bool_:
            raise ValueError(
                f"initial_conditions has dtype {array.dtype}: expected floats (rps would update "
                "an integer array in place and truncate every step); pass "
                "initial_conditions.astype(float)"
            )
        poses = as_columns("initial_conditions", array, 3, "x, y, theta (m, m, rad)")
        if poses.shape[1] != n:
            raise ValueError(
                f"initial_conditions has {poses.shape[1]} columns: expected (3, {n}), one "
                "column per robot"
            )
        poses[2] = np.arctan2(np.sin(poses[2]), np.cos(poses[2]))
        return poses

    def _init_figure(self) -> None:
        import matplotlib.patches as patches
        import matplotlib.pyplot as plt

        self.figure, self.axes = plt.subplots()
        self.axes.set_axis_off()
        self.axes.set_aspect("equal")
        x0, y0, width, height = self.boundaries
        self.axes.add_patch(patches.Rectangle((x0, y0), width, height, fill=False))
        self.axes.set_xlim(x0 - 0.1, x0 + width + 0.1)
        self.axes.set_ylim(y0 - 0.1, y0 + height + 0.1)
        for i in range(self.number_of_robots):
            chassis = patches.RegularPolygon(
                tuple(self.poses[:2, i]),
                4,
                radius=math.sqrt(2.0) * self.robot_radius,
                orientation=self.poses[2, i] + math.pi / 4,
                facecolor="#FFD700",
                edgecolor="k",
            )
            self.axes.add_patch(chassis)
            (heading,) = self.axes.plot([], [], "k-", linewidth=2)
            self._chassis.append(chassis)
            self._headings.append(heading)
        self._draw()
        if plt.get_backend().lower() != "agg":
            plt.ion()
            plt.show()

    def _draw(self) -> None:
        for i in range(self.number_of_robots):
            x, y, theta = self.poses[:, i]
            self._chassis[i].xy = (x, y)
            self._chassis[i].orientation = theta + math.pi / 4
            tip = (x + self.robot_radius * math.cos(theta), y + self.robot_radius * math.sin(theta))
            self._headings[i].set_data([x, tip[0]], [y, tip[1]])
        self.figure.canvas.draw_idle()
        self.figure.canvas.flush_events()

    # ------------------------------------------------------------------ the rps API

    def get_poses(self) -> FloatArray:
        """The poses (3, N) ``[x; y; theta]`` (m, m, rad), a copy; once per :meth:`step`.

        With ``plant="sim"`` and pose noise, these are the measured (noisy) poses. With
        ``plant="emulator"``, ``"boards"`` or ``"mqtt"``, the tracker's newest poses; a pose older
        than ``max_pose_age`` raises :class:`nidmpc.robotarium.hardware.StalePoseError` after
        every robot is stopped.
        """
        if self._checked_poses_already:
            raise RuntimeError("Can only call get_poses() once per call of step().")
        if self._realtime:
            assert self._loop is not None
            with self._stopping_on_error():
                self._measured = self._loop.poses()
            self.poses = self._measured.copy()
        self._called_step_already = False
        self._checked_poses_already = True
        return self._measured.copy()

    def set_velocities(self, ids: ArrayLike, velocities: ArrayLike) -> None:
        """Command ``[v; w]`` (m/s, rad/s) to the robots ``ids``: ``velocities`` is (2, len(ids)).

        Robots not in ``ids`` keep their previous command. Nothing is clipped here: ``step()``
        counts the commands that exceed the wheel limit, then clips each wheel.
        """
        index = np.asarray(ids)
        if index.ndim == 0:
            index = index.reshape(1)
        if index.ndim != 1 or not (index.size == 0 or np.issubdtype(index.dtype, np.integer)):
            raise ValueError(f"ids = {ids!r}: expected a 1-D sequence of integer robot indices")
        if np.any(index < 0) or np.any(index >= self.number_of_robots):
            raise ValueError(
                f"ids = {index.tolist()}: expected indices in [0, {self.number_of_robots})"
            )
        if np.unique(index).size != index.size:
            raise ValueError(f"ids = {index.tolist()}: expected each robot at most once")
        dxu = as_columns("velocities", velocities, 2, "v (m/s) and w (rad/s)")
        if dxu.shape[1] != index.size:
            raise ValueError(
                f"velocities has {dxu.shape[1]} columns but ids has {index.size} entries: "
                "expected one column per id"
            )
        self.velocities[:, index] = dxu

    def step(self) -> None:
        """Validate, then one tick of the loop: clip each wheel, advance every robot by
        ``time_step`` (s) (or send the wheel speeds and wait for the next deadline); redraw."""
        if self._called_step_already:
            raise RuntimeError("Make sure to call get_poses before calling step() again.")
        self._called_step_already = True
        self._checked_poses_already = False

        self._validate()
        self._iterations += 1
        if self._realtime:
            assert self._loop is not None
            with self._stopping_on_error():
                if self.show_figure:
                    self._draw()
                # One tick of the loop: the same per-wheel clipping as the in-process plants (the
                # board clips again), the send, the log row, the wait for the next deadline.
                self._applied(self._loop, self._loop.step(self.velocities))
            return
        if self._loop is not None:
            # One tick of the loop: wheel speeds, per-wheel clipping, the plant's step.
            self._applied(self._loop, self._loop.step(self.velocities))
            true = self._loop.true_poses()
            assert true is not None
            measured = self._loop.poses()
            if self.plant == "sim":  # the sim's theta is continuous; rps's is wrapped
                true[2] = np.arctan2(np.sin(true[2]), np.cos(true[2]))
                measured[2] = np.arctan2(np.sin(measured[2]), np.cos(measured[2]))
            self.poses = true
            self._measured = measured

        if self.show_figure:
            if self.sim_in_real_time:
                wait = self._previous_render_time + self.time_step - time.monotonic()
                if wait > 0.0:
                    time.sleep(wait)
                self._previous_render_time = time.monotonic()
            self._draw()

    def call_at_scripts_end(self) -> RunSummary:
        """Stop the robots (:meth:`close`), print the end-of-script report (estimated run time,
        errors) and return it."""
        self.close()
        summary = self.summary()
        for line in summary.lines():
            print(line)
        return summary

    # ------------------------------------------------------------------ the loop's end

    @property
    def loop(self) -> LoopPlant | None:
        """The real-time loop of ``plant="emulator"``/``"boards"``/``"mqtt"`` (else None)."""
        return self._loop if self._realtime else None

    def close(self) -> list[str]:
        """Stop every robot and close the links (and an emulator this class started); per robot
        ``""`` or why the stop was not confirmed. Harmless twice; nothing to do on the in-process
        plants."""
        if self._loop is None or not self._realtime:
            return []
        return self._loop.close()

    def _stopping_on_error(self) -> _StopOnError:
        return _StopOnError(self)

    # ------------------------------------------------------------------ counters

    @property
    def iterations(self) -> int:
        """Steps taken so far."""
        return self._iterations

    @property
    def boundary_violations(self) -> NDArray[np.int64]:
        """Per robot, the steps it started outside the arena (N,)."""
        return self._boundary.copy()

    @property
    def collisions(self) -> NDArray[np.int64]:
        """Per robot, the steps it started in collision with another robot (N,)."""
        return self._collision.copy()

    @property
    def actuator_limit_hits(self) -> NDArray[np.int64]:
        """Per robot, the steps whose command exceeded the wheel limit (N,)."""
        return self._actuator_robot.copy()

    @property
    def actuator_limit_iterations(self) -> int:
        """Steps where at least one robot's command exceeded the wheel limit."""
        return self._actuator_iterations

    @property
    def errors(self) -> dict[str, int]:
        """The counters as rps keeps them: ``boundary``, ``collision`` (largest per robot) and
        ``actuator`` (steps), present only when non-zero."""
        out: dict[str, int] = {}
        if self._boundary.size and self._boundary.max() > 0:
            out["boundary"] = int(self._boundary.max())
        if self._collision.size and self._collision.max() > 0:
            out["collision"] = int(self._collision.max())
        if self._actuator_iterations:
            out["actuator"] = self._actuator_iterations
        return out

    def summary(self) -> RunSummary:
        """The counters so far as a :class:`RunSummary` (nothing printed)."""
        errors = self.errors
        return RunSummary(
            iterations=self._iterations,
            estimated_time=math.ceil(round(self._iterations * self.time_step, 9)),
            boundary=errors.get("boundary", 0),
            collision=errors.get("collision", 0),
            actuator=errors.get("actuator", 0),
            boundary_per_robot=self._boundary.copy(),
            collision_per_robot=self._collision.copy(),
            actuator_per_robot=self._actuator_robot.copy(),
        )

    def wheel_speeds(self, dxu: ArrayLike) -> FloatArray:
        """Wheel speeds (2, N) ``[left; right]`` (rad/s) of unicycle commands ``dxu`` (2, N)."""
        u = as_columns("dxu", dxu, 2, "v (m/s) and w (rad/s)")
        if u.shape[1] == 0:
            return np.zeros((2, 0))
        return np.ascontiguousarray(nidmpc.unicycle_to_wheels(u.T, self.robot).T)

    def _validate(self) -> None:
        x, y = self.poses[0], self.poses[1]
        x0, y0, width, height = self.boundaries
        outside = (x < x0) | (x > x0 + width) | (y < y0) | (y > y0 + height)
        self._boundary += outside
        # Collision geometry of rps: points offset forward along each heading.
        points = self.poses[:2] + self.collision_offset * np.vstack(
            (np.cos(self.poses[2]), np.sin(self.poses[2]))
        )
        hit = np.zeros(self.number_of_robots, dtype=bool)
        for j in range(self.number_of_robots - 1):
            distance = np.hypot(*(points[:, j + 1 :] - points[:, j : j + 1]))
            close = distance < self.collision_diameter
            if np.any(close):
                hit[j] = True
                hit[j + 1 :][close] = True
        self._collision += hit

    def _applied(self, loop: LoopPlant, record: TickRecord) -> None:
        """Count the robots whose command the tick clipped (a wheel over the limit) and keep
        what it sent."""
        exceeded = record.values["saturated"] > 0.0
        self._actuator_robot += exceeded
        if np.any(exceeded):
            self._actuator_iterations += 1
        self.applied_velocities = loop.applied(record)


class _StopOnError:
    """Context manager: an exception inside stops the robot's plant before it propagates."""

    def __init__(self, owner: ClassicRobotarium) -> None:
        self.owner = owner

    def __enter__(self) -> None:
        return None

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc is not None:
            self.owner.close()
