"""The Emulator launcher against stand-ins (no gritsbot-sim needed)."""

from __future__ import annotations

import os
import signal
import stat
import sys
import time
from pathlib import Path

import pytest

from nidmpc.driver import Emulator, EmulatorError
from nidmpc.driver.emulator import ENV_VAR, find_emulator

READY = {
    "event": "ready",
    "robots": [{"id": 0, "device": "/dev/null"}],
    "tracker": {"host": "127.0.0.1", "port": 9},
    "time_scale": 2.0,
    "extensions": True,
    "profile": "gritsbot-x",
}


def fake_sim(tmp_path: Path, body: str) -> str:
    """Write an executable Python script standing in for gritsbot-sim."""
    path = tmp_path / "gritsbot-sim"
    path.write_text(f"#!{sys.executable}\nimport json, signal, sys, time\n{body}\n")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return str(path)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.timeout(20)
def test_ready_line_and_events_are_parsed(tmp_path: Path) -> None:
    reopened = {"event": "reopened", "robot": 0, "device": "/dev/zero"}
    script = fake_sim(
        tmp_path,
        f"print(json.dumps({READY!r}), flush=True)\n"
        f"print(sys.argv[1:], file=sys.stderr, flush=True)\n"
        f"time.sleep(0.2)\nprint(json.dumps({reopened!r}), flush=True)\ntime.sleep(30)",
    )
    with Emulator(1, 2.0, ["--seed", "3"], executable=script) as emu:
        assert emu.devices == ["/dev/null"]
        assert emu.tracker_address == ("127.0.0.1", 9)
        assert (emu.time_scale, emu.extensions, emu.profile) == (2.0, True, "gritsbot-x")
        assert emu.real_seconds(1.0) == 0.5 and emu.emulated_seconds(1.0) == 2.0
        provide = emu.device_provider(0)
        assert provide() == "/dev/zero"  # waits for the announced device
        assert emu.events == [reopened]
        pid = emu.pid
        assert pid is not None and alive(pid)
    assert emu.returncode == -signal.SIGTERM and not alive(pid)
    flags = "['--robots', '1', '--time-scale', '2.0', '--exit-with-parent', '--boot-time', '0.0'"
    assert flags + ", '--seed', '3']" in emu.stderr_text()


@pytest.mark.timeout(20)
def test_a_process_that_ignores_sigterm_is_killed(tmp_path: Path) -> None:
    script = fake_sim(
        tmp_path,
        "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
        f"print(json.dumps({READY!r}), flush=True)\ntime.sleep(30)",
    )
    emu = Emulator(executable=script, stop_timeout=0.3).start()
    start = time.monotonic()
    assert emu.stop() == -signal.SIGKILL
    assert 0.3 <= time.monotonic() - start < 3.0
    assert not emu.running


@pytest.mark.timeout(20)
def test_a_process_that_dies_raises_with_its_stderr(tmp_path: Path) -> None:
    script = fake_sim(tmp_path, "print('bad flag --bogus', file=sys.stderr); sys.exit(2)")
    emu = Emulator(executable=script)
    with pytest.raises(EmulatorError, match=r"exited with status 2.*bad flag --bogus"):
        emu.start()
    assert emu.returncode == 2


@pytest.mark.timeout(20)
def test_no_ready_line_times_out_and_the_process_is_stopped(tmp_path: Path) -> None:
    script = fake_sim(tmp_path, "print('hello', flush=True); time.sleep(30)")
    emu = Emulator(executable=script, ready_timeout=1.0)
    start = time.monotonic()
    with pytest.raises(EmulatorError, match=r"no ready line within 1 s"):
        emu.start()
    assert time.monotonic() - start < 5.0
    assert emu.pid is not None and not alive(emu.pid)


def test_launcher_arguments_are_validated() -> None:
    with pytest.raises(ValueError, match=r"robots must be an integer 1\.\.64, got 0"):
        Emulator(robots=0)
    with pytest.raises(ValueError, match="time_scale must be a positive number, got -1"):
        Emulator(time_scale=-1)
    with pytest.raises(ValueError, match="extra_args must be a sequence of strings"):
        Emulator(extra_args="--seed 1")


def test_find_emulator_honours_the_environment(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    script = fake_sim(tmp_path, "")
    monkeypatch.setenv(ENV_VAR, script)
    assert find_emulator() == script
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "missing"))
    with pytest.raises(EmulatorError, match="is not an executable file"):
        find_emulator()
    monkeypatch.delenv(ENV_VAR)
    monkeypatch.setenv("PATH", "/nonexistent")
    monkeypatch.setattr(sys, "executable", str(tmp_path / "python"))
    assert find_emulator() == script  # beside the interpreter, where pip install puts it
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setattr(sys, "executable", "/nonexistent/python")
    assert find_emulator() == script
