"""Launcher for the ``gritsbot-sim`` emulator: start it, read its ready line and events, stop it."""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import weakref
from collections.abc import Callable, Sequence
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from nidmpc.driver import checks
from nidmpc.driver.board import GRITSBOT_X, PROFILES, Board
from nidmpc.driver.errors import EmulatorError, LinkClosed
from nidmpc.driver.tracker import Tracker

__all__ = ["BOARDS", "ENV_VAR", "EXECUTABLE", "Emulator", "find_emulator"]

logger = logging.getLogger(__name__)

#: Environment variable naming the emulator executable; it takes precedence over the search.
ENV_VAR = "NIDMPC_GRITSBOT_SIM"
#: The board variants the emulator reproduces (``--board``).
BOARDS = ("gritsbot-x", "gritsbot-x3", "gternal")
#: The executable's name, next to the Python interpreter (``pip install .``) or on PATH.
EXECUTABLE = "gritsbot-sim"


def _is_executable(path: Path) -> bool:
    return path.is_file() and os.access(path, os.X_OK)


def find_emulator() -> str | None:
    """Path of ``gritsbot-sim``: ``$NIDMPC_GRITSBOT_SIM``, else beside sys.executable, else PATH.

    Returns None if it is nowhere; raises EmulatorError if the environment variable is set but
    does not name an executable file (a misconfiguration must not look like a missing binary).
    """
    configured = os.environ.get(ENV_VAR)
    if configured:
        if not _is_executable(Path(configured)):
            raise EmulatorError(f"{ENV_VAR}={configured!r} is not an executable file")
        return configured
    beside = Path(sys.executable).parent / EXECUTABLE
    if _is_executable(beside):
        return str(beside)
    return shutil.which(EXECUTABLE)


def _reap(process: subprocess.Popen[bytes]) -> None:
    """Kill and reap ``process`` if it still runs (finaliser of an Emulator left unstopped)."""
    if process.poll() is None:
        process.kill()
        process.wait()


class Emulator:
    """One ``gritsbot-sim`` process serving ``robots`` boards on ptys, ``time_scale`` times fast.

    Used as a context manager (or with :meth:`start` and :meth:`stop`): starting waits at most
    ``ready_timeout`` seconds for the ready line; stopping sends SIGTERM, then SIGKILL after
    ``stop_timeout`` seconds, and reaps the process. ``extra_args`` are passed on unchanged (see
    docs/protocol.md, section 10). After the ready line, :attr:`devices` holds each robot's pty
    path, updated when the emulator announces a reopened link.
    """

    def __init__(
        self,
        robots: int = 1,
        time_scale: float = 1.0,
        extra_args: Sequence[str] = (),
        *,
        executable: str | None = None,
        ready_timeout: float = 10.0,
        stop_timeout: float = 5.0,
        reopen_wait: float = 3.0,
        board: str | None = None,
        extensions: bool | None = None,
        boot_time: float | None = 0.0,
        profile: str | None = None,
        wait_boot: bool = True,
    ) -> None:
        """Configure the emulator; nothing runs until :meth:`start`.

        ``board`` (``--board``: ``gritsbot-x``, ``gritsbot-x3`` or ``gternal``), ``extensions``
        (``--extensions`` / ``--no-extensions``), ``boot_time`` (``--boot-time``, s) and
        ``profile`` (``--profile``) are passed on when given; the emulator's defaults are a real
        GRITSbot X without extensions. ``boot_time`` defaults to 0 here, so that fault times
        given in ``extra_args`` count from boards that are up; None keeps the firmware's boot
        silence (2.56 s, GTernal 5.12 s). With ``wait_boot`` (the default), :meth:`start` returns
        once the boards have booted.
        """
        if isinstance(robots, bool) or not isinstance(robots, int) or not 1 <= robots <= 64:
            raise ValueError(f"robots must be an integer 1..64, got {robots!r}")
        if board is not None and board not in BOARDS:
            raise ValueError(f"board must be one of {list(BOARDS)}, got {board!r}")
        if profile is not None and not isinstance(profile, str):
            raise ValueError(f"profile must be a profile name, got {profile!r}")
        if extensions is not None and not isinstance(extensions, bool):
            raise ValueError(f"extensions must be None, True or False, got {extensions!r}")
        if boot_time is not None and (
            isinstance(boot_time, bool)
            or not isinstance(boot_time, (int, float))
            or not math.isfinite(boot_time)
            or boot_time < 0
        ):
            raise ValueError(f"boot_time must be a non-negative number, got {boot_time!r}")
        flags: list[str] = []
        if board is not None:
            flags += ["--board", board]
        if extensions is not None:
            flags.append("--extensions" if extensions else "--no-extensions")
        if boot_time is not None:
            flags += ["--boot-time", repr(float(boot_time))]
        if profile is not None:
            flags += ["--profile", profile]
        for name, value in (
            ("time_scale", time_scale),
            ("ready_timeout", ready_timeout),
            ("stop_timeout", stop_timeout),
            ("reopen_wait", reopen_wait),
        ):
            checks.positive(name, value)
        if isinstance(extra_args, (str, bytes)) or not all(isinstance(a, str) for a in extra_args):
            raise ValueError(f"extra_args must be a sequence of strings, got {extra_args!r}")
        self.robots = robots
        self.requested_time_scale = float(time_scale)
        self.extra_args = flags + list(extra_args)
        self.executable = executable
        self.ready_timeout = float(ready_timeout)
        self.stop_timeout = float(stop_timeout)
        self.reopen_wait = float(reopen_wait)
        self.wait_boot = bool(wait_boot)
        self.ready: dict[str, Any] | None = None
        self.events: list[dict[str, Any]] = []
        self.devices: list[str] = []
        self.returncode: int | None = None
        self._generations: list[int] = []
        self._cond = threading.Condition()
        self._process: subprocess.Popen[bytes] | None = None
        self._stderr: IO[bytes] | None = None
        self._stderr_text = ""
        self._reader: threading.Thread | None = None
        self._stdout_closed = False
        self._bad_lines: list[bytes] = []

    # -- lifecycle -------------------------------------------------------------------------

    @property
    def command(self) -> list[str]:
        """The command line that :meth:`start` runs (the executable is looked up if not given)."""
        executable = self.executable or find_emulator()
        if executable is None:
            raise EmulatorError(
                f"{EXECUTABLE} not found: set {ENV_VAR}, install nidmpc, or put it on PATH"
            )
        return [
            executable,
            "--robots",
            str(self.robots),
            "--time-scale",
            repr(self.requested_time_scale),
            # A launcher killed with SIGKILL leaves no orphaned emulator behind.
            "--exit-with-parent",
            *self.extra_args,
        ]

    def start(self) -> Emulator:
        """Start the process and wait for its ready line; raise EmulatorError (with stderr)."""
        if self._process is not None:
            raise EmulatorError("emulator already started")
        command = self.command
        self._stderr = tempfile.TemporaryFile()
        try:
            self._process = subprocess.Popen(
                command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=self._stderr
            )
        except OSError as exc:
            self._stderr.close()
            self._stderr = None
            raise EmulatorError(f"could not run {command}: {exc}") from exc
        weakref.finalize(self, _reap, self._process)
        self._reader = threading.Thread(target=self._read_stdout, name="gritsbot-sim", daemon=True)
        self._reader.start()
        try:
            self._wait_ready(command)
            started = time.monotonic()
            if self.wait_boot:
                # The emulated boot started with the ready line; sleep out what is left of it.
                time.sleep(
                    max(0.0, self.real_seconds(self.boot_time) - (time.monotonic() - started))
                )
        except BaseException:
            self.stop()
            raise
        return self

    def _wait_ready(self, command: list[str]) -> None:
        deadline = time.monotonic() + self.ready_timeout
        with self._cond:
            while self.ready is None:
                if self._stdout_closed:
                    break
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                self._cond.wait(remaining)
            if self.ready is not None:
                return
        process = self._process
        assert process is not None
        if self._stdout_closed:
            try:
                process.wait(timeout=self.stop_timeout)
            except subprocess.TimeoutExpired:
                pass
        code = process.poll()
        what = (
            f"exited with status {code}"
            if code is not None
            else f"printed no ready line within {self.ready_timeout:g} s"
        )
        bad = f"; unparsed stdout {self._bad_lines[:3]!r}" if self._bad_lines else ""
        raise EmulatorError(f"{command} {what}{bad}; stderr: {self.stderr_text()!r}")

    def _read_stdout(self) -> None:
        process = self._process
        assert process is not None and process.stdout is not None
        for line in process.stdout:
            if not line.strip():
                continue
            try:
                event = json.loads(line)
                if not isinstance(event, dict):
                    raise ValueError("not an object")
                self._handle(event)
            except (ValueError, KeyError, TypeError, IndexError) as exc:
                logger.error("unexpected line from %s (%s): %r", EXECUTABLE, exc, line)
                with self._cond:
                    self._bad_lines.append(line)
        with self._cond:
            self._stdout_closed = True
            self._cond.notify_all()

    def _handle(self, event: dict[str, Any]) -> None:
        with self._cond:
            if self.ready is None:
                if event.get("event") != "ready":
                    raise ValueError(f"first event is {event!r}, expected a ready line")
                robots = event["robots"]
                devices = [str(r["device"]) for r in sorted(robots, key=lambda r: int(r["id"]))]
                if len(devices) != self.robots:
                    raise ValueError(f"ready line lists {len(devices)} robots, not {self.robots}")
                tracker = event["tracker"]
                self._tracker_address = (str(tracker["host"]), int(tracker["port"]))
                self._time_scale = float(event["time_scale"])
                self.devices = devices
                self._generations = [0] * len(devices)
                self.ready = event
            else:
                self.events.append(event)
                if event.get("event") == "reopened":
                    robot = int(event["robot"])
                    self.devices[robot] = str(event["device"])
                    self._generations[robot] += 1
                    logger.info("robot %d reopened on %s", robot, event["device"])
            self._cond.notify_all()

    def stop(self) -> int | None:
        """Stop the process (SIGTERM, then SIGKILL), reap it and return its exit status."""
        process = self._process
        if process is None:
            return None
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
            try:
                process.wait(timeout=self.stop_timeout)
            except subprocess.TimeoutExpired:
                logger.error(
                    "%s ignored SIGTERM for %g s; killing it", EXECUTABLE, self.stop_timeout
                )
                process.kill()
                process.wait()
        self.returncode = process.returncode
        if self._reader is not None:
            self._reader.join(timeout=self.stop_timeout)
        if process.stdout is not None:
            process.stdout.close()
        if self._stderr is not None:
            self._stderr_text = self.stderr_text()
            self._stderr.close()
            self._stderr = None
        return self.returncode

    @property
    def running(self) -> bool:
        """True while the process runs."""
        return self._process is not None and self._process.poll() is None

    @property
    def pid(self) -> int | None:
        """The process id, once started."""
        return None if self._process is None else self._process.pid

    def stderr_text(self) -> str:
        """Everything the process wrote to stderr so far."""
        if self._stderr is None:
            return self._stderr_text
        self._stderr.flush()
        self._stderr.seek(0)
        return self._stderr.read().decode("utf-8", errors="replace")

    def __enter__(self) -> Emulator:
        """Start the emulator (unless started already) and return it."""
        if self._process is None:
            self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Stop the emulator."""
        self.stop()

    # -- what the ready line says ----------------------------------------------------------

    def _ready(self) -> dict[str, Any]:
        if self.ready is None:
            raise EmulatorError("emulator not started")
        return self.ready

    @property
    def tracker_address(self) -> tuple[str, int]:
        """``(host, port)`` of the tracker feed."""
        self._ready()
        return self._tracker_address

    @property
    def time_scale(self) -> float:
        """How many times faster than real time emulated time runs (from the ready line)."""
        self._ready()
        return self._time_scale

    @property
    def extensions(self) -> bool:
        """Whether the boards support the wheels/encoders extensions."""
        return bool(self._ready()["extensions"])

    @property
    def profile(self) -> str:
        """The robot profile name, e.g. ``gritsbot-x``."""
        return str(self._ready()["profile"])

    @property
    def board_variant(self) -> str:
        """The board variant, e.g. ``gternal`` (``gritsbot-x`` if the ready line omits it)."""
        return str(self._ready().get("board", "gritsbot-x"))

    @property
    def boot_time(self) -> float:
        """Emulated seconds after start during which the boards answer nothing."""
        return float(self._ready().get("boot_time", 0.0))

    # -- emulated time ---------------------------------------------------------------------

    def real_seconds(self, emulated: float) -> float:
        """Real seconds that ``emulated`` seconds of emulated time take."""
        return emulated / self.time_scale

    def emulated_seconds(self, real: float) -> float:
        """Emulated seconds that pass in ``real`` seconds."""
        return real * self.time_scale

    def sleep(self, emulated: float) -> None:
        """Sleep for ``emulated`` seconds of emulated time."""
        time.sleep(self.real_seconds(emulated))

    def reopen_count(self, robot: int = 0) -> int:
        """How many times ``robot``'s link has been reopened (announced) so far. A reopened pty
        may get the number of the one that closed, so the device name alone does not tell."""
        with self._cond:
            return self._generations[robot] if robot < len(self._generations) else 0

    # -- clients ---------------------------------------------------------------------------

    def device_provider(self, robot: int = 0) -> Callable[[], str]:
        """A port provider for :class:`Board`: the robot's device, waiting for a reopened one.

        Each call after the first waits up to ``reopen_wait`` seconds for the emulator to
        announce a new device for ``robot`` (it does so after closing the link), then returns
        the current device.
        """
        self._ready()
        if not 0 <= robot < self.robots:
            raise ValueError(f"robot must be in 0..{self.robots - 1}, got {robot!r}")
        with self._cond:
            handed = [self._generations[robot]]

        def provide() -> str:
            deadline = time.monotonic() + self.reopen_wait
            with self._cond:
                while self._generations[robot] == handed[0]:
                    if not self.running:
                        raise LinkClosed(f"{EXECUTABLE} is not running (robot {robot})")
                    remaining = deadline - time.monotonic()
                    if remaining <= 0:
                        break
                    self._cond.wait(min(remaining, 0.1))
                handed[0] = self._generations[robot]
                return self.devices[robot]

        return provide

    def board(self, robot: int = 0, **kwargs: Any) -> Board:
        """A :class:`Board` on ``robot``'s device that follows reopened links (with the
        emulator's profile unless ``profile`` is given)."""
        provider = self.device_provider(robot)
        kwargs.setdefault("profile", PROFILES.get(self.profile, GRITSBOT_X))
        kwargs.setdefault("time_scale", self.time_scale)
        return Board(self.devices[robot], port_provider=provider, **kwargs)

    def tracker(self, **kwargs: Any) -> Tracker:
        """A :class:`Tracker` connected to the emulator's feed."""
        host, port = self.tracker_address
        return Tracker(host, port, **kwargs)

    def __repr__(self) -> str:
        """Show the command and state."""
        state = "running" if self.running else "stopped"
        return f"Emulator(robots={self.robots}, time_scale={self.requested_time_scale}, {state})"
