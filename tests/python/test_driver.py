"""The driver against the real gritsbot-sim process on real ptys (docs/protocol.md)."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import serial

from conftest import EmulatorFactory
from nidmpc.driver import Board, DriverError, LinkTimeout, ProtocolError, Tracker, UnsupportedIface
from nidmpc.driver.protocol import COUNTS_PER_REVOLUTION, Framer
from nidmpc.driver.tracker import Frame

VECTORS = json.loads(
    (Path(__file__).resolve().parents[1] / "data" / "protocol_vectors.json").read_text("ascii")
)["vectors"]
R_W, L_W = 0.016, 0.105
SCALE = 5.0  # emulated time runs this many times faster than real time in these tests


def drive(board: Board, tracker: Tracker, command: Callable[[], None], seconds: float) -> None:
    """Send ``command`` about every 50 ms (emulated) for about ``seconds`` (emulated)."""
    start, _ = tracker.wait_for_frame(2.0)
    while True:
        command()
        newest = tracker.newest()
        assert newest is not None
        if newest[0].t >= start.t + seconds:
            return
        time.sleep(0.05 / SCALE)


def settle(board: Board, tracker: Tracker) -> Frame:
    """Stop the robot and return the first frame at rest."""
    board.stop()
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        frame, _ = tracker.wait_for_frame(1.0)
        assert frame.wheels is not None
        if all(abs(w) < 1e-6 for pair in frame.wheels for w in pair):
            return frame
    raise AssertionError("the robot did not come to rest")


def speed(frame: Frame) -> float:
    assert frame.wheels is not None
    return abs(frame.wheels[0][0]) + abs(frame.wheels[0][1])


def command_interval(frames: list[Frame]) -> tuple[float, float]:
    """Bounds of how long the wheel command was in effect, from the emulator's true wheel speeds.

    The command starts between the last frame at rest and the first moving one, and ends between
    the last frame before the speed first falls and that frame. Timing it on the emulator's clock,
    not the host's, keeps the kinematics checks exact on a loaded machine.
    """
    first = next(i for i, f in enumerate(frames) if speed(f) > 0)
    fall = next(i for i in range(first + 1, len(frames)) if speed(frames[i]) < speed(frames[i - 1]))
    start_lo, start_hi = frames[first - 1].t, frames[first].t
    end_lo, end_hi = frames[fall - 1].t, frames[fall].t
    return end_lo - start_hi, end_hi - start_lo


def run(board: Board, tracker: Tracker, command: Callable[[], None], seconds: float) -> Any:
    """Drive, stop; return (pose at rest before, pose at rest after, interval bounds, frames)."""
    before, _ = tracker.wait_for_frame(2.0)
    assert speed(before) == 0
    drive(board, tracker, command, seconds)
    after = settle(board, tracker)
    frames = [f for f, _ in tracker.frames() if before.t <= f.t <= after.t]
    lo, hi = command_interval(frames)
    # Far shorter means the host stalled for 500 ms (emulated) and the watchdog fired.
    assert 0.5 * seconds <= lo <= hi <= seconds + 2.0, f"command loop stalled: {lo}..{hi} s"
    return before.poses[0], after.poses[0], (lo, hi), frames


def emulated_clock(history: list[tuple[Frame, float]]) -> Callable[[float], float]:
    """Map host ``time.monotonic()`` to emulated time, from frames' receive times.

    A frame arrives no earlier than it is published, so the smallest ``receive - t/scale`` is
    the clock offset plus the smallest delivery delay: the map never runs ahead of the emulator.
    """
    offset = min(received - frame.t / SCALE for frame, received in history)
    return lambda host: (host - offset) * SCALE


# How far emulated_clock may lag the emulator: SCALE times the smallest delivery delay of a frame
# in the history, which a loaded 2-core CI host has pushed to about 0.8 ms (4 ms emulated).
CLOCK_LAG = 0.010


def matches(expected: Any, actual: Any) -> bool:
    """Compare a reply with a vector's reply, honouring the "<float>"/"<int>"/"<bool>" wildcards."""
    if expected == "<float>":
        return isinstance(actual, float)
    if expected == "<int>":
        return isinstance(actual, int) and not isinstance(actual, bool)
    if expected == "<bool>":
        return isinstance(actual, bool)
    if isinstance(expected, dict):
        return (
            isinstance(actual, dict)
            and set(expected) == set(actual)
            and all(matches(expected[k], actual[k]) for k in expected)
        )
    if isinstance(expected, list):
        return (
            isinstance(actual, list)
            and len(expected) == len(actual)
            and all(matches(e, a) for e, a in zip(expected, actual))
        )
    return type(expected) is type(actual) and bool(expected == actual)


@pytest.mark.timeout(30)
def test_every_vector_against_the_emulator(emulator: EmulatorFactory) -> None:
    boards = {
        True: emulator(time_scale=SCALE),
        False: emulator(time_scale=SCALE, extra_args=["--no-extensions"]),
    }
    ports = {k: serial.Serial(emu.devices[0], 500000, timeout=0.5) for k, emu in boards.items()}
    try:
        for vector in VECTORS:
            extended = vector.get("board", {}).get("extensions", True)
            port = ports[extended]
            port.reset_input_buffer()
            data = bytes.fromhex(vector["request_hex"]) if "request_hex" in vector else None
            chunks = [c.encode("ascii") for c in vector.get("chunks", [])] or [
                data if data is not None else vector["request"].encode("ascii")
            ]
            for chunk in chunks:
                port.write(chunk)
                port.flush()
                time.sleep(0.002)
            wait = 1.0 / SCALE + 0.3 if vector.get("reply_after_idle") else 0.3
            framer, replies = Framer(), []
            deadline = time.monotonic() + wait
            while len(replies) < len(vector["replies"]) and time.monotonic() < deadline:
                port.timeout = max(deadline - time.monotonic(), 0.001)
                replies += [json.loads(m) for m in framer.feed(port.read(port.in_waiting or 1))]
            if not vector["replies"]:
                time.sleep(0.05)
                replies += [json.loads(m) for m in framer.feed(port.read(port.in_waiting))]
            assert len(replies) == len(vector["replies"]), vector["name"]
            for expected, actual in zip(vector["replies"], replies):
                assert matches(expected, actual), (vector["name"], expected, actual)
    finally:
        for port in ports.values():
            port.close()


@pytest.mark.timeout(20)
def test_every_iface_round_trips(emulator: EmulatorFactory) -> None:
    emu = emulator(time_scale=SCALE)
    assert emu.extensions and emu.profile == "gritsbot-x" and emu.time_scale == SCALE
    with emu.board(timeout=1.0) as board:
        battery = board.read_battery()
        assert 3.3 <= battery <= 4.2
        assert board.read_charge_status() is False
        assert board.read_bus_voltage() == pytest.approx(1000 * battery, abs=5.0)
        current = board.read_bus_current()
        assert current >= 150.0
        assert board.read_power() == pytest.approx(battery * current, rel=0.02)
        assert board.read_encoders() == (0, 0)
        assert board.supports_extensions() is True
        board.set_motor(0.0, 0.0)
        board.set_wheels(0.0, 0.0)
        board.set_leds(left=[255, 0, 0], right=[0, 0, 255])
        tx = board.transaction()
        indices = [
            tx.read_battery(),
            tx.read_charge_status(),
            tx.read_bus_voltage(),
            tx.read_bus_current(),
            tx.read_power(),
            tx.read_encoders(),
            tx.set_motor(0.0, 0.0),
            *tx.set_leds(left=[1, 2, 3]),
        ]
        values = tx.send()
        assert len(values) == len(indices) == 8
        assert isinstance(values[0], float) and values[1] is False and values[5] == (0, 0)
        assert values[6:] == [None, None]


@pytest.mark.timeout(20)
def test_wheels_move_the_robot_as_the_kinematics_predict(emulator: EmulatorFactory) -> None:
    emu = emulator(time_scale=SCALE)
    with emu.board(timeout=1.0) as board, emu.tracker(history=5000) as tracker:
        start, end, (lo, hi), frames = run(board, tracker, lambda: board.set_wheels(5.0, 5.0), 1.0)
        counts = board.read_encoders()
    assert max(speed(f) for f in frames) == pytest.approx(10.0, abs=1e-5)
    # The first-order lag delays the start and the stop alike, so the distance is that of the
    # command's duration at 5 rad/s; 1e-4 m covers the tracker's 6-decimal rounding.
    distance = end[0] - start[0]
    assert 5.0 * R_W * lo - 1e-4 <= distance <= 5.0 * R_W * hi + 1e-4
    assert distance == pytest.approx(5.0 * R_W * 1.0, rel=0.5)
    assert abs(end[1] - start[1]) < 1e-9 and abs(end[2] - start[2]) < 1e-9
    expected_counts = distance / R_W * COUNTS_PER_REVOLUTION / (2 * math.pi)
    assert counts[0] == counts[1] == pytest.approx(expected_counts, abs=2)


@pytest.mark.timeout(20)
def test_motor_moves_and_turns_as_the_kinematics_predict(emulator: EmulatorFactory) -> None:
    emu = emulator(time_scale=SCALE)
    v, w = 0.05, 0.5
    with emu.board(timeout=1.0) as board, emu.tracker(history=5000) as tracker:
        start, end, (lo, hi), frames = run(board, tracker, lambda: board.set_motor(v, w), 1.0)
    steady = max(frames, key=speed)
    assert steady.wheels is not None
    left, right = steady.wheels[0]
    assert right == pytest.approx((v + w * L_W / 2) / R_W, rel=1e-5)
    assert left == pytest.approx((v - w * L_W / 2) / R_W, rel=1e-5)
    turned = end[2] - start[2]
    assert w * lo - 1e-5 <= turned <= w * hi + 1e-5
    chord = math.dist(end[:2], start[:2])
    assert chord == pytest.approx(2 * (v / w) * math.sin(turned / 2), abs=1e-5)


@pytest.mark.timeout(20)
def test_watchdog_stops_the_robot_and_reads_do_not_keep_it_alive(
    emulator: EmulatorFactory,
) -> None:
    emu = emulator(time_scale=SCALE)
    with emu.board(timeout=1.0) as board, emu.tracker(history=5000) as tracker:
        drive(board, tracker, lambda: board.set_wheels(5.0, 5.0), 0.3)
        sent = time.monotonic()
        board.set_wheels(5.0, 5.0)
        replied = time.monotonic()
        reads = 0
        newest = tracker.newest()
        assert newest is not None
        until = newest[0].t + 1.0
        while tracker.wait_for_frame(1.0)[0].t < until:
            assert board.read_battery() > 3.0  # reads keep coming; the watchdog must still fire
            reads += 1
        history = tracker.frames()
    clock = emulated_clock(history)
    # The last write was served between these emulated times (5 ms for the delivery delay; the
    # map from host time may lag by CLOCK_LAG).
    write_lo, write_hi = clock(sent), clock(replied) + 0.005 + CLOCK_LAG
    frames = [f for f, _ in history if f.t >= write_lo]
    stopped = next(f for f in frames if f.wheels is not None and f.wheels[0] == (0.0, 0.0))
    assert all(speed(f) > 5.0 for f in frames if f.t < stopped.t)
    # At rest 500 ms (emulated) after the last write; frames come every 10 ms.
    assert write_lo + 0.5 <= stopped.t <= write_hi + 0.5 + 0.011
    assert reads >= 5


@pytest.mark.timeout(20)
def test_unextended_board_is_driven_with_motor_only(emulator: EmulatorFactory) -> None:
    emu = emulator(time_scale=SCALE, extra_args=["--no-extensions"])
    assert emu.extensions is False
    with emu.board(timeout=1.0) as board, emu.tracker(history=5000) as tracker:
        assert board.supports_extensions() is False
        with pytest.raises(UnsupportedIface):
            board.read_encoders()
        start, end, (lo, hi), frames = run(board, tracker, lambda: board.set_wheels(5.0, 3.0), 1.0)
    steady = max(frames, key=speed)
    assert steady.wheels is not None and steady.wheels[0] == pytest.approx((5.0, 3.0), rel=1e-5)
    w = R_W * (3.0 - 5.0) / L_W
    assert w * hi - 1e-5 <= end[2] - start[2] <= w * lo + 1e-5


def _fault_run(board: Board, count: int) -> tuple[int, list[type[BaseException]]]:
    successes, failures = 0, []
    for _ in range(count):
        try:
            assert board.read_charge_status() is False
            successes += 1
        except DriverError as exc:
            failures.append(type(exc))
    return successes, failures


@pytest.mark.timeout(30)
@pytest.mark.parametrize("flag", ["--drop-rate", "--corrupt-rate"])
def test_damaged_replies_give_errors_and_the_driver_recovers(
    emulator: EmulatorFactory, flag: str
) -> None:
    emu = emulator(time_scale=SCALE, extra_args=[flag, "0.03", "--seed", "7"])
    board = emu.board(timeout=0.05, retries=0)
    successes, failures = _fault_run(board, 40)
    assert successes >= 3 and len(failures) >= 3, (successes, failures)
    assert set(failures) <= {ProtocolError, LinkTimeout, UnsupportedIface}
    board.retries = 25
    assert _fault_run(board, 10) == (10, [])
    board.close()


@pytest.mark.timeout(20)
def test_delayed_replies_time_out_then_recover(emulator: EmulatorFactory) -> None:
    emu = emulator(time_scale=SCALE, extra_args=["--reply-delay", "0.8"])
    delay = emu.real_seconds(0.8)
    board = emu.board(timeout=delay / 4)
    start = time.monotonic()
    with pytest.raises(LinkTimeout):
        board.read_charge_status()
    assert time.monotonic() - start < delay
    time.sleep(delay)  # the late reply arrives now; the next transaction must discard it
    start = time.monotonic()
    assert board.read_battery(timeout=4 * delay) > 3.0
    assert time.monotonic() - start >= delay * 0.9
    board.timeout = 4 * delay
    assert board.read_charge_status() is False
    board.close()


@pytest.mark.timeout(20)
def test_board_that_stops_answering_times_out(emulator: EmulatorFactory) -> None:
    emu = emulator(time_scale=SCALE, extra_args=["--stop-answering-after", "0.8"])
    board = emu.board(timeout=0.05, retries=2)
    assert board.read_charge_status() is False
    emu.sleep(1.0)
    start = time.monotonic()
    with pytest.raises(LinkTimeout, match="no complete reply"):
        board.read_charge_status()
    assert 0.15 <= time.monotonic() - start < 1.0
    board.close()


@pytest.mark.timeout(20)
def test_closed_link_is_reopened(emulator: EmulatorFactory) -> None:
    emu = emulator(
        time_scale=SCALE, extra_args=["--close-link-after", "1.0", "--reopen-after", "0.2"]
    )
    first = emu.devices[0]
    with emu.board(timeout=0.2) as board, emu.tracker(history=5000) as tracker:
        deadline = time.monotonic() + 5.0
        while board.reopen_count == 0 and time.monotonic() < deadline:
            assert board.read_charge_status() is False
            time.sleep(0.01)
        assert board.reopen_count == 1
        assert board.port == emu.devices[0]
        assert emu.events == [{"event": "reopened", "robot": 0, "device": emu.devices[0]}]
        start, end, (lo, _), _ = run(board, tracker, lambda: board.set_wheels(5.0, 5.0), 0.5)
        assert end[0] - start[0] >= 5.0 * R_W * lo - 1e-4
    assert first  # the old device was valid at start


@pytest.mark.timeout(20)
def test_tracker_reports_failure_when_the_feed_ends(emulator: EmulatorFactory) -> None:
    emu = emulator(time_scale=SCALE, extra_args=["--pose", "0.1,0.2,0.3"])
    with emu.tracker() as tracker:
        frame, received = tracker.wait_for_frame(2.0)
        assert frame.poses[0] == pytest.approx((0.1, 0.2, 0.3))
        assert received <= time.monotonic()
        later, _ = tracker.wait_for_frame(2.0, min_t=frame.t + 0.5)
        assert later.t >= frame.t + 0.5 and later.seq > frame.seq
        emu.stop()
        deadline = time.monotonic() + 3.0
        with pytest.raises(DriverError, match="tracker"):
            while time.monotonic() < deadline:
                tracker.newest()
                time.sleep(0.01)


@pytest.mark.timeout(30)
def test_emulator_exits_when_its_launcher_is_killed(gritsbot_sim: str) -> None:
    import os
    import signal
    import subprocess
    import sys

    launcher = (
        "import sys, time\n"
        "from nidmpc.driver.emulator import Emulator\n"
        "emulator = Emulator(robots=1).start()\n"
        "print(emulator.pid, flush=True)\n"
        "time.sleep(60)\n"
    )
    env = {**os.environ, "NIDMPC_GRITSBOT_SIM": gritsbot_sim}
    process = subprocess.Popen(
        [sys.executable, "-c", launcher], stdout=subprocess.PIPE, text=True, env=env
    )
    assert process.stdout is not None
    emulator_pid = int(process.stdout.readline())
    assert _running(emulator_pid)
    process.send_signal(signal.SIGKILL)
    process.wait()
    process.stdout.close()
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        if not _running(emulator_pid):
            return
        time.sleep(0.05)
    os.kill(emulator_pid, signal.SIGKILL)
    pytest.fail("gritsbot-sim outlived its SIGKILLed launcher by more than 5 s")


def _running(pid: int) -> bool:
    """True while process pid exists and is not a zombie (an orphan's reaper may be slow)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"
