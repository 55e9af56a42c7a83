"""The network plant: a fleet over MQTT in the Robotarium's formats (docs/network.md).

:class:`MqttPlant` owns one broker connection and gives the control loop both ends:

- :class:`MqttPoses`, a pose source subscribed to ``overhead_tracker/all_robot_pose_data``. Each
  frame (keyed by robot id, no time stamp, no sequence number) is stamped with its receive time
  and mapped onto the robots by id. A robot absent from the newest frame gets a NaN row, and the
  whole frame ages from its receive time, so the loop's stale check (age > ``max_pose_age``, or
  no pose) covers both kinds of staleness. Malformed, oversized and ambiguous frames, bad
  entries and unknown ids are counted (:attr:`MqttPoses.counters`) and ignored.
- :class:`MqttCommands`, a command sink publishing ``{"v": .., "w": ..}`` on ``matlab_api/<id>``
  (QoS 0) for every robot each tick. The loop hands it saturated wheel speeds; they are mapped
  back to ``(v, w)`` with the robot's profile (``nidmpc.wheels_to_unicycle``, exact: the map is
  linear and invertible), so what goes on the wire is what the wheels will do.

QoS 0 has no acknowledgement, so a robot's link state is what can be known: ``LinkClosed`` while
the broker connection is down (nothing is sent), ``LinkTimeout`` while the robot's agent has not
answered a vizier GET of ``<id>/status`` for ``status_timeout`` seconds (the command is still
sent), else ``ok``. The tick path takes no lock and waits on nothing: a publish hands the
message to paho's socket buffer.

If the broker stays unreachable for ``broker_timeout`` seconds, :meth:`MqttPoses.newest` raises
:class:`nidmpc.driver.DriverError`, which ends the loop with an error (``nidmpc run`` exits 1);
shorter losses are reconnected (with the subscriptions renewed) and the run goes on. During a
loss every agent stops its robot at once (it sees the connection drop), and a robot whose own
link is down stops after its agent's command timeout (0.3 s) or its board's watchdog (0.5 s).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

import nidmpc
from nidmpc.driver import DriverError
from nidmpc.network.client import BrokerOptions, Connection
from nidmpc.network.vizier import StatusPoller
from nidmpc.network.wire import (
    TRACKER_TOPIC,
    Counters,
    Rejected,
    check_robot_id,
    command_topic,
    decode_frame,
    decode_status,
    encode_command,
)
from nidmpc.plant.base import PoseSample

__all__ = ["MqttCommands", "MqttPlant", "MqttPoses"]

logger = logging.getLogger(__name__)

FloatArray = Any


class MqttPoses:
    """Poses of robots ``robot_ids`` (in that order) from the tracker topic (see the module)."""

    def __init__(
        self,
        connection: Connection,
        robot_ids: Sequence[str],
        *,
        broker_timeout: float = 5.0,
        topic: str = TRACKER_TOPIC,
    ) -> None:
        """Subscribe the tracker ``topic`` on ``connection``."""
        self.connection = connection
        self.robot_ids = [check_robot_id(i) for i in robot_ids]
        if len(set(self.robot_ids)) != len(self.robot_ids):
            raise ValueError(f"robot ids {list(robot_ids)!r}: an id appears twice")
        self.broker_timeout = broker_timeout
        self.counters = Counters()
        self.bad_entries = 0
        self.frames = 0
        self.battery = np.full(len(self.robot_ids), np.nan)
        self.charging = np.zeros(len(self.robot_ids), dtype=bool)
        self._rows = {robot_id: i for i, robot_id in enumerate(self.robot_ids)}
        self._wanted = frozenset(self.robot_ids)
        self._newest: PoseSample | None = None
        self._last_bad = ""
        connection.subscribe(topic, self._on_frame)

    def _on_frame(self, topic: str, payload: bytes, received: float) -> None:
        frame = decode_frame(payload, self._wanted)
        if isinstance(frame, Rejected):
            self.counters.reject(frame)
            if frame.reason != self._last_bad:
                self._last_bad = frame.reason
                logger.warning("tracker frame ignored: %s", frame.reason)
            return
        self.counters.unknown_id += frame.unknown
        if not frame.poses and not frame.bad:
            # A frame about none of these robots (another tracker, another fleet) says nothing
            # about them: it must not make them look absent.
            return
        self.counters.accepted += 1
        self.bad_entries += len(frame.bad)
        poses = np.full((len(self.robot_ids), 3), np.nan)
        for robot_id, pose in frame.poses.items():
            row = self._rows[robot_id]
            poses[row] = (pose.x, pose.y, pose.theta)
            self.battery[row] = pose.batt_volt
            self.charging[row] = pose.charge_status
        self.frames += 1
        # One reference assignment: the tick reads it without a lock.
        self._newest = PoseSample(poses, received, 0.0, None, self.frames)

    def newest(self) -> PoseSample | None:
        """The newest frame's poses (NaN rows for robots it lacks), or None before the first.
        Raises DriverError when the broker has been unreachable for ``broker_timeout`` s."""
        lost = self.connection.lost_at
        if (
            lost is not None
            and not self.connection.connected
            and time.monotonic() - lost > self.broker_timeout
        ):
            raise DriverError(
                f"{self.connection.last_reason}; not back within {self.broker_timeout:g} s"
            )
        return self._newest


class MqttCommands:
    """Commands of robots ``robot_ids`` to their ``matlab_api/<id>`` topics (see the module).

    ``robot`` is the :class:`nidmpc.RobotProfile` that maps wheel speeds back to ``(v, w)``;
    ``stamp`` puts the publication time (``time.monotonic()``) in each message as ``"t_pub"``,
    for measuring latency (the real robots ignore the key). ``poller`` (a running
    :class:`StatusPoller`) gives the agents' freshness; without it the link state only follows
    the broker connection. :attr:`send_times` and :attr:`send_cpu` hold each :meth:`send`'s
    wall and CPU time (s; the first million; one entry per call, link up or not); :attr:`writes`
    the monotonic times of the last :meth:`send`'s first and last publication (NaN if none).
    """

    def __init__(
        self,
        connection: Connection,
        robot_ids: Sequence[str],
        robot: nidmpc.RobotProfile,
        *,
        poller: StatusPoller | None = None,
        status_timeout: float = 1.5,
        stamp: bool = False,
    ) -> None:
        """Publish on ``connection``; nothing is sent until :meth:`send`."""
        self.connection = connection
        self.robot_ids = [check_robot_id(i) for i in robot_ids]
        self.topics = [command_topic(i) for i in self.robot_ids]
        self.robot = robot
        self.poller = poller
        self.status_timeout = status_timeout
        self.stamp = stamp
        self.published = 0
        self.failed = 0
        self.send_times: list[float] = []
        self.send_cpu: list[float] = []
        self.writes = (math.nan, math.nan)
        self._errors = [""] * len(self.robot_ids)
        self._started = time.monotonic()

    def __len__(self) -> int:
        return len(self.robot_ids)

    def _agent_silent(self, index: int, now: float) -> bool:
        poller = self.poller
        if poller is None:
            return False
        age = poller.age(index, now)
        if math.isinf(age):
            return now - self._started > self.status_timeout
        return age > self.status_timeout

    def send(self, wheels: FloatArray, mask: Any, deadline: float) -> list[str]:
        """Publish every masked robot's command; return the link states (see the module)."""
        began = time.perf_counter()
        began_cpu = time.thread_time()
        count = len(self.robot_ids)
        states = ["stale"] * count
        uv = np.asarray(
            nidmpc.wheels_to_unicycle(np.asarray(wheels, dtype=np.float64), self.robot),
            dtype=np.float64,
        ).reshape(count, 2)
        table = uv.tolist()
        connected = self.connection.connected
        now = time.monotonic()
        publish = self.connection.publish
        first = last = math.nan
        self.writes = (first, last)
        if not connected:
            # Reported for every robot, masked or not: the link, not the pose, is the problem.
            self._errors = [self.connection.last_reason] * count
            self._timed(began, began_cpu)
            return ["LinkClosed"] * count
        for index in range(count):
            if not mask[index]:
                continue
            v, w = table[index]
            if not (math.isfinite(v) and math.isfinite(w)):
                v = w = 0.0
            payload = encode_command(v, w, stamp=time.monotonic() if self.stamp else None)
            if publish(self.topics[index], payload):
                last = time.monotonic()
                if math.isnan(first):
                    first = last
                self.published += 1
                if self._agent_silent(index, now):
                    states[index] = "LinkTimeout"
                    self._errors[index] = (
                        f"robot {self.robot_ids[index]}: no status answer for "
                        f"{self.status_timeout:g} s (agent or robot down?)"
                    )
                else:
                    states[index] = "ok"
            else:
                self.failed += 1
                states[index] = "LinkClosed"
                self._errors[index] = self.connection.last_reason
        self.writes = (first, last)
        self._timed(began, began_cpu)
        return states

    def _timed(self, began: float, began_cpu: float) -> None:
        # One entry per call (the first million), so entry k is the k-th tick's send.
        if len(self.send_times) < 1_000_000:
            self.send_times.append(time.perf_counter() - began)
            self.send_cpu.append(time.thread_time() - began_cpu)

    def stop_all(self, timeout: float = 0.5) -> list[str]:
        """Publish a zero command to every robot (twice); ``""`` where it went out."""
        results = [""] * len(self.robot_ids)
        for _ in range(2):
            for index, topic in enumerate(self.topics):
                if not self.connection.publish(topic, encode_command(0.0, 0.0)):
                    results[index] = (
                        f"not sent ({self.connection.last_reason}); the agent stops the robot "
                        "when its connection drops or commands stop"
                    )
        return results

    def last_error(self, index: int) -> str:
        """The last link problem of robot ``index`` as text."""
        return self._errors[index]


class MqttPlant:
    """A fleet of robots ``robot_ids`` over the broker ``options``: :attr:`poses` (a pose
    source) and :attr:`commands` (a command sink) for :class:`nidmpc.loop.ControlLoop`, and the
    agents' status (:meth:`status`). Use as a context manager, or :meth:`start` and
    :meth:`close`."""

    def __init__(
        self,
        options: BrokerOptions,
        robot_ids: Sequence[str | int],
        robot: nidmpc.RobotProfile,
        *,
        status_interval: float = 0.5,
        status_timeout: float = 1.5,
        broker_timeout: float = 5.0,
        stamp: bool = False,
    ) -> None:
        """Set up the connection and both ends; nothing connects until :meth:`start`."""
        ids = [check_robot_id(i) for i in robot_ids]
        if not ids:
            raise ValueError("robot_ids is empty: expected one id per robot")
        self.robot_ids = ids
        self.connection = Connection(options, "nidmpc_host")
        self.poses = MqttPoses(self.connection, ids, broker_timeout=broker_timeout)
        self.poller = StatusPoller(self.connection, ids, interval=status_interval)
        self.commands = MqttCommands(
            self.connection,
            ids,
            robot,
            poller=self.poller,
            status_timeout=status_timeout,
            stamp=stamp,
        )

    def start(self) -> MqttPlant:
        """Connect (in the background) and start polling the agents' status."""
        self.connection.start()
        self.poller.start()
        return self

    def wait_ready(self, timeout: float = 5.0) -> None:
        """Wait for the broker, a status answer of every robot and a frame with every robot;
        raise DriverError naming what is missing."""
        deadline = time.monotonic() + timeout
        if not self.connection.wait_connected(timeout):
            raise DriverError(
                f"broker {self.connection.options.address} not reachable within {timeout:g} s "
                f"({self.connection.last_reason})"
            )
        while time.monotonic() < deadline:
            sample = self.poses.newest()
            frame_ok = sample is not None and bool(np.all(np.isfinite(sample.poses)))
            if frame_ok and all(a is not None for a in self.poller.answered):
                return
            time.sleep(0.02)
        missing = [i for i, a in zip(self.robot_ids, self.poller.answered) if a is None]
        sample = self.poses.newest()
        unseen = (
            self.robot_ids
            if sample is None
            else [i for i, row in zip(self.robot_ids, sample.poses) if not np.all(np.isfinite(row))]
        )
        problems = []
        if missing:
            problems.append(f"no status answer from robots {missing} (agents running?)")
        if unseen:
            problems.append(f"robots {unseen} not in the tracker frames")
        raise DriverError(f"fleet not ready within {timeout:g} s: " + "; ".join(problems))

    def status(self, index: int) -> dict[str, Any] | None:
        """Robot ``index``'s newest ``<id>/status`` (``batt_volt``, ``charge_status``), or None."""
        text = self.poller.status[index]
        if text is None:
            return None
        decoded = decode_status(text)
        return None if isinstance(decoded, Rejected) else decoded

    def close(self) -> None:
        """Stop polling and disconnect (queued messages are sent first)."""
        self.poller.stop()
        self.connection.stop()

    def __enter__(self) -> MqttPlant:
        """Start and return the plant."""
        return self.start()

    def __exit__(self, *exc: object) -> None:
        """Close."""
        self.close()
