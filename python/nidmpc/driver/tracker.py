"""Client for an overhead tracker feed: newline-delimited JSON pose frames over TCP."""

from __future__ import annotations

import collections
import logging
import math
import reprlib
import socket
import threading
import time
from dataclasses import dataclass
from typing import Any

from nidmpc.driver import checks
from nidmpc.driver.errors import LinkTimeout, TrackerError
from nidmpc.driver.lifetime import Closing
from nidmpc.driver.wirejson import loads

__all__ = ["Frame", "Tracker"]

logger = logging.getLogger(__name__)

_MAX_LINE_BYTES = 1 << 20
#: Deepest nesting of objects and arrays accepted in a frame (a frame itself nests 3 deep).
MAX_FRAME_DEPTH = 32

_brief = reprlib.Repr()
_brief.maxstring = _brief.maxother = 60
_brief.maxlist = 6


@dataclass(frozen=True)
class Frame:
    """One tracker frame: emulated time ``t`` (s), counter ``seq``, per-robot poses and wheels.

    ``poses`` holds ``(x, y, theta)`` (m, m, rad) per robot; ``wheels`` holds the emulator's
    true ``(left, right)`` wheel speeds (rad/s), or None from a tracker without that field.
    ``raw`` is the decoded JSON object.
    """

    t: float
    seq: int
    poses: tuple[tuple[float, float, float], ...]
    wheels: tuple[tuple[float, float], ...] | None
    raw: dict[str, Any]


def _number(value: object, what: str) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(float(value))
    ):
        raise TrackerError(
            f"tracker frame {what} is {_brief.repr(value)}, expected a finite number"
        )
    return float(value)


def parse_frame(line: bytes) -> Frame:
    """Decode one feed line into a :class:`Frame`, raising TrackerError if it is malformed.

    The decoding is bounded (:func:`nidmpc.driver.wirejson.loads`: at most
    :data:`MAX_FRAME_DEPTH` levels, integers of at most 19 digits, the first of duplicate keys),
    so any line, however built, gives a Frame or a TrackerError.
    """
    try:
        raw = loads(line, encoding="utf-8", max_depth=MAX_FRAME_DEPTH)
    except ValueError as exc:
        raise TrackerError(f"tracker frame is not JSON ({exc}): {line[:120]!r}") from None
    if not isinstance(raw, dict):
        raise TrackerError(f"tracker frame is not an object: {line[:120]!r}")
    seq = raw.get("seq")
    if isinstance(seq, bool) or not isinstance(seq, int):
        raise TrackerError(f"tracker frame seq is {_brief.repr(seq)}, expected an integer")
    t = _number(raw.get("t"), "t")
    poses_raw = raw.get("poses")
    if not isinstance(poses_raw, list):
        raise TrackerError(f"tracker frame poses is {_brief.repr(poses_raw)}, expected an array")
    poses: list[tuple[float, float, float]] = []
    for index, pose in enumerate(poses_raw):
        if not isinstance(pose, list) or len(pose) != 3:
            raise TrackerError(
                f"tracker frame poses[{index}] is {_brief.repr(pose)}, expected [x, y, theta]"
            )
        x, y, theta = (_number(c, f"poses[{index}]") for c in pose)
        poses.append((x, y, theta))
    wheels: list[tuple[float, float]] | None = None
    if "wheels" in raw:
        wheels_raw = raw["wheels"]
        if not isinstance(wheels_raw, list) or len(wheels_raw) != len(poses):
            raise TrackerError(
                f"tracker frame wheels is {_brief.repr(wheels_raw)}, expected one per robot"
            )
        wheels = []
        for index, pair in enumerate(wheels_raw):
            if not isinstance(pair, list) or len(pair) != 2:
                raise TrackerError(
                    f"tracker frame wheels[{index}] is {_brief.repr(pair)}, expected 2 speeds"
                )
            left, right = (_number(c, f"wheels[{index}]") for c in pair)
            wheels.append((left, right))
    return Frame(t, seq, tuple(poses), None if wheels is None else tuple(wheels), raw)


class Tracker(Closing):
    """Background reader of a tracker feed on ``host``:``port``.

    A daemon thread reads frames as they come; :meth:`newest` returns the latest with the host's
    ``time.monotonic()`` at its arrival. If the feed fails (connection lost, malformed frame, or
    any other error in the reader), the thread stops and every later call raises that failure as
    a :class:`TrackerError`; the last good frame is never served after it. ``history`` > 0
    keeps that many recent frames for :meth:`frames`. Use as a context manager, or call
    :meth:`close`.
    """

    def __init__(
        self,
        host: str,
        port: int,
        *,
        connect_timeout: float = 5.0,
        history: int = 0,
    ) -> None:
        """Connect to the feed and start the reader thread."""
        if not isinstance(host, str) or not host:
            raise ValueError(f"host must be a non-empty string, got {host!r}")
        if isinstance(port, bool) or not isinstance(port, int) or not 0 < port < 65536:
            raise ValueError(f"port must be an integer 1..65535, got {port!r}")
        checks.positive("connect_timeout", connect_timeout)
        if isinstance(history, bool) or not isinstance(history, int) or history < 0:
            raise ValueError(f"history must be a non-negative integer, got {history!r}")
        self.address = (host, port)
        self._cond = threading.Condition()
        self._newest: tuple[Frame, float] | None = None
        self._history: collections.deque[tuple[Frame, float]] = collections.deque(
            maxlen=max(history, 1)
        )
        self._keep_history = history > 0
        self._error: TrackerError | None = None
        self._closing = False
        try:
            self._sock = socket.create_connection(self.address, timeout=connect_timeout)
        except OSError as exc:
            raise TrackerError(f"could not connect to the tracker at {host}:{port}: {exc}") from exc
        self._sock.settimeout(None)
        self._thread = threading.Thread(
            target=self._run, name=f"tracker-{host}:{port}", daemon=True
        )
        self._thread.start()

    def _run(self) -> None:
        buffer = bytearray()
        try:
            while True:
                chunk = self._sock.recv(65536)
                if not chunk:
                    raise TrackerError(f"tracker at {self.address[0]}:{self.address[1]} closed")
                buffer += chunk
                while True:
                    end = buffer.find(b"\n")
                    if end < 0:
                        break
                    line = bytes(buffer[:end])
                    del buffer[: end + 1]
                    if not line.strip():
                        continue
                    frame = parse_frame(line)
                    received = time.monotonic()
                    with self._cond:
                        self._newest = (frame, received)
                        if self._keep_history:
                            self._history.append((frame, received))
                        self._cond.notify_all()
                if len(buffer) > _MAX_LINE_BYTES:
                    raise TrackerError(f"tracker line longer than {_MAX_LINE_BYTES} bytes")
        except TrackerError as exc:
            self._fail(exc)
        except BaseException as exc:  # any end of the reader is the feed's failure, never silent
            error = TrackerError(
                f"tracker feed at {self.address[0]}:{self.address[1]} failed: "
                f"{type(exc).__name__}: {exc}"
            )
            error.__cause__ = exc
            self._fail(error)
            if not isinstance(exc, Exception):
                raise  # SystemExit and the like, once recorded, end the thread as they would

    def _fail(self, error: TrackerError) -> None:
        with self._cond:
            if not self._closing:
                self._error = error
                logger.error("%s", error)
            self._cond.notify_all()

    def _raise_if_failed(self) -> None:
        if self._error is not None:
            raise self._error
        if self._closing:
            raise TrackerError("tracker is closed")

    def newest(self) -> tuple[Frame, float] | None:
        """The latest frame and its host receive time (``time.monotonic()``), or None if none yet.

        Raises :class:`TrackerError` if the feed has failed.
        """
        with self._cond:
            self._raise_if_failed()
            return self._newest

    def frames(self) -> list[tuple[Frame, float]]:
        """The kept recent frames (oldest first) with their receive times; needs ``history`` > 0."""
        if not self._keep_history:
            raise ValueError("frames() needs a Tracker made with history > 0")
        with self._cond:
            self._raise_if_failed()
            return list(self._history)

    def wait_for_frame(self, timeout: float, *, min_t: float | None = None) -> tuple[Frame, float]:
        """Wait for a frame that arrives after this call (or, with ``min_t``, whose ``t >= min_t``).

        Raises :class:`LinkTimeout` if none arrives within ``timeout`` seconds (real time) and
        :class:`TrackerError` if the feed fails.
        """
        if (
            isinstance(timeout, bool)
            or not isinstance(timeout, (int, float))
            or not math.isfinite(timeout)
            or timeout <= 0
        ):
            raise ValueError(f"timeout must be a positive number of seconds, got {timeout!r}")
        if min_t is not None and (
            isinstance(min_t, bool) or not isinstance(min_t, (int, float)) or math.isnan(min_t)
        ):
            raise ValueError(f"min_t must be a number of seconds, got {min_t!r}")
        deadline = time.monotonic() + timeout
        with self._cond:
            start = self._newest[0].seq if self._newest is not None else None
            while True:
                self._raise_if_failed()
                current = self._newest
                if current is not None:
                    if min_t is not None:
                        if current[0].t >= min_t:
                            return current
                    elif start is None or current[0].seq != start:
                        return current
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise LinkTimeout(
                        f"no tracker frame within {timeout:g} s"
                        + (f" with t >= {min_t}" if min_t is not None else "")
                    )
                self._cond.wait(remaining)

    def close(self) -> None:
        """Stop the reader thread and close the connection. Closing twice is harmless."""
        with self._cond:
            if self._closing:
                return
            self._closing = True
        try:
            self._sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass  # already disconnected; the reader thread exits either way
        self._sock.close()
        self._thread.join(timeout=5.0)
