"""The failure contract of ``nidmpc run`` and the fault matrix that checks it on a real run.

:data:`FAULTS` is the contract, one :class:`Fault` per fault class: how the matrix injects it,
and what ``nidmpc run`` promises then (the message the user sees, the exit status, what the
robots do and within what time, what the log holds). docs/reliability.md prints it
(:func:`promise_table`) and the table the matrix observed (:func:`observed_table`), so the
promises and the checks come from this one table.

:func:`run_fault` performs one row for real: it starts ``gritsbot-sim`` (two GRITSbot X boards
on ptys, faster than real time), runs ``nidmpc run --port ... --tracker ...`` against it as a
separate process (the emulator outlives it, so a killed run can be watched), injects the fault
(an emulator option, a tracker frame changed, held back or cut by a relay between the emulator's
feed and the loop, a signal, a file-size limit, an existing output folder), and observes what
the user sees (stderr and the exit status), what the robots do (the emulator's true wheel speeds,
from a second tracker connection) and what the log holds. ``bench/fault_matrix.py`` runs every
row and prints the table.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import resource
import shutil
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nidmpc.driver.emulator import Emulator
from nidmpc.driver.errors import DriverError
from nidmpc.driver.tracker import Frame, Tracker
from nidmpc.loop.log import LOG_NAME, SUMMARY_NAME, read_log

__all__ = [
    "FAULTS",
    "FAULT_AT",
    "Fault",
    "Outcome",
    "observed_table",
    "promise_table",
    "run_fault",
    "run_matrix",
]

#: Emulated time (s, the emulator's clock) at which a board or link fault (an emulator option)
#: strikes; the loop runs by then (it starts about 1 s of real time, 2 s emulated, after the
#: emulator; see :func:`run_fault` for a loop that starts too late).
FAULT_AT = 8.0
#: Emulated seconds after the loop's first ticks at which the other faults strike.
LEAD = 1.5
#: Emulated seconds the loop runs: long enough to see the robots driven again after a fault
#: that lasts 1 s, longer for faults at a fixed time.
DURATION = 5.0
DURATION_TIMED = 9.0
#: Time scale of the emulator and the loop: twice as fast as real time (at 4, a loaded host
#: leaves a robot without a command for 0.5 s, 125 ms real, now and then).
TIME_SCALE = 2.0
#: Reply timeout of the boards (s, real; ``--board-timeout``): the default 0.1 s is exceeded now
#: and then on a loaded host, which is a link error and so a degraded run.
BOARD_TIMEOUT = 0.5
#: A wheel slower than this (rad/s) is at rest; faster than :data:`MOVING`, driving.
REST = 0.05
MOVING = 0.5
#: Emulated seconds after the process ends by which every robot is at rest.
END_WITHIN = 0.6
#: The emulator's feed publishes a frame every FRAME s (emulated); a gap over STALL between two
#: frames is time the emulator itself was not running, which is not counted in a stop time.
FRAME = 0.01
STALL = 0.03
#: Real seconds a run may take beyond its duration (start-up, the boards' boot, the report):
#: more is a hang.
HANG = 10.0
#: Robots of every run; faults that strike one robot strike robot 1.
ROBOTS = 2
ONE = (1,)
EVERY = (0, 1)


@dataclass(frozen=True)
class Relay:
    """A tracker fault, made by the relay between the emulator's feed and the loop from the
    fault's time on: ``inject`` one ``line``; ``freeze`` (forward nothing) for ``seconds``;
    ``pose`` (robot ``robot`` reported at ``pose``) for ``seconds``; ``close`` the
    connection."""

    kind: str
    seconds: float = math.inf
    robot: int = 1
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    line: bytes = b""


@dataclass(frozen=True)
class Fault:
    """One row of the contract: the fault, how it is injected, and what is promised."""

    name: str
    """The fault class."""
    injected: str
    """How the matrix injects it (shown in the tables)."""
    sees: str
    """What the user sees, as shown in the doc."""
    messages: tuple[str, ...]
    """Regular expressions that stderr must each match (empty: no ``nidmpc run:`` line at
    all)."""
    exit_code: int
    """The promised exit status (-9: killed, no status of its own)."""
    robots: str
    """What the robots do, as shown in the doc."""
    log: str
    """What the log holds, as shown in the doc."""
    affected: tuple[int, ...] = ()
    """The robots the fault stops (empty: none)."""
    within: float | None = None
    """Emulated seconds after the fault by which the affected robots are at rest."""
    resumes: bool = False
    """The affected robots are driven again once the fault has cleared."""
    others_run: bool = False
    """The robots not affected keep driving after the fault."""
    moves: bool = True
    """The robots drive at all (False: the run is refused before any command)."""
    log_kind: str = "complete"
    """``complete`` (every tick, summary.json), ``until`` (every complete tick up to the fault,
    readable) or ``untouched`` (the folder's files as they were)."""
    marks: tuple[str, ...] = ()
    """Link states that the log holds for the affected robots (``A|B``: either)."""
    emulator_args: tuple[str, ...] = ()
    """Emulator options; ``{at}`` stands for the fault's emulated time."""
    relay: Relay | None = None
    run_args: tuple[str, ...] = ()
    kill: bool = False
    file_size: int | None = None
    """Bytes the run may write per file (RLIMIT_FSIZE): the disk is full beyond."""
    boot: bool = False
    """The boards boot (2.56 s of silence) after the run has started."""
    existing: bool = False
    """The ``--output`` folder holds an earlier run."""

    @property
    def timed(self) -> bool:
        """The fault is an emulator option with a fixed emulated time."""
        return any("{at}" in a for a in self.emulator_args)

    @property
    def key(self) -> str:
        """The row's name as a file name."""
        return re.sub(r"[^a-z0-9]+", "-", self.name.lower()).strip("-")


_STOPPED_BY_COMMAND = 0.5
_STOPPED_BY_WATCHDOG = 0.75  # up to 0.1 s for a pose to turn stale, 0.5 s watchdog, braking

FAULTS: tuple[Fault, ...] = (
    Fault(
        "none (clean run)",
        "-",
        "the summary",
        (),
        0,
        "driven to the end, then stopped by the final stop command",
        "every tick, summary.json",
    ),
    Fault(
        "bad frame",
        "one line of the tracker feed is not JSON",
        "`nidmpc run: TrackerError: tracker frame is not JSON ...`",
        (r"nidmpc run: TrackerError: .*tracker frame is not JSON",),
        1,
        f"all stopped by a stop command within {_STOPPED_BY_COMMAND:g} s",
        "every tick up to the fault, summary.json",
        EVERY,
        _STOPPED_BY_COMMAND,
        relay=Relay("inject", line=b'{"t": 1.0, "seq":\n'),
    ),
    Fault(
        "stale pose",
        "the tracker feed holds every frame back for 1 s",
        "`t=... robot 0: pose stale (... s old > 0.1 s); not acting on it; ...` (warnings are "
        "rate-limited: one per robot per 5 s), then `nidmpc run: degraded: robot 0: no command "
        "for ... s in a row, ... ticks with a stale pose`",
        (
            r"degraded: robot 0: .*no command for [\d.]+ s in a row, \d+ ticks with a stale pose",
            r"degraded: robot 1: .*no command for [\d.]+ s in a row, \d+ ticks with a stale pose",
        ),
        3,
        f"not commanded: their boards' watchdogs stop them within {_STOPPED_BY_WATCHDOG:g} s; "
        "driven again once the poses are fresh",
        "every tick (`link` = `stale`), summary.json",
        EVERY,
        _STOPPED_BY_WATCHDOG,
        resumes=True,
        marks=("stale",),
        relay=Relay("freeze", seconds=1.0),
    ),
    Fault(
        "absurd pose",
        "robot 1 reported at x = 1e300 m for 1 s",
        "`t=... robot 1: pose missing or implausible; not acting on it; the others keep "
        "running`, then `nidmpc run: degraded: robot 1: no command for ... s in a row, ... "
        "ticks with a stale pose`",
        (r"degraded: robot 1: .*no command for [\d.]+ s in a row, \d+ ticks with a stale pose",),
        3,
        f"robot 1 not commanded: its watchdog stops it within {_STOPPED_BY_WATCHDOG:g} s, "
        "then driven again; robot 0 drives on",
        "every tick (robot 1: `link` = `stale`), summary.json",
        ONE,
        _STOPPED_BY_WATCHDOG,
        resumes=True,
        others_run=True,
        marks=("stale",),
        relay=Relay("pose", seconds=1.0, pose=(1e300, 0.0, 0.0)),
    ),
    Fault(
        "link lost",
        "robot 1's serial link closes for good",
        "`t=... robot 1: link ...; the others keep running`, then `nidmpc run: degraded: robot "
        "1: ... ticks with a link error (last: LinkClosed: ...), stop not confirmed (...)`",
        (r"degraded: robot 1: .*ticks with a link error \(last: LinkClosed.*stop not confirmed",),
        3,
        f"robot 1 stopped by its board's watchdog within {_STOPPED_BY_WATCHDOG:g} s; robot 0 "
        "drives on; the run ends on time",
        "every tick (robot 1: `LinkClosed`), summary.json",
        ONE,
        _STOPPED_BY_WATCHDOG,
        others_run=True,
        marks=("LinkClosed",),
        emulator_args=("--close-link-after", "1:{at}", "--reopen-after", "1:-1"),
    ),
    Fault(
        "link back",
        "robot 1's serial link closes; the port is back 0.5 s (real) later",
        "`t=... robot 1: link busy ...` (the command waits up to the reply timeout for the port "
        "to come back), then `nidmpc run: degraded: robot 1: ... no command for ... s in a row`",
        (r"degraded: robot 1: .*no command for [\d.]+ s in a row",),
        3,
        f"robot 1 stopped by its watchdog within {_STOPPED_BY_WATCHDOG:g} s, driven again "
        "once the port is reopened; robot 0 drives on",
        "every tick (robot 1: `busy` or `LinkClosed`, then `ok`), summary.json",
        ONE,
        _STOPPED_BY_WATCHDOG,
        resumes=True,
        others_run=True,
        marks=("busy|LinkClosed",),
        emulator_args=("--close-link-after", "1:{at}", "--reopen-after", "1:0.5"),
    ),
    Fault(
        "board silent",
        "robot 1's board stops answering (a dead RX line)",
        "`t=... robot 1: link ...`, `robot 1: stop not confirmed (...); its board's watchdog "
        "stops it ...`, then `nidmpc run: degraded: robot 1: ... ticks with a link error "
        "(last: LinkTimeout: ...), stop not confirmed (...)`",
        (
            r"degraded: robot 1: .*ticks with a link error \(last: LinkTimeout.*stop not "
            r"confirmed",
        ),
        3,
        f"robot 1 stopped by its board's watchdog within {_STOPPED_BY_WATCHDOG:g} s; robot 0 "
        "drives on",
        "every tick (robot 1: `LinkTimeout`, `busy`), summary.json",
        ONE,
        _STOPPED_BY_WATCHDOG,
        others_run=True,
        marks=("LinkTimeout",),
        emulator_args=("--stop-answering-after", "1:{at}"),
    ),
    Fault(
        "board booting",
        "the boards are silent for 2.56 s (emulated) after power-up, as the run starts",
        "the summary (nothing about the boot)",
        (),
        0,
        "not driven until every board answers (waited for up to 6 s, real), then driven to the end",
        "every tick, summary.json",
        boot=True,
    ),
    Fault(
        "tracker lost",
        "the tracker connection closes",
        "`nidmpc run: TrackerError: tracker at ... closed`",
        (r"nidmpc run: TrackerError: tracker at \S+ closed",),
        1,
        f"all stopped by a stop command within {_STOPPED_BY_COMMAND:g} s",
        "every tick up to the fault, summary.json",
        EVERY,
        _STOPPED_BY_COMMAND,
        relay=Relay("close"),
    ),
    Fault(
        "solver failure",
        "robot 1 reported at (999, 999) m for 1 s with `--l-bounds 0.01,0.05`: its RK4 sweep "
        "overflows",
        "`t=... robot 1: no input from the controller (its solver failed); stopped; ...`, then "
        "`nidmpc run: degraded: robot 1: ... ticks without controller input (stopped), last "
        "failure: integration_failed: ...`",
        (
            r"degraded: robot 1: .*ticks without controller input \(stopped\), last failure: "
            r"integration_failed",
        ),
        3,
        f"robot 1 sent a stop every tick (at rest within {_STOPPED_BY_COMMAND:g} s), driven "
        "again once its solver works; robot 0 drives on",
        "every tick (robot 1: `link` = `no_input`, `v`, `w` NaN, wheels 0), summary.json with "
        "`controller_errors`",
        ONE,
        _STOPPED_BY_COMMAND,
        resumes=True,
        others_run=True,
        marks=("no_input",),
        relay=Relay("pose", seconds=1.0, pose=(999.0, 999.0, 0.0)),
        run_args=("--l-bounds", "0.01,0.05"),
    ),
    Fault(
        "host killed",
        "SIGKILL to `nidmpc run`",
        "nothing: the process is gone (a shell says `Killed`)",
        (),
        -9,
        f"stopped by their boards' watchdogs within {_STOPPED_BY_WATCHDOG:g} s",
        "every complete tick up to the kill (`read_log` drops a half-written one); no summary.json",
        EVERY,
        _STOPPED_BY_WATCHDOG,
        log_kind="until",
        kill=True,
    ),
    Fault(
        "disk full",
        "writing ticks.csv fails (a 64 KiB file-size limit, RLIMIT_FSIZE: `EFBIG`)",
        "`nidmpc run: OSError: [Errno 27] File too large`",
        (r"nidmpc run: OSError: \[Errno 27\] File too large",),
        1,
        f"all stopped by a stop command within {_STOPPED_BY_COMMAND:g} s",
        "every complete tick that fitted (`read_log` drops a half-written one)",
        EVERY,
        _STOPPED_BY_COMMAND,
        log_kind="until",
        file_size=64 * 1024,
    ),
    Fault(
        "log folder exists",
        "`--output` names the folder of an earlier run",
        "`nidmpc run: --output ...: the folder exists and is not empty; pass --overwrite ...`",
        (r"nidmpc run: --output .*the folder exists and is not empty; pass --overwrite",),
        2,
        "never driven: the run is refused before any port is opened",
        "the earlier run's files untouched",
        moves=False,
        log_kind="untouched",
        existing=True,
    ),
)
"""The contract, one row per fault class (see :class:`Fault`)."""


@dataclass
class Outcome:
    """What a row's run showed, and how it measured against the promise."""

    fault: Fault
    exit_code: int | None
    stderr: str
    seen: str
    stop_after: float | None = None
    """Emulated seconds from the fault until the affected robots were all at rest, less
    :attr:`stalled`."""
    stalled: float = 0.0
    """Emulated seconds of that time in which the emulator itself was not running."""
    stayed: bool = True
    resumed: bool = False
    others_drove: bool = False
    moved: bool = False
    rest_at_end: bool = False
    log_rows: int = 0
    log_dropped: int = 0
    log_complete: bool = False
    summary: bool = False
    untouched: bool = False
    marks: dict[str, int] = field(default_factory=dict)
    wall: float = 0.0
    lasted: float = 0.0
    """Real seconds from the start of ``nidmpc run`` to its exit."""
    struck: float | None = None
    """Emulated time of the fault (None: the run ended first)."""
    running: float | None = None
    """Emulated time of the loop's first ticks (None: it never ran)."""
    broken: list[str] = field(default_factory=list)

    @property
    def kept(self) -> bool:
        """The run did what the row promises."""
        return not self.broken


# -- the relay between the emulator's tracker feed and the loop ---------------------------


_TIME = re.compile(rb'"t"\s*:\s*([-+0-9.eE]+)')


def _time_of(line: bytes) -> float:
    """The emulated time ``t`` of the first frame in ``line`` (-inf if it has none)."""
    match = _TIME.search(line)
    return float(match.group(1)) if match else -math.inf


class _Relay:
    """Serves one client on 127.0.0.1 with the lines of ``upstream``, applying ``fault`` from
    emulated time :attr:`at` on (set once the loop runs)."""

    def __init__(self, upstream: tuple[str, int], fault: Relay | None) -> None:
        self.fault = fault
        self.upstream = upstream
        self.at = math.inf
        self._injected = False  # the fault has begun
        self._server = socket.create_server(("127.0.0.1", 0))
        self._server.settimeout(0.2)
        self.address: tuple[str, int] = self._server.getsockname()[:2]
        self._closing = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="fault-relay", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        with contextlib.suppress(OSError):
            client = self._accept()
            if client is None:
                return
            with client, socket.create_connection(self.upstream, timeout=5.0) as up:
                up.settimeout(0.2)
                self._pump(up, client)

    def _accept(self) -> socket.socket | None:
        while not self._closing.is_set():
            try:
                client, _ = self._server.accept()
                return client
            except TimeoutError:
                continue
        return None

    def _pump(self, up: socket.socket, client: socket.socket) -> None:
        buffer = b""
        while not self._closing.is_set():
            try:
                chunk = up.recv(65536)
            except TimeoutError:
                continue
            if not chunk:
                return
            buffer += chunk
            end = buffer.rfind(b"\n") + 1
            if not end:
                continue
            lines, buffer = buffer[:end], buffer[end:]
            first, last = _time_of(lines), _time_of(lines[lines.rfind(b"\n", 0, -1) + 1 :])
            fault, at = self.fault, self.at
            if fault is None or last < at or (first >= at + fault.seconds and self._injected):
                client.sendall(lines)  # the fault is not due: pass the feed on as it is
            elif not self._apply(fault, lines, client):
                return

    def _apply(self, fault: Relay, lines: bytes, client: socket.socket) -> bool:
        """Pass ``lines`` on with the fault applied; False once the connection is cut."""
        out: list[bytes] = []
        for line in lines.split(b"\n")[:-1]:
            t = _time_of(line)
            if t < self.at:
                out.append(line + b"\n")
                continue
            if fault.kind == "close":
                client.sendall(b"".join(out))
                return False
            if not self._injected:
                out.append(fault.line)
                self._injected = True
            within = t < self.at + fault.seconds
            if fault.kind == "freeze" and within:
                continue
            if fault.kind == "pose" and within:
                frame = json.loads(line)
                frame["poses"][fault.robot] = list(fault.pose)
                line = json.dumps(frame).encode()
            out.append(line + b"\n")
        client.sendall(b"".join(out))
        return True

    def close(self) -> None:
        self._closing.set()
        self._thread.join(timeout=2.0)
        self._server.close()


class _Ports:
    """Symbolic links to the emulator's ptys, as udev's ``/dev/serial/by-id`` links to boards:
    a link is removed as its pty closes (1 s before the emulated times ``closes``, robot -> s,
    read on ``clock``) and made again when the emulator announces the reopened one. A link left
    to a closed pty could lead to another program's pty once the system reuses its number."""

    def __init__(
        self, emulator: Emulator, folder: Path, clock: Tracker, closes: dict[int, float]
    ) -> None:
        self.emulator = emulator
        self.clock = clock
        self.closes = dict(closes)
        folder.mkdir(parents=True, exist_ok=True)
        self.links = [folder / f"robot{i}" for i in range(emulator.robots)]
        # (device, reopen count) each link points to: a reopened pty may reuse the number.
        self._targets: list[tuple[str, int]] = [("", -1)] * emulator.robots
        self._point()
        self._before = {robot: emulator.reopen_count(robot) for robot in self.closes}
        self._closing = threading.Event()
        self._thread = threading.Thread(target=self._follow, name="fault-ports", daemon=True)
        self._thread.start()

    def _update(self) -> None:
        newest = self.clock.newest()
        now = newest[0].t if newest is not None else -math.inf
        for robot, at in list(self.closes.items()):
            reopened = self.emulator.reopen_count(robot) != self._before[robot]
            # Removed a little before the pty closes: the board keeps its open port, and no
            # attempt to reopen it can reach the closed pty's number once another program has it.
            if reopened or now >= at - 1.0:
                if not reopened:
                    with contextlib.suppress(FileNotFoundError):
                        self.links[robot].unlink()
                del self.closes[robot]
        self._point()

    def _point(self) -> None:
        for i, device in enumerate(list(self.emulator.devices)):
            target = (device, self.emulator.reopen_count(i))
            if target != self._targets[i]:
                new = self.links[i].with_suffix(".new")
                with contextlib.suppress(FileNotFoundError):
                    new.unlink()
                new.symlink_to(device)
                os.replace(new, self.links[i])
                self._targets[i] = target

    def _follow(self) -> None:
        while not self._closing.wait(0.002):
            with contextlib.suppress(DriverError):
                self._update()

    def close(self) -> None:
        self._closing.set()
        self._thread.join(timeout=2.0)


def _closes(arguments: Sequence[str]) -> dict[int, float]:
    """Robot -> emulated time of each ``--close-link-after ROBOT:SECONDS`` in ``arguments``."""
    found: dict[int, float] = {}
    for flag, value in zip(arguments, arguments[1:]):
        if flag == "--close-link-after":
            robot, _, at = value.partition(":")
            found[int(robot)] = float(at)
    return found


# -- one row ------------------------------------------------------------------------------


def _start_poses() -> list[str]:
    from nidmpc import EllipseReference

    flags: list[str] = []
    for i in range(ROBOTS):
        r, rdot = EllipseReference(phase=2 * math.pi * i / ROBOTS)(0.0)
        pose = (float(r[0]), float(r[1]), math.atan2(float(rdot[1]), float(rdot[0])))
        flags += ["--pose", ",".join(repr(v) for v in pose)]
    return flags


def _environment() -> dict[str, str]:
    root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    return env


#: ``python -c`` start of a run whose writes beyond the file-size limit fail with EFBIG (as a
#: full disk fails them with ENOSPC) instead of killing the process with SIGXFSZ.
_DISK_FULL = (
    "import runpy, signal, sys; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); "
    "sys.argv[0] = 'nidmpc'; runpy.run_module('nidmpc', run_name='__main__')"
)


def _command(fault: Fault, ports: Sequence[Path], tracker: tuple[str, int], out: Path) -> list[str]:
    start = ["-c", _DISK_FULL] if fault.file_size is not None else ["-m", "nidmpc"]
    command = [sys.executable, *start, "run"]
    for port in ports:
        command += ["--port", str(port)]
    command += ["--tracker", f"{tracker[0]}:{tracker[1]}", "--time-scale", repr(TIME_SCALE)]
    command += ["--board-timeout", repr(BOARD_TIMEOUT)]
    duration = DURATION_TIMED if fault.timed else DURATION
    command += ["--duration", repr(duration), "--output", str(out), "--no-figures", "--quiet"]
    return [*command, *fault.run_args]


def _at_rest(frames: list[Frame], robots: Sequence[int], after: float) -> float | None:
    """The first emulated time from ``after`` on at which every wheel of ``robots`` is at
    rest."""
    for frame in frames:
        if frame.t >= after and frame.wheels is not None:
            if all(abs(w) < REST for r in robots for w in frame.wheels[r]):
                return frame.t
    return None


def _peak(frames: list[Frame], robots: Sequence[int], start: float, end: float) -> float:
    speeds = [
        abs(w)
        for frame in frames
        if start <= frame.t <= end and frame.wheels is not None
        for r in robots
        for w in frame.wheels[r]
    ]
    return max(speeds, default=0.0)


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def _earlier_run(out: Path) -> dict[str, bytes]:
    out.mkdir(parents=True)
    (out / LOG_NAME).write_text("tick,t\n0,0.0\n", encoding="utf-8")
    (out / "notes.txt").write_text("an earlier run\n", encoding="utf-8")
    return _snapshot(out)


def _watch(
    fault: Fault,
    process: subprocess.Popen[bytes],
    monitor: Tracker,
    log: Path,
    relay: _Relay,
    at: float | None,
) -> tuple[float | None, float | None]:
    """Wait for the fault: at emulated time ``at`` (an emulator option), else :data:`LEAD` s
    after the loop's first ticks (the relay's, or a kill), or when ticks.csv reaches the file
    size limit. The emulated times of the fault (None if the run ended first) and of the
    loop's first ticks (None: never)."""
    running: float | None = None
    while process.poll() is None:
        try:
            frame, _ = monitor.wait_for_frame(1.0)
        except DriverError:
            time.sleep(0.01)
            continue
        size = log.stat().st_size if log.exists() else 0
        if running is None and size > 2048:  # the header and the first ticks
            running = frame.t
            if at is None and fault.file_size is None:
                at = relay.at = running + LEAD
        if fault.file_size is not None:
            if size >= fault.file_size:
                return frame.t, running
            continue
        if at is not None and frame.t >= at:
            if fault.kill:
                process.kill()
            return frame.t, running
    return None, running


def _run(fault: Fault, folder: Path, executable: str | None, at: float) -> Outcome:
    out = folder / "run"
    if out.exists():
        shutil.rmtree(out)
    before = _earlier_run(out) if fault.existing else {}
    emulator_args = [a.format(at=repr(at)) for a in fault.emulator_args]
    flags = ["--profile", "gritsbot-x", *_start_poses(), *emulator_args]
    began = time.monotonic()
    emulator = Emulator(
        ROBOTS,
        TIME_SCALE,
        flags,
        executable=executable,
        boot_time=None if fault.boot else 0.0,
        wait_boot=not fault.boot,
    )
    with emulator, emulator.tracker(history=100_000) as monitor:
        ports = _Ports(emulator, folder / "ports", monitor, _closes(emulator_args))
        relay = _Relay(emulator.tracker_address, fault.relay)
        feed = relay.address if fault.relay is not None else emulator.tracker_address
        stderr_path, stdout_path = folder / "stderr.txt", folder / "stdout.txt"
        try:
            with stderr_path.open("wb") as stderr, stdout_path.open("wb") as stdout:
                started = time.monotonic()
                process = subprocess.Popen(
                    _command(fault, ports.links, feed, out),
                    env=_environment(),
                    stdin=subprocess.DEVNULL,
                    stdout=stdout,
                    stderr=stderr,
                )
            try:
                if fault.file_size is not None:
                    limit = (fault.file_size, fault.file_size)
                    resource.prlimit(process.pid, resource.RLIMIT_FSIZE, limit)
                struck, running = _watch(
                    fault, process, monitor, out / LOG_NAME, relay, at if fault.timed else None
                )
                try:
                    code = process.wait(timeout=60.0)
                except subprocess.TimeoutExpired:  # a hang: judged by the time it took
                    process.kill()
                    code = process.wait()
                lasted = time.monotonic() - started
            finally:
                if process.poll() is None:
                    process.kill()
                    process.wait()
            ended = monitor.wait_for_frame(5.0)[0].t
            monitor.wait_for_frame(10.0, min_t=ended + END_WITHIN + 1.0)
            frames = [f for f, _ in monitor.frames()]
        finally:
            relay.close()
            ports.close()
    text = stderr_path.read_text(encoding="utf-8", errors="replace")
    printed = stdout_path.read_text(encoding="utf-8", errors="replace")
    seen = _seen(fault, text, printed).replace(str(folder), "DIR")
    outcome = Outcome(fault, code, text, seen, wall=time.monotonic() - began)
    outcome.lasted = lasted
    outcome.struck, outcome.running = struck, running
    _robots(outcome, frames, struck, ended)
    _log(outcome, out, before)
    _judge(outcome)
    return outcome


def run_fault(fault: Fault, folder: Path | str, *, executable: str | None = None) -> Outcome:
    """Perform ``fault``'s row in ``folder`` (created) and measure it against its promise.

    A board or link fault strikes at :data:`FAULT_AT` of the emulator's clock; should the loop
    start too late for it (a loaded machine) or so early that it would end before the fault has
    shown its effect, the row runs again (at most twice) with the fault 3 s after the time the
    loop started at."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    at = FAULT_AT
    outcome = _run(fault, folder, executable, at)
    attempts = [(at, outcome.running)]
    for _attempt in range(2):
        started = outcome.running
        if not fault.timed or (started is not None and at - 6.0 <= started <= at - 1.0):
            break
        at = at + 4.0 if started is None else started + 3.0
        outcome = _run(fault, folder, executable, at)
        attempts.append((at, outcome.running))
    if len(attempts) > 1 and not outcome.kept:
        tried = ", ".join(
            f"fault {a:g} s, loop {'-' if r is None else f'{r:.1f}'} s" for a, r in attempts
        )
        outcome.broken.append(f"attempts: {tried}")
    return outcome


def _seen(fault: Fault, text: str, printed: str) -> str:
    """What the user saw, in a line: the first line that a promised message matches, else the
    first ``nidmpc run:`` line, else the summary or nothing."""
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    for message in fault.messages:
        for line in lines:
            if re.search(message, line):
                return line
    for line in lines:
        if line.startswith("nidmpc run:"):
            return line
    return "the summary" if " ticks, " in printed else "nothing"


def _settled(frames: list[Frame]) -> float | None:
    """The emulated time from which every wheel stays at rest to the last frame (None: still
    moving at the last frame)."""
    settled: float | None = None
    for frame in reversed(frames):
        if frame.wheels is not None and any(abs(w) >= REST for pair in frame.wheels for w in pair):
            return settled
        settled = frame.t
    return settled


def _stalled(frames: list[Frame], start: float, end: float) -> float:
    """Emulated seconds in ``[start, end]`` during which the emulator itself did not run (a
    loaded host descheduled it): its feed's frames, 0.01 s apart, came with a gap."""
    times = np.array([f.t for f in frames if start <= f.t <= end])
    gaps = np.diff(times) if times.size > 1 else np.zeros(0)
    return float(np.sum(gaps[gaps > STALL] - FRAME))


def _robots(outcome: Outcome, frames: list[Frame], struck: float | None, ended: float) -> None:
    fault = outcome.fault
    everyone = range(ROBOTS)
    outcome.moved = _peak(frames, everyone, -math.inf, math.inf) > MOVING
    settled = _settled(frames)
    outcome.rest_at_end = settled is not None and (
        settled - ended - _stalled(frames, ended, settled) <= END_WITHIN
    )
    if struck is None or not fault.affected:
        return
    rest = _at_rest(frames, fault.affected, struck)
    if rest is not None:
        outcome.stalled = _stalled(frames, struck, rest)
        outcome.stop_after = rest - struck - outcome.stalled
    clear = struck + (fault.relay.seconds if fault.relay is not None else 0.0)
    if rest is not None:
        resumed = _peak(frames, fault.affected, max(rest, clear), ended)
        outcome.resumed = bool(math.isfinite(clear)) and resumed > MOVING
        outcome.stayed = resumed < REST
    others = [r for r in everyone if r not in fault.affected]
    outcome.others_drove = bool(others) and _peak(frames, others, struck + 1.0, ended) > MOVING


def _log(outcome: Outcome, out: Path, before: dict[str, bytes]) -> None:
    fault = outcome.fault
    if fault.existing:
        outcome.untouched = _snapshot(out) == before
        return
    path = out / LOG_NAME
    if not path.exists():
        return
    try:
        log = read_log(out)
    except (OSError, ValueError) as error:
        outcome.broken.append(f"log unreadable: {error}")
        return
    outcome.log_rows, outcome.log_dropped = log.rows, log.dropped
    outcome.log_complete = path.read_bytes().endswith(b"\n") and log.dropped == 0
    outcome.summary = (out / SUMMARY_NAME).exists()
    robots = np.asarray(log.columns["robot"])
    states = Counter(s for s, r in zip(log.link, robots.tolist()) if int(r) in fault.affected)
    outcome.marks = dict(states)


def _judge(outcome: Outcome) -> None:
    fault, broken = outcome.fault, outcome.broken
    budget = (DURATION_TIMED if fault.timed else DURATION) / TIME_SCALE + HANG
    if outcome.lasted > budget:
        broken.append(f"the run took {outcome.lasted:.1f} s (real), more than {budget:g} s")
    if outcome.exit_code != fault.exit_code:
        broken.append(f"exit {outcome.exit_code}, promised {fault.exit_code}")
    if outcome.struck is None and fault.affected:
        broken.append("the run ended before the fault")
    elif outcome.running is None or (
        outcome.struck is not None and outcome.running > outcome.struck
    ):
        if fault.moves:
            broken.append("the loop was not running when the fault struck")
    if not fault.messages and "nidmpc run:" in outcome.stderr:
        broken.append(f"stderr says {outcome.seen!r}")
    for message in fault.messages:
        if not re.search(message, outcome.stderr):
            broken.append(f"stderr lacks /{message}/")
    if outcome.moved != fault.moves:
        broken.append("robots moved" if outcome.moved else "robots never moved")
    if fault.moves and not outcome.rest_at_end:
        broken.append(f"a robot still moving {END_WITHIN:g} s after the run ended")
    if fault.within is not None:
        if outcome.stop_after is None or outcome.stop_after > fault.within:
            took = "never" if outcome.stop_after is None else f"{outcome.stop_after:.2f} s"
            broken.append(f"affected robots not at rest within {fault.within:g} s ({took})")
        if fault.resumes and not outcome.resumed:
            broken.append("affected robots not driven again")
        if not fault.resumes and not outcome.stayed:
            broken.append("affected robots moved again")
    if fault.others_run and not outcome.others_drove:
        broken.append("the other robots did not drive on")
    if fault.log_kind == "untouched":
        if not outcome.untouched:
            broken.append("the earlier run's files changed")
    elif outcome.log_rows == 0:
        broken.append("no log")
    elif fault.log_kind == "complete" and not (outcome.log_complete and outcome.summary):
        broken.append("log incomplete or no summary.json")
    elif fault.log_kind == "until" and outcome.log_rows % ROBOTS:
        broken.append("log holds half a tick")
    for mark in fault.marks:
        if not any(outcome.marks.get(m) for m in mark.split("|")):
            broken.append(f"log has no {mark!r} state for robots {list(fault.affected)}")


def run_matrix(
    folder: Path | str,
    faults: Sequence[Fault] = FAULTS,
    *,
    executable: str | None = None,
    parallel: int = 1,
) -> list[Outcome]:
    """Perform every row of ``faults`` (``parallel`` at a time, each in a process of its own so
    that the rows' relays and monitors do not share an interpreter), each in its own
    subfolder."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    folder = Path(folder)
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=max(1, parallel), mp_context=context) as pool:
        futures = [
            pool.submit(run_fault, fault, folder / fault.key, executable=executable)
            for fault in faults
        ]
        return [future.result() for future in futures]


# -- the tables ---------------------------------------------------------------------------


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _exit_text(code: int | None) -> str:
    return "killed (-9)" if code == -9 else str(code)


def promise_table(faults: Sequence[Fault] = FAULTS) -> str:
    """The contract as a Markdown table (docs/reliability.md)."""
    lines = [
        "| fault | injected by the matrix | the user sees | exit | the robots | the log |",
        "| --- | --- | --- | ---: | --- | --- |",
    ]
    for f in faults:
        cells = (f.name, f.injected, f.sees, _exit_text(f.exit_code), f.robots, f.log)
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


def _robots_text(o: Outcome) -> str:
    fault = o.fault
    if not fault.moves:
        return "never moved" if not o.moved else "moved"
    parts: list[str] = []
    if fault.affected:
        who = "all" if len(fault.affected) == ROBOTS else f"robot {fault.affected[0]}"
        if o.stop_after is None:
            parts.append(f"{who} not at rest after the fault")
        else:
            stall = f" (+{o.stalled:.2f} s the emulator stalled)" if o.stalled >= 0.005 else ""
            parts.append(f"{who} at rest {o.stop_after:.2f} s after the fault{stall}")
        if o.resumed:
            parts.append("driven again")
        if fault.others_run:
            parts.append("robot 0 drove on" if o.others_drove else "robot 0 stopped")
    parts.append("all at rest after the end" if o.rest_at_end else "MOVING after the end")
    return "; ".join(parts)


def _log_text(o: Outcome) -> str:
    if o.fault.log_kind == "untouched":
        return "untouched" if o.untouched else "CHANGED"
    if not o.log_rows:
        return "none"
    text = f"{o.log_rows} rows"
    text += ", complete" if o.log_complete else f", {o.log_dropped} half-tick rows dropped"
    text += ", summary.json" if o.summary else ", no summary.json"
    shown = {k: v for k, v in sorted(o.marks.items()) if k != "ok"}
    if shown and o.fault.marks:
        text += "; " + ", ".join(f"{k} {v}" for k, v in shown.items())
    return text


def observed_table(outcomes: Sequence[Outcome]) -> str:
    """What the matrix saw, as a Markdown table (pasted into docs/reliability.md)."""
    lines = [
        "| fault | the user saw | exit | the robots (emulator's true wheels) | the log | promise |",
        "| --- | --- | ---: | --- | --- | --- |",
    ]
    for o in outcomes:
        seen = o.seen if len(o.seen) <= 110 else o.seen[:107] + "..."
        verdict = "kept" if o.kept else "BROKEN: " + "; ".join(o.broken)
        cells = (
            o.fault.name,
            f"`{seen}`" if seen not in ("the summary", "nothing") else seen,
            _exit_text(o.exit_code),
            _robots_text(o),
            _log_text(o),
            verdict,
        )
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"
