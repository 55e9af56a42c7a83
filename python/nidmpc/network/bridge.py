"""The tracker publisher for the emulator: ``gritsbot-sim``'s feed on the real tracker topic.

Reads the emulator's TCP tracker feed (its ground truth with the emulator's ``--tracker-noise``
and ``--tracker-latency`` applied) and publishes, every ``interval`` seconds (0.016, the Vicon
tracker's), the newest frame on ``overhead_tracker/all_robot_pose_data`` in exactly the real
format: one object keyed by robot id, x/y/theta rounded to 3 decimals, ``batt_volt`` and
``charge_status``, no time stamp and no sequence number. A frame is published once: if no new
frame came since the last publication, that slot is skipped. Like the real tracker, it GETs every
robot's ``<id>/status`` (every ``status_interval`` s, 2 by default) and merges the answers in;
a robot not answering keeps its last values (``-1``/``false`` before the first answer). Unlike
the Vicon tracker, it lists every robot the emulator has, answered or not.

Run it as ``python -m nidmpc.network.bridge --tracker HOST:PORT --broker HOST:PORT --ids 3,7``.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
import time
from collections.abc import Sequence

from nidmpc import _signals as signals
from nidmpc.driver import DriverError, Tracker
from nidmpc.network.agent import add_broker_arguments, broker_options
from nidmpc.network.client import Connection, parse_broker
from nidmpc.network.vizier import StatusPoller
from nidmpc.network.wire import (
    TRACKER_TOPIC,
    Rejected,
    RobotPose,
    check_robot_id,
    decode_status,
    encode_frame,
)

__all__ = ["Bridge", "build_parser", "main", "parse_ids"]

logger = logging.getLogger("nidmpc.bridge")


def parse_ids(text: str) -> list[str]:
    """``3,7,12`` as ``["3", "7", "12"]``; ValueError for an empty, bad or repeated id."""
    ids = [part.strip() for part in text.split(",")]
    for robot_id in ids:
        check_robot_id(robot_id)
    if len(set(ids)) != len(ids):
        raise ValueError(f"robot ids {text!r}: an id appears twice")
    return ids


class Bridge:
    """Publishes ``tracker``'s frames for robots ``robot_ids`` (feed index ``i`` is
    ``robot_ids[i]``) on ``connection`` (see the module). Call :meth:`run`."""

    def __init__(
        self,
        tracker: Tracker,
        connection: Connection,
        robot_ids: Sequence[str],
        *,
        interval: float = 0.016,
        status_interval: float | None = 2.0,
        pad_to: int = 0,
    ) -> None:
        """Set the bridge up; nothing is published until :meth:`run`."""
        self.tracker = tracker
        self.connection = connection
        self.robot_ids = [check_robot_id(i) for i in robot_ids]
        self.interval = interval
        self.pad_to = pad_to
        self.published = 0
        self.skipped = 0
        self.status: list[tuple[float, bool]] = [(-1.0, False)] * len(self.robot_ids)
        self.poller = (
            StatusPoller(
                connection, self.robot_ids, interval=status_interval, on_status=self._on_status
            )
            if status_interval is not None
            else None
        )
        self._stop = threading.Event()

    def _on_status(self, index: int, text: str) -> None:
        decoded = decode_status(text)
        if isinstance(decoded, Rejected):
            return
        batt, charge = decoded.get("batt_volt"), decoded.get("charge_status")
        if isinstance(batt, (int, float)) and not isinstance(batt, bool):
            self.status[index] = (float(batt), bool(charge))

    def request_stop(self) -> None:
        """End :meth:`run` (thread-safe; a signal handler calls it through
        :func:`nidmpc._signals.in_thread`)."""
        self._stop.set()

    def run(self) -> None:
        """Publish until :meth:`request_stop`; raises TrackerError if the feed fails."""
        if self.poller is not None:
            self.poller.start()
        try:
            last_seq: int | None = None
            start = time.monotonic()
            k = 0
            while not self._stop.is_set():
                k += 1
                due = start + k * self.interval
                if self._stop.wait(max(0.0, due - time.monotonic())):
                    break
                if time.monotonic() - due > self.interval:
                    # Fell behind (the machine was busy): skip the missed slots, never burst.
                    k = int((time.monotonic() - start) / self.interval)
                got = self.tracker.newest()
                if got is None or got[0].seq == last_seq:
                    self.skipped += 1
                    continue
                frame = got[0]
                last_seq = frame.seq
                poses = {}
                for robot_id, pose, (batt, charge) in zip(self.robot_ids, frame.poses, self.status):
                    poses[robot_id] = RobotPose(pose[0], pose[1], pose[2], batt, charge)
                if self.connection.publish(TRACKER_TOPIC, encode_frame(poses, pad_to=self.pad_to)):
                    self.published += 1
        finally:
            if self.poller is not None:
                self.poller.stop()


def build_parser() -> argparse.ArgumentParser:
    """The bridge's command line."""
    parser = argparse.ArgumentParser(
        prog="python -m nidmpc.network.bridge",
        description="Publish the emulator's tracker feed on the real tracker's MQTT topic.",
    )
    parser.add_argument("--tracker", required=True, metavar="HOST:PORT", help="emulator feed")
    parser.add_argument("--broker", required=True, metavar="HOST:PORT", help="the MQTT broker")
    parser.add_argument("--ids", required=True, help="robot ids in emulator order, e.g. 3,7,12")
    parser.add_argument("--interval", type=float, default=0.016, help="s between frames")
    parser.add_argument(
        "--status-interval", type=float, default=2.0, help="s between status GETs (0: none)"
    )
    parser.add_argument("--pad", type=int, default=0, help="pad frames to this many bytes")
    add_broker_arguments(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m nidmpc.network.bridge``: parse ``argv`` and run; the exit status."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s bridge %(message)s")
    try:
        ids = parse_ids(args.ids)
        options = broker_options(args)
        host, port = parse_broker(args.tracker)
        if not (args.interval > 0):
            raise ValueError(f"--interval {args.interval!r}: expected a positive number")
    except ValueError as exc:
        print(f"bridge: {exc}", file=sys.stderr)
        return 2
    try:
        tracker = Tracker(host, port)
    except DriverError as exc:
        print(f"bridge: {exc}", file=sys.stderr)
        return 1
    connection = Connection(options, "nidmpc_bridge").start()
    bridge = Bridge(
        tracker,
        connection,
        ids,
        interval=args.interval,
        status_interval=args.status_interval if args.status_interval > 0 else None,
        pad_to=args.pad,
    )

    signals.install((signal.SIGINT, signal.SIGTERM), lambda signum: bridge.request_stop())
    connected = connection.wait_subscribed(5.0)
    print(json.dumps({"event": "ready", "ids": ids, "connected": connected}), flush=True)
    try:
        bridge.run()
    except DriverError as exc:
        print(f"bridge: {exc}", file=sys.stderr)
        return 1
    finally:
        connection.stop()
        tracker.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
