"""The driver against the real gritsbot-sim process on real ptys (docs/protocol.md), on each of
the three board variants the emulator reproduces (GRITSbot X, X3, GTernal)."""

from __future__ import annotations

import json
import math
import re
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pytest
import serial

from conftest import EmulatorFactory
from nidmpc.driver import (
    PROFILES,
    Board,
    DriverError,
    Emulator,
    LinkClosed,
    LinkTimeout,
    ProtocolError,
    StillDriving,
    Tracker,
    UnsupportedIface,
)
from nidmpc.driver.board import STOP_REST, STOP_SETTLE
from nidmpc.driver.emulator import BOARDS
from nidmpc.driver.protocol import Framer
from nidmpc.driver.tracker import Frame

VECTORS = json.loads(
    (Path(__file__).resolve().parents[1] / "data" / "protocol_vectors.json").read_text("ascii")
)["vectors"]
R_W = 0.016
SCALE = 5.0  # emulated time runs this many times faster than real time in these tests
BOOT = 0.2  # emulated boot silence in these tests (a real board's is 2.6 to 5.1 s)
COUNTS = {"gritsbot-x": 28 * 100.37, "gritsbot-x3": 28 * 100.37, "gternal": 28 * 100.0}
# The wheel loop's delay at the start of a command (the X/X3 prefilter's time constant, about
# that of the GTernal's PID), not made up at the stop, where a board brakes or coasts faster.
START_LAG = 0.08


class Variant:
    """The emulator on one board variant: ``start(...)`` runs it and waits out its boot."""

    def __init__(self, name: str, factory: EmulatorFactory) -> None:
        self.name = name
        self.factory = factory
        self.l_w = PROFILES["gternal" if name == "gternal" else "gritsbot-x"].l_w
        self.counts_per_rev = COUNTS[name]

    def start(
        self, extensions: bool = False, extra_args: Sequence[str] = (), scale: float = SCALE
    ) -> Emulator:
        emu = self.factory(
            time_scale=scale,
            extra_args=extra_args,
            board=self.name,
            extensions=extensions,
            boot_time=BOOT,
        )
        assert emu.board_variant == self.name and emu.boot_time == BOOT
        emu.sleep(BOOT + 0.05)
        return emu


@pytest.fixture(params=BOARDS)
def variant(request: pytest.FixtureRequest, emulator: EmulatorFactory) -> Variant:
    """Each test that takes it runs once per board variant."""
    return Variant(str(request.param), emulator)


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
    """Compare a reply with a vector's reply, honouring the "<number>"/"<float>"/"<int>"/"<bool>"
    wildcards."""
    if expected == "<number>":
        return isinstance(actual, (int, float)) and not isinstance(actual, bool)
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


@pytest.mark.timeout(60)
def test_every_vector_against_the_emulator(variant: Variant) -> None:
    boards = {extended: variant.start(extensions=extended) for extended in (False, True)}
    ports = {k: serial.Serial(emu.devices[0], 500000, timeout=0.5) for k, emu in boards.items()}
    # A vector that needs a board that has served nothing yet is checked by the C++ tests.
    vectors = [
        v
        for v in VECTORS
        if variant.name in v.get("board", {}).get("variants", BOARDS) and not v.get("fresh_board")
    ]
    assert len(vectors) >= 40
    try:
        for vector in vectors:
            port = ports[vector.get("board", {}).get("extensions", False)]
            port.reset_input_buffer()
            data = bytes.fromhex(vector["request_hex"]) if "request_hex" in vector else None
            chunks = [c.encode("ascii") for c in vector.get("chunks", [])] or [
                data if data is not None else vector["request"].encode("ascii")
            ]
            for chunk in chunks:
                port.write(chunk)
                port.flush()
                # Long enough for the emulator to read each chunk on its own (a UART board
                # clears what one read leaves), far shorter than the 1 s Stream timeout.
                time.sleep(0.02)
            wait = 1.0 / SCALE + 0.3 if vector.get("reply_after_idle") else 0.3
            framer, replies = Framer(), []
            deadline = time.monotonic() + wait
            while len(replies) < len(vector["replies"]) and time.monotonic() < deadline:
                port.timeout = max(deadline - time.monotonic(), 0.001)
                replies += [json.loads(m) for m in framer.feed(port.read(port.in_waiting or 1))]
            time.sleep(0.05)  # nothing more may come
            replies += [json.loads(m) for m in framer.feed(port.read(port.in_waiting))]
            assert len(replies) == len(vector["replies"]), (vector["name"], replies)
            for expected, actual in zip(vector["replies"], replies):
                assert matches(expected, actual), (vector["name"], expected, actual)
    finally:
        for port in ports.values():
            port.close()


@pytest.mark.timeout(20)
def test_every_iface_round_trips(variant: Variant) -> None:
    emu = variant.start(extensions=True)
    assert emu.extensions and emu.time_scale == SCALE
    assert emu.profile == ("gternal" if variant.name == "gternal" else "gritsbot-x")
    ina = variant.name != "gritsbot-x"  # the X3 and the GTernal have an INA260
    with emu.board(timeout=1.0) as board:
        battery = board.read_battery()
        assert 3.3 <= battery <= 4.2
        assert board.read_charge_status() is False
        if ina:
            assert board.read_bus_voltage() == pytest.approx(1000 * battery, abs=10.0)
            current = board.read_bus_current()
            assert current >= 150.0
            assert board.read_power() == pytest.approx(battery * current, abs=15.0)
        else:
            with pytest.raises(UnsupportedIface):
                board.read_bus_voltage()
        assert board.read_encoders() == (0, 0)
        assert board.supports_extensions() is True
        board.set_motor(0.0, 0.0)
        board.set_wheels(0.0, 0.0)
        board.set_leds(left=[255, 0, 0], right=[0, 0, 255])
        tx = board.transaction()
        indices = [
            tx.read_battery(),
            tx.read_charge_status(),
            tx.read_encoders(),
            tx.set_motor(0.0, 0.0),
            *tx.set_leds(left=[1, 2, 3]),
        ]
        if ina:
            indices += [tx.read_bus_voltage(), tx.read_bus_current(), tx.read_power()]
        values = tx.send()
        assert len(values) == len(indices)
        assert isinstance(values[0], float) and values[1] is False and values[2] == (0, 0)
        assert values[3:5] == [None, None]
        if ina:
            assert all(isinstance(v, float) for v in values[5:])


@pytest.mark.timeout(20)
def test_wheels_move_the_robot_as_the_kinematics_predict(variant: Variant) -> None:
    emu = variant.start(extensions=True)
    with emu.board(timeout=1.0) as board, emu.tracker(history=5000) as tracker:
        start, end, (lo, hi), frames = run(board, tracker, lambda: board.set_wheels(5.0, 5.0), 1.0)
        counts = board.read_encoders()
    assert max(speed(f) for f in frames) == pytest.approx(10.0, abs=1e-5)
    # The distance is that of the command's duration at 5 rad/s, less the wheel loop's delay at
    # the start; 1e-4 m covers the tracker's 6-decimal rounding.
    distance = end[0] - start[0]
    assert 5.0 * R_W * (lo - START_LAG) - 1e-4 <= distance <= 5.0 * R_W * hi + 1e-4
    assert distance == pytest.approx(5.0 * R_W * 1.0, rel=0.5)
    assert abs(end[1] - start[1]) < 1e-9 and abs(end[2] - start[2]) < 1e-9
    expected_counts = distance / R_W * variant.counts_per_rev / (2 * math.pi)
    assert counts[0] == counts[1] == pytest.approx(expected_counts, abs=2)


@pytest.mark.timeout(20)
def test_motor_moves_and_turns_as_the_kinematics_predict(variant: Variant) -> None:
    emu = variant.start()
    v, w, l_w = 0.05, 0.5, variant.l_w
    with emu.board(timeout=1.0) as board, emu.tracker(history=5000) as tracker:
        start, end, (lo, hi), frames = run(board, tracker, lambda: board.set_motor(v, w), 1.0)
    steady = max(frames, key=speed)
    assert steady.wheels is not None
    left, right = steady.wheels[0]
    assert right == pytest.approx((v + w * l_w / 2) / R_W, rel=1e-5)
    assert left == pytest.approx((v - w * l_w / 2) / R_W, rel=1e-5)
    turned = end[2] - start[2]
    assert w * (lo - START_LAG) - 1e-5 <= turned <= w * hi + 1e-5
    chord = math.dist(end[:2], start[:2])
    # An arc of constant curvature, up to the start and stop transients (the wheels' slew).
    assert chord == pytest.approx(2 * (v / w) * math.sin(turned / 2), rel=0.01)


@pytest.mark.timeout(20)
def test_watchdog_stops_the_robot_and_reads_do_not_keep_it_alive(variant: Variant) -> None:
    emu = variant.start()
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
    # At rest 500 ms (emulated) after the last write: every frame from then on (a loaded host's
    # emulator may skip frames, so the first frame at rest can come later) shows the wheels at
    # rest, every frame before it shows them driving.
    assert write_lo + 0.5 <= stopped.t
    assert all(speed(f) == 0.0 for f in frames if f.t > write_hi + 0.5)
    assert any(write_hi + 0.5 < f.t < write_hi + 0.6 for f in frames)
    assert reads >= 5


@pytest.mark.timeout(20)
def test_stop_on_an_extended_board_returns_with_the_wheels_at_rest(variant: Variant) -> None:
    # A coasting wheel (X3, GTernal) still turns when the zero is acknowledged; stop() reads the
    # encoders back until it is at rest, so the emulator's ground truth shows it at rest then.
    emu = variant.start(extensions=True)
    with emu.board(timeout=1.0) as board, emu.tracker(history=5000) as tracker:
        drive(board, tracker, lambda: board.set_wheels(8.0, -8.0), 0.3)
        board.stop()
        returned = time.monotonic()
        after = [f for f, received in tracker.frames() if received > returned]
        while not after:
            frame, received = tracker.wait_for_frame(1.0)
            if received > returned:
                after = [frame]
    assert after[0].wheels is not None
    assert max(abs(w) for w in after[0].wheels[0]) <= STOP_REST


@pytest.mark.timeout(20)
def test_stop_of_a_board_that_ignores_motion_fails_loudly(variant: Variant) -> None:
    # From 0.6 s on the board acknowledges every write but keeps its set-points: the acknowledged
    # stop does not stop it, which only the encoder read-back can see. In real time, so that a
    # stalled host cannot let the watchdog stop the robot before the fault begins.
    emu = variant.start(extensions=True, extra_args=["--ignore-motion-after", "0.6"], scale=1.0)
    with emu.board(timeout=1.0) as board, emu.tracker(history=5000) as tracker:
        drive(board, tracker, lambda: board.set_wheels(5.0, 5.0), 0.5)
        while tracker.wait_for_frame(1.0)[0].t < 0.65:
            board.set_wheels(5.0, 5.0)
        began = time.monotonic()
        with pytest.raises(StillDriving, match=r"still turn 1 s later \(left ") as raised:
            board.stop()
        took = time.monotonic() - began
        failed, _ = tracker.wait_for_frame(1.0)
        assert failed.wheels is not None and failed.wheels[0] == pytest.approx((5.0, 5.0))
        # No more writes after the failed stop: the watchdog stops the robot 0.5 s later.
        while tracker.wait_for_frame(1.0)[0].t < failed.t + 0.6:
            pass
        rest, _ = tracker.wait_for_frame(1.0)
        board.close()
    assert STOP_SETTLE <= took <= STOP_SETTLE + 1.0
    # The speeds read back are the wheels' (5 rad/s), to the timing of the two reads.
    reported = re.findall(r"(left|right) ([-0-9.]+) rad/s", str(raised.value))
    assert [float(value) for _, value in reported] == pytest.approx([5.0, 5.0], rel=0.05)
    assert rest.wheels is not None and rest.wheels[0] == (0.0, 0.0)


@pytest.mark.timeout(20)
def test_a_usb_board_with_dtr_low_drives_silently_and_the_stop_still_stops_it(
    emulator: EmulatorFactory,
) -> None:
    # From 1 s (emulated) the GRITSbot X sees DTR low: it serves every request, answers none.
    emu = Variant("gritsbot-x", emulator).start(extra_args=["--dtr-low-after", "1.0"])
    with emu.tracker(history=5000) as tracker:
        board = emu.board(timeout=0.1)
        drive(board, tracker, lambda: board.set_motor(0.1, 0.0), 0.3)
        while tracker.wait_for_frame(1.0)[0].t < 0.8:
            board.set_motor(0.1, 0.0)
        while tracker.wait_for_frame(1.0)[0].t < 1.05:
            pass  # the watchdog (0.5 s) does not fire meanwhile
        unanswered = time.monotonic()
        with pytest.raises(LinkTimeout, match="no complete reply"):
            board.set_motor(0.1, 0.0)
        began = time.monotonic()
        with pytest.raises(LinkTimeout):
            board.stop()  # unconfirmed, so it fails loudly...
        stopped_by = time.monotonic()
        end = tracker.wait_for_frame(1.0)[0].t + 1.0
        while tracker.wait_for_frame(1.0)[0].t < end:
            pass
        board.close()
        history = tracker.frames()
    clock = emulated_clock(history)
    frames = [f for f, _ in history]
    # Silent, yet driving: the unanswered write was applied (and fed the watchdog), so the robot
    # still drives 0.3 s (emulated) after it, when a board that ignored it would have stopped
    # 0.5 s after the last answered write, before it.
    written = clock(unanswered)
    late = [f for f in frames if written + 0.25 < f.t < written + 0.4]
    assert late and all(speed(f) > 10.0 for f in late)
    # ...but its zero motor was applied too: at rest once the stop's writes are over.
    rest = [f for f in frames if f.t > clock(stopped_by) + CLOCK_LAG]
    assert rest and all(speed(f) == 0.0 for f in rest)
    assert stopped_by - began < 2.0


@pytest.mark.timeout(20)
def test_real_board_is_driven_with_motor_only(variant: Variant) -> None:
    emu = variant.start()
    assert emu.extensions is False
    with emu.board(timeout=1.0) as board, emu.tracker(history=5000) as tracker:
        assert board.supports_extensions() is False
        with pytest.raises(UnsupportedIface):
            board.read_encoders()
        start, end, (lo, hi), frames = run(board, tracker, lambda: board.set_wheels(5.0, 3.0), 1.0)
    steady = max(frames, key=speed)
    assert steady.wheels is not None and steady.wheels[0] == pytest.approx((5.0, 3.0), rel=1e-5)
    w = R_W * (3.0 - 5.0) / variant.l_w
    assert w * hi - 1e-5 <= end[2] - start[2] <= w * (lo - START_LAG) + 1e-5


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
def test_damaged_replies_give_errors_and_the_driver_recovers(variant: Variant, flag: str) -> None:
    emu = variant.start(extra_args=[flag, "0.03", "--seed", "7"])
    board = emu.board(timeout=0.05, retries=0)
    successes, failures = _fault_run(board, 40)
    assert successes >= 3 and len(failures) >= 3, (successes, failures)
    assert set(failures) <= {ProtocolError, LinkTimeout, UnsupportedIface}
    board.retries = 25
    assert _fault_run(board, 10) == (10, [])
    board.close()


@pytest.mark.timeout(20)
def test_delayed_replies_time_out_then_recover(variant: Variant) -> None:
    emu = variant.start(extra_args=["--reply-delay", "0.8"])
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
def test_board_that_stops_answering_times_out(variant: Variant) -> None:
    emu = variant.start(extra_args=["--stop-answering-after", str(BOOT + 0.6)])
    board = emu.board(timeout=0.05, retries=2)
    assert board.read_charge_status() is False
    emu.sleep(1.0)
    start = time.monotonic()
    with pytest.raises(LinkTimeout, match="no complete reply"):
        board.read_charge_status()
    assert 0.15 <= time.monotonic() - start < 1.0
    board.close()


@pytest.mark.timeout(20)
def test_closed_link_is_reopened(variant: Variant) -> None:
    emu = variant.start(
        extensions=True, extra_args=["--close-link-after", "1.0", "--reopen-after", "0.2"]
    )
    with emu.board(timeout=0.2) as board, emu.tracker(history=5000) as tracker:
        deadline = time.monotonic() + 5.0
        while board.reopen_count == 0 and time.monotonic() < deadline:
            start = time.monotonic()
            try:
                assert board.read_charge_status() is False
            except LinkClosed:
                # While the link is down a call fails within about its timeout (twice: one wait
                # for a quick reopen, then the error).
                assert time.monotonic() - start < 1.0
            time.sleep(0.01)
        assert board.reopen_count == 1
        assert board.port == emu.devices[0]
        assert emu.events == [{"event": "reopened", "robot": 0, "device": emu.devices[0]}]
        assert emu.reopen_count(0) == 1  # the new pty may well have the old one's number
        start, end, (lo, _), _ = run(board, tracker, lambda: board.set_wheels(5.0, 5.0), 0.5)
        assert end[0] - start[0] >= 5.0 * R_W * (lo - START_LAG) - 1e-4
        assert board.supports_extensions() is True  # asked again on the new connection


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


# -- safety on the real (unextended) boards ---------------------------------------------------


@pytest.mark.timeout(20)
def test_wheels_sent_to_a_real_board_keep_it_driving(variant: Variant) -> None:
    # The emulator's fidelity: a real board answers wheels as an unknown iface, yet every write
    # entry feeds its watchdog, so it keeps its last motor set-point for as long as they come.
    emu = variant.start()
    motor = b'{"request":["write"],"iface":["motor"],"body":[{"v":0.08,"w":0.0}]}'
    wheels = b'{"request":["write"],"iface":["wheels"],"body":[{"left":0.0,"right":0.0}]}'
    with serial.Serial(emu.devices[0], 500000, timeout=0.5) as port, emu.tracker() as tracker:
        start, _ = tracker.wait_for_frame(2.0)
        port.write(motor)
        assert port.read(len(b'{"status":[1],"body":[{}]}')) == b'{"status":[1],"body":[{}]}'
        replies = []
        while tracker.wait_for_frame(1.0)[0].t < start.t + 1.5:
            port.reset_input_buffer()
            port.write(wheels)
            replies.append(port.read(len(b'{"status":[],"body":[{}]}')))
            emu.sleep(0.1)
        driving, _ = tracker.wait_for_frame(1.0)
        assert set(replies) == {b'{"status":[],"body":[{}]}'}
        assert driving.wheels is not None and min(driving.wheels[0]) > 4.0  # 0.08 m/s = 5 rad/s
        silent, _ = tracker.wait_for_frame(2.0, min_t=driving.t + 0.6)
        assert silent.wheels == ((0.0, 0.0),)  # the watchdog brakes once the writes stop


@pytest.mark.timeout(20)
def test_the_driver_never_sends_wheels_to_a_real_board(variant: Variant) -> None:
    emu = variant.start()
    with emu.board(timeout=0.5) as board, emu.tracker() as tracker:
        with pytest.raises(UnsupportedIface, match="extensions=True"):
            Board(emu.devices[0], extensions=True, timeout=0.5).set_wheels(5.0, 5.0)
        start, _ = tracker.wait_for_frame(2.0)
        while tracker.wait_for_frame(1.0)[0].t < start.t + 0.5:
            board.set_wheels(5.0, 5.0)  # sent as motor
        moving, _ = tracker.wait_for_frame(1.0)
        assert moving.wheels is not None
        assert moving.wheels[0] == pytest.approx((5.0, 5.0), rel=0.01), moving
        board.stop()
        # Stopped by the zero motor command itself, well before the watchdog's 0.5 s.
        rest, _ = tracker.wait_for_frame(1.0, min_t=moving.t + 0.25)
        assert rest.wheels == ((0.0, 0.0),)
        assert board.supports_extensions() is False


@pytest.mark.timeout(20)
def test_a_booting_board_is_waited_for(variant: Variant) -> None:
    emu = variant.factory(time_scale=SCALE, board=variant.name, boot_time=1.5, wait_boot=False)
    assert emu.boot_time == 1.5
    with emu.tracker() as tracker:
        frame, _ = tracker.wait_for_frame(2.0)
        board = emu.board(timeout=0.05)
        if frame.t < 1.0:
            with pytest.raises(LinkTimeout):
                board.read_charge_status()  # silent while booting
        assert board.prepare(boot_timeout=10.0) is False
        after, _ = tracker.wait_for_frame(2.0)
        assert after.t >= 1.5
        assert board.read_charge_status() is False
        board.close()


def test_default_boot_times_are_the_firmwares(emulator: EmulatorFactory) -> None:
    expected = {"gritsbot-x": 2.56, "gritsbot-x3": 2.56, "gternal": 5.12}
    for name, boot in expected.items():
        emu = emulator(time_scale=SCALE, board=name, boot_time=None, wait_boot=False)
        assert (emu.board_variant, emu.boot_time, emu.extensions) == (name, boot, False)
        emu.stop()


HOST = """
import signal, sys, time
from nidmpc.driver import Board, PROFILES
mode, devices = sys.argv[1], sys.argv[2:]
boards = [Board(d, timeout=0.5) for d in devices]
def drive(seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for board in boards:
            board.set_wheels(5.0, 5.0)
        time.sleep(0.01)
drive(0.3)
print("driving", flush=True)
if mode in ("sigterm", "sigkill"):
    drive(60.0)
elif mode == "stop":
    for board in boards:
        board.stop()
    print("event", flush=True)
    time.sleep(60.0)  # the ports stay open, nothing more is written
elif mode == "close":
    for board in boards:
        board.close()
    print("event", flush=True)
    time.sleep(60.0)
elif mode == "exception":
    import contextlib
    with contextlib.ExitStack() as stack:
        for board in boards:
            stack.enter_context(board)
        print("event", flush=True)
        raise RuntimeError("the host program failed")
"""


@pytest.mark.timeout(40)
@pytest.mark.parametrize(
    ("path", "within"),
    # How soon after the event the robots must be at rest (emulated s): a stop by the driver
    # itself (brake, or a coast of about 0.1 s), else the boards' watchdog (0.5 s).
    [("stop", 0.25), ("exception", 0.25), ("close", 0.5), ("sigterm", 0.5), ("sigkill", 0.5)],
)
def test_no_host_path_leaves_a_real_board_driving(
    emulator: EmulatorFactory, path: str, within: float
) -> None:
    import os
    import signal
    import subprocess
    import sys

    # Real time: a host stalled by a loaded machine for 0.1 s must not look like a stop.
    emus = [emulator(time_scale=1.0, board=name, boot_time=0.0) for name in BOARDS]
    trackers = [emu.tracker(history=5000) for emu in emus]
    host = subprocess.Popen(
        [sys.executable, "-c", HOST, path, *[emu.devices[0] for emu in emus]],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=os.environ.copy(),
    )
    try:
        assert host.stdout is not None
        assert host.stdout.readline() == "driving\n", host.communicate(timeout=10)
        if path in ("sigterm", "sigkill"):
            time.sleep(0.05)
            event = time.monotonic()
            host.send_signal(signal.SIGTERM if path == "sigterm" else signal.SIGKILL)
        else:
            assert host.stdout.readline() == "event\n"
            event = time.monotonic()
        for tracker in trackers:
            tracker.wait_for_frame(2.0)
        time.sleep(within + 0.3)
        for emu, tracker in zip(emus, trackers):
            history = tracker.frames()
            offset = min(received - frame.t for frame, received in history)
            at = event - offset  # the event on the emulator's clock (never early)
            assert any(speed(f) > 4.0 for f, _ in history if f.t < at), emu.board_variant
            late = [f for f, _ in history if f.t > at + within + 0.02]
            assert late, emu.board_variant
            assert all(speed(f) == 0.0 for f in late), (emu.board_variant, late[0])
    finally:
        host.kill()
        host.communicate()
        for tracker in trackers:
            tracker.close()
