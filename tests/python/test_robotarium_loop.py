"""nidmpc.robotarium.Robotarium on the emulator, on boards and over MQTT through nidmpc.loop."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import nidmpc
from conftest import EmulatorFactory
from nidmpc.driver import Emulator, Tracker
from nidmpc.loop.log import read_log
from nidmpc.network.launch import Child, Mosquitto, start_agent, start_bridge
from nidmpc.robotarium import (
    ClassicRobotarium as Robotarium,
)
from nidmpc.robotarium import (
    create_si_position_controller,
    create_si_to_uni_mapping,
)
from nidmpc.robotarium.hardware import StalePoseError, emulator_pose_args

N = 3
START = np.array([[-0.6, 0.0, 0.6], [0.0, 0.3, 0.0], [0.0, np.pi, 1.5]])
GOALS = np.array([[-0.2, 0.4, 0.9], [0.4, -0.3, 0.3]])
SCALE = 3.0  # 11 ms of real time per 0.033 s step: two cores carry the emulator and the loop
# Constant commands that turn every wheel at 3 to 10 rad/s.
DRIVE = np.array([[0.1, 0.1, 0.1], [1.0, -1.0, 0.5]])
# After a stop, every wheel is below this within STOP_WITHIN s (emulated); the watchdog, which is
# all that stops a robot nobody stops, acts only 0.5 s after the last command.
STOPPED = 0.3
STOP_WITHIN = 0.3


def go_to_goal(steps: int, **plant: Any) -> tuple[np.ndarray, Robotarium]:
    """The classic go-to-goal script; returns each NID point's final distance from its goal."""
    r = Robotarium(number_of_robots=N, show_figure=False, initial_conditions=START, **plant)
    si_to_uni_dyn, uni_to_si_states = create_si_to_uni_mapping()
    controller = create_si_position_controller()
    for _ in range(steps):
        x = r.get_poses()
        dxi = controller(uni_to_si_states(x), GOALS)
        r.set_velocities(np.arange(N), si_to_uni_dyn(dxi, x))
        r.step()
    x = r.get_poses()
    r.call_at_scripts_end()
    return np.hypot(*(uni_to_si_states(x) - GOALS)), r


def on_emulator(emu: Emulator) -> Robotarium:
    """The N robots at START, on an emulator the test started (and stops)."""
    return Robotarium(
        number_of_robots=N,
        show_figure=False,
        initial_conditions=START,
        plant="emulator",
        emulator=emu,
    )


def wheels_after(tracker: Tracker, t0: float, delay: float) -> tuple[float, np.ndarray]:
    """The true wheel speeds (N, 2) of the first frame at emulated time ``t0 + delay`` or later."""
    frame, _ = tracker.wait_for_frame(5.0, min_t=t0 + delay)
    assert frame.wheels is not None
    return frame.t, np.abs(np.asarray(frame.wheels))


def drive(r: Robotarium, steps: int) -> None:
    for _ in range(steps):
        r.get_poses()
        r.set_velocities(np.arange(N), DRIVE)
        r.step()


@pytest.mark.timeout(30)
def test_go_to_goal_on_the_emulator_reaches_the_goals_as_in_process(gritsbot_sim: str) -> None:
    steps = 300  # 9.9 s emulated, 3.3 s of wall time at time scale 3
    reference, _ = go_to_goal(steps)
    began = time.monotonic()
    errors, r = go_to_goal(steps, plant="emulator", time_scale=SCALE)
    wall = time.monotonic() - began
    assert np.all(reference < 0.005)
    # Wheel lag, tracker sampling and the pacing cost a little, not more.
    assert np.all(errors < reference + 0.01), (errors, reference)
    # Paced at 0.033 s / 5 per step with absolute deadlines.
    assert steps * 0.033 / SCALE <= wall < steps * 0.033 / SCALE + 2.0
    assert r.iterations == steps
    loop = r.loop
    assert loop is not None and loop.emulator is not None
    assert loop.overruns < steps // 10
    assert loop.stops == ["", "", ""]
    assert loop.link_errors.tolist() == [0, 0, 0]
    assert not loop.emulator.running  # the emulator it started is gone
    with pytest.raises(RuntimeError, match="robots were stopped"):
        r.step()


@pytest.mark.timeout(20)
def test_the_emulator_starts_at_the_initial_conditions(emulator: EmulatorFactory) -> None:
    emu = emulator(N, SCALE, emulator_pose_args(START))
    r = on_emulator(emu)
    with r:
        np.testing.assert_allclose(r.get_poses(), START, atol=1e-6)  # 6 decimals on the feed
    assert emu.running  # not ours to stop


@pytest.mark.timeout(20)
def test_call_at_scripts_end_stops_every_emulated_robot(emulator: EmulatorFactory) -> None:
    emu = emulator(N, SCALE, emulator_pose_args(START))
    with emu.tracker() as tracker:
        r = on_emulator(emu)
        drive(r, 30)
        frame, _ = tracker.wait_for_frame(1.0)
        assert frame.wheels is not None
        assert np.all(np.abs(frame.wheels) > 2.0), frame.wheels  # moving
        r.call_at_scripts_end()
        t, wheels = wheels_after(tracker, frame.t, STOP_WITHIN)
        assert t < frame.t + 0.45  # before any watchdog
        assert np.all(wheels < STOPPED), wheels
        _, wheels = wheels_after(tracker, t, 0.5)
        assert np.all(wheels == 0.0)
    assert r.loop is not None and r.loop.stops == ["", "", ""]


@pytest.mark.timeout(20)
def test_a_script_that_raises_still_stops_the_robots(emulator: EmulatorFactory) -> None:
    emu = emulator(N, SCALE, emulator_pose_args(START))
    with emu.tracker() as tracker:
        with pytest.raises(ZeroDivisionError):
            with on_emulator(emu) as r:
                drive(r, 30)
                frame, _ = tracker.wait_for_frame(1.0)
                assert frame.wheels is not None
                assert np.all(np.abs(frame.wheels) > 2.0), frame.wheels
                _ = 1 / 0
        t, wheels = wheels_after(tracker, frame.t, STOP_WITHIN)
        assert t < frame.t + 0.45
        assert np.all(wheels < STOPPED), wheels
    assert r.loop is not None and r.loop.closed


@pytest.mark.timeout(20)
def test_a_stalled_tracker_is_refused_and_stops_the_robots(emulator: EmulatorFactory) -> None:
    emu = emulator(N, SCALE, emulator_pose_args(START))
    # The feed stops (the emulator is frozen): the next get_poses refuses the old pose.
    r = on_emulator(emu)
    drive(r, 5)
    assert emu.pid is not None
    os.kill(emu.pid, 19)  # SIGSTOP
    try:
        time.sleep(0.1)
        with pytest.raises(StalePoseError, match="older than max_pose_age"):
            r.get_poses()
        assert r.loop is not None and r.loop.closed
    finally:
        os.kill(emu.pid, 18)  # SIGCONT


@pytest.mark.timeout(30)
def test_boards_and_tracker_stop_at_interpreter_exit(emulator: EmulatorFactory) -> None:
    # The same emulator seen as real boards (ports, tracker address) from a script that dies of
    # an uncaught exception; time scale 1 as on real boards.
    emu = emulator(N, 1.0, emulator_pose_args(START))
    host, port = emu.tracker_address
    script = textwrap.dedent(
        f"""
        import numpy as np
        from nidmpc.robotarium import ClassicRobotarium as Robotarium
        r = Robotarium(number_of_robots={N}, show_figure=False, plant="boards",
                       ports={emu.devices!r}, tracker="{host}:{port}")
        for _ in range(20):
            r.get_poses()
            r.set_velocities(np.arange({N}), np.array({DRIVE.tolist()!r}))
            r.step()
        raise SystemError("the script fails here")
        """
    )
    # The nidmpc this interpreter imports: installed, or the source tree of a developer build.
    package_root = str(Path(nidmpc.__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=package_root + os.pathsep + os.environ.get("PYTHONPATH", ""))
    with emu.tracker() as tracker:
        done = subprocess.run(
            [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=20
        )
        frame, _ = tracker.wait_for_frame(1.0)
        assert done.returncode == 1 and "the script fails here" in done.stderr, done.stderr
        _, wheels = wheels_after(tracker, frame.t, 0.2)
        assert np.all(wheels < STOPPED), wheels
        moved = np.hypot(*(np.asarray(frame.poses)[:, :2] - START[:2].T).T)
        assert np.all(moved > 0.04), moved  # it did drive


@pytest.mark.timeout(10)
def test_loop_options_are_checked() -> None:
    with pytest.raises(ValueError, match="only used with plant='emulator' or 'boards'"):
        Robotarium(number_of_robots=1, show_figure=False, time_scale=2.0)
    with pytest.raises(ValueError, match="broker, robot_ids: only used with plant='mqtt'"):
        Robotarium(
            number_of_robots=1,
            show_figure=False,
            plant="emulator",
            broker="127.0.0.1:1",
            robot_ids=["1"],
        )
    with pytest.raises(ValueError, match="needs broker='host:port'"):
        Robotarium(number_of_robots=1, show_figure=False, plant="mqtt", robot_ids=["1"])
    with pytest.raises(ValueError, match="expected a sequence of 2 robot ids"):
        Robotarium(
            number_of_robots=2, show_figure=False, plant="mqtt", broker="h:1", robot_ids=["1"]
        )
    with pytest.raises(ValueError, match="broker = 'h': expected 'host:port'"):
        Robotarium(number_of_robots=1, show_figure=False, plant="mqtt", broker="h", robot_ids=[1])
    # The broker's security options reach nidmpc.network.client.BrokerOptions, which checks them.
    for options, message in (
        ({"password": "secret"}, "a password needs a username"),
        ({"tls": True, "ca_file": "/nonexistent/ca.pem"}, "ca_file"),
        ({"port": 2}, r"broker_options\['port'\]: give it in broker='host:port'"),
        ({"colour": "red"}, "broker_options: .*colour"),
    ):
        with pytest.raises(ValueError, match=message):
            Robotarium(
                number_of_robots=1,
                show_figure=False,
                plant="mqtt",
                broker="127.0.0.1:1",
                robot_ids=["1"],
                broker_options=options,
            )
    with pytest.raises(ValueError, match="one per robot"):
        Robotarium(number_of_robots=2, show_figure=False, plant="boards", ports=["/dev/x"])
    with pytest.raises(ValueError, match="time_scale 1"):
        Robotarium(
            number_of_robots=1,
            show_figure=False,
            plant="boards",
            ports=["/dev/x"],
            tracker="h:1",
            time_scale=2.0,
        )
    with pytest.raises(ValueError, match="needs tracker"):
        Robotarium(number_of_robots=1, show_figure=False, plant="boards", ports=["/dev/x"])
    with pytest.raises(ValueError, match="expected one of"):
        Robotarium(number_of_robots=1, show_figure=False, plant="hardware")


@pytest.mark.timeout(20)
def test_the_emulator_must_serve_every_robot(emulator: EmulatorFactory) -> None:
    emu: Emulator = emulator(2, SCALE)
    with pytest.raises(ValueError, match="serves 2 robots: expected 3"):
        on_emulator(emu)


@pytest.mark.timeout(30)
def test_every_step_is_one_tick_of_the_loop(emulator: EmulatorFactory, tmp_path: Path) -> None:
    # The façade's steps are the loop's ticks (nidmpc.loop.tick.tick through the Stepper): the
    # log the Stepper writes holds, per step, the pose the script got, its command, the wheel
    # speeds rps's per-wheel clipping gives, and what the link did with them.
    emu = emulator(N, SCALE, emulator_pose_args(START))
    rng = np.random.default_rng(5)
    got, commands = [], []
    with Robotarium(
        number_of_robots=N,
        show_figure=False,
        initial_conditions=START,
        plant="emulator",
        emulator=emu,
        log_folder=tmp_path,
    ) as r:
        for _ in range(40):
            got.append(r.get_poses())
            # w up to 6 rad/s: some wheels beyond the 12.5 rad/s limit, so clipping shows.
            dxu = np.vstack((rng.uniform(-0.1, 0.1, N), rng.uniform(-6.0, 6.0, N)))
            commands.append(dxu)
            r.set_velocities(np.arange(N), dxu)
            r.step()
        iterations = r.iterations
    log = read_log(tmp_path)
    assert log.ticks == iterations == 40
    assert log.meta["source"] == "emulator" and log.meta["saturation"] == "clipped"
    clipped = 0
    for i in range(N):
        row = log.robot(i)
        np.testing.assert_array_equal(row["v"], [c[0, i] for c in commands])
        np.testing.assert_array_equal(row["w"], [c[1, i] for c in commands])
        np.testing.assert_allclose(row["x"], [g[0, i] for g in got], atol=1e-12)
        np.testing.assert_allclose(row["theta"], [g[2, i] for g in got], atol=1e-12)
        wheels = np.array([r.wheel_speeds(c[:, i : i + 1])[:, 0] for c in commands])
        np.testing.assert_allclose(row["wheel_left_cmd"], wheels[:, 0], rtol=1e-12)
        limit = r.max_wheel_velocity
        np.testing.assert_allclose(row["wheel_left"], np.clip(wheels[:, 0], -limit, limit))
        np.testing.assert_allclose(row["wheel_right"], np.clip(wheels[:, 1], -limit, limit))
        clipped += int(row["saturated"].sum())
    assert clipped > 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stops"] == ["", "", ""]


#: Emulator robot j is robot EMULATOR_IDS[j]; the script lists them in another order, so a wrong
#: mapping of ids would drive one robot with the other's commands.
EMULATOR_IDS = ["3", "12"]
SCRIPT_IDS = ["12", "3"]
MQTT_START = np.array([[-0.5, 0.4], [0.2, -0.3], [0.0, np.pi / 2]])
MQTT_GOALS = np.array([[-0.1, 0.6], [0.0, 0.2]])


@pytest.mark.timeout(60)
def test_a_script_drives_a_fleet_over_mqtt(
    emulator: EmulatorFactory, mosquitto: Mosquitto, tmp_path: Path
) -> None:
    # Robotarium(plant="mqtt") -> mosquitto -> one agent per robot -> the emulator's ptys, and
    # the emulator's tracker -> the bridge -> mosquitto -> get_poses(); time scale 1.
    placed = MQTT_START[:, [SCRIPT_IDS.index(robot_id) for robot_id in EMULATOR_IDS]]
    emu = emulator(2, 1.0, [*emulator_pose_args(placed), "--tracker-rate", "250"])
    children: list[Child] = []
    try:
        for index, robot_id in enumerate(EMULATOR_IDS):
            children.append(
                start_agent(
                    emu.devices[index], mosquitto.address, robot_id, "--profile", "gritsbot-x"
                )
            )
        host, port = emu.tracker_address
        children.append(start_bridge(f"{host}:{port}", mosquitto.address, EMULATOR_IDS))
        with emu.tracker() as truth:
            r = Robotarium(
                number_of_robots=2,
                show_figure=False,
                initial_conditions=MQTT_START,
                plant="mqtt",
                broker=mosquitto.address,
                robot_ids=SCRIPT_IDS,
                log_folder=tmp_path,
            )
            np.testing.assert_allclose(r.get_poses(), MQTT_START, atol=2e-3)  # 3 decimals
            r.set_velocities(np.arange(2), np.zeros((2, 2)))
            r.step()
            si_to_uni_dyn, uni_to_si_states = create_si_to_uni_mapping()
            controller = create_si_position_controller()
            for _ in range(90):  # 3 s
                x = r.get_poses()
                r.set_velocities(
                    np.arange(2), si_to_uni_dyn(controller(uni_to_si_states(x), MQTT_GOALS), x)
                )
                r.step()
            frame, _ = truth.wait_for_frame(1.0)
            r.call_at_scripts_end()
            # The emulator's ground truth: each robot went to its own goal, and stands still.
            true = np.asarray(frame.poses)[[EMULATOR_IDS.index(i) for i in SCRIPT_IDS]].T
            start_gap = np.hypot(*(uni_to_si_states(MQTT_START) - MQTT_GOALS))
            gap = np.hypot(*(uni_to_si_states(true) - MQTT_GOALS))
            assert np.all(gap < 0.3 * start_gap), (gap, start_gap)
            _, wheels = wheels_after(truth, frame.t, 0.5)
            assert np.all(wheels < STOPPED), wheels
        assert r.loop is not None and r.loop.closed and r.loop.stops == ["", ""]
        log = read_log(tmp_path)
        assert log.ticks == r.iterations == 91
        assert log.meta["source"] == "mqtt" and log.meta["robot_ids"] == SCRIPT_IDS
    finally:
        for child in children:
            child.stop()
