"""Starting the network parts as processes: a local mosquitto broker, agents and the bridge.

Used by the tests and ``bench/network_fleet.py`` (and by anyone trying the network stack on one
machine). :class:`Mosquitto` runs Debian's ``mosquitto`` on 127.0.0.1 only, on a free port,
with a generated configuration (anonymous access, no persistence); it can be killed and
restarted on the same port. :class:`Child` starts ``nidmpc agent`` (as ``python -m nidmpc``) or
``python -m nidmpc.network.bridge`` and waits for its ready line.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

__all__ = ["Child", "Mosquitto", "find_mosquitto", "free_port", "start_agent", "start_bridge"]


def find_mosquitto() -> str | None:
    """The ``mosquitto`` executable (PATH, then /usr/sbin where Debian puts it), or None."""
    found = shutil.which("mosquitto")
    if found:
        return found
    candidate = Path("/usr/sbin/mosquitto")
    return str(candidate) if os.access(candidate, os.X_OK) else None


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _wait_listening(port: int, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return True
        except OSError:
            time.sleep(0.02)
    return False


class Mosquitto:
    """A mosquitto broker on ``127.0.0.1:port`` (a free port unless given)."""

    def __init__(
        self,
        executable: str | None = None,
        port: int | None = None,
        *,
        password_file: str | None = None,
        tls: tuple[str, str] | None = None,
    ) -> None:
        """Configure; :meth:`start` runs it. ``password_file`` (made by ``mosquitto_passwd``)
        turns anonymous access off; ``tls`` is ``(certfile, keyfile)`` of the server."""
        found = executable or find_mosquitto()
        if found is None:
            raise FileNotFoundError("mosquitto not found (apt-get install mosquitto)")
        self.executable = found
        self.port = port if port is not None else free_port()
        self._folder = tempfile.TemporaryDirectory(prefix="nidmpc-mosquitto-")
        self.config = Path(self._folder.name) / "mosquitto.conf"
        self.log = Path(self._folder.name) / "mosquitto.log"
        self._process: subprocess.Popen[bytes] | None = None
        # mosquitto started as root runs as the user "mosquitto": it reads its files from this
        # folder, made readable, not from where they were (a test's folder is private).
        os.chmod(self._folder.name, 0o755)
        self.password_file = self._readable(password_file) if password_file else None
        self.tls = (self._readable(tls[0]), self._readable(tls[1])) if tls else None

    def _readable(self, path: str) -> str:
        copy = Path(self._folder.name) / Path(path).name
        shutil.copyfile(path, copy)
        os.chmod(copy, 0o644)
        return str(copy)

    def config_text(self) -> str:
        """The generated configuration: one listener on 127.0.0.1 only."""
        lines = [f"listener {self.port} 127.0.0.1"]
        if self.password_file is not None:
            lines += ["allow_anonymous false", f"password_file {self.password_file}"]
        else:
            lines.append("allow_anonymous true")
        if self.tls is not None:
            lines += [f"certfile {self.tls[0]}", f"keyfile {self.tls[1]}"]
        lines += ["persistence false", "log_dest stderr", "log_type error", "log_type warning"]
        return "\n".join(lines) + "\n"

    @property
    def address(self) -> str:
        """``127.0.0.1:port``."""
        return f"127.0.0.1:{self.port}"

    def start(self, timeout: float = 5.0) -> Mosquitto:
        """Start (again, on the same port) and wait until it accepts connections."""
        if self.running:
            raise RuntimeError("mosquitto already running")
        self.config.write_text(self.config_text(), encoding="utf-8")
        with self.log.open("ab") as log:
            self._process = subprocess.Popen(
                [self.executable, "-c", str(self.config)],
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=log,
            )
        if not _wait_listening(self.port, timeout):
            self.kill()
            raise RuntimeError(
                f"mosquitto did not listen on {self.address}: {self.log.read_text()!r}"
            )
        return self

    @property
    def pid(self) -> int | None:
        """The broker's process id, once started."""
        return None if self._process is None else self._process.pid

    @property
    def running(self) -> bool:
        """Whether the broker process runs."""
        return self._process is not None and self._process.poll() is None

    def kill(self) -> None:
        """SIGKILL the broker (a crash: no goodbye to the clients) and reap it."""
        if self._process is not None and self._process.poll() is None:
            self._process.kill()
            self._process.wait()

    def stop(self) -> None:
        """SIGTERM (then SIGKILL after 5 s) and reap."""
        process = self._process
        if process is not None and process.poll() is None:
            process.send_signal(signal.SIGTERM)
            try:
                process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()

    def close(self) -> None:
        """Stop and remove the configuration."""
        self.stop()
        self._folder.cleanup()

    def __enter__(self) -> Mosquitto:
        """Start unless running."""
        return self if self.running else self.start()

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Close."""
        self.close()


class Child:
    """A ``python -m MODULE ARGS`` process that prints a JSON ready line first; stderr is
    collected (bounded) in :attr:`stderr_lines`."""

    def __init__(self, module: str, args: Sequence[str], *, ready_timeout: float = 20.0) -> None:
        """Start it and wait for the ready line (RuntimeError with its stderr otherwise)."""
        self.command = [sys.executable, "-m", module, *args]
        self.process = subprocess.Popen(
            self.command,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        self.stderr_lines: list[str] = []
        self._reader = threading.Thread(target=self._read_stderr, daemon=True)
        self._reader.start()
        assert self.process.stdout is not None
        line = self._readline(ready_timeout)
        try:
            self.ready = json.loads(line) if line else None
        except ValueError:
            self.ready = None
        if not isinstance(self.ready, dict) or self.ready.get("event") != "ready":
            self.kill()
            raise RuntimeError(
                f"{self.command} gave no ready line ({line!r}); stderr: "
                + "".join(self.stderr_lines[-20:])
            )

    def _readline(self, timeout: float) -> bytes:
        result: list[bytes] = []
        stdout = self.process.stdout
        assert stdout is not None
        reader = threading.Thread(target=lambda: result.append(stdout.readline()), daemon=True)
        reader.start()
        reader.join(timeout)
        return result[0] if result else b""

    def _read_stderr(self) -> None:
        assert self.process.stderr is not None
        for raw in self.process.stderr:
            self.stderr_lines.append(raw.decode("utf-8", "replace"))
            if len(self.stderr_lines) > 2000:
                del self.stderr_lines[:1000]

    @property
    def running(self) -> bool:
        """Whether the process runs."""
        return self.process.poll() is None

    def kill(self) -> None:
        """SIGKILL and reap."""
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()
        self._close_pipes()

    def _close_pipes(self) -> None:
        self._reader.join(timeout=1.0)
        for pipe in (self.process.stdout, self.process.stderr):
            if pipe is not None and not pipe.closed:
                pipe.close()

    def stop(self, timeout: float = 5.0) -> int:
        """SIGTERM, wait (SIGKILL after ``timeout``), reap; the exit status."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._close_pipes()
        return self.process.returncode


def start_agent(port: str, broker: str, robot_id: str, *extra: str) -> Child:
    """``nidmpc agent --port PORT --broker BROKER --id ID EXTRA...`` (as ``python -m nidmpc``)."""
    return Child("nidmpc", ["agent", "--port", port, "--broker", broker, "--id", robot_id, *extra])


def start_bridge(tracker: str, broker: str, ids: Sequence[str], *extra: str) -> Child:
    """``python -m nidmpc.network.bridge --tracker T --broker B --ids I,J EXTRA...``."""
    return Child(
        "nidmpc.network.bridge",
        ["--tracker", tracker, "--broker", broker, "--ids", ",".join(ids), *extra],
    )
