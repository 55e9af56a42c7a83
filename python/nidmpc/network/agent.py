"""The robot-side agent: one robot's board driven from its MQTT command topic.

What the Robotarium's host program on each robot does, built on nidmpc's :class:`Board`
(extension probe, request validation, reopening): it subscribes ``matlab_api/<id>``, keeps only
the newest command, writes it to the board as a ``motor`` request at most once per ``period``
(0.016 s, the real host's rate), reads ``batt_volt`` and ``charge_status`` once per
``status_period`` (1 s) in the same request and serves them as the vizier DATA link
``<id>/status``. Its own counters are served as ``<id>/agent``.

Safety: the board is stopped when no command has arrived for ``command_timeout`` (0.3 s, below
the board's 500 ms watchdog), as soon as the broker connection drops, on a command with a
non-finite or out-of-range ``v``/``w`` (refused with a log line naming it), and when the agent
ends (SIGINT, SIGTERM, an error). If the agent is killed outright, the board's watchdog stops
the robot 0.5 s after the last write. Malformed, oversized and ambiguous (repeated key)
messages are counted and ignored: the robot keeps its last command until the timeout.

Run it as ``python -m nidmpc.network.agent --port DEV --broker HOST:PORT --id ID``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import signal
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from nidmpc import _signals as signals
from nidmpc.driver import Board, DriverError, Profile, StillDriving
from nidmpc.driver.protocol import led_entry, motor_entry, read_entry
from nidmpc.network.client import BrokerOptions, Connection
from nidmpc.network.vizier import DataServer
from nidmpc.network.wire import (
    Command,
    Counters,
    Rejected,
    command_topic,
    decode_command,
    encode_status,
    status_link,
)
from nidmpc.profiles import PRESETS, driver_profile

__all__ = ["Agent", "AgentStats", "build_parser", "main"]

logger = logging.getLogger("nidmpc.agent")

_MAX_LATENCIES = 200_000


@dataclass
class AgentStats:
    """What the agent counted: command messages (``commands``: accepted and refused by kind),
    ``written`` board writes of a command, ``superseded`` commands replaced by a newer one before
    they were written, ``stops`` by reason, ``write_errors``, the latencies (s) from a stamped
    command's publication to the end of its board write, and ``deliveries``, from publication
    to its arrival in the agent (bounded lists); ``cpu_s`` in :meth:`as_dict` is the process's
    CPU time since :meth:`Agent.run` began (s)."""

    commands: Counters = field(default_factory=Counters)
    written: int = 0
    superseded: int = 0
    write_errors: int = 0
    stops: dict[str, int] = field(default_factory=dict)
    latencies: list[float] = field(default_factory=list)
    cpu_start: float = field(default_factory=time.process_time)
    deliveries: list[float] = field(default_factory=list)

    def as_dict(self, *, with_latencies: bool = False) -> dict[str, Any]:
        """The counts (and latencies) as a JSON-ready dictionary."""
        data: dict[str, Any] = {
            "commands": self.commands.as_dict(),
            "written": self.written,
            "superseded": self.superseded,
            "write_errors": self.write_errors,
            "stops": dict(self.stops),
            "stamped": len(self.latencies),
            "cpu_s": time.process_time() - self.cpu_start,
        }
        if with_latencies:
            data["latencies"] = list(self.latencies)
            data["deliveries"] = list(self.deliveries)
        return data


class Agent:
    """Drives ``board`` from robot ``robot_id``'s command topic on ``connection`` (see the
    module text). Times are real seconds. Call :meth:`run`; :meth:`request_stop` ends it."""

    def __init__(
        self,
        board: Board,
        connection: Connection,
        robot_id: str,
        *,
        period: float = 0.016,
        command_timeout: float = 0.3,
        status_period: float = 1.0,
        max_v: float = math.inf,
        max_w: float = math.inf,
    ) -> None:
        """Set the agent up (subscribes at once; nothing is written until :meth:`run`)."""
        for name, value in (
            ("period", period),
            ("command_timeout", command_timeout),
            ("status_period", status_period),
        ):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r}: expected a positive number of seconds")
        if not (max_v > 0 and max_w > 0):
            raise ValueError(f"max_v = {max_v!r}, max_w = {max_w!r}: expected positive limits")
        self.board = board
        self.connection = connection
        self.robot_id = robot_id
        self.period = float(period)
        self.command_timeout = float(command_timeout)
        self.status_period = float(status_period)
        self.max_v = max_v
        self.max_w = max_w
        self.stats = AgentStats()
        self.status: dict[str, Any] = {"batt_volt": -1, "charge_status": False}
        self._lock = threading.Lock()
        self._newest: tuple[Command, float] | None = None
        self._refused: str | None = None
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._moving = False
        self._last_command = -math.inf
        self._log_times: dict[str, float] = {}
        self.server = DataServer(connection, robot_id)
        self.server.put(status_link(robot_id), encode_status(-1, False))
        self.server.provide(f"{robot_id}/agent", lambda: json.dumps(self.stats.as_dict()))
        connection.subscribe(command_topic(robot_id), self._on_command)
        connection.add_listener(lambda up, reason: self._wake.set())

    # -- network thread ------------------------------------------------------------------

    def _on_command(self, topic: str, payload: bytes, received: float) -> None:
        decoded = decode_command(payload, max_v=self.max_v, max_w=self.max_w)
        with self._lock:
            if isinstance(decoded, Rejected):
                self.stats.commands.reject(decoded)
                if decoded.kind == "invalid":
                    self._refused = decoded.reason
                    self._newest = None
            else:
                self.stats.commands.accepted += 1
                if self._newest is not None:
                    self.stats.superseded += 1
                self._newest = (decoded, received)
        if isinstance(decoded, Rejected):
            self._log_limited(decoded.kind, f"robot {self.robot_id}: refused {decoded.reason}")
        self._wake.set()

    def _log_limited(self, key: str, text: str) -> None:
        now = time.monotonic()
        if now - self._log_times.get(key, -math.inf) >= 1.0:
            self._log_times[key] = now
            logger.warning("%s", text)

    # -- the agent's loop ----------------------------------------------------------------

    def request_stop(self) -> None:
        """End :meth:`run` (thread-safe; a signal handler calls it through
        :func:`nidmpc._signals.in_thread`)."""
        self._stop.set()
        self._wake.set()

    def _stop_board(self, reason: str) -> None:
        self.stats.stops[reason] = self.stats.stops.get(reason, 0) + 1
        try:
            self.board.stop()
        except StillDriving as exc:
            # Acknowledged but the wheels still turn: writing again would only feed the watchdog.
            self.stats.write_errors += 1
            self._moving = False
            logger.error(
                "robot %s: stop (%s) acknowledged but %s; not writing again, so that the "
                "board's watchdog stops it within 0.5 s",
                self.robot_id,
                reason,
                exc,
            )
            return
        except DriverError as exc:
            self.stats.write_errors += 1
            logger.error(
                "robot %s: stop (%s) failed: %s; the board's watchdog stops it within 0.5 s",
                self.robot_id,
                reason,
                exc,
            )
            self._stop.wait(0.05)  # retried from the loop, not in a tight spin
            return
        self._moving = False
        logger.info("robot %s: stopped (%s)", self.robot_id, reason)

    def _write(self, command: Command | None, with_status: bool) -> bool:
        entries = []
        if command is not None:
            entries.append(motor_entry(command.v, command.w))
            if command.left_led is not None:
                entries.append(led_entry("left", command.left_led))
            if command.right_led is not None:
                entries.append(led_entry("right", command.right_led))
        if with_status:
            entries += [read_entry("batt_volt"), read_entry("charge_status")]
        try:
            values = self.board.transact(entries)
        except DriverError as exc:
            self.stats.write_errors += 1
            self._log_limited("board", f"robot {self.robot_id}: board request failed: {exc}")
            return False
        if with_status:
            self.status["batt_volt"] = values[-2]
            self.status["charge_status"] = values[-1]
            self.server.put(
                status_link(self.robot_id),
                encode_status(float(values[-2]), bool(values[-1])),  # type: ignore[arg-type]
            )
        return True

    def run(self) -> None:
        """Serve commands until :meth:`request_stop`; the board is stopped on the way out."""
        last_write = -math.inf
        last_status = -math.inf
        self.stats.cpu_start = time.process_time()
        try:
            self._stop_board("start")
            while not self._stop.is_set():
                now = time.monotonic()
                # Sleep until the next thing due: a command, the timeout, the status read.
                due = last_status + self.status_period
                if self._moving:
                    due = min(due, self._last_command + self.command_timeout)
                self._wake.wait(max(0.0, due - now))
                self._wake.clear()
                if self._stop.is_set():
                    break
                now = time.monotonic()
                if not self.connection.connected:
                    with self._lock:
                        self._newest = None  # never act on a command from before the loss
                    if self._moving:
                        self._stop_board("broker connection lost")
                    else:
                        # Nothing to do until the connection is back (its listener wakes this
                        # loop) or a stop is asked for: wait, not spin.
                        self._wake.wait(self.status_period)
                    continue
                with self._lock:
                    refused, self._refused = self._refused, None
                    newest = self._newest if now - last_write >= self.period else None
                    if newest is not None:
                        self._newest = None
                if refused is not None:
                    logger.error("robot %s: %s; robot stopped", self.robot_id, refused)
                    self._stop_board("refused command")
                    continue
                status_due = now - last_status >= self.status_period
                if newest is not None:
                    command, received = newest
                    self._last_command = received
                    if self._write(command, status_due):
                        done = time.monotonic()
                        self.stats.written += 1
                        self._moving = command.v != 0.0 or command.w != 0.0
                        if command.stamp is not None and len(self.stats.latencies) < _MAX_LATENCIES:
                            self.stats.latencies.append(done - command.stamp)
                            self.stats.deliveries.append(received - command.stamp)
                    last_write = now
                    if status_due:
                        last_status = now
                    continue
                if self._moving and now - self._last_command > self.command_timeout:
                    self._stop_board(f"no command for {self.command_timeout:g} s")
                if status_due:
                    self._write(None, True)
                    last_status = now
                if self._newest is not None:
                    # A command is waiting for the rate limit: wake when it may be written.
                    self._stop.wait(max(0.0, last_write + self.period - time.monotonic()))
                    self._wake.set()
        finally:
            self._stop_board("agent ends")


def build_parser() -> argparse.ArgumentParser:
    """The agent's command line."""
    parser = argparse.ArgumentParser(
        prog="nidmpc agent",
        description="Drive one robot's board from its MQTT command topic (matlab_api/<id>).",
    )
    add_arguments(parser)
    return parser


def add_broker_arguments(parser: argparse._ActionsContainer) -> None:
    """``--broker-tls``, ``--broker-ca``, ``--broker-cert``, ``--broker-key``,
    ``--broker-user``, ``--broker-password-file`` (shared by every network command)."""
    parser.add_argument("--broker-tls", action="store_true", help="connect with TLS")
    parser.add_argument("--broker-ca", metavar="FILE", help="CA certificate(s) for TLS")
    parser.add_argument("--broker-cert", metavar="FILE", help="client certificate for TLS")
    parser.add_argument("--broker-key", metavar="FILE", help="client key for TLS")
    parser.add_argument("--broker-user", metavar="NAME", help="user name at the broker")
    parser.add_argument(
        "--broker-password-file", metavar="FILE", help="file whose first line is the password"
    )


def broker_options(args: argparse.Namespace, *, keepalive: int = 5) -> BrokerOptions:
    """The :class:`BrokerOptions` of parsed arguments (``--broker`` and the security flags)."""
    return BrokerOptions.parse(
        args.broker,
        keepalive=keepalive,
        username=args.broker_user,
        password_file=args.broker_password_file,
        tls=args.broker_tls,
        ca_file=args.broker_ca,
        cert_file=args.broker_cert,
        key_file=args.broker_key,
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the agent's options on ``parser``."""
    parser.add_argument("--port", required=True, help="the board's serial device")
    parser.add_argument("--broker", required=True, metavar="HOST:PORT", help="the MQTT broker")
    parser.add_argument("--id", required=True, dest="robot_id", help="the robot's id")
    parser.add_argument(
        "--profile",
        choices=sorted(PRESETS),
        default="gritsbot-x",
        help="the robot (wheel geometry and limit: bounds the accepted commands)",
    )
    parser.add_argument("--period", type=float, default=0.016, help="min s between writes")
    parser.add_argument(
        "--command-timeout",
        type=float,
        default=0.3,
        help="stop the robot after this long without a command (s; default 0.3)",
    )
    parser.add_argument("--status-period", type=float, default=1.0, help="s between reads")
    parser.add_argument("--board-timeout", type=float, default=0.1, help="reply timeout (s)")
    parser.add_argument(
        "--board-wait", type=float, default=5.0, help="s to keep trying to open the board"
    )
    parser.add_argument("--max-v", type=float, help="refuse |v| above this (m/s)")
    parser.add_argument("--max-w", type=float, help="refuse |w| above this (rad/s)")
    parser.add_argument("--stats", metavar="FILE", help="write the counters here at the end")
    parser.add_argument("--keepalive", type=int, default=2, help="MQTT keep-alive (s)")
    add_broker_arguments(parser)


def _open_board(args: argparse.Namespace, profile: Profile) -> Board:
    deadline = time.monotonic() + args.board_wait
    while True:
        try:
            board = Board(args.port, timeout=args.board_timeout, profile=profile)
            try:
                board.supports_extensions()  # the probe: the board answers, or this raises
            except BaseException:
                board.close()
                raise
            return board
        except DriverError as exc:
            if time.monotonic() >= deadline:
                raise DriverError(
                    f"board on {args.port} not ready within {args.board_wait:g} s: {exc}"
                ) from exc
            time.sleep(0.2)


def run(args: argparse.Namespace) -> int:
    """Run the agent of parsed ``args``; the exit status."""
    profile = driver_profile(args.profile)
    wheel_limit = PRESETS[args.profile].wheel_speed_limit
    max_v = args.max_v if args.max_v is not None else wheel_limit * profile.r_w * (1 + 1e-9)
    max_w = (
        args.max_w
        if args.max_w is not None
        else 2.0 * wheel_limit * profile.r_w / profile.l_w * (1 + 1e-9)
    )
    try:
        options = broker_options(args, keepalive=args.keepalive)
        robot_id = args.robot_id
        command_topic(robot_id)
    except ValueError as exc:
        print(f"nidmpc agent: {exc}", file=sys.stderr)
        return 2
    try:
        board = _open_board(args, profile)
    except DriverError as exc:
        print(f"nidmpc agent: {exc}", file=sys.stderr)
        return 1
    connection = Connection(options, f"nidmpc_agent_{robot_id}")
    try:
        agent = Agent(
            board,
            connection,
            robot_id,
            period=args.period,
            command_timeout=args.command_timeout,
            status_period=args.status_period,
            max_v=max_v,
            max_w=max_w,
        )
    except ValueError as exc:
        board.close()
        print(f"nidmpc agent: {exc}", file=sys.stderr)
        return 2

    previous = signals.install((signal.SIGINT, signal.SIGTERM), lambda signum: agent.request_stop())
    connection.start()
    logger.info(
        "robot %s on %s, broker %s, limits |v| <= %.4g m/s, |w| <= %.4g rad/s",
        robot_id,
        args.port,
        options.address,
        max_v,
        max_w,
    )
    # The ready line: the board answered and (unless the broker is down: the agent keeps trying)
    # the command topic is subscribed.
    subscribed = connection.wait_subscribed(args.board_wait)
    print(
        json.dumps({"event": "ready", "id": robot_id, "port": args.port, "subscribed": subscribed}),
        flush=True,
    )
    try:
        agent.run()
    finally:
        signals.restore(previous)
        connection.stop()
        board.close()
        if args.stats:
            Path(args.stats).write_text(
                json.dumps(agent.stats.as_dict(with_latencies=True)), encoding="utf-8"
            )
    return 0


def command(args: argparse.Namespace) -> int:
    """``nidmpc agent``'s handler: log to stderr and :func:`run`; the exit status."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s agent %(message)s")
    return run(args)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m nidmpc.network.agent``: parse ``argv`` and run; the exit status."""
    return command(build_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
