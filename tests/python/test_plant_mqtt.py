"""The network plant (nidmpc.plant.mqtt) through the real stack: the control loop publishes to
mosquitto, one agent process per robot drives the emulator's ptys, and the emulator's tracker
reaches the loop through the bridge process and mosquitto. Nothing is mocked.

The emulator runs at time scale 1: the agents' limits are real seconds.
"""

from __future__ import annotations

import argparse
import json
import math
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import nidmpc
from conftest import EmulatorFactory
from nidmpc.cli import network as commands
from nidmpc.control import ReferenceTracker
from nidmpc.driver import DriverError, Emulator, Tracker
from nidmpc.loop import ControlLoop, LoopSettings, read_log
from nidmpc.network import vizier
from nidmpc.network.client import BrokerOptions, Connection
from nidmpc.network.launch import Child, Mosquitto, start_agent, start_bridge
from nidmpc.network.wire import TRACKER_TOPIC
from nidmpc.plant.mqtt import MqttPlant

pytestmark = pytest.mark.timeout(90)

ROBOT = nidmpc.RobotProfile.gritsbot()
#: Emulator robot i is robot EMULATOR_IDS[i]; the loop lists them in another order, so a wrong
#: mapping of ids would drive one robot with the other's commands and show in the errors.
EMULATOR_IDS = ["3", "12"]
LOOP_IDS = ["12", "3"]


def _on_reference(ref: nidmpc.EllipseReference) -> list[float]:
    r, rdot = ref(0.0)
    return [float(r[0]), float(r[1]), math.atan2(float(rdot[1]), float(rdot[0]))]


@dataclass
class Stack:
    emu: Emulator
    broker: Mosquitto
    agents: dict[str, Child]
    bridge: Child
    plant: MqttPlant
    refs: list[nidmpc.EllipseReference]

    def controller(self) -> ReferenceTracker:
        return ReferenceTracker(ROBOT, self.refs, mode="static")


@pytest.fixture
def stack(emulator: EmulatorFactory, mosquitto: Mosquitto) -> Iterator[Stack]:
    # The loop's robot k follows refs[k]; it is emulator robot EMULATOR_IDS.index(LOOP_IDS[k]).
    refs = [nidmpc.EllipseReference(phase=math.pi * k) for k in range(2)]
    starts = [_on_reference(refs[LOOP_IDS.index(robot_id)]) for robot_id in EMULATOR_IDS]
    flags = ["--profile", "gritsbot", "--tracker-rate", "250"]
    for pose in starts:
        flags += ["--pose", ",".join(repr(v) for v in pose)]
    emu = emulator(2, 1.0, flags)
    agents: dict[str, Child] = {}
    bridge = None
    plant = None
    try:
        for index, robot_id in enumerate(EMULATOR_IDS):
            agents[robot_id] = start_agent(
                emu.devices[index], mosquitto.address, robot_id, "--profile", "gritsbot"
            )
        host, port = emu.tracker_address
        bridge = start_bridge(f"{host}:{port}", mosquitto.address, EMULATOR_IDS)
        plant = MqttPlant(
            BrokerOptions.parse(mosquitto.address),
            LOOP_IDS,
            ROBOT,
            broker_timeout=3.0,
            status_timeout=2.0,  # a starved shared machine answers GETs late
        ).start()
        plant.wait_ready(10.0)
        yield Stack(emu, mosquitto, agents, bridge, plant, refs)
    finally:
        if plant is not None:
            plant.close()
        if bridge is not None:
            bridge.stop()
        for child in agents.values():
            child.stop()


def _loop(stack: Stack, folder: Path, duration: float, warnings: list[str]) -> ControlLoop:
    return ControlLoop(
        stack.controller(),
        ROBOT,
        stack.plant.poses,
        stack.plant.commands,
        LoopSettings(duration=duration),
        folder,
        warn=warnings.append,
    )


def _agent_counters(plant: MqttPlant, robot_id: str) -> dict[str, Any]:
    text = vizier.get(plant.connection, f"{robot_id}/agent", timeout=0.5)
    assert text is not None
    data: dict[str, Any] = json.loads(text)
    return data


def _in_background(loop: ControlLoop) -> tuple[threading.Thread, list[Any]]:
    outcome: list[Any] = []

    def run() -> None:
        try:
            outcome.append(loop.run())
        except BaseException as exc:
            outcome.append(exc)

    thread = threading.Thread(target=run)
    thread.start()
    return thread, outcome


def test_a_fleet_tracks_its_references_over_mqtt(stack: Stack, tmp_path: Path) -> None:
    warnings: list[str] = []
    result = _loop(stack, tmp_path, 4.0, warnings).run()
    assert result.end == "completed" and result.stops == ["", ""], warnings
    ticks = LoopSettings(duration=4.0).ticks
    # Every tick ran or was skipped as missed (this machine is shared); each robot's command
    # went out in every tick that ran, bar stale poses (none expected, a few tolerated).
    assert result.summary["ticks"] + result.summary["missed"] >= ticks - 1
    for robot in result.summary["per_robot"]:
        assert robot["stale"] <= 0.05 * robot["ticks"] and robot["link_errors"] == 0, warnings
        assert robot["sent"] == robot["ticks"] - robot["stale"]
        # Near the reference (robot k on the far side of the ellipse would be 0.8 m off).
        assert robot["nid_error_mean"] < 0.05
    # Every tick's command reached the board: the agents wrote what the loop published.
    written = sum(_agent_counters(stack.plant, i)["written"] for i in EMULATOR_IDS)
    published = stack.plant.commands.published
    assert written >= 0.97 * published and published >= 2 * 0.9 * result.summary["ticks"]
    status = stack.plant.status(0)
    assert status is not None and set(status) == {"batt_volt", "charge_status"}
    assert np.all(stack.plant.poses.battery > 3.0)  # the bridge merged the agents' status in
    # The log has the latency by stage: the publications' spread and the pose's way to them.
    log = read_log(tmp_path)
    published = log.columns["sent"].reshape(log.ticks, log.robots).any(axis=1)
    send, ack = log.per_tick("send")[published], log.per_tick("ack")[published]
    assert published.sum() >= 0.9 * log.ticks
    assert np.all(np.isfinite(send)) and np.all(send >= 0.0) and np.all(ack >= 0.0)
    assert result.summary["stages_ms"]["pose_to_last_write"]["count"] >= published.sum()


def test_bad_tracker_frames_are_counted_and_ignored(stack: Stack, tmp_path: Path) -> None:
    other = Connection(BrokerOptions.parse(stack.broker.address), "noise").start()
    assert other.wait_connected(5.0)
    stop = threading.Event()
    bad = [
        b"{oops",
        b'{"3": {"x": 0, "y": 0, "theta": 0}, "3": {"x": 1, "y": 1, "theta": 1}}',
        b"{" + b" " * (300 * 1024) + b"}",
        b'{"99": {"x": 5.0, "y": 5.0, "theta": 0.0}}',
        b'{"3": {"x": NaN, "y": 0, "theta": 0}}',
    ]

    def noise() -> None:
        while not stop.wait(0.01):
            for payload in bad:
                other.publish(TRACKER_TOPIC, payload)

    thread = threading.Thread(target=noise)
    thread.start()
    try:
        warnings: list[str] = []
        result = _loop(stack, tmp_path, 3.0, warnings).run()
    finally:
        stop.set()
        thread.join()
        other.stop()
    assert result.end == "completed"
    counters = stack.plant.poses.counters
    assert counters.malformed > 50 and counters.duplicate > 50 and counters.oversized > 50
    assert counters.unknown_id > 50
    for robot in result.summary["per_robot"]:
        assert robot["nid_error_mean"] < 0.05 and robot["link_errors"] == 0


def _wheels(tracker: Tracker, after: float, until: float) -> tuple[np.ndarray, np.ndarray]:
    tracker.wait_for_frame(10.0, min_t=until)
    frames = [f for f, _ in tracker.frames() if after <= f.t <= until]
    assert frames and frames[0].t <= after + 0.05
    times = np.array([f.t for f in frames])
    peaks = np.array([[max(abs(w) for w in pair) for pair in f.wheels or ()] for f in frames])
    return times, peaks


def test_a_killed_broker_stops_every_robot_and_ends_the_run_with_an_error(
    stack: Stack, tmp_path: Path
) -> None:
    warnings: list[str] = []
    loop = _loop(stack, tmp_path, 30.0, warnings)
    with stack.emu.tracker(history=5000) as tracker:
        thread, outcome = _in_background(loop)
        time.sleep(2.0)
        stack.broker.kill()
        killed = tracker.wait_for_frame(1.0)[0].t
        times, peaks = _wheels(tracker, killed - 0.2, killed + 0.8)
        thread.join(20.0)
    assert np.all(peaks[0] > 1.0)
    moving = np.flatnonzero(np.any(peaks >= 0.05, axis=1))
    assert times[moving[-1] + 1] < killed + 0.5  # every wheel at rest within 0.5 s
    # The loop reported the lost link, then gave up after broker_timeout (3 s): an error.
    assert len(outcome) == 1 and isinstance(outcome[0], DriverError)
    assert "not back within 3 s" in str(outcome[0])
    assert any("link LinkClosed" in w for w in warnings)
    log = read_log(tmp_path / "ticks.csv")
    assert "LinkClosed" in set(log.link)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["end"].startswith("error: DriverError")


def test_a_restarted_broker_is_reconnected_and_the_run_goes_on(
    stack: Stack, tmp_path: Path
) -> None:
    warnings: list[str] = []
    loop = _loop(stack, tmp_path, 7.0, warnings)
    thread, outcome = _in_background(loop)
    time.sleep(2.0)
    stack.broker.kill()
    time.sleep(0.5)
    before = stack.plant.connection.connects
    stack.broker.start()
    thread.join(30.0)
    assert len(outcome) == 1 and not isinstance(outcome[0], BaseException), outcome
    result = outcome[0]
    assert result.end == "completed" and stack.plant.connection.connects == before + 1
    log = read_log(tmp_path / "ticks.csv")
    ticks = log.per_tick("tick")
    links = np.array(log.link).reshape(len(ticks), 2)
    lost = np.flatnonzero(np.any(links == "LinkClosed", axis=1))
    assert lost.size > 0
    # After the restart: the poses came back (bridge and plant resubscribed) and the commands
    # reach the boards again (agents resubscribed): the last second is all "ok".
    assert np.all(links[-30:] == "ok")
    assert any("back to normal" in w for w in warnings)


def test_a_killed_agent_is_marked_and_the_others_keep_going(stack: Stack, tmp_path: Path) -> None:
    warnings: list[str] = []
    loop = _loop(stack, tmp_path, 6.0, warnings)
    with stack.emu.tracker(history=5000) as tracker:
        thread, outcome = _in_background(loop)
        time.sleep(2.0)
        stack.agents["3"].kill()
        killed = tracker.wait_for_frame(1.0)[0].t
        times, peaks = _wheels(tracker, killed - 0.2, killed + 1.0)
        thread.join(20.0)
    result = outcome[0]
    assert result.end == "completed"
    dead = EMULATOR_IDS.index("3")
    alive = 1 - dead
    assert np.all(peaks[times > killed + 0.5, dead] == 0.0)  # the board's watchdog braked
    assert np.all(peaks[:, alive] > 1.0)  # the other robot kept driving
    log = read_log(tmp_path / "ticks.csv")
    links = np.array(log.link).reshape(-1, 2)
    row = LOOP_IDS.index("3")
    assert links[-1, row] == "LinkTimeout" and np.all(links[-30:, 1 - row] == "ok")
    assert any(f"robot {row}: link LinkTimeout" in w for w in warnings)
    assert result.summary["per_robot"][1 - row]["nid_error_mean"] < 0.05


def test_nidmpc_run_over_a_broker_drives_the_fleet(stack: Stack, tmp_path: Path) -> None:
    from nidmpc.cli import main

    out = tmp_path / "run"
    args = ["run", "--broker", stack.broker.address, "--robot-ids", ",".join(LOOP_IDS)]
    args += ["--profile", "gritsbot", "--controller", "static", "--duration", "2"]
    assert main([*args, "--output", str(out), "--no-figures", "--quiet"]) == 0
    meta = json.loads((out / "run.json").read_text())
    assert meta["source"] == "mqtt" and meta["robot_ids"] == LOOP_IDS
    summary = json.loads((out / "summary.json").read_text())
    assert summary["end"] == "completed" and summary["stops"] == ["", ""]
    for robot in summary["per_robot"]:
        assert robot["link_errors"] == 0 and robot["nid_error_mean"] < 0.05
    # Bad options: exit 2 with the reason.
    assert main(["run", "--broker", stack.broker.address, "--output", str(tmp_path / "x")]) == 2
    parser = argparse.ArgumentParser()
    commands.add_run_arguments(parser, parser)
    with pytest.raises(SystemExit):
        parser.parse_args(["--broker", "h:1", "--robot-ids", "3,3"])
