"""A GRITSbot X board over a serial port: typed calls, batching, timeouts, retries, reopening."""

from __future__ import annotations

import logging
import math
import select
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Any

import serial

from nidmpc.driver import checks
from nidmpc.driver.errors import (
    DriverError,
    LinkClosed,
    LinkTimeout,
    ProtocolError,
    StillDriving,
    UnsupportedIface,
)
from nidmpc.driver.protocol import (
    COUNTS_PER_REVOLUTION,
    EXTENSION_IFACES,
    Entry,
    Framer,
    decode_probe,
    decode_reply,
    encode_request,
    led_entry,
    motor_entry,
    probe_entry,
    read_entry,
    wheels_entry,
)

__all__ = [
    "BOOTING_HINT",
    "GRITSBOT",
    "GRITSBOT_X",
    "GTERNAL",
    "PROFILES",
    "Board",
    "PendingReply",
    "PortProvider",
    "Profile",
    "Transaction",
]

logger = logging.getLogger(__name__)

# pyserial lets termios.error (not an OSError) escape from e.g. reset_input_buffer on a hung-up tty.
_PORT_ERRORS: tuple[type[Exception], ...]
try:
    import termios

    _PORT_ERRORS = (serial.SerialException, OSError, termios.error)
except ImportError:  # pragma: no cover - not POSIX
    _PORT_ERRORS = (serial.SerialException, OSError)
_OPEN_ERRORS: tuple[type[Exception], ...] = (*_PORT_ERRORS, ValueError)
# What keeps Board.start_wheels from writing at once: a port without a descriptor (loop://,
# socket://), a failing one, or an extension not acknowledged (set_wheels raises it).
_NOT_AT_ONCE: tuple[type[Exception], ...] = (
    DriverError,
    AttributeError,
    NotImplementedError,
    *_OPEN_ERRORS,
)


def _writable(fileno: int) -> bool:
    """Whether a write to the descriptor ``fileno`` would not block now."""
    poller = select.poll()
    poller.register(fileno, select.POLLOUT)
    return any(event & select.POLLOUT for _, event in poller.poll(0))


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


#: The GRITSbot X and X3 geometry (the emulator's default profile).
GRITSBOT_X = Profile("gritsbot-x", r_w=0.016, l_w=0.105)
#: The GTernal, the current Robotarium robot: axle 0.11 m.
GTERNAL = Profile("gternal", r_w=0.016, l_w=0.11)
#: The original GRITSbot of the paper (its firmware does not speak this protocol).
GRITSBOT = Profile("gritsbot", r_w=0.005, l_w=0.03)
#: Every profile by name.
PROFILES: dict[str, Profile] = {p.name: p for p in (GRITSBOT_X, GTERNAL, GRITSBOT)}

#: What a board that does not answer at start-up may be doing.
BOOTING_HINT = (
    "the board may still be booting (a GRITSbot X or X3 is silent for about 2.6 s after power-up "
    "or a reset, a GTernal for about 5.1 s), be in fast-charge mode (a GTernal then does not "
    "answer at all until its battery has recovered), or, on a GRITSbot X over USB, see DTR low "
    "(it replies only while the host asserts DTR, which pyserial does on open)"
)

#: How often an ambiguous or damaged reply to the extension probe is asked again.
PROBE_ATTEMPTS = 4
#: Attempts of the zero ``motor`` write in :meth:`Board.stop`.
STOP_ATTEMPTS = 3
#: How long :meth:`Board.stop` lets the wheels run down before it calls them still driving (s):
#: a coasting wheel (X3, GTernal) or the slew-limited set-point of a GRITSbot X is at rest well
#: within it.
STOP_SETTLE = 1.0
#: Wheel speed (rad/s) below which :meth:`Board.stop` takes a wheel read back as at rest: about
#: four encoder counts in the 50 ms between the two reads.
STOP_REST = 0.2


def _check_timeout(name: str, value: object) -> float:
    return checks.positive(name, value, " of seconds")


def _check_count(name: str, value: object) -> int:
    return checks.count(name, value)


def _check_delay(name: str, value: object) -> float:
    return checks.non_negative(name, value, " of seconds")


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


class PendingReply:
    """A wheel command :meth:`Board.start_wheels` has written whose reply is still owed.

    :meth:`poll` reads what has arrived without blocking (many boards' replies can so be read
    by one thread that waits on their :attr:`fileno`); :meth:`wait` blocks until the reply is
    complete or its deadline has passed.
    """

    def __init__(
        self,
        board: Board,
        request: bytes,
        entries: Sequence[Entry],
        deadline: float,
        timeout: float,
        fileno: int | None = None,
    ) -> None:
        """The ``request`` for ``entries`` written to ``board``; its reply is due by
        ``deadline`` (monotonic) after the board's per-transaction ``timeout`` (s); ``fileno``
        the port's descriptor (None if it has none)."""
        self.board = board
        self.request = request
        self.entries = list(entries)
        self.deadline = deadline
        self.timeout = timeout
        self.fileno = fileno
        self.done = False
        """True once the reply is read or has failed (:attr:`error`)."""
        self.error: DriverError | None = None
        """Why the reply failed once :attr:`done` (None: acknowledged)."""
        self.received = 0
        """Bytes read so far."""

    def poll(self) -> bool:
        """Read what has arrived of the reply, without blocking; True once :attr:`done`: the
        reply is complete (acknowledged, or :attr:`error` says what was wrong with it), its
        deadline has passed (:class:`LinkTimeout`) or the link failed (:class:`LinkClosed`).
        A board that retries (``retries`` > 0) leaves a failed reply to :meth:`wait`."""
        return self.board._poll(self)

    def wait(self) -> None:
        """Read the reply (blocking at most until the deadline); raise what the board's
        transaction would: :class:`LinkTimeout`, :class:`ProtocolError`, :class:`LinkClosed`."""
        if self.done:
            if self.error is not None:
                raise self.error
            return
        self.board._collect(self)

    def __repr__(self) -> str:
        """Show the request."""
        return f"{self.request[:120]!r}"


class Board:
    """One GRITSbot X-family board on a serial port (or any pyserial URL such as ``loop://``).

    Every transaction writes one request and frames the reply by brace matching. A reply that does
    not arrive complete within ``timeout`` raises :class:`LinkTimeout`; a malformed or mismatched
    one raises :class:`ProtocolError`. Both are retried ``retries`` times first.

    When the port fails, the transaction raises :class:`LinkClosed` (after waiting at most its
    timeout for the link to come back) and a background thread reopens the port, asking
    ``port_provider`` for the path if given, up to ``reopen_attempts`` times with exponential
    backoff from ``backoff`` seconds (capped at ``max_backoff``); a later transaction after a
    failed round starts a new one. No lock is held while reopening, so :meth:`close` returns
    promptly whatever the link does. All methods are thread-safe (one lock per board). Used as a
    context manager, the board stops the robot and closes the port on exit.

    nidmpc's ``wheels``/``encoders`` extensions are used only once the board has acknowledged the
    ``nidmpc_ext`` probe on the current connection (the answer is forgotten on every reopen); a
    real board answers the probe as an unknown iface and is driven with ``motor``. Sending
    ``wheels`` to a real board would be unsafe: it answers it as unknown, yet the write feeds its
    watchdog, so the robot keeps its last ``motor`` set-point.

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
        boot_timeout: float = 6.0,
        time_scale: float = 1.0,
    ) -> None:
        """Open ``port`` at ``baudrate``.

        ``extensions`` None: use them if the board acknowledges them; False: never; True:
        require them (a board that does not acknowledge them raises :class:`UnsupportedIface`
        where they would be used). ``boot_timeout`` is how long :meth:`prepare` waits for a
        board that does not answer yet. ``time_scale`` is the board's seconds per host second:
        1 for a real board, an emulator's ``--time-scale`` for an emulated one
        (:meth:`read_wheel_speeds` divides encoder counts by the board's time).
        """
        if not isinstance(port, str) or not port:
            raise ValueError(f"port must be a non-empty string, got {port!r}")
        if isinstance(baudrate, bool) or not isinstance(baudrate, int) or baudrate <= 0:
            raise ValueError(f"baudrate must be a positive integer, got {baudrate!r}")
        self._timeout = _check_timeout("timeout", timeout)
        self.retries = _check_count("retries", retries)
        self.reopen_attempts = _check_count("reopen_attempts", reopen_attempts)
        self.backoff = _check_delay("backoff", backoff)
        self.max_backoff = _check_delay("max_backoff", max_backoff)
        self.boot_timeout = _check_timeout("boot_timeout", boot_timeout)
        self.time_scale = checks.positive("time_scale", time_scale)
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
        self._want_extensions = extensions
        # The probe's answer on the current connection: None = not asked yet.
        self._extensions: bool | None = None
        self._lock = threading.RLock()
        self._cond = threading.Condition(self._lock)
        self._framer = Framer()
        self._closed = False
        self._closing = threading.Event()
        self._reopener: threading.Thread | None = None
        self._link_error: LinkClosed | None = None
        # The request of start_wheels whose reply is not read yet: others wait for it.
        self._owed: PendingReply | None = None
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
        self._extensions = None
        if port is not None:
            try:
                port.close()
            except _PORT_ERRORS as exc:
                logger.debug("closing %s failed: %s", self._port, exc)

    def _link_lost(self, cause: LinkClosed) -> None:
        """Close the failed port and start a background reopen round (lock held)."""
        self._close_port()
        if self.reopen_attempts == 0 or self._closed:
            self._link_error = cause
            return
        if self._reopener is None:
            self._link_error = None
            self._reopener = threading.Thread(
                target=self._reopen_round, args=(cause,), name="nidmpc-reopen", daemon=True
            )
            self._reopener.start()

    def _reopen_round(self, cause: LinkClosed) -> None:
        delay = self.backoff
        last: Exception = cause
        for attempt in range(self.reopen_attempts):
            if attempt and self._closing.wait(min(delay, self.max_backoff)):
                break
            delay *= 2.0
            if self._closed:
                break
            try:
                port = self._port_provider() if self._port_provider is not None else self._port
                opened = self._open(port)
            except DriverError as exc:
                last = exc
                logger.info(
                    "reopen attempt %d of %d failed: %s", attempt + 1, self.reopen_attempts, exc
                )
                continue
            with self._cond:
                self._reopener = None
                if self._closed:
                    opened.close()
                    return
                self._serial = opened
                self._port = port
                self._framer.reset()
                self._extensions = None  # a new connection, perhaps another board: ask again
                self.reopen_count += 1
                self._cond.notify_all()
            logger.info("reopened the link on %s (%s)", port, cause)
            return
        with self._cond:
            self._reopener = None
            self._link_error = LinkClosed(
                f"link closed ({cause}) and {self.reopen_attempts} reopen attempts failed: {last}"
            )
            self._cond.notify_all()

    def _await_link(self, limit: float) -> None:
        """Return once the port is open; raise LinkClosed after ``limit`` s (lock held)."""
        if self._serial is not None:
            return
        if self._reopener is None:
            error = self._link_error or LinkClosed(f"{self._port} is not open")
            if self.reopen_attempts == 0:
                raise error
            self._link_lost(error)  # a new round
            self._link_error = error
        deadline = time.monotonic() + limit
        while self._serial is None and not self._closed:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or (self._reopener is None and self._serial is None):
                break
            self._cond.wait(remaining)
        if self._closed:
            raise LinkClosed(f"board on {self._port} is closed")
        if self._serial is None:
            failure = self._link_error
            raise LinkClosed(
                f"link {self._port} is down"
                + (f": {failure}" if failure is not None else "; reopening it in the background")
            )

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
        """Close the port; later calls raise :class:`LinkClosed`. Closing twice is harmless.

        Returns within about one transaction timeout: a background reopen in progress is told
        to stop and closes whatever it opens.
        """
        self._closed = True
        self._closing.set()
        with self._cond:
            self._close_port()
            self._cond.notify_all()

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

    def _exchange(
        self,
        request: bytes,
        entries: Sequence[Entry],
        timeout: float,
        decode: Callable[[bytes, Sequence[Entry]], Any] = decode_reply,
    ) -> Any:
        """Write ``request`` and read its reply (lock held), after any reply still owed to a
        request of :meth:`start_wheels`."""
        self._await_owed()
        port = self._serial
        if port is None:
            raise LinkClosed(f"{self._port} is not open")
        deadline = self._write_request(port, request, timeout)
        return self._read_reply(port, request, entries, deadline, timeout, decode)

    def _write_request(self, port: Any, request: bytes, timeout: float) -> float:
        """Drop stale input and write ``request`` (lock held); return the reply's deadline."""
        try:
            # Stale bytes (a late reply to an earlier request) must not be taken for this reply.
            port.reset_input_buffer()
            self._framer.reset()
            deadline = time.monotonic() + timeout
            if port.write_timeout != timeout:
                port.write_timeout = timeout
            port.write(request)
            return deadline
        except serial.SerialTimeoutException as exc:
            raise LinkTimeout(
                f"write to {self._port} did not complete within {timeout:g} s"
            ) from exc
        except _PORT_ERRORS as exc:
            raise LinkClosed(f"link {self._port} failed: {exc}") from exc

    def _read_reply(
        self,
        port: Any,
        request: bytes,
        entries: Sequence[Entry],
        deadline: float,
        timeout: float,
        decode: Callable[[bytes, Sequence[Entry]], Any],
    ) -> Any:
        """Read and decode the reply to ``request`` until ``deadline`` (lock held)."""
        received = bytearray()
        overflows = self._framer.overflows
        try:
            while True:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    # Bytes that arrived while this process was not scheduled still count.
                    late = port.in_waiting
                    got = self._feed_reply(
                        port.read(late) if late > 0 else b"", entries, decode, overflows
                    )
                    if got is not None:
                        return got[0]
                    raise self._no_reply(timeout, request, bytes(received))
                port.timeout = remaining
                waiting = port.in_waiting
                chunk = port.read(waiting if waiting > 0 else 1)
                received += chunk
                got = self._feed_reply(chunk, entries, decode, overflows)
                if got is not None:
                    return got[0]
        except _PORT_ERRORS as exc:
            raise LinkClosed(f"link {self._port} failed: {exc}") from exc

    def _feed_reply(
        self,
        chunk: bytes,
        entries: Sequence[Entry],
        decode: Callable[[bytes, Sequence[Entry]], Any],
        overflows: int,
    ) -> list[Any] | None:
        """Feed ``chunk`` of a reply to the framer (lock held): ``[value]`` once a message is
        complete (decoded), None while it is not; ProtocolError once the framer has dropped more
        than ``overflows`` over-long messages."""
        messages = self._framer.feed(chunk) if chunk else []
        if messages:
            return [decode(messages[0], entries)]
        if self._framer.overflows != overflows:
            raise ProtocolError(
                f"reply on {self._port} exceeded {self._framer.max_bytes} bytes without ending"
            )
        return None

    def _no_reply(self, timeout: float, request: bytes, received: bytes | int) -> LinkTimeout:
        """The LinkTimeout of a reply to ``request`` not complete within ``timeout`` (s) after
        ``received`` (the bytes, or how many)."""
        got = (
            f"{received} bytes"
            if isinstance(received, int)
            else f"{len(received)} bytes: {received[:120]!r}"
        )
        return LinkTimeout(
            f"no complete reply within {timeout:g} s on {self._port} to {request[:120]!r} "
            f"(received {got})"
        )

    def _await_owed(self) -> None:
        """Wait (lock held) until the reply owed to a :meth:`start_wheels` request has been read
        or its deadline, plus one timeout of grace, has passed."""
        while self._owed is not None and not self._closed:
            owed = self._owed
            remaining = owed.deadline + owed.timeout - time.monotonic()
            if remaining <= 0:
                # Never collected: the next request flushes whatever of it came.
                owed.error = LinkTimeout(
                    f"the reply on {self._port} to {owed} was not read within "
                    f"{owed.timeout:g} s after it was due"
                )
                owed.done = True
                self._owed = None
                self._cond.notify_all()
                break
            self._cond.wait(remaining)

    def start_wheels(self, left: float, right: float) -> PendingReply | None:
        """Write a wheel command at once, without waiting for its reply: :meth:`PendingReply.wait`
        (on any thread) reads the reply. Until then every other transaction on this board waits.

        Returns None, having written nothing, where the write could not be made at once without
        blocking: another transaction holds the board, a reply is still owed, the link is down
        or reopening, the extensions are not probed on this connection yet, the port has no
        descriptor, or its buffer is full (its reader stopped reading). :meth:`set_wheels` then
        does it all (and raises what stands in its way). Raises :class:`LinkClosed` if the port
        fails on the write and :class:`LinkTimeout` if the write does not complete within the
        timeout.
        """
        entries = [wheels_entry(left, right)]
        if not self._lock.acquire(blocking=False):
            return None
        try:
            port = self._serial
            if self._closed or port is None or self._owed is not None:
                return None
            if self._extensions is None and self._want_extensions is not False:
                return None  # the probe is an exchange of its own: not on the caller's thread
            try:
                resolved = self._resolve(entries, self._timeout)
                fileno: int = port.fileno()
                # A full buffer (a reader that stopped reading): the write could block.
                if not _writable(fileno):
                    return None
            except _NOT_AT_ONCE:
                return None  # and a port without a descriptor (loop://, socket://)
            request = encode_request(resolved)
            limit = self._timeout
            try:
                deadline = self._write_request(port, request, limit)
            except LinkClosed as exc:
                self._link_lost(exc)
                raise
            pending = PendingReply(self, request, resolved, deadline, limit, fileno)
            self._owed = pending
            return pending
        finally:
            self._lock.release()

    def _owed_port(self, pending: PendingReply) -> Any:
        """The port on which ``pending``'s reply is still owed (lock held); LinkClosed if the
        board was closed or the link lost since the request was written."""
        if self._closed:
            raise LinkClosed(f"board on {self._port} is closed")
        port = self._serial
        if self._owed is not pending or port is None:
            raise LinkClosed(f"link {self._port} was lost before the reply to {pending}")
        return port

    def _collect(self, pending: PendingReply) -> list[object]:
        """Read the reply owed to ``pending`` (see :meth:`PendingReply.wait`)."""
        with self._cond:
            if pending.done:
                if pending.error is not None:
                    raise pending.error
                return [None]
            try:
                port = self._owed_port(pending)
                try:
                    values: list[object] = self._read_reply(
                        port,
                        pending.request,
                        pending.entries,
                        pending.deadline,
                        pending.timeout,
                        decode_reply,
                    )
                    return values
                except LinkClosed as exc:
                    if not self._closed and self._serial is not None:
                        self._link_lost(exc)
                    raise
                except (LinkTimeout, ProtocolError):
                    if self.retries == 0:
                        raise
                    self._owed = None
                    self._cond.notify_all()
                    return self._run(pending.entries, pending.timeout, self.retries - 1)
            except DriverError as exc:
                pending.error = exc
                raise
            finally:
                pending.done = True
                if self._owed is pending:
                    self._owed = None
                    self._cond.notify_all()

    def _poll(self, pending: PendingReply) -> bool:
        """See :meth:`PendingReply.poll`."""
        with self._cond:
            if pending.done:
                return True
            try:
                port = self._owed_port(pending)
                try:
                    waiting = port.in_waiting
                    chunk = port.read(waiting) if waiting > 0 else b""
                except _PORT_ERRORS as exc:
                    lost = LinkClosed(f"link {self._port} failed: {exc}")
                    self._link_lost(lost)
                    raise lost from exc
                pending.received += len(chunk)
                got = self._feed_reply(chunk, pending.entries, decode_reply, self._framer.overflows)
                if got is None:
                    if time.monotonic() <= pending.deadline:
                        return False
                    raise self._no_reply(pending.timeout, pending.request, pending.received)
            except (LinkTimeout, ProtocolError) as exc:
                if self.retries > 0:
                    return False  # wait() retries it
                pending.error = exc
            except DriverError as exc:
                pending.error = exc
            pending.done = True
            if self._owed is pending:
                self._owed = None
                self._cond.notify_all()
            return True

    def _run(
        self, entries: Sequence[Entry], timeout: float | None, retries: int | None = None
    ) -> list[object]:
        """Resolve ``entries`` for the current connection, send them and decode the reply.

        The resolution (``wheels`` as ``motor`` unless acknowledged) is redone after every
        reopen, so an extension is never resent onto a connection that has not acknowledged it.
        """
        limit = self._timeout if timeout is None else _check_timeout("timeout", timeout)
        with self._cond:
            if self._closed:
                raise LinkClosed(f"board on {self._port} is closed")
            retries_left = self.retries if retries is None else retries
            link_retried = False
            while True:
                try:
                    # An owed reply first: its collector may lose the link and a reopen bring
                    # another board, so the resolution below must come after it.
                    self._await_owed()
                    self._await_link(limit)
                    if self._owed is not None:
                        continue  # a reply became owed while the link was awaited
                    resolved = self._resolve(entries, limit)
                    values: list[object] = self._exchange(encode_request(resolved), resolved, limit)
                    return values
                except LinkClosed as exc:
                    if self._closed:
                        raise
                    lost_now = self._serial is not None
                    if lost_now:
                        self._link_lost(exc)
                    if lost_now and not link_retried:
                        link_retried = True  # wait up to the timeout for a quick reopen
                        continue
                    if retries_left == 0:
                        raise
                    retries_left -= 1
                except (LinkTimeout, ProtocolError) as exc:
                    if retries_left == 0:
                        raise
                    retries_left -= 1
                    logger.debug("retrying after %s", exc)

    def _probe(self, limit: float) -> bool:
        """Ask the board on this connection for nidmpc's extensions (lock held, link open).

        A damaged or ambiguous answer is asked again (:data:`PROBE_ATTEMPTS` times in all),
        never taken for "no extensions"; if none is clear, ProtocolError (or LinkTimeout).
        """
        entries = [probe_entry()]
        request = encode_request(entries)
        last: DriverError | None = None
        for _attempt in range(PROBE_ATTEMPTS):
            try:
                answer = bool(self._exchange(request, entries, limit, decode_probe))
            except (LinkTimeout, ProtocolError) as exc:
                last = exc
                logger.debug("extension probe on %s: %s", self._port, exc)
                continue
            self._extensions = answer
            logger.info("board on %s supports extensions: %s", self._port, answer)
            return answer
        assert last is not None
        raise type(last)(
            f"no clear answer to the extension probe on {self._port} in {PROBE_ATTEMPTS} "
            f"attempts: {last}"
        )

    def _resolve(self, entries: Sequence[Entry], limit: float) -> list[Entry]:
        resolved = list(entries)
        uses = [i for i, e in enumerate(resolved) if e.iface in EXTENSION_IFACES]
        if not uses:
            return resolved
        if self._want_extensions is False:
            extended = False
        else:
            extended = self._extensions if self._extensions is not None else self._probe(limit)
        if extended:
            return resolved
        for index in uses:
            entry = resolved[index]
            if entry.iface == "wheels" and entry.method == "write":
                left = float(entry.body["left"])  # type: ignore[arg-type]
                right = float(entry.body["right"])  # type: ignore[arg-type]
                if self._want_extensions:
                    raise UnsupportedIface(
                        f"extensions=True but the board on {self._port} does not acknowledge "
                        "nidmpc's extensions; wheels is not sent"
                    )
                resolved[index] = motor_entry(*self.profile.wheels_to_motor(left, right))
            else:
                raise UnsupportedIface(
                    f"the board on {self._port} has not acknowledged nidmpc's extensions: "
                    f"{entry.method} {entry.iface} is not sent"
                )
        return resolved

    def transact(self, entries: Sequence[Entry], timeout: float | None = None) -> list[object]:
        """Send ``entries`` as one request; return one value per entry (None for writes).

        ``wheels`` writes become ``motor`` writes on a board that has not acknowledged the
        extensions on this connection; an ``encoders`` read (or any other extension) there
        raises :class:`UnsupportedIface` without being sent. ``timeout`` overrides the board's
        per-transaction timeout for this call.
        """
        if timeout is not None:
            _check_timeout("timeout", timeout)
        entries = list(entries)
        if not all(isinstance(e, Entry) for e in entries):
            raise ValueError(f"entries must be Entry objects, got {entries!r}")
        encode_request(entries)  # reject empty or oversized requests before probing anything
        return self._run(entries, timeout)

    def transaction(self) -> Transaction:
        """Start a :class:`Transaction` (a batch of reads and writes sent as one request)."""
        return Transaction(self)

    def supports_extensions(self) -> bool:
        """Whether the board on the current connection acknowledges nidmpc's extensions.

        The probe reads ``nidmpc_ext``, a name no firmware uses for anything else, once per
        connection; a real board answers it as an unknown iface (status ``[]``, body ``[{}]``).
        A damaged answer is asked again, not taken for "no extensions". With
        ``extensions=False`` this is False without asking.
        """
        if self._want_extensions is False:
            return False
        with self._cond:
            if self._closed:
                raise LinkClosed(f"board on {self._port} is closed")
            if self._extensions is None:
                limit = self._timeout
                for attempt in range(self.retries + 2):
                    try:
                        self._await_link(limit)
                        self._probe(limit)
                        break
                    except LinkClosed as exc:
                        if self._closed or attempt == self.retries + 1:
                            raise
                        if self._serial is not None:
                            self._link_lost(exc)
            assert self._extensions is not None
            return self._extensions

    def prepare(self, boot_timeout: float | None = None) -> bool:
        """Wait for the board to answer, probe its extensions and stop it; return the probe's
        answer.

        A board that is silent or answers badly is asked again until ``boot_timeout``
        (default: the board's, 6 s) has passed; then :class:`LinkTimeout` (or the last error)
        says that the board may be booting or in fast-charge mode.
        """
        wait = (
            self.boot_timeout
            if boot_timeout is None
            else _check_timeout("boot_timeout", boot_timeout)
        )
        deadline = time.monotonic() + wait
        last: DriverError | None = None
        while True:
            try:
                self.read_charge_status()  # every firmware knows it; no side effect
                break
            except (LinkTimeout, ProtocolError, LinkClosed) as exc:
                if self._closed:
                    raise
                last = exc
            if time.monotonic() >= deadline:
                raise type(last)(
                    f"board on {self._port} gave no valid answer within {wait:g} s ({last}); "
                    f"{BOOTING_HINT}"
                ) from last
            time.sleep(min(0.05, max(0.0, deadline - time.monotonic())))
        extended = False
        while True:
            try:
                extended = self.supports_extensions()
                self.stop()
                return extended
            except (LinkTimeout, ProtocolError, LinkClosed) as exc:
                if self._closed or isinstance(exc, UnsupportedIface):
                    raise
                if time.monotonic() >= deadline:
                    raise
                logger.debug("prepare on %s: %s", self._port, exc)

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

    def stop(self, *, timeout: float | None = None, verify: bool = True) -> None:
        """Command zero motion with a ``motor`` zero, which every firmware knows, and check that
        the board acknowledged it (asked up to :data:`STOP_ATTEMPTS` times); on a board with the
        extensions (which reports its encoders), also read the wheel speeds back until they are
        at rest (``verify``; see :meth:`_verify_stopped`).

        Raises the last :class:`DriverError` (and logs an error) if no acknowledgement came: the
        robot may still be driving until its board's watchdog stops it 0.5 s after the last
        write. Raises :class:`StillDriving` if the acknowledged board's wheels still turn
        :data:`STOP_SETTLE` s later.
        """
        try:
            values = self._run([motor_entry(0.0, 0.0)], timeout, retries=STOP_ATTEMPTS - 1)
        except DriverError as exc:
            logger.error("robot on %s NOT confirmed stopped: %s", self._port, exc)
            raise
        if values != [None]:  # pragma: no cover - decode_reply guarantees it
            raise ProtocolError(f"stop on {self._port} got {values!r}")
        if verify and self._extensions:
            self._verify_stopped(timeout)

    def _verify_stopped(self, timeout: float | None) -> None:
        """Read the wheel speeds back until both are at rest (below :data:`STOP_REST`), the
        zero ``motor`` sent again between reads, for up to :data:`STOP_SETTLE` s.

        Raises :class:`StillDriving` if the wheels read back still turn after that. A read
        that fails on the link is not taken for motion: the acknowledged zero stands, with a
        warning that the speeds could not be read back.
        """
        deadline = time.monotonic() + STOP_SETTLE
        speeds: tuple[float, float] | None = None
        failure: DriverError | None = None
        while True:
            try:
                speeds = self.read_wheel_speeds(timeout=timeout)
                failure = None
                if max(abs(speeds[0]), abs(speeds[1])) <= STOP_REST:
                    return
            except UnsupportedIface:
                return  # a board that stopped answering the extensions: nothing to read back
            except DriverError as exc:
                failure = exc
            if time.monotonic() >= deadline:
                break
            try:
                self._run([motor_entry(0.0, 0.0)], timeout)
            except DriverError as exc:
                failure = exc
        if failure is not None and speeds is None:
            logger.warning(
                "robot on %s acknowledged the stop but its wheel speeds could not be read back: %s",
                self._port,
                failure,
            )
            return
        assert speeds is not None
        message = (
            f"robot on {self._port} acknowledged the stop but its wheels still turn "
            f"{STOP_SETTLE:g} s later (left {speeds[0]:.3f} rad/s, right {speeds[1]:.3f} rad/s)"
        )
        logger.error(message)
        raise StillDriving(message)

    def read_wheel_speeds(
        self, interval: float = 0.05, *, timeout: float | None = None
    ) -> tuple[float, float]:
        """Wheel speeds (rad/s) from two ``encoders`` reads ``interval`` host seconds apart (the
        board's time between them is that times :attr:`time_scale`; extension;
        :class:`UnsupportedIface` on a board that has not acknowledged it)."""
        interval = _check_timeout("interval", interval)
        # Each read is dated at the middle of its round trip, when the board most likely read
        # its counters.
        t0 = time.monotonic()
        first = self.read_encoders(timeout=timeout)
        t1 = time.monotonic()
        time.sleep(interval)
        t2 = time.monotonic()
        second = self.read_encoders(timeout=timeout)
        t3 = time.monotonic()
        dt = 0.5 * ((t2 + t3) - (t0 + t1)) * self.time_scale
        scale = 2.0 * math.pi / COUNTS_PER_REVOLUTION / dt
        return (second[0] - first[0]) * scale, (second[1] - first[1]) * scale

    def __repr__(self) -> str:
        """Show the port and state."""
        state = "closed" if self._closed else "open"
        return f"Board({self._port!r}, baudrate={self.baudrate}, timeout={self._timeout}, {state})"
