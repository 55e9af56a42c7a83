"""The control loop through the whole stack: emulated boards over ptys, poses from the tracker.

Every test runs the emulator faster than real time (``--time-scale``); the loop's period follows.
The subprocess tests run ``nidmpc run`` with this interpreter (``python -m nidmpc``) against an
emulator the test starts itself, so killing the loop leaves the emulator running to observe.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import nidmpc
from conftest import EmulatorFactory, simulate
from nidmpc.control import ReferenceTracker
from nidmpc.driver import GRITSBOT, Emulator, Tracker
from nidmpc.loop import ControlLoop, LoopResult, LoopSettings, format_summary, read_log
from nidmpc.plant.boards import BoardFleet, TrackerPoses

ROBOT = nidmpc.RobotProfile.gritsbot()
PACKAGE_ROOT = str(Path(nidmpc.__file__).resolve().parents[1])


def _pose_flags(poses: np.ndarray) -> list[str]:
    flags = ["--profile", "gritsbot"]
    for pose in poses.tolist():
        flags += ["--pose", ",".join(repr(v) for v in pose)]
    return flags


def _run_loop(
    emu: Emulator,
    controller: ReferenceTracker,
    settings: LoopSettings,
    folder: Path,
    warnings: list[str] | None = None,
) -> LoopResult:
    fleet = BoardFleet.from_emulator(emu, profile=GRITSBOT)
    try:
        fleet.prepare()
        with emu.tracker() as tracker:
            loop = ControlLoop(
                controller,
                ROBOT,
                TrackerPoses(tracker, controller.count),
                fleet,
                settings,
                folder,
                warn=None if warnings is None else warnings.append,
            )
            return loop.run()
    finally:
        fleet.close()


def _on_reference(ref: nidmpc.EllipseReference) -> list[float]:
    r, rdot = ref(0.0)
    return [float(r[0]), float(r[1]), math.atan2(float(rdot[1]), float(rdot[0]))]


@pytest.mark.timeout(60)
def test_one_gritsbot_tracks_the_ellipse_like_the_in_process_simulation(
    emulator: EmulatorFactory, tmp_path: Path
) -> None:
    start = np.array([[0.3, -0.05, 1.2]])  # off the reference, so there is a transient to match
    scale = 5.0
    emu = emulator(1, scale, _pose_flags(start))
    settings = LoopSettings(time_scale=scale, duration=25.0)
    ref = nidmpc.EllipseReference()
    stack = _run_loop(
        emu, ReferenceTracker(ROBOT, [ref], mode="pmpc_paper"), settings, tmp_path / "stack"
    )
    same = simulate(
        ReferenceTracker(ROBOT, [ref], mode="pmpc_paper"), ROBOT, start, settings, tmp_path / "sim"
    )
    assert stack.end == "completed" and stack.stops == [""]
    ours, theirs = stack.summary["per_robot"][0], same.summary["per_robot"][0]
    assert ours["sent"] >= 0.97 * settings.ticks and ours["link_errors"] == 0
    for key in ("body_error_mean", "body_error_final", "nid_error_mean"):
        assert ours[key] == pytest.approx(theirs[key], rel=0.20), key
    assert ours["nid_error_final"] < 0.01  # the NID point is on the reference at the end


@pytest.mark.timeout(60)
def test_five_robots_each_with_its_own_reference_are_all_tracked(
    emulator: EmulatorFactory, tmp_path: Path
) -> None:
    refs = [
        nidmpc.EllipseReference(a=0.3, b=0.2, omega=0.15, phase=i, center_x=1.0 * i)
        for i in range(5)
    ]
    starts = np.array([_on_reference(r) for r in refs])
    starts[:, :2] += 0.05  # each starts 7 cm off its own reference
    scale = 2.0  # 16.5 ms of real time per tick: two cores carry five boards and the loop
    emu = emulator(5, scale, _pose_flags(starts))
    settings = LoopSettings(time_scale=scale, duration=15.0)
    result = _run_loop(emu, ReferenceTracker(ROBOT, refs, mode="pmpc_paper"), settings, tmp_path)
    log = read_log(tmp_path)
    for i, robot in enumerate(result.summary["per_robot"]):
        assert robot["sent"] >= 0.95 * settings.ticks, i
        assert robot["nid_error_final"] < 0.01, i
        run = log.robot(i)
        # Its own reference, not another robot's.
        for k in (0, len(run["t"]) // 2, len(run["t"]) - 1):
            r, _ = refs[i](float(run["t"][k]))
            assert [run["r_x"][k], run["r_y"][k]] == pytest.approx(list(r), abs=1e-9)
        assert np.hypot(run["x"][-1] - 1.0 * i, run["y"][-1]) < 0.5  # near its own ellipse
    # The latency by stage, every tick: each stage measured, and together they are the latency
    # from the pose to the last acknowledgement (less the log row's own making).
    stages = {name: log.per_tick(name) for name in ("pose_read", "wheel_map", "send", "ack")}
    for name, values in stages.items():
        assert np.all(np.isfinite(values)) and np.all(values >= 0.0), name
    to_ack = stages["pose_read"] + log.per_tick("solve_time") + stages["wheel_map"]
    to_ack += stages["send"] + stages["ack"]
    latency = log.per_tick("latency")
    assert np.all(to_ack <= latency) and np.all(latency - to_ack < 5e-3)
    assert np.median(stages["send"]) < 2e-3  # five writes, one after the other, no round trip
    described = result.summary["stages_ms"]["pose_to_last_write"]
    assert described["count"] == len(latency)
    expected = 1e3 * (to_ack - stages["ack"]).max()
    assert described["max"] == pytest.approx(expected)
    assert "pose to last write p50/p99/max" in format_summary(result.summary)


@pytest.mark.timeout(60)
def test_a_board_that_stops_answering_is_reported_and_the_others_keep_running(
    emulator: EmulatorFactory, tmp_path: Path
) -> None:
    refs = [nidmpc.EllipseReference(center_x=1.0 * i) for i in range(3)]
    starts = np.array([_on_reference(r) for r in refs])
    # Twice real time (16.5 ms a tick): at four times (8 ms ticks) one run on a 2-core machine
    # found a live board's link busy on 3 % of the ticks, over the bound below.
    scale = 2.0
    emu = emulator(3, scale, [*_pose_flags(starts), "--stop-answering-after", "1:2.0"])
    settings = LoopSettings(time_scale=scale, duration=6.0)
    warnings: list[str] = []
    result = _run_loop(
        emu, ReferenceTracker(ROBOT, refs, mode="static"), settings, tmp_path, warnings
    )
    dead, alive = result.summary["per_robot"][1], [result.summary["per_robot"][i] for i in (0, 2)]
    assert dead["link_errors"] > 0 and dead["first_link_error_t"] >= 2.0
    assert "LinkTimeout" in result.summary["link_error_text"][1]
    assert any("robot 1: link" in w and "others keep running" in w for w in warnings)
    assert result.stops[1] != "" and result.stops[0] == result.stops[2] == ""
    for robot in alive:
        assert robot["link_errors"] == 0 and robot["link_busy"] <= 0.02 * settings.ticks
        assert robot["sent"] >= 0.97 * settings.ticks
        assert robot["nid_error_final"] < 0.005
    assert result.summary["missed"] <= 0.03 * settings.ticks  # the loop kept its period


def _start_cli(emu: Emulator, folder: Path, scale: float) -> subprocess.Popen[bytes]:
    host, port = emu.tracker_address
    command = [sys.executable, "-m", "nidmpc", "run"]
    for device in emu.devices:
        command += ["--port", device]
    command += [
        "--tracker",
        f"{host}:{port}",
        "--time-scale",
        str(scale),
        "--controller",
        "static",
        "--duration",
        "600",
        "--output",
        str(folder),
        "--no-figures",
        "--quiet",
    ]
    env = dict(os.environ)
    env["PYTHONPATH"] = PACKAGE_ROOT + os.pathsep + env.get("PYTHONPATH", "")
    with (folder.parent / f"{folder.name}.stderr").open("wb") as stderr:
        return subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=stderr)


def _wait_for_motion(tracker: Tracker, process: subprocess.Popen[bytes], folder: Path) -> None:
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        assert process.poll() is None, (folder.parent / f"{folder.name}.stderr").read_text()
        frame, _ = tracker.wait_for_frame(5.0)
        log = folder / "ticks.csv"
        if (
            frame.wheels is not None
            and all(abs(left) > 1.0 for left, _ in frame.wheels)
            and log.exists()
            and log.stat().st_size > 80000  # about a hundred ticks
        ):
            return
        time.sleep(0.05)
    raise AssertionError("the loop did not get the robots moving")


def _wheel_history(tracker: Tracker, after: float, until: float) -> tuple[np.ndarray, np.ndarray]:
    """Emulated times and the largest |wheel speed| of any robot, from ``after`` to ``until``."""
    tracker.wait_for_frame(10.0, min_t=until)
    frames = [f for f, _ in tracker.frames() if after <= f.t <= until]
    assert frames and frames[0].t <= after + 0.05, "tracker history does not reach back"
    times = np.array([f.t for f in frames])
    peak = np.array([max(abs(w) for pair in f.wheels or () for w in pair) for f in frames])
    return times, peak


def _stopped_at(tracker: Tracker, after: float, until: float) -> float:
    """Emulated time from which every wheel stays below 0.05 rad/s (of about 3 when driving)."""
    times, peak = _wheel_history(tracker, after, until)
    assert peak[-1] < 0.05, "robots still moving"
    moving = np.flatnonzero(peak >= 0.05)
    return float(times[moving[-1] + 1]) if moving.size else float(times[0])


def _emulator_for_cli(emulator: EmulatorFactory, scale: float) -> Emulator:
    # GRITSbot X boards: `nidmpc run --port` drives real boards with the gritsbot-x preset.
    refs = [nidmpc.EllipseReference(phase=math.pi * i) for i in range(2)]
    flags = _pose_flags(np.array([_on_reference(r) for r in refs]))[2:]
    return emulator(2, scale, ["--profile", "gritsbot-x", *flags])


@pytest.mark.timeout(60)
def test_killing_the_loop_leaves_every_robot_stopped_by_the_watchdog(
    emulator: EmulatorFactory, tmp_path: Path
) -> None:
    scale = 2.0
    emu = _emulator_for_cli(emulator, scale)
    with emu.tracker(history=4000) as tracker:
        process = _start_cli(emu, tmp_path, scale)
        try:
            _wait_for_motion(tracker, process, tmp_path)
            killed_at = tracker.wait_for_frame(1.0)[0].t
            process.kill()
            process.wait(timeout=10)
            stopped = _stopped_at(tracker, killed_at, killed_at + 1.0)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
    # The last command came before the kill; the watchdog brakes 0.5 s after it.
    assert stopped <= killed_at + 0.5 + 0.02
    # The log of the killed run is readable up to its last complete tick.
    log = read_log(tmp_path)
    assert log.ticks > 50 and log.robots == 2
    ticks = log.per_tick("tick")
    assert np.all(np.diff(ticks) >= 1) and log.rows == 2 * log.ticks
    assert set(log.controller) == {"static"} and np.all(np.isfinite(log.columns["x"]))
    assert not (tmp_path / "summary.json").exists()


@pytest.mark.timeout(60)
def test_sigterm_stops_every_robot_at_once(emulator: EmulatorFactory, tmp_path: Path) -> None:
    scale = 2.0
    emu = _emulator_for_cli(emulator, scale)
    with emu.tracker(history=4000) as tracker:
        process = _start_cli(emu, tmp_path, scale)
        try:
            _wait_for_motion(tracker, process, tmp_path)
            signalled_at = tracker.wait_for_frame(1.0)[0].t
            process.send_signal(signal.SIGTERM)
            code = process.wait(timeout=10)
            times, peak = _wheel_history(tracker, signalled_at, signalled_at + 0.8)
            stopped = _stopped_at(tracker, signalled_at, signalled_at + 0.8)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
    assert code == 143
    # A stop command, not the watchdog (which would hold full speed until 0.5 s, then brake):
    # the wheels slow down at once (first-order lag, 0.05 s) and are at rest before 0.5 s.
    assert peak[0] > 1.0  # driving: the static l* on the ellipse, 1.5-3 rad/s on a GRITSbot X
    assert np.all(peak[times >= signalled_at + 0.25] < 0.1 * peak[0])
    assert stopped < signalled_at + 0.48
    summary: dict[str, Any] = json.loads((tmp_path / "summary.json").read_text())
    assert summary["end"] == "SIGTERM" and summary["stops"] == ["", ""]


@pytest.mark.timeout(90)
def test_run_command_races_static_against_pmpc_on_the_emulator(
    gritsbot_sim: str, tmp_path: Path
) -> None:
    env = dict(os.environ)
    env["PYTHONPATH"] = PACKAGE_ROOT + os.pathsep + env.get("PYTHONPATH", "")
    env["NIDMPC_GRITSBOT_SIM"] = gritsbot_sim
    out = tmp_path / "race"
    command = [sys.executable, "-m", "nidmpc", "run", "--emulate", "2"]
    command += ["--compare", "static,pmpc_paper", "--time-scale", "8", "--duration", "4"]
    done = subprocess.run(
        [*command, "--output", str(out)], env=env, capture_output=True, timeout=80, check=False
    )
    assert done.returncode == 0, done.stderr.decode()
    summary = json.loads((out / "summary.json").read_text())
    assert [r["controller"] for r in summary["per_robot"]] == ["static", "pmpc_paper"]
    assert summary["end"] == "completed"
    assert "/122 t=" in done.stderr.decode()  # the progress display: done/total ticks
    for name in ("path.png", "parameter_and_horizon.png", "tracking_error.png", "metrics.md"):
        assert (out / name).stat().st_size > 0, name
    again = subprocess.run(
        [sys.executable, "-m", "nidmpc", "run", "--from-log", str(out), "--no-figures"],
        env=env,
        capture_output=True,
        timeout=60,
        check=False,
    )
    assert again.returncode == 0 and b"pmpc_paper" in again.stdout
