"""The GRITSbot X JSON wire protocol: request encoding, reply framing and reply validation.

A request is one JSON object of three parallel arrays ``request``, ``iface`` and ``body``; the
reply is one object of two arrays ``status`` and ``body``. Messages have no terminator: a message
ends at the closing brace of its top-level object, which :class:`Framer` finds incrementally.
``docs/protocol.md`` is the specification; this module implements the host side of it.
"""

from __future__ import annotations

import json
import math
import operator
import reprlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

from nidmpc.driver.errors import ProtocolError, UnsupportedIface
from nidmpc.driver.wirejson import loads

__all__ = [
    "COUNTS_PER_REVOLUTION",
    "EXTENSION_IFACES",
    "MAX_MESSAGE_BYTES",
    "PROBE_IFACE",
    "READ_IFACES",
    "WRITE_IFACES",
    "Entry",
    "Framer",
    "decode_probe",
    "decode_reply",
    "encode_request",
    "led_entry",
    "motor_entry",
    "probe_entry",
    "read_entry",
    "wheels_entry",
]

#: The board's message buffer (ArduinoJson ``StaticJsonBuffer<2048>``); it discards longer
#: requests.
MAX_MESSAGE_BYTES = 2048

#: Encoder counts per wheel revolution: 28 counts per motor revolution times the 100.37 gear.
COUNTS_PER_REVOLUTION = 28 * 100.37

ValueKind = Literal["number", "bool", "counts"]

#: Read ifaces and the JSON type of the value each carries in its reply body.
READ_IFACES: Mapping[str, ValueKind] = {
    "batt_volt": "number",
    "charge_status": "bool",
    "bus_volt": "number",
    "bus_current": "number",
    "power": "number",
    "encoders": "counts",
}

#: Write ifaces and the keys of their request bodies.
WRITE_IFACES: Mapping[str, tuple[str, ...]] = {
    "motor": ("v", "w"),
    "left_led": ("rgb",),
    "right_led": ("rgb",),
    "wheels": ("left", "right"),
}

#: nidmpc's extensions; a real, unextended board does not recognise them.
EXTENSION_IFACES = frozenset({"wheels", "encoders"})

#: The read that asks a board for nidmpc's extensions: a name no firmware uses for anything
#: else. An extended board answers ``{"nidmpc_ext": 1}`` (the extensions' version).
PROBE_IFACE = "nidmpc_ext"

#: Plausible range of each numeric read (docs/protocol.md section 11): a value outside it is a
#: corrupted reply, not a measurement. Battery in V, bus voltage in mV, current in mA, power in mW.
PLAUSIBLE_RANGES: Mapping[str, tuple[float, float]] = {
    "batt_volt": (0.0, 10.0),
    "bus_volt": (0.0, 10_000.0),
    "bus_current": (-10_000.0, 10_000.0),
    "power": (-100_000.0, 100_000.0),
}

#: Encoder counts are the board's signed 64-bit integers.
COUNTS_RANGE = (-(2**63), 2**63 - 1)

#: Deepest nesting of objects and arrays accepted in a reply: a valid reply nests 4 deep, and no
#: board's parser goes deeper than 10 (docs/protocol.md section 2).
MAX_REPLY_DEPTH = 16

_brief = reprlib.Repr()
_brief.maxstring = _brief.maxother = 60
_brief.maxlist = 6

_LBRACE = 0x7B
_RBRACE = 0x7D
_QUOTE = 0x22
_BACKSLASH = 0x5C


@dataclass(frozen=True)
class Entry:
    """One sub-request: a ``read`` or ``write`` of one iface with its body (``{}`` for reads)."""

    method: Literal["read", "write"]
    iface: str
    body: Mapping[str, object] = field(default_factory=dict)


def check_finite(name: str, value: object) -> float:
    """Return ``value`` as a float; raise ValueError naming ``name`` unless it is a finite real."""
    if isinstance(value, (bool, str, bytes)):
        raise ValueError(f"{name} must be a finite real number, got {value!r}")
    try:
        # Accepts int, float and NumPy scalars (anything with a real __float__).
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite real number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be a finite real number, got {value!r}")
    return number


def check_rgb(name: str, value: object) -> tuple[int, int, int]:
    """Return ``value`` as an (r, g, b) tuple of ints in 0..255, or raise ValueError naming it."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise ValueError(f"{name} must be a sequence of three integers 0..255, got {value!r}")
    items = list(value)
    if len(items) != 3:
        raise ValueError(f"{name} must be a sequence of three integers 0..255, got {value!r}")
    channels: list[int] = []
    for channel in items:
        if isinstance(channel, bool):
            raise ValueError(f"{name} must hold integers 0..255, got {value!r}")
        try:
            number = operator.index(channel)
        except TypeError:
            raise ValueError(f"{name} must hold integers 0..255, got {value!r}") from None
        if not 0 <= number <= 255:
            raise ValueError(f"{name} must hold integers 0..255, got {value!r}")
        channels.append(number)
    return channels[0], channels[1], channels[2]


def read_entry(iface: str) -> Entry:
    """A read of ``iface`` (any name; the known ones are in :data:`READ_IFACES`)."""
    if not isinstance(iface, str) or not iface:
        raise ValueError(f"iface must be a non-empty string, got {iface!r}")
    return Entry("read", iface, {})


def motor_entry(v: object, w: object) -> Entry:
    """A ``motor`` write: forward speed ``v`` (m/s) and turn rate ``w`` (rad/s)."""
    return Entry("write", "motor", {"v": check_finite("v", v), "w": check_finite("w", w)})


def wheels_entry(left: object, right: object) -> Entry:
    """A ``wheels`` write (extension): wheel speeds ``left``, ``right`` (rad/s)."""
    return Entry(
        "write",
        "wheels",
        {"left": check_finite("left", left), "right": check_finite("right", right)},
    )


def led_entry(side: Literal["left", "right"], rgb: object) -> Entry:
    """A ``left_led`` or ``right_led`` write of colour ``rgb`` (three integers 0..255)."""
    if side not in ("left", "right"):
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    return Entry("write", f"{side}_led", {"rgb": list(check_rgb(side, rgb))})


def probe_entry() -> Entry:
    """The extension probe: a read of :data:`PROBE_IFACE`."""
    return Entry("read", PROBE_IFACE, {})


def decode_probe(message: bytes, entries: Sequence[Entry] = (probe_entry(),)) -> bool:
    """Decode the reply to the extension probe: True for an acknowledgement (a version >= 1),
    False only for the exact answer of a board without them (``{"status":[],"body":[{}]}``).

    Anything else (a damaged reply, a status or body that disagree, a value that is not a
    version) raises :class:`ProtocolError`, so that the probe is asked again rather than taken
    for "no extensions".
    """
    try:
        value = decode_reply(message, entries)[0]
    except UnsupportedIface:
        if message.replace(b" ", b"") != b'{"status":[],"body":[{}]}':
            raise ProtocolError(
                f"ambiguous reply to the extension probe: {message[:120]!r}"
            ) from None
        return False
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ProtocolError(f"{PROBE_IFACE} is {value!r}, expected a version >= 1")
    return True


def encode_request(entries: Sequence[Entry]) -> bytes:
    """Encode ``entries`` as one compact ASCII request (keys request, iface, body).

    Raises ValueError if there are no entries or the request would exceed
    :data:`MAX_MESSAGE_BYTES`, which the board would discard.
    """
    if not entries:
        raise ValueError("a request needs at least one entry, got none")
    obj = {
        "request": [e.method for e in entries],
        "iface": [e.iface for e in entries],
        "body": [dict(e.body) for e in entries],
    }
    text = json.dumps(obj, separators=(",", ":"), allow_nan=False, ensure_ascii=True)
    data = text.encode("ascii")
    if len(data) > MAX_MESSAGE_BYTES:
        raise ValueError(
            f"request is {len(data)} bytes; the board accepts at most {MAX_MESSAGE_BYTES}"
        )
    return data


class Framer:
    """Incremental brace-matching framer for unterminated JSON objects.

    Bytes before an opening brace are discarded (counted in :attr:`discarded`). Braces inside
    JSON strings, including escaped quotes, do not count. A message longer than ``max_bytes`` is
    dropped (counted in :attr:`overflows`) and skipped to its end, so memory stays bounded.
    """

    def __init__(self, max_bytes: int = 2 * MAX_MESSAGE_BYTES) -> None:
        """Create a framer that keeps at most ``max_bytes`` (at least 2048) of one message."""
        if isinstance(max_bytes, bool) or not isinstance(max_bytes, int):
            raise ValueError(f"max_bytes must be an integer, got {max_bytes!r}")
        if max_bytes < MAX_MESSAGE_BYTES:
            raise ValueError(f"max_bytes must be at least {MAX_MESSAGE_BYTES}, got {max_bytes}")
        self.max_bytes = max_bytes
        self.discarded = 0
        self.overflows = 0
        self._buf = bytearray()
        self._depth = 0
        self._in_string = False
        self._escape = False
        self._skipping = False

    @property
    def pending(self) -> int:
        """Number of bytes of an incomplete message held in the buffer."""
        return len(self._buf)

    @property
    def in_message(self) -> bool:
        """True while the framer is inside a message (kept or being skipped)."""
        return self._depth > 0

    def reset(self) -> None:
        """Forget any partial message (its bytes count as discarded)."""
        self.discarded += len(self._buf)
        self._buf.clear()
        self._depth = 0
        self._in_string = False
        self._escape = False
        self._skipping = False

    def feed(self, data: bytes) -> list[bytes]:
        """Consume ``data`` and return the messages it completes, in order."""
        messages: list[bytes] = []
        for byte in data:
            if self._depth == 0:
                if byte == _LBRACE:
                    self._depth = 1
                    self._buf.append(byte)
                else:
                    self.discarded += 1
                continue
            if self._skipping:
                self.discarded += 1
            else:
                self._buf.append(byte)
            if self._in_string:
                if self._escape:
                    self._escape = False
                elif byte == _BACKSLASH:
                    self._escape = True
                elif byte == _QUOTE:
                    self._in_string = False
            elif byte == _QUOTE:
                self._in_string = True
            elif byte == _LBRACE:
                self._depth += 1
            elif byte == _RBRACE:
                self._depth -= 1
                if self._depth == 0:
                    if self._skipping:
                        self._skipping = False
                    else:
                        messages.append(bytes(self._buf))
                        self._buf.clear()
                    continue
            if not self._skipping and len(self._buf) > self.max_bytes:
                self.overflows += 1
                self.discarded += len(self._buf)
                self._buf.clear()
                self._skipping = True
        return messages


def _check_value(index: int, iface: str, value: object) -> object:
    kind = READ_IFACES.get(iface)
    if kind is None:
        return value
    shown = _brief.repr(value)
    if kind == "number":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ProtocolError(f"body[{index}] {iface} is {shown}, expected a number")
        number = float(value)
        if not math.isfinite(number):
            raise ProtocolError(f"body[{index}] {iface} is {shown}, expected a finite number")
        low, high = PLAUSIBLE_RANGES.get(iface, (-math.inf, math.inf))
        if not low <= number <= high:
            raise ProtocolError(
                f"body[{index}] {iface} is {shown}, outside the plausible {low:g}..{high:g}"
            )
        return number
    if kind == "bool":
        if not isinstance(value, bool):
            raise ProtocolError(f"body[{index}] {iface} is {shown}, expected true or false")
        return value
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(type(c) is int and COUNTS_RANGE[0] <= c <= COUNTS_RANGE[1] for c in value)
    ):
        raise ProtocolError(
            f"body[{index}] {iface} is {shown}, expected two integer counts (signed 64-bit)"
        )
    return (value[0], value[1])


def decode_reply(message: bytes, entries: Sequence[Entry]) -> list[object]:
    """Validate the reply ``message`` to a request of ``entries`` and return one value per entry.

    Reads give their value (float, bool, or an (left, right) tuple of counts), writes give None.
    Raises :class:`UnsupportedIface` when the board did not recognise an iface (short status)
    and :class:`ProtocolError` for anything else that is malformed, implausible or does not
    match, and nothing else: the decoding is bounded (at most :data:`MAX_REPLY_DEPTH` levels,
    integers of at most 19 digits) and of a key given twice the first counts, as on the board.
    """
    try:
        reply = loads(message, encoding="ascii", max_depth=MAX_REPLY_DEPTH)
    except ValueError as exc:
        raise ProtocolError(f"reply is not ASCII JSON ({exc}): {message[:120]!r}") from None
    if not isinstance(reply, dict):
        raise ProtocolError(f"reply is not a JSON object: {message[:120]!r}")
    keys = set(reply)
    if keys != {"status", "body"}:
        missing = sorted({"status", "body"} - keys)
        extra = sorted(keys - {"status", "body"})
        raise ProtocolError(f"reply keys are {sorted(keys)}: missing {missing}, unexpected {extra}")
    status, body = reply["status"], reply["body"]
    if not isinstance(status, list):
        raise ProtocolError(f"reply status is {_brief.repr(status)}, expected an array")
    if not isinstance(body, list):
        raise ProtocolError(f"reply body is {_brief.repr(body)}, expected an array")
    count = len(entries)
    ifaces = [e.iface for e in entries]
    if count and not status and not body:
        raise ProtocolError(
            f"reply has empty status and body for {count} entries {ifaces}: "
            "the board could not parse the request"
        )
    if len(body) != count:
        raise ProtocolError(f"reply body has {len(body)} entries for {count} requested {ifaces}")
    for index, item in enumerate(status):
        if type(item) is not int or item != 1:
            raise ProtocolError(f"status[{index}] is {_brief.repr(item)}, expected 1 (an integer)")
    if len(status) < count:
        unrecognised = [
            e.iface for e, b in zip(entries, body) if e.iface in EXTENSION_IFACES and b == {}
        ]
        raise UnsupportedIface(
            f"reply status has {len(status)} entries for {count} requested {ifaces}: the board "
            f"did not recognise {count - len(status)} of them"
            + (f" (likely {unrecognised}, extensions it lacks)" if unrecognised else "")
        )
    if len(status) > count:
        raise ProtocolError(
            f"reply status has {len(status)} entries for {count} requested {ifaces}"
        )
    values: list[object] = []
    for index, (entry, item) in enumerate(zip(entries, body)):
        if not isinstance(item, dict):
            raise ProtocolError(f"body[{index}] is {_brief.repr(item)}, expected an object")
        if entry.method == "write":
            if item:
                raise ProtocolError(
                    f"body[{index}] for write {entry.iface} is {_brief.repr(item)}, expected {{}}"
                )
            values.append(None)
            continue
        if set(item) != {entry.iface}:
            raise ProtocolError(
                f"body[{index}] for read {entry.iface} has keys {sorted(item)}, "
                f"expected [{entry.iface!r}]"
            )
        values.append(_check_value(index, entry.iface, item[entry.iface]))
    return values
