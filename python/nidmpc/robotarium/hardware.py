"""The ``Robotarium`` classes' plants, column-major, over :mod:`nidmpc.loop`.

:class:`LoopPlant` adapts the script-driven loop (:class:`nidmpc.loop.stepper.Stepper`: the one
tick, :func:`nidmpc.loop.tick.tick`; first-pose wait, pose age, link states, absolute deadlines
at ``period / time_scale`` real seconds, the log) to rps's (3, N) / (2, N) arrays, on one of the
plants of :mod:`nidmpc.plant`: a ``gritsbot-sim`` emulator (:meth:`LoopPlant.start_emulator`),
serial boards and a tracker feed (:meth:`LoopPlant.open_boards`), a fleet over MQTT
(:meth:`LoopPlant.connect_mqtt`), or an in-process plant advanced one period per step
(:meth:`LoopPlant.simulate`: rps's forward Euler, :class:`nidmpc.plant.euler.EulerPlant`, or
:class:`nidmpc.plant.sim.SimPlant`). Its own part is rps's rule that a script acts on every
robot: a stale or missing pose raises :class:`StalePoseError` (the robots are stopped) instead of
skipping that robot as the loop would.

:meth:`LoopPlant.close` stops every robot (the Stepper's stop, in parallel and retried once) and
then closes the plant it owns; it runs once, whether called, or at garbage collection, or at
interpreter exit (a :func:`weakref.finalize`).
"""

from __future__ import annotations

import logging
import weakref
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import nidmpc
from nidmpc.driver import GRITSBOT_X, DriverError, Emulator, Tracker, TrackerError
from nidmpc.loop.settings import LoopSettings, Saturation
from nidmpc.loop.stepper import Stepper
from nidmpc.loop.tick import TickRecord
from nidmpc.plant.base import Plant, PlantPair, SteppedPlant
from nidmpc.plant.boards import BoardFleet, TrackerPoses
from nidmpc.profiles import robot_profile
from nidmpc.robotarium._arrays import FloatArray

__all__ = ["LoopPlant", "StalePoseError", "emulator_pose_args", "parse_address"]

logger = logging.getLogger(__name__)


class StalePoseError(TrackerError):
    """The tracker has no pose of a robot younger than the plant's ``max_pose_age``."""


def emulator_pose_args(poses: FloatArray) -> list[str]:
    """``gritsbot-sim`` arguments placing robot ``i`` at ``poses[:, i]`` (3, N), GRITSbot X."""
    args = ["--profile", GRITSBOT_X.name]
    for x, y, theta in np.asarray(poses, dtype=np.float64).T.tolist():
        args += ["--pose", f"{x!r},{y!r},{theta!r}"]
    return args


def parse_address(address: str | tuple[str, int], what: str = "tracker") -> tuple[str, int]:
    """``(host, port)`` from ``"host:port"`` or a pair; ValueError naming ``what`` otherwise."""
    if isinstance(address, tuple):
        if len(address) == 2 and isinstance(address[0], str) and isinstance(address[1], int):
            return address[0], address[1]
    elif isinstance(address, str) and ":" in address:
        host, _, port = address.rpartition(":")
        if host and port.isdigit():
            return host, int(port)
    raise ValueError(f"{what} = {address!r}: expected 'host:port' or (host, port)")


def _robot() -> nidmpc.RobotProfile:
    """The GRITSbot X of classic rps (the driver's boards run it)."""
    return robot_profile(GRITSBOT_X.name)


def _shutdown(stepper: Stepper, closers: Sequence[Callable[[], object]]) -> None:
    """Stop every robot (the stepper's stop), then close what the plant owns, in order."""
    try:
        try:
            stepper.close()
        finally:
            for index, problem in enumerate(stepper.stops):
                if problem:
                    logger.warning(
                        "robot %d: stop not confirmed (%s); its board's watchdog stops it 0.5 s "
                        "after the last command",
                        index,
                        problem,
                    )
    finally:
        problems: list[BaseException] = []
        for close in closers:
            try:
                close()
            except Exception as error:  # close the rest; report the first
                problems.append(error)
        if problems:
            raise problems[0]


class LoopPlant:
    """N robots of a ``plant``, stepped by a :class:`Stepper`: a real-time plant once per real
    period, a simulated one (:class:`nidmpc.plant.base.SteppedPlant`) one period per step.

    ``closers`` close what the plant is made of (boards, tracker, broker connection, an emulator
    started for it) after the final stop. ``period`` (s, emulated) over ``time_scale`` is the
    real period; ``max_pose_age`` (s, emulated) is the oldest pose :meth:`poses` returns;
    ``folder``: where the steps are logged as a loop run (None: not logged); ``robot``: the
    wheel geometry and limit the tick uses (default the GRITSbot X of classic rps).
    """

    def __init__(
        self,
        plant: Plant | SteppedPlant,
        count: int,
        closers: Sequence[Callable[[], object]] = (),
        *,
        period: float,
        time_scale: float = 1.0,
        max_pose_age: float = 0.1,
        emulator: Emulator | None = None,
        first_pose_timeout: float = 5.0,
        send_budget: float = 0.6,
        stop_timeout: float = 1.5,
        folder: Path | str | None = None,
        meta: Mapping[str, Any] | None = None,
        robot: nidmpc.RobotProfile | None = None,
    ) -> None:
        """Wait for a complete pose of every robot (closing everything if none comes)."""
        self.count = count
        self.plant = plant
        self.robot = robot if robot is not None else _robot()
        self.emulator = emulator
        """The ``gritsbot-sim`` this plant started and stops (None: not one of ours)."""
        self.settings = LoopSettings(
            period=float(period),
            time_scale=float(time_scale),
            # rps clips each wheel to its limit; so does the tick with "clipped".
            saturation=Saturation.CLIPPED,
            max_pose_age=float(max_pose_age),
            send_budget=float(send_budget),
            stop_timeout=float(stop_timeout),
            first_pose_timeout=float(first_pose_timeout),
        )
        try:
            self.stepper = Stepper(
                self.robot, plant, count, self.settings, folder=folder, name="rps", meta=meta
            )
        except BaseException:
            for close in closers:
                close()
            raise
        self._finalizer = weakref.finalize(self, _shutdown, self.stepper, list(closers))

    # -- construction ------------------------------------------------------------------------

    @classmethod
    def simulate(
        cls,
        plant: SteppedPlant,
        robot: nidmpc.RobotProfile,
        *,
        folder: Path | str | None = None,
    ) -> LoopPlant:
        """Step the in-process ``plant`` one ``robot.period`` per :meth:`step` (simulated time,
        never paced): the tick with ``robot``'s wheel geometry and per-wheel clipping."""
        return cls(
            plant,
            plant.count,
            period=robot.period,
            folder=folder,
            meta={"source": "simulated"},
            robot=robot,
        )

    @classmethod
    def start_emulator(
        cls,
        poses: FloatArray,
        *,
        period: float,
        time_scale: float,
        max_pose_age: float = 0.1,
        extra_args: Sequence[str] = (),
        emulator: Emulator | None = None,
        folder: Path | str | None = None,
    ) -> LoopPlant:
        """Start ``gritsbot-sim`` with one robot per column of ``poses`` (3, N) and drive it.

        With ``emulator`` (already started, e.g. with :func:`emulator_pose_args`), drive that one
        instead; it is left running by :meth:`close`.
        """
        owned = emulator is None
        emu = (
            Emulator(poses.shape[1], time_scale, [*emulator_pose_args(poses), *extra_args]).start()
            if emulator is None
            else emulator
        )
        try:
            if emu.robots != poses.shape[1]:
                raise ValueError(f"emulator serves {emu.robots} robots: expected {poses.shape[1]}")
            fleet = BoardFleet.from_emulator(emu, profile=GRITSBOT_X)
            try:
                fleet.prepare()
                tracker = emu.tracker()
            except BaseException:
                fleet.close()
                raise
        except BaseException:
            if owned:
                emu.stop()
            raise
        closers: list[Callable[[], object]] = [fleet.close, tracker.close]
        if owned:
            closers.append(emu.stop)
        return cls(
            PlantPair(TrackerPoses(tracker, len(fleet)), fleet),
            len(fleet),
            closers,
            period=period,
            time_scale=emu.time_scale,
            max_pose_age=max_pose_age,
            emulator=emu if owned else None,
            folder=folder,
            meta={"source": "emulator"},
        )

    @classmethod
    def open_boards(
        cls,
        ports: Sequence[str],
        tracker: str | tuple[str, int],
        *,
        period: float,
        max_pose_age: float = 0.1,
        indices: Sequence[int] | None = None,
        board_timeout: float = 0.1,
        folder: Path | str | None = None,
    ) -> LoopPlant:
        """Open a board on every port (robot ``i`` on ``ports[i]``) and the tracker feed at
        ``tracker`` (``"host:port"``); ``indices[i]`` is robot ``i``'s entry in the feed."""
        host, port = parse_address(tracker)
        fleet = BoardFleet.open(list(ports), profile=GRITSBOT_X, timeout=board_timeout)
        try:
            fleet.prepare()
            feed = Tracker(host, port)
            try:
                poses = TrackerPoses(feed, len(fleet), indices)
            except BaseException:
                feed.close()
                raise
        except BaseException:
            fleet.close()
            raise
        return cls(
            PlantPair(poses, fleet),
            len(fleet),
            [fleet.close, feed.close],
            period=period,
            max_pose_age=max_pose_age,
            folder=folder,
            meta={"source": "boards", "ports": list(ports), "tracker": f"{host}:{port}"},
        )

    @classmethod
    def connect_mqtt(
        cls,
        broker: str | tuple[str, int],
        robot_ids: Sequence[str | int],
        *,
        period: float,
        time_scale: float = 1.0,
        max_pose_age: float = 0.1,
        broker_options: Mapping[str, Any] | None = None,
        ready_timeout: float = 10.0,
        folder: Path | str | None = None,
    ) -> LoopPlant:
        """Drive the robots ``robot_ids`` through the MQTT broker at ``broker`` (``"host:port"``)
        (:class:`nidmpc.plant.mqtt.MqttPlant`); ``broker_options`` are further fields of
        :class:`nidmpc.network.client.BrokerOptions` (``username``, ``password``,
        ``password_file``, ``tls``, ``ca_file``, ``cert_file``, ``key_file``, ``keepalive``).
        Waits ``ready_timeout`` real seconds for every agent and robot."""
        from nidmpc.network.client import BrokerOptions
        from nidmpc.plant.mqtt import MqttPlant

        host, port = parse_address(broker, "broker")
        extra = dict(broker_options or {})
        for name in ("host", "port"):
            if name in extra:
                raise ValueError(f"broker_options[{name!r}]: give it in broker='host:port'")
        try:
            options = BrokerOptions(host, port, **extra)
        except TypeError as error:
            raise ValueError(f"broker_options: {error}") from None
        fleet = MqttPlant(options, list(robot_ids), _robot())
        fleet.start()
        try:
            fleet.wait_ready(ready_timeout)
        except BaseException:
            fleet.close()
            raise
        return cls(
            PlantPair(fleet.poses, fleet.commands),
            len(fleet.robot_ids),
            [fleet.close],
            period=period,
            time_scale=time_scale,
            max_pose_age=max_pose_age,
            folder=folder,
            meta={"source": "mqtt", "broker": options.address, "robot_ids": fleet.robot_ids},
        )

    # -- one step ----------------------------------------------------------------------------

    def poses(self) -> FloatArray:
        """The newest poses (3, N) ``[x; y; theta]`` (m, m, rad).

        Waits at most ``max_pose_age`` (real seconds over the time scale) for a newer sample
        while some pose is too old; raises :class:`StalePoseError` naming the robots and ages
        if one stays so, or if the plant has no pose of a robot.
        """
        self._require_open()
        settings = self.settings
        seen = self.stepper.refresh(settings.max_pose_age / settings.time_scale)
        if not bool(np.all(seen.fresh)):
            missing = np.flatnonzero(~np.all(np.isfinite(seen.poses), axis=1))
            if missing.size:
                raise StalePoseError(
                    f"the tracker has no pose of robots {missing.tolist()}; the robots were stopped"
                )
            old = np.flatnonzero(~seen.fresh)
            raise StalePoseError(
                f"the newest tracker pose of robots {old.tolist()} is "
                f"{float(np.max(seen.age)):.3f} s old (emulated time), older than "
                f"max_pose_age = {settings.max_pose_age:g} s: the tracker feed has stalled; the "
                "robots were stopped"
            )
        return np.asarray(seen.poses, dtype=np.float64).T.copy()

    def true_poses(self) -> FloatArray | None:
        """A simulated plant's true poses (3, N) the next step starts from (None for real
        robots)."""
        true = self.stepper.observation.true_poses
        return None if true is None else true.T.copy()

    def step(self, velocities: FloatArray) -> TickRecord:
        """Run robot ``i``'s ``velocities[:, i]`` ``[v; w]`` (m/s, rad/s) through the loop's tick
        (wheel speeds, per-wheel clipping, send, log), then wait for the next deadline (a
        real-time plant) or advance the plant one period (a simulated one)."""
        self._require_open()
        return self.stepper.step(velocities[0], velocities[1])

    def applied(self, record: TickRecord) -> FloatArray:
        """``[v; w]`` (2, N) (m/s, rad/s) that ``record``'s tick sent: its clipped wheel speeds
        as unicycle inputs (rps's thresholded velocities)."""
        sent = np.column_stack((record.values["wheel_left"], record.values["wheel_right"]))
        return np.asarray(nidmpc.wheels_to_unicycle(sent, self.robot)).T.copy()

    # -- what the loop counted ---------------------------------------------------------------

    @property
    def link_states(self) -> list[str]:
        """Each robot's link state after the last command (``ok``, ``pending``, ``busy``, or an
        error name; see :meth:`nidmpc.plant.base.CommandSink.send`)."""
        links = self.stepper.links
        states = links.states if links is not None else []
        return list(states) if states else ["ok"] * self.count

    @property
    def link_errors(self) -> np.ndarray[Any, np.dtype[np.int64]]:
        """Per robot, the commands whose link state was an error (neither ``ok``, ``pending``,
        ``busy`` nor ``stale``)."""
        out = np.zeros(self.count, dtype=np.int64)
        links = self.stepper.links
        if links is not None:
            for index, errors in links.link_errors.items():
                out[index] = errors
        return out

    @property
    def overruns(self) -> int:
        """Steps that ended after the next deadline (the deadlines they covered are skipped)."""
        return self.stepper.overruns

    @property
    def missed(self) -> int:
        """Deadlines skipped because of overruns."""
        return self.stepper.missed

    @property
    def stops(self) -> list[str]:
        """The final stop's result per robot (``""`` = confirmed), once closed."""
        return list(self.stepper.stops)

    @property
    def folder(self) -> Path | None:
        """Where the steps are logged (``run.json``, ``ticks.csv``, ``summary.json``)."""
        return self.stepper.folder

    # -- the end -----------------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run."""
        return not self._finalizer.alive

    def _require_open(self) -> None:
        if self.closed:
            raise DriverError("the robots were stopped and their links closed")

    def close(self) -> list[str]:
        """Stop every robot, close the links and an owned emulator (once); the stop results."""
        self._finalizer()
        return self.stops

    def __repr__(self) -> str:
        """Show the robots, the period and the state."""
        state = "closed" if self.closed else "open"
        return (
            f"LoopPlant({self.count} robots, real period {self.settings.real_period:g} s, {state})"
        )
