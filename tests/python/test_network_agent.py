"""The robot-side agent (nidmpc.network.agent) as a process: real mosquitto, the emulator's ptys.

Wheel speeds are the emulator's ground truth (its tracker feed), in emulated seconds; the
emulator runs at time scale 1 so the agent's timeouts (real seconds) compare directly.
"""

from __future__ import annotations

import json
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import EmulatorFactory
from nidmpc.driver import Emulator, Tracker
from nidmpc.network import vizier
from nidmpc.network.client import BrokerOptions, Connection
from nidmpc.network.launch import Child, Mosquitto, start_agent
from nidmpc.network.wire import command_topic, encode_command

pytestmark = pytest.mark.timeout(60)


@pytest.fixture
def client(mosquitto: Mosquitto) -> Iterator[Connection]:
    """A test client on the broker (a stand-in for the host: it publishes commands)."""
    connection = Connection(BrokerOptions.parse(mosquitto.address), "test").start()
    assert connection.wait_connected(5.0)
    yield connection
    connection.stop()


@pytest.fixture
def agents() -> Iterator[list[Child]]:
    started: list[Child] = []
    yield started
    for child in started:
        child.stop()


def _start(agents: list[Child], emu: Emulator, broker: str, ids: list[str], *extra: str) -> None:
    for index, robot_id in enumerate(ids):
        agents.append(start_agent(emu.devices[index], broker, robot_id, *extra))


def _peaks(tracker: Tracker, after: float, until: float) -> tuple[np.ndarray, np.ndarray]:
    """Emulated times and each robot's largest |wheel speed| (frames, robots)."""
    tracker.wait_for_frame(10.0, min_t=until)
    frames = [f for f, _ in tracker.frames() if after <= f.t <= until]
    assert frames and frames[0].t <= after + 0.05
    times = np.array([f.t for f in frames])
    peaks = np.array([[max(abs(w) for w in pair) for pair in f.wheels or ()] for f in frames])
    return times, peaks


def _drive(client: Connection, robot_id: str, v: float, w: float, seconds: float) -> int:
    """Publish ``(v, w)`` at about 30 Hz for ``seconds`` (at least once); how many were sent."""
    end = time.monotonic() + seconds
    sent = 0
    while True:
        assert client.publish(command_topic(robot_id), encode_command(v, w))
        sent += 1
        if time.monotonic() >= end:
            return sent
        time.sleep(0.033)


def _counters(client: Connection, robot_id: str) -> dict[str, Any]:
    text = vizier.get(client, f"{robot_id}/agent", timeout=0.5)
    assert text is not None, f"agent {robot_id} did not answer"
    data: dict[str, Any] = json.loads(text)
    return data


def _wait_counters(client: Connection, robot_id: str, key: str, value: int) -> dict[str, Any]:
    deadline = time.monotonic() + 3.0
    while True:
        data = _counters(client, robot_id)
        if data["commands"][key] >= value or time.monotonic() > deadline:
            return data
        time.sleep(0.2)


def test_commands_reach_the_board_and_stop_it_when_they_stop(
    emulator: EmulatorFactory, mosquitto: Mosquitto, client: Connection, agents: list[Child]
) -> None:
    emu = emulator(1, 1.0)
    _start(agents, emu, mosquitto.address, ["5"])
    with emu.tracker(history=2000) as tracker:
        sent = _drive(client, "5", 0.1, 0.0, 1.0)
        last = tracker.wait_for_frame(1.0)[0].t
        times, peaks = _peaks(tracker, last - 0.3, last + 0.9)
    # 0.1 m/s on r_w = 0.016 m: both wheels at 6.25 rad/s while commanded.
    assert np.all(np.abs(peaks[times < last, 0] - 6.25) < 0.3)
    # Stopped by the agent 0.3 s after the last command, not by the watchdog at 0.5 s, which
    # would hold full speed until then: below 10 % by 0.48 s, at rest by 0.9 s.
    assert np.all(peaks[times > last + 0.48, 0] < 0.625)
    assert peaks[-1, 0] < 0.05
    status = json.loads(vizier.get(client, "5/status", timeout=0.5) or "null")
    assert set(status) == {"batt_volt", "charge_status"} and status["batt_volt"] > 3.0
    counters = _counters(client, "5")
    # Every command arrived; each was written or replaced by a newer one within 16 ms.
    assert counters["commands"]["accepted"] == sent
    assert counters["written"] + counters["superseded"] == sent and counters["written"] > 0.8 * sent
    assert counters["stops"].get("no command for 0.3 s") == 1


@pytest.mark.parametrize(
    "payload",
    [b'{"v": 1e400, "w": 0.0}', b'{"v": 0.1, "w": 100.0}', b'{"v": "fast", "w": 0}'],
)
def test_a_non_finite_or_out_of_range_command_stops_the_robot(
    emulator: EmulatorFactory,
    mosquitto: Mosquitto,
    client: Connection,
    agents: list[Child],
    payload: bytes,
) -> None:
    emu = emulator(1, 1.0)
    _start(agents, emu, mosquitto.address, ["5"])
    with emu.tracker(history=2000) as tracker:
        _drive(client, "5", 0.1, 0.0, 0.6)
        client.publish(command_topic("5"), payload)  # the last message: nothing follows it
        refused = tracker.wait_for_frame(1.0)[0].t
        times, peaks = _peaks(tracker, refused - 0.2, refused + 0.35)
    assert peaks[0, 0] > 5.0
    # Stopped at once (the lag model: below 10 % within 0.15 s), long before any timeout.
    assert np.all(peaks[times > refused + 0.15, 0] < 0.625)
    counters = _counters(client, "5")
    assert counters["commands"]["invalid"] == 1 and counters["stops"]["refused command"] == 1
    agents[0].stop()
    log = "".join(agents[0].stderr_lines)
    assert "robot 5: refused command" in log and "robot stopped" in log


def test_malformed_oversized_duplicated_and_unknown_id_messages_are_counted_and_ignored(
    emulator: EmulatorFactory, mosquitto: Mosquitto, client: Connection, agents: list[Child]
) -> None:
    emu = emulator(2, 1.0)
    _start(agents, emu, mosquitto.address, ["5", "6"])
    with emu.tracker(history=2000) as tracker:
        bad = [
            b"{not json",
            b"\xff\xfe\x00",
            b'{"v": 0.1, "w": 0.0, "v": 0.2}',
            b'{"v": 0.0, "w": 0.0, "x": "' + b"y" * 5000 + b'"}',
            b"",
        ]
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            client.publish(command_topic("5"), encode_command(0.1, 0.0))
            for payload in bad:
                client.publish(command_topic("5"), payload)
            client.publish(command_topic("77"), encode_command(0.2, 0.0))  # nobody's robot
            client.publish("5/requests", b'{"id": 3, "method": "GET"}')
            time.sleep(0.033)
        now = tracker.wait_for_frame(1.0)[0].t
        _times, peaks = _peaks(tracker, now - 0.5, now)
    # Robot 5 follows its good commands; robot 6 never moved.
    assert np.all(np.abs(peaks[:, 0] - 6.25) < 0.3)
    assert np.all(peaks[:, 1] == 0.0)
    counters = _wait_counters(client, "5", "malformed", 40)
    assert counters["commands"]["malformed"] >= 40  # not JSON, bad UTF-8, empty
    assert counters["commands"]["duplicate"] >= 20
    assert counters["commands"]["oversized"] >= 20
    assert counters["commands"]["accepted"] >= 20
    assert _counters(client, "6")["commands"]["accepted"] == 0
    assert all(child.running for child in agents)


def test_a_second_publisher_on_a_command_topic_the_last_writer_wins(
    emulator: EmulatorFactory, mosquitto: Mosquitto, client: Connection, agents: list[Child]
) -> None:
    emu = emulator(1, 1.0)
    _start(agents, emu, mosquitto.address, ["5"])
    other = Connection(BrokerOptions.parse(mosquitto.address), "intruder").start()
    try:
        assert other.wait_connected(5.0)
        with emu.tracker(history=2000) as tracker:
            _drive(client, "5", 0.1, 0.0, 0.5)
            _drive(other, "5", -0.1, 0.0, 0.5)
            switched = tracker.wait_for_frame(1.0)[0].t
            _drive(client, "5", 0.1, 0.0, 0.5)
            back = tracker.wait_for_frame(1.0)[0].t
            frames = [f for f, _ in tracker.frames() if switched - 1.0 <= f.t <= back]
    finally:
        other.stop()
    left = {round(f.t, 2): f.wheels[0][0] for f in frames if f.wheels}
    # Each phase ends at the speed its last writer asked for: forward, backward, forward.
    speed_at = lambda t: left[min(left, key=lambda s: abs(s - t))]  # noqa: E731
    assert speed_at(switched - 0.55) == pytest.approx(6.25, abs=0.3)
    assert speed_at(switched) == pytest.approx(-6.25, abs=0.3)
    assert speed_at(back) == pytest.approx(6.25, abs=0.3)


def test_the_agent_stops_its_robot_when_the_broker_dies(
    emulator: EmulatorFactory, mosquitto: Mosquitto, client: Connection, agents: list[Child]
) -> None:
    emu = emulator(2, 1.0)
    _start(agents, emu, mosquitto.address, ["5", "6"], "--command-timeout", "5")
    with emu.tracker(history=3000) as tracker:
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            for robot_id in ("5", "6"):
                client.publish(command_topic(robot_id), encode_command(0.1, 0.5))
            time.sleep(0.033)
        # A stale command stays on the board otherwise: the timeout is 5 s, the watchdog 0.5 s.
        mosquitto.kill()
        killed = tracker.wait_for_frame(1.0)[0].t
        times, peaks = _peaks(tracker, killed - 0.2, killed + 0.6)
        assert np.all(peaks[0] > 5.0)
        stopped = times[np.flatnonzero(np.any(peaks >= 0.05, axis=1))[-1] + 1]
        assert stopped < killed + 0.5
        # Restarted on the same port: the agents reconnect and resubscribe by themselves.
        mosquitto.start()
        assert client.wait_connected(10.0)
        deadline = time.monotonic() + 10.0
        moving = False
        while time.monotonic() < deadline and not moving:
            for robot_id in ("5", "6"):
                client.publish(command_topic(robot_id), encode_command(0.1, 0.0))
            time.sleep(0.033)
            frame = tracker.newest()
            moving = frame is not None and all(
                abs(pair[0] - 6.25) < 0.3 for pair in frame[0].wheels or ()
            )
        assert moving, "the agents did not take commands after the broker came back"
    assert all(child.running for child in agents)


def test_a_killed_agent_leaves_its_robot_to_the_board_watchdog(
    emulator: EmulatorFactory, mosquitto: Mosquitto, client: Connection, agents: list[Child]
) -> None:
    emu = emulator(1, 1.0)
    _start(agents, emu, mosquitto.address, ["5"])
    with emu.tracker(history=2000) as tracker:
        _drive(client, "5", 0.1, 0.0, 0.6)
        agents[0].kill()
        killed = tracker.wait_for_frame(1.0)[0].t
        times, peaks = _peaks(tracker, killed - 0.1, killed + 0.7)
    # The board keeps its last command until its 500 ms watchdog brakes (at once).
    assert peaks[0, 0] > 5.0
    assert np.all(peaks[times > killed + 0.5, 0] == 0.0)


def _cpu_seconds(pid: int) -> float:
    """User and system CPU time of process ``pid`` so far (s), from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_agents_wait_out_a_broker_outage_idle_and_end_at_once_on_sigterm(
    emulator: EmulatorFactory, mosquitto: Mosquitto, client: Connection, agents: list[Child]
) -> None:
    emu = emulator(3, 1.0)
    ids = ["5", "6", "7"]
    _start(agents, emu, mosquitto.address, ids, "--command-timeout", "5")
    with emu.tracker() as tracker:
        end = time.monotonic() + 0.6
        while time.monotonic() < end:
            for robot_id in ids:
                client.publish(command_topic(robot_id), encode_command(0.1, 0.0))
            time.sleep(0.033)
        frame = tracker.wait_for_frame(1.0)[0]
    assert frame.wheels is not None and len(frame.wheels) == 3
    assert all(min(abs(w) for w in pair) > 5.0 for pair in frame.wheels)  # all driving
    mosquitto.kill()
    time.sleep(1.0)  # the agents see the loss and stop their robots
    before = [_cpu_seconds(child.process.pid) for child in agents]
    time.sleep(2.0)
    used = [_cpu_seconds(child.process.pid) - b for child, b in zip(agents, before, strict=True)]
    # Waiting for the broker is idle: a few status reads a second, not a spin on a core.
    assert max(used) < 0.2, used
    for child in agents:
        start = time.monotonic()
        child.process.send_signal(signal.SIGTERM)
        # Its handler once deadlocked on the lock of the Event the agent was waiting on.
        assert child.process.wait(timeout=3.0) == 0
        assert time.monotonic() - start < 2.0
    with emu.tracker() as tracker:
        frame = tracker.wait_for_frame(5.0)[0]
    assert frame.wheels is not None and len(frame.wheels) == 3
    assert all(max(abs(w) for w in pair) == 0.0 for pair in frame.wheels or ())
