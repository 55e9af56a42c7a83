"""A GRITSbot X board over a serial port: typed calls, batching, timeouts, retries, reopening."""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Any

import serial

from nidmpc.driver.errors import (
    DriverError,
    LinkClosed,
    LinkTimeout,
    ProtocolError,
    UnsupportedIface,
)
from nidmpc.driver.protocol import (
    Entry,
    Framer,
    decode_reply,
    encode_request,
    led_entry,
    motor_entry,
    read_entry,
    wheels_entry,
)

__all__ = ["GRITSBOT", "GRITSBOT_X", "Board", "PortProvider", "Profile", "Transaction"]

logger = logging.getLogger(__name__)

# pyserial lets termios.error (not an OSError) escape from e.g. reset_input_buffer on a hung-up tty.
_PORT_ERRORS: tuple[type[Exception], ...]
try:
    import termios

    _PORT_ERRORS = (serial.SerialException, OSError, termios.error)
except ImportError:  # pragma: no cover - not POSIX
    _PORT_ERRORS = (serial.SerialException, OSError)
_OPEN_ERRORS: tuple[type[Exception], ...] = (*_PORT_ERRORS, ValueError)

#: A callable returning the port to (re)open, e.g. the emulator's current device for a robot.
PortProvider = Callable[[], str]


@dataclass(frozen=True)
class Profile:
    """Wheel geometry of a differential-drive board: wheel radius ``r_w`` and axle ``l_w`` (m)."""

    name: str
    r_w: float
    l_w: float

    def wheels_to_motor(self, left: float, right: float) -> tuple[float, float]:
        """Map wheel speeds ``left``, ``right`` (rad/s) to ``(v, w)`` (m/s, rad/s)."""
        return self.r_w * (right + left) / 2.0, self.r_w * (right - left) / self.l_w


#: The GRITSbot X (and X3, GTernal) geometry the emulator's default profile uses.
GRITSBOT_X = Profile("gritsbot-x", r_w=0.016, l_w=0.105)
#: The original GRITSbot of the paper.
GRITSBOT = Profile("gritsbot", r_w=0.005, l_w=0.03)


def _check_timeout(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
    return float(value)


def _check_count(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return value


def _check_delay(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a non-negative number of seconds, got {value!r}")
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a non-negative number of seconds, got {value!r}")
    return float(value)


class Transaction:
    """Several reads and writes sent to one board as one request.

    Each ``read_*``/``set_*``/``read``/``write`` call appends one entry and returns its index into
    the list that :meth:`send` returns (the read value, or None for a write).
    """

    def __init__(self, board: Board) -> None:
        """Start an empty transaction on ``board``; nothing is sent until :meth:`send`."""
        self._board = board
        self._entries: list[Entry] = []

    @property
    def entries(self) -> tuple[Entry, ...]:
        """The entries added so far, in order."""
        return tuple(self._entries)

    def _add(self, entry: Entry) -> int:
        self._entries.append(entry)
        return len(self._entries) - 1

    def read(self, iface: str) -> int:
        """Add a read of any ``iface``."""
        return self._add(read_entry(iface))

    def write(self, iface: str, body: dict[str, object]) -> int:
        """Add a write of any ``iface`` with ``body`` (no validation beyond JSON encodability)."""
        if not isinstance(iface, str) or not iface:
            raise ValueError(f"iface must be a non-empty string, got {iface!r}")
        if not isinstance(body, dict):
            raise ValueError(f"body must be a dict, got {body!r}")
        return self._add(Entry("write", iface, dict(body)))

    def read_battery(self) -> int:
        """Add a ``batt_volt`` read (V)."""
        return self.read("batt_volt")

    def read_charge_status(self) -> int:
        """Add a ``charge_status`` read (bool)."""
        return self.read("charge_status")

    def read_bus_voltage(self) -> int:
        """Add a ``bus_volt`` read (mV)."""
        return self.read("bus_volt")

    def read_bus_current(self) -> int:
        """Add a ``bus_current`` read (mA)."""
        return self.read("bus_current")

    def read_power(self) -> int:
        """Add a ``power`` read (mW)."""
        return self.read("power")

    def read_encoders(self) -> int:
        """Add an ``encoders`` read (extension; value is ``(left, right)`` cumulative counts)."""
        return self.read("encoders")

    def set_motor(self, v: float, w: float) -> int:
        """Add a ``motor`` write: ``v`` (m/s), ``w`` (rad/s)."""
        return self._add(motor_entry(v, w))

    def set_wheels(self, left: float, right: float) -> int:
        """Add a ``wheels`` write (rad/s); sent as ``motor`` if the board lacks the extension."""
        return self._add(wheels_entry(left, right))

    def set_leds(
        self,
        left: Sequence[int] | None = None,
        right: Sequence[int] | None = None,
    ) -> list[int]:
        """Add ``left_led``/``right_led`` writes for the colours given (``[r, g, b]``, 0..255)."""
        if left is None and right is None:
            raise ValueError("set_leds needs left or right, got neither")
        # Validate both before adding either, so a bad colour leaves the transaction unchanged.
        entries = []
        if left is not None:
            entries.append(led_entry("left", left))
        if right is not None:
            entries.append(led_entry("right", right))
        return [self._add(e) for e in entries]

    def send(self, timeout: float | None = None) -> list[object]:
        """Send the entries as one request and return one value per entry (None for writes)."""
        return self._board.transact(self._entries, timeout=timeout)


class Board:
    """One GRITSbot X-family board on a serial port (or any pyserial URL such as ``loop://``).

    Every transaction writes one request and frames the reply by brace matching. A reply that does
    not arrive complete within ``timeout`` raises :class:`LinkTimeout`; a malformed or mismatched
    one raises :class:`ProtocolError`. Both are retried ``retries`` times first. When the port
    fails (:class:`LinkClosed`), the board reopens it, asking ``port_provider`` for the path if
    given, up to ``reopen_attempts`` times with exponential backoff from ``backoff`` seconds
    (capped at ``max_backoff``), then resends. All methods are thread-safe (one lock per board).
    Used as a context manager, the board stops the robot and closes the port on exit.

    The protocol has no sequence numbers: pending input is flushed before each request, but a
    reply that arrives after its transaction timed out and after the next request was written is
    indistinguishable from that request's reply when the two have the same shape.
    """

    def __init__(
        self,
        port: str,
        baudrate: int = 500000,
        *,
        timeout: float = 0.1,
        retries: int = 0,
        reopen_attempts: int = 5,
        backoff: float = 0.05,
        max_backoff: float = 1.0,
        port_provider: PortProvider | None = None,
        profile: Profile = GRITSBOT_X,
        extensions: bool | None = None,
    ) -> None:
        """Open ``port`` at ``baudrate``; ``extensions`` None means detect on first need."""
        if not isinstance(port, str) or not port:
            raise ValueError(f"port must be a non-empty string, got {port!r}")
        if isinstance(baudrate, bool) or not isinstance(baudrate, int) or baudrate <= 0:
            raise ValueError(f"baudrate must be a positive integer, got {baudrate!r}")
        self._timeout = _check_timeout("timeout", timeout)
        self.retries = _check_count("retries", retries)
        self.reopen_attempts = _check_count("reopen_attempts", reopen_attempts)
        self.backoff = _check_delay("backoff", backoff)
        self.max_backoff = _check_delay("max_backoff", max_backoff)
        if port_provider is not None and not callable(port_provider):
            raise ValueError(f"port_provider must be callable, got {port_provider!r}")
        if not isinstance(profile, Profile):
            raise ValueError(f"profile must be a Profile, got {profile!r}")
        if extensions is not None and not isinstance(extensions, bool):
            raise ValueError(f"extensions must be None, True or False, got {extensions!r}")
        self.baudrate = baudrate
        self.profile = profile
        self._port = port
        self._port_provider = port_provider
        self._extensions = extensions
        self._lock = threading.RLock()
        self._framer = Framer()
        self._closed = False
        self.reopen_count = 0
        self._serial: Any = self._open(port)

    # -- port management -------------------------------------------------------------------

    def _open(self, port: str) -> Any:
        try:
            return serial.serial_for_url(
                port, baudrate=self.baudrate, timeout=self._timeout, write_timeout=self._timeout
            )
        except _OPEN_ERRORS as exc:
            raise LinkClosed(f"could not open {port}: {exc}") from exc

    def _close_port(self) -> None:
        port, self._serial = self._serial, None
        if port is not None:
            try:
                port.close()
            except _PORT_ERRORS as exc:
                logger.debug("closing %s failed: %s", self._port, exc)

    def _reopen(self, cause: LinkClosed) -> None:
        self._close_port()
        if self.reopen_attempts == 0:
            raise cause
        delay = self.backoff
        last: Exception = cause
        for attempt in range(self.reopen_attempts):
            if attempt:
                time.sleep(min(delay, self.max_backoff))
                delay *= 2.0
            try:
                port = self._port_provider() if self._port_provider is not None else self._port
                self._serial = self._open(port)
            except DriverError as exc:
                last = exc
                logger.info(
                    "reopen attempt %d of %d failed: %s", attempt + 1, self.reopen_attempts, exc
                )
                continue
            self._port = port
            self._framer.reset()
            self.reopen_count += 1
            logger.info("reopened the link on %s (%s)", port, cause)
            return
        raise LinkClosed(
            f"link closed ({cause}) and {self.reopen_attempts} reopen attempts failed: {last}"
        ) from last

    @property
    def port(self) -> str:
        """The port (path or URL) currently open or last opened."""
        return self._port

    @property
    def is_open(self) -> bool:
        """True until :meth:`close`, and while the port is open."""
        return not self._closed and self._serial is not None

    @property
    def timeout(self) -> float:
        """Default per-transaction timeout (s)."""
        return self._timeout

    @timeout.setter
    def timeout(self, value: float) -> None:
        checked = _check_timeout("timeout", value)
        with self._lock:
            self._timeout = checked

    def close(self) -> None:
        """Close the port; later calls raise :class:`LinkClosed`. Closing twice is harmless."""
        with self._lock:
            self._closed = True
            self._close_port()

    def __enter__(self) -> Board:
        """Return the board itself."""
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Stop the robot and close the port, also when leaving by an exception."""
        try:
            if not self._closed:
                self.stop()
        except DriverError as stop_error:
            if exc_type is None:
                raise
            logger.warning("could not stop the robot while leaving on %r: %s", exc, stop_error)
        finally:
            self.close()

    # -- transactions ----------------------------------------------------------------------

    def _exchange(self, request: bytes, entries: Sequence[Entry], timeout: float) -> list[object]:
        port = self._serial
        if port is None:
            raise LinkClosed(f"{self._port} is not open")
        framer = self._framer
        received = bytearray()
        try:
            # Stale bytes (a late reply to an earlier request) must not be taken for this reply.
            port.reset_input_buffer()
            framer.reset()
            overflows = framer.overflows
            deadline = time.monotonic() + timeout
            port.write_timeout = timeout
            port.write(request)
            while True:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    # Bytes that arrived while this process was not scheduled still count.
                    late = port.in_waiting
                    messages = framer.feed(port.read(late)) if late > 0 else []
                    if messages:
                        return decode_reply(messages[0], entries)
                    raise LinkTimeout(
                        f"no complete reply within {timeout:g} s on {self._port} to "
                        f"{request[:120]!r} (received {len(received)} bytes: "
                        f"{bytes(received[:120])!r})"
                    )
                port.timeout = remaining
                waiting = port.in_waiting
                chunk = port.read(waiting if waiting > 0 else 1)
                if not chunk:
                    continue
                received += chunk
                messages = framer.feed(chunk)
                if messages:
                    return decode_reply(messages[0], entries)
                if framer.overflows != overflows:
                    raise ProtocolError(
                        f"reply on {self._port} exceeded {framer.max_bytes} bytes without ending"
                    )
        except serial.SerialTimeoutException as exc:
            raise LinkTimeout(
                f"write to {self._port} did not complete within {timeout:g} s"
            ) from exc
        except _PORT_ERRORS as exc:
            raise LinkClosed(f"link {self._port} failed: {exc}") from exc

    def _run(self, entries: Sequence[Entry], timeout: float | None) -> list[object]:
        limit = self._timeout if timeout is None else _check_timeout("timeout", timeout)
        request = encode_request(entries)
        with self._lock:
            if self._closed:
                raise LinkClosed(f"board on {self._port} is closed")
            retries_left = self.retries
            failures_closed = 0
            while True:
                try:
                    if self._serial is None:
                        raise LinkClosed(f"{self._port} is not open")
                    return self._exchange(request, entries, limit)
                except LinkClosed as exc:
                    failures_closed += 1
                    if failures_closed > self.retries + 1:
                        raise
                    self._reopen(exc)
                except (LinkTimeout, ProtocolError) as exc:
                    if retries_left == 0:
                        raise
                    retries_left -= 1
                    logger.debug("retrying after %s", exc)

    def _resolve(self, entries: Sequence[Entry]) -> list[Entry]:
        resolved = list(entries)
        if any(e.iface == "wheels" and e.method == "write" for e in resolved):
            if not self.supports_extensions():
                for index, entry in enumerate(resolved):
                    if entry.iface == "wheels" and entry.method == "write":
                        left = float(entry.body["left"])  # type: ignore[arg-type]
                        right = float(entry.body["right"])  # type: ignore[arg-type]
                        resolved[index] = motor_entry(*self.profile.wheels_to_motor(left, right))
        return resolved

    def transact(self, entries: Sequence[Entry], timeout: float | None = None) -> list[object]:
        """Send ``entries`` as one request; return one value per entry (None for writes).

        ``wheels`` writes become ``motor`` writes on a board without the extensions. ``timeout``
        overrides the board's per-transaction timeout for this call.
        """
        if timeout is not None:
            _check_timeout("timeout", timeout)
        entries = list(entries)
        if not all(isinstance(e, Entry) for e in entries):
            raise ValueError(f"entries must be Entry objects, got {entries!r}")
        encode_request(entries)  # reject empty or oversized requests before probing anything
        with self._lock:
            return self._run(self._resolve(entries), timeout)

    def transaction(self) -> Transaction:
        """Start a :class:`Transaction` (a batch of reads and writes sent as one request)."""
        return Transaction(self)

    def supports_extensions(self) -> bool:
        """Whether the board knows the ``wheels``/``encoders`` extensions (probed once, cached).

        The probe is a read of ``encoders``, which has no side effect (docs/protocol.md, section
        11); a real board answers it with a short status (status ``[]``, body ``[{}]``).
        """
        with self._lock:
            if self._extensions is None:
                try:
                    self._run([read_entry("encoders")], None)
                except UnsupportedIface:
                    self._extensions = False
                else:
                    self._extensions = True
                logger.info("board on %s supports extensions: %s", self._port, self._extensions)
            return self._extensions

    # -- typed calls -----------------------------------------------------------------------

    def read(self, iface: str, *, timeout: float | None = None) -> object:
        """Read any ``iface`` and return its value."""
        return self.transact([read_entry(iface)], timeout)[0]

    def _read_float(self, iface: str, timeout: float | None) -> float:
        value = self.read(iface, timeout=timeout)
        assert isinstance(value, float)
        return value

    def read_battery(self, *, timeout: float | None = None) -> float:
        """Battery voltage (V)."""
        return self._read_float("batt_volt", timeout)

    def read_charge_status(self, *, timeout: float | None = None) -> bool:
        """Whether the charger is connected."""
        value = self.read("charge_status", timeout=timeout)
        assert isinstance(value, bool)
        return value

    def read_bus_voltage(self, *, timeout: float | None = None) -> float:
        """Bus voltage (mV)."""
        return self._read_float("bus_volt", timeout)

    def read_bus_current(self, *, timeout: float | None = None) -> float:
        """Bus current (mA)."""
        return self._read_float("bus_current", timeout)

    def read_power(self, *, timeout: float | None = None) -> float:
        """Power drawn (mW)."""
        return self._read_float("power", timeout)

    def read_encoders(self, *, timeout: float | None = None) -> tuple[int, int]:
        """Cumulative encoder counts ``(left, right)`` (extension; 2810.36 counts per revolution).

        Raises :class:`UnsupportedIface` on a board without the extensions.
        """
        value = self.read("encoders", timeout=timeout)
        assert isinstance(value, tuple)
        return value[0], value[1]

    def set_motor(self, v: float, w: float, *, timeout: float | None = None) -> None:
        """Command forward speed ``v`` (m/s) and turn rate ``w`` (rad/s)."""
        self.transact([motor_entry(v, w)], timeout)

    def set_wheels(self, left: float, right: float, *, timeout: float | None = None) -> None:
        """Command wheel speeds ``left``, ``right`` (rad/s).

        On a board without the extensions this sends the equivalent ``motor`` command,
        ``v = r_w (right + left) / 2`` and ``w = r_w (right - left) / l_w`` from the profile.
        """
        self.transact([wheels_entry(left, right)], timeout)

    def set_leds(
        self,
        left: Sequence[int] | None = None,
        right: Sequence[int] | None = None,
        *,
        timeout: float | None = None,
    ) -> None:
        """Set the colour of the left and/or right LED (``[r, g, b]``, integers 0..255)."""
        tx = self.transaction()
        tx.set_leds(left, right)
        tx.send(timeout)

    def stop(self, *, timeout: float | None = None) -> None:
        """Command zero motion (zero ``wheels`` on an extended board, else zero ``motor``)."""
        with self._lock:
            if self._extensions:
                self.transact([wheels_entry(0.0, 0.0)], timeout)
            else:
                self.transact([motor_entry(0.0, 0.0)], timeout)

    def __repr__(self) -> str:
        """Show the port and state."""
        state = "closed" if self._closed else "open"
        return f"Board({self._port!r}, baudrate={self.baudrate}, timeout={self._timeout}, {state})"
