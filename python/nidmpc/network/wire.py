"""The Robotarium's MQTT topics and message formats: encoding and bounded, validated decoding.

The formats are the real stack's (docs/network.md has them side by side):

- commands on ``matlab_api/<id>``: ``{"v": <m/s>, "w": <rad/s>}``, optionally ``"left_led"`` /
  ``"right_led"`` (``[r, g, b]``), QoS 0, one message per robot per step;
- poses on ``overhead_tracker/all_robot_pose_data``: one object keyed by robot id, each value
  ``{"x", "y", "theta", "batt_volt", "charge_status"}``, x/y/theta rounded to 3 decimals, no
  time stamp and no sequence number;
- a robot's status, the vizier DATA link ``<id>/status``: the JSON text
  ``{"batt_volt": .., "charge_status": ..}``.

Decoding never raises on bad input: every decoder returns a result or a :class:`Rejected` naming
what was wrong, so a malformed, oversized or ambiguous message is counted and ignored by its
caller. A message is *ambiguous* (``duplicate``) when an object in it has a key twice: JSON
parsers disagree on which one wins, so neither is trusted.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = [
    "COMMAND_PREFIX",
    "MAX_COMMAND_BYTES",
    "MAX_FRAME_BYTES",
    "MAX_STATUS_BYTES",
    "TRACKER_TOPIC",
    "Command",
    "Counters",
    "Rejected",
    "RobotPose",
    "check_robot_id",
    "command_topic",
    "decode_command",
    "decode_frame",
    "decode_status",
    "encode_command",
    "encode_frame",
    "encode_status",
    "status_link",
]

COMMAND_PREFIX = "matlab_api/"
TRACKER_TOPIC = "overhead_tracker/all_robot_pose_data"
#: A command is about 30 bytes (80 with both LEDs); anything past this is not a command.
MAX_COMMAND_BYTES = 1024
#: The Vicon tracker pads every frame to 1500 bytes; 64 robots take about 6 KB.
MAX_FRAME_BYTES = 256 * 1024
MAX_STATUS_BYTES = 4096
#: At most this many robots in one frame (more is refused as oversized).
MAX_FRAME_ROBOTS = 4096


def check_robot_id(robot_id: object) -> str:
    """``robot_id`` as the id string of the topics; ValueError if it cannot name a topic level."""
    if isinstance(robot_id, bool) or not isinstance(robot_id, (str, int)):
        raise ValueError(f"robot id {robot_id!r}: expected a string or an integer")
    text = str(robot_id)
    if not text or len(text) > 64 or any(c in text for c in "/+#\x00") or text != text.strip():
        raise ValueError(
            f"robot id {robot_id!r}: expected 1-64 characters without '/', '+', '#' or spaces"
        )
    return text


def command_topic(robot_id: str | int) -> str:
    """``matlab_api/<id>``, the topic a robot takes its commands from."""
    return COMMAND_PREFIX + check_robot_id(robot_id)


def status_link(robot_id: str | int) -> str:
    """``<id>/status``, the vizier DATA link holding a robot's status."""
    return check_robot_id(robot_id) + "/status"


@dataclass(frozen=True)
class Rejected:
    """Why a message was refused: ``kind`` is ``malformed``, ``oversized``, ``duplicate`` or
    ``invalid`` (well-formed but out of range or non-finite); ``reason`` says what was wrong."""

    kind: str
    reason: str


@dataclass
class Counters:
    """Messages seen on one topic: accepted, and refused by kind (see :class:`Rejected`), plus
    entries of unknown robots (a frame's ids that name no robot of the fleet)."""

    accepted: int = 0
    malformed: int = 0
    oversized: int = 0
    duplicate: int = 0
    invalid: int = 0
    unknown_id: int = 0

    def reject(self, rejected: Rejected) -> None:
        """Count ``rejected`` under its kind."""
        setattr(self, rejected.kind, getattr(self, rejected.kind) + 1)

    @property
    def refused(self) -> int:
        """All refused messages."""
        return self.malformed + self.oversized + self.duplicate + self.invalid

    def as_dict(self) -> dict[str, int]:
        """The counts by name."""
        return {
            "accepted": self.accepted,
            "malformed": self.malformed,
            "oversized": self.oversized,
            "duplicate": self.duplicate,
            "invalid": self.invalid,
            "unknown_id": self.unknown_id,
        }


class _Duplicate(ValueError):
    pass


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    result: dict[str, Any] = {}
    for key, value in pairs:
        if key in result:
            raise _Duplicate(f"key {key!r} appears twice")
        result[key] = value
    return result


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not JSON")


def _loads(payload: bytes, limit: int, what: str) -> Any:
    """Decode ``payload`` as strict JSON (no NaN/Infinity tokens, no repeated keys)."""
    if not isinstance(payload, (bytes, bytearray, memoryview)):
        raise _Refusal(Rejected("malformed", f"{what} payload is {type(payload).__name__}"))
    if len(payload) > limit:
        raise _Refusal(
            Rejected("oversized", f"{what} of {len(payload)} bytes exceeds {limit} bytes")
        )
    try:
        text = bytes(payload).decode("utf-8")
        return json.loads(text, object_pairs_hook=_no_duplicates, parse_constant=_reject_constant)
    except _Duplicate as exc:
        raise _Refusal(Rejected("duplicate", f"{what}: {exc}")) from None
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise _Refusal(Rejected("malformed", f"{what} is not JSON ({exc})")) from None


class _Refusal(Exception):
    def __init__(self, rejected: Rejected) -> None:
        super().__init__(rejected.reason)
        self.rejected = rejected


def _finite(value: object) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    number = float(value)
    return number if math.isfinite(number) else None


# -- commands ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Command:
    """A decoded ``matlab_api/<id>`` message: ``v`` (m/s), ``w`` (rad/s), the LED colours if
    given, and ``stamp``, the sender's ``time.monotonic()`` at publication if it put one in
    (``"t_pub"``, nidmpc's latency measurement; real senders do not)."""

    v: float
    w: float
    left_led: tuple[int, int, int] | None = None
    right_led: tuple[int, int, int] | None = None
    stamp: float | None = None


def encode_command(v: float, w: float, *, stamp: float | None = None) -> bytes:
    """The payload ``{"v": v, "w": w}`` (Python's default separators, as the real senders'
    ``json.dumps``); ``stamp`` adds ``"t_pub"`` (ignored by the real robots' host program, which
    reads only ``v``, ``w`` and the LEDs). ValueError if ``v`` or ``w`` is not finite."""
    if not (math.isfinite(v) and math.isfinite(w)):
        raise ValueError(f"command v={v!r}, w={w!r}: expected finite numbers")
    text = '{"v": ' + json.dumps(float(v)) + ', "w": ' + json.dumps(float(w))
    if stamp is not None:
        text += ', "t_pub": ' + json.dumps(float(stamp))
    return (text + "}").encode("ascii")


def _led(value: object, key: str) -> tuple[int, int, int]:
    if (
        not isinstance(value, list)
        or len(value) != 3
        or not all(not isinstance(c, bool) and isinstance(c, int) and 0 <= c <= 255 for c in value)
    ):
        raise _Refusal(Rejected("invalid", f"{key} is {value!r}, expected [r, g, b] in 0..255"))
    return (value[0], value[1], value[2])


def decode_command(
    payload: bytes, *, max_v: float = math.inf, max_w: float = math.inf
) -> Command | Rejected:
    """Decode a command payload. Refused: not a JSON object, larger than
    :data:`MAX_COMMAND_BYTES`, a repeated key, ``v``/``w`` missing, not numbers, non-finite, or
    beyond ``|v| <= max_v``, ``|w| <= max_w``; bad LED colours."""
    try:
        data = _loads(payload, MAX_COMMAND_BYTES, "command")
        if not isinstance(data, dict):
            raise _Refusal(Rejected("malformed", f"command is {type(data).__name__}, not object"))
        if "v" not in data or "w" not in data:
            raise _Refusal(Rejected("invalid", f"command lacks v or w: keys {sorted(data)}"))
        v = _finite(data["v"])
        w = _finite(data["w"])
        if v is None or w is None:
            raise _Refusal(
                Rejected("invalid", f"command v={data['v']!r}, w={data['w']!r}: not finite")
            )
        if abs(v) > max_v or abs(w) > max_w:
            raise _Refusal(
                Rejected(
                    "invalid",
                    f"command v={v!r}, w={w!r} out of range (|v| <= {max_v:g} m/s, "
                    f"|w| <= {max_w:g} rad/s)",
                )
            )
        left = _led(data["left_led"], "left_led") if "left_led" in data else None
        right = _led(data["right_led"], "right_led") if "right_led" in data else None
        stamp = _finite(data.get("t_pub"))
        return Command(v, w, left, right, stamp)
    except _Refusal as refusal:
        return refusal.rejected


# -- tracker frames ------------------------------------------------------------------------


@dataclass(frozen=True)
class RobotPose:
    """One robot's entry in a tracker frame (m, m, rad; V; charging)."""

    x: float
    y: float
    theta: float
    batt_volt: float = -1.0
    charge_status: bool = False


def encode_frame(poses: Mapping[str, RobotPose], *, pad_to: int = 0) -> bytes:
    """A tracker frame in the real format: ids as keys, x/y/theta rounded to 3 decimals, Python's
    default separators, no time stamp or sequence number; padded with spaces to ``pad_to`` bytes
    (the Vicon tracker pads to 1500) when shorter."""
    parts = []
    for robot_id, pose in poses.items():
        check_robot_id(robot_id)
        values = (pose.x, pose.y, pose.theta, pose.batt_volt)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"robot {robot_id}: pose {pose!r} is not finite")
        entry = {
            "x": round(pose.x, 3),
            "y": round(pose.y, 3),
            "theta": round(pose.theta, 3),
            "batt_volt": pose.batt_volt,
            "charge_status": bool(pose.charge_status),
        }
        parts.append(json.dumps(robot_id) + ": " + json.dumps(entry))
    data = ("{" + ", ".join(parts) + "}").encode("utf-8")
    return data.ljust(pad_to, b" ") if pad_to > len(data) else data


@dataclass(frozen=True)
class Frame:
    """A decoded tracker frame: the poses of the robots asked for, the entries refused
    (``bad``: id -> reason) and the count of ids of no robot asked for."""

    poses: dict[str, RobotPose]
    bad: dict[str, str]
    unknown: int


def _robot_entry(value: object) -> RobotPose | str:
    if not isinstance(value, dict):
        return f"entry is {type(value).__name__}, not an object"
    coords = [_finite(value.get(k)) for k in ("x", "y", "theta")]
    if any(c is None for c in coords):
        return f"x/y/theta {[value.get(k) for k in ('x', 'y', 'theta')]!r} are not finite numbers"
    x, y, theta = (float(c) for c in coords if c is not None)
    batt = _finite(value.get("batt_volt", -1.0))
    charge = value.get("charge_status", False)
    return RobotPose(x, y, theta, -1.0 if batt is None else batt, bool(charge))


def decode_frame(payload: bytes, wanted: Sequence[str] | frozenset[str]) -> Frame | Rejected:
    """Decode a tracker frame keeping the robots in ``wanted``. Refused as a whole: not a JSON
    object, larger than :data:`MAX_FRAME_BYTES`, more than 4096 entries, or a repeated id. One
    robot's malformed entry (missing or non-finite x/y/theta) is refused alone (in ``bad``)."""
    try:
        data = _loads(payload, MAX_FRAME_BYTES, "tracker frame")
    except _Refusal as refusal:
        return refusal.rejected
    if not isinstance(data, dict):
        return Rejected("malformed", f"tracker frame is {type(data).__name__}, not an object")
    if len(data) > MAX_FRAME_ROBOTS:
        return Rejected("oversized", f"tracker frame has {len(data)} entries")
    poses: dict[str, RobotPose] = {}
    bad: dict[str, str] = {}
    unknown = 0
    wanted_set = wanted if isinstance(wanted, frozenset) else frozenset(wanted)
    for robot_id, value in data.items():
        if robot_id not in wanted_set:
            unknown += 1
            continue
        entry = _robot_entry(value)
        if isinstance(entry, str):
            bad[robot_id] = entry
        else:
            poses[robot_id] = entry
    return Frame(poses, bad, unknown)


# -- status --------------------------------------------------------------------------------


def encode_status(batt_volt: float, charge_status: bool, **extra: float) -> str:
    """The status text of ``<id>/status``: ``{"batt_volt": .., "charge_status": ..}`` (the
    real host's ``json.dumps``; GTernal adds ``bus_volt``, ``bus_current``, ``power``)."""
    data: dict[str, Any] = {"batt_volt": batt_volt, "charge_status": bool(charge_status)}
    data.update(extra)
    return json.dumps(data)


def decode_status(text: object) -> dict[str, Any] | Rejected:
    """Decode a status text (a DATA link's body is a string holding JSON)."""
    if not isinstance(text, str):
        return Rejected("malformed", f"status body is {type(text).__name__}, not a string")
    try:
        data = _loads(text.encode("utf-8"), MAX_STATUS_BYTES, "status")
    except _Refusal as refusal:
        return refusal.rejected
    if not isinstance(data, dict):
        return Rejected("malformed", f"status is {type(data).__name__}, not an object")
    return data
