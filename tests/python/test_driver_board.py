"""Board against a scripted peer on a real pty: typed calls, vectors, errors, retries, reopening."""

from __future__ import annotations

import json
import os
import select
import threading
import time
import tty
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Union

import pytest
import serial

from nidmpc.driver import Board, LinkClosed, LinkTimeout, ProtocolError, UnsupportedIface
from nidmpc.driver.protocol import Framer

VECTORS = json.loads(
    (Path(__file__).resolve().parents[1] / "data" / "protocol_vectors.json").read_text("ascii")
)["vectors"]
DRIVER_VECTORS = [v for v in VECTORS if "driver" in v]

Reply = Union[bytes, list[bytes], None]
Responder = Callable[[bytes], Reply]

VALUES: dict[str, object] = {
    "batt_volt": 4.1,
    "charge_status": False,
    "bus_volt": 4100.0,
    "bus_current": 150.0,
    "power": 615.0,
    "encoders": [10, 20],
    "nidmpc_ext": 1,
}


WRITES = ("motor", "left_led", "right_led", "wheels")


def firmware(extensions: bool = True) -> Responder:
    """A responder that answers like the firmware (docs/protocol.md sections 4-6, simplified)."""

    def respond(message: bytes) -> bytes:
        request = json.loads(message)
        status: list[int] = []
        body: list[dict[str, object]] = []
        for method, iface in zip(request["request"], request["iface"]):
            known = extensions or iface not in ("wheels", "encoders", "nidmpc_ext")
            if method == "read" and iface in VALUES and known:
                status.append(1)
                body.append({iface: VALUES[iface]})
            elif method == "write" and iface in WRITES and known:
                status.append(1)
                body.append({})
            else:
                body.append({})
        return json.dumps({"status": status, "body": body}, separators=(",", ":")).encode()

    return respond


class PtyPeer:
    """A scripted board on the master side of a real pty; records every request it frames."""

    def __init__(self, responder: Responder | None = None, chunk_gap: float = 0.0) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.path = os.ttyname(self.slave)
        self.responder = responder or firmware()
        self.chunk_gap = chunk_gap
        self.requests: list[bytes] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        framer = Framer()
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.01)
            if not ready:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            for message in framer.feed(data):
                self.requests.append(message)
                reply = self.responder(message)
                for chunk in [reply] if isinstance(reply, bytes) else reply or []:
                    os.write(self.master, chunk)
                    if self.chunk_gap:
                        time.sleep(self.chunk_gap)

    def inject(self, data: bytes) -> None:
        """Write unsolicited bytes towards the host."""
        os.write(self.master, data)

    def close_link(self) -> None:
        """Close the master: the host sees a hang-up (EIO), as when a board is unplugged."""
        self._stop.set()
        self._thread.join()
        os.close(self.master)
        self.master = -1

    def close(self) -> None:
        if self.master >= 0:
            self.close_link()
        os.close(self.slave)


@pytest.fixture
def peers() -> Iterator[Callable[..., PtyPeer]]:
    made: list[PtyPeer] = []

    def make(responder: Responder | None = None, chunk_gap: float = 0.0) -> PtyPeer:
        peer = PtyPeer(responder, chunk_gap)
        made.append(peer)
        return peer

    yield make
    for peer in made:
        peer.close()


def fill_wildcards(value: Any) -> Any:
    """Replace the vectors' "<float>", "<int>", "<bool>" wildcards with values of that type."""
    if isinstance(value, dict):
        return {k: fill_wildcards(v) for k, v in value.items()}
    if isinstance(value, list):
        return [fill_wildcards(v) for v in value]
    return (
        # An integral "<number>": the boards write 4.0 as 4 (docs/protocol.md section 4).
        {"<number>": 4, "<float>": 4.0, "<int>": 0, "<bool>": False}.get(value, value)
        if isinstance(value, str)
        else value
    )


def call(board: Board, spec: dict[str, Any]) -> object:
    """Run the vector's driver call (a typed call or a batch) on ``board``."""
    if spec["call"] == "batch":
        tx = board.transaction()
        for item in spec["calls"]:
            getattr(tx, item["call"])(**item["kwargs"])
        return tx.send()
    return getattr(board, spec["call"])(**spec["kwargs"])


def test_the_shared_file_has_driver_vectors() -> None:
    assert len(DRIVER_VECTORS) >= 20
    kinds = {("reply_bytes" in v["driver"], v["driver"]["call"]) for v in DRIVER_VECTORS}
    assert (False, "batch") in kinds and (True, "read_battery") in kinds


@pytest.mark.timeout(10)
@pytest.mark.parametrize("vector", DRIVER_VECTORS, ids=[v["name"] for v in DRIVER_VECTORS])
def test_driver_vector(vector: dict[str, Any], peers: Callable[..., PtyPeer]) -> None:
    spec = vector["driver"]
    if "reply_bytes" in spec:
        reply = spec["reply_bytes"].encode("ascii")
    else:
        reply = json.dumps(fill_wildcards(vector["reply"]), separators=(",", ":")).encode()
    answers = [reply]
    good = firmware()
    probe = b"nidmpc_ext" in vector["request"].encode("ascii")

    def respond(message: bytes) -> bytes:
        if probe and b"nidmpc_ext" in message:  # asked again after a bad answer: every time
            return reply
        return answers.pop() if answers and b"nidmpc_ext" not in message else good(message)

    peer = peers(respond)
    with Board(peer.path, timeout=1.0) as board:
        if spec.get("error"):
            assert spec["error"] == "ProtocolError"
            with pytest.raises(ProtocolError):
                call(board, spec)
        else:
            result = call(board, spec)
            if "result" in spec:
                expected = spec["result"]
                assert (list(result) if isinstance(result, tuple) else result) == expected
        sent = [m for m in peer.requests if probe or b"nidmpc_ext" not in m]
        assert sent[0] == vector["request"].encode("ascii")


@pytest.mark.timeout(10)
def test_every_typed_call_round_trips(peers: Callable[..., PtyPeer]) -> None:
    peer = peers()
    with Board(peer.path) as board:
        assert board.read_battery() == 4.1
        assert board.read_charge_status() is False
        assert board.read_bus_voltage() == 4100.0
        assert board.read_bus_current() == 150.0
        assert board.read_power() == 615.0
        assert board.read_encoders() == (10, 20)
        assert board.supports_extensions() is True
        board.set_motor(0.1, -0.5)
        board.set_wheels(1.0, 2.0)
        board.set_leds(left=[1, 2, 3], right=(4, 5, 6))
        tx = board.transaction()
        i_batt, i_motor, i_enc = tx.read_battery(), tx.set_motor(0, 0), tx.read_encoders()
        values = tx.send()
        assert (values[i_batt], values[i_motor], values[i_enc]) == (4.1, None, (10, 20))
    # stop() is a motor zero, which every firmware knows, on an extended board too; then the
    # wheel speeds read back (two encoder reads; the peer's counts do not move: at rest).
    tail = [json.loads(m) for m in peer.requests[-3:]]
    assert tail[0] == {"request": ["write"], "iface": ["motor"], "body": [{"v": 0.0, "w": 0.0}]}
    assert tail[1:] == [{"request": ["read"], "iface": ["encoders"], "body": [{}]}] * 2


@pytest.mark.timeout(10)
def test_reply_split_with_garbage_is_framed(peers: Callable[..., PtyPeer]) -> None:
    reply = [b"\r\n\x00junk}", b'{"status":[1],"bo', b'dy":[{"batt_volt":3.9}]}', b"\n"]
    peer = peers(lambda _m: reply, chunk_gap=0.01)
    board = Board(peer.path, timeout=1.0)
    assert board.read_battery() == 3.9
    assert board.read_battery() == 3.9
    board.close()


@pytest.mark.timeout(10)
def test_missing_reply_times_out_within_the_timeout(peers: Callable[..., PtyPeer]) -> None:
    peer = peers(lambda _m: b'{"status":[1],')
    board = Board(peer.path, timeout=0.05)
    start = time.monotonic()
    with pytest.raises(LinkTimeout, match=r"no complete reply within 0.05 s.*received 14 bytes"):
        board.read_battery()
    assert 0.05 <= time.monotonic() - start < 0.5
    start = time.monotonic()
    with pytest.raises(LinkTimeout, match=r"within 0.2 s"):
        board.read_battery(timeout=0.2)
    assert 0.2 <= time.monotonic() - start < 0.7
    board.close()


@pytest.mark.timeout(10)
def test_lost_and_corrupt_replies_are_retried_then_recovered(
    peers: Callable[..., PtyPeer],
) -> None:
    good = firmware()
    script: list[Reply] = [None, b'{"status":[1],"body":[{"batt_volt":4.1}],}']

    def respond(message: bytes) -> Reply:
        return script.pop(0) if script else good(message)

    peer = peers(respond)
    board = Board(peer.path, timeout=0.05, retries=0)
    with pytest.raises(LinkTimeout):
        board.read_battery()
    with pytest.raises(ProtocolError, match="not ASCII JSON"):
        board.read_battery()
    assert board.read_battery() == 4.1
    script[:] = [None, b"{}"]
    board.retries = 2
    assert board.read_battery() == 4.1
    assert len(peer.requests) == 6
    board.close()


@pytest.mark.timeout(10)
def test_stale_bytes_are_not_taken_for_the_reply(peers: Callable[..., PtyPeer]) -> None:
    peer = peers()
    with Board(peer.path, timeout=0.5) as board:
        peer.inject(b'{"status":[1],"body":[{"batt_volt":9.9}]}{"status":[1],')
        time.sleep(0.05)  # let the stale bytes reach the host's input buffer
        assert board.read_battery() == 4.1


@pytest.mark.timeout(10)
def test_oversized_reply_is_a_protocol_error(peers: Callable[..., PtyPeer]) -> None:
    peer = peers(lambda _m: b'{"pad":"' + b"x" * 5000 + b'"}')
    board = Board(peer.path, timeout=1.0)
    with pytest.raises(ProtocolError, match="exceeded 4096 bytes"):
        board.read_battery()
    board.close()


@pytest.mark.timeout(10)
def test_unextended_board_is_driven_with_motor(peers: Callable[..., PtyPeer]) -> None:
    peer = peers(firmware(extensions=False))
    with Board(peer.path) as board:
        assert board.supports_extensions() is False
        assert board.supports_extensions() is False  # cached: probed once
        assert peer.requests == [b'{"request":["read"],"iface":["nidmpc_ext"],"body":[{}]}']
        board.set_wheels(5.0, 3.0)
        sent = json.loads(peer.requests[-1])
        assert sent["iface"] == ["motor"]
        assert sent["body"][0]["v"] == pytest.approx(0.016 * (5.0 + 3.0) / 2)
        assert sent["body"][0]["w"] == pytest.approx(0.016 * (3.0 - 5.0) / 0.105)
        sent_before = len(peer.requests)
        with pytest.raises(UnsupportedIface, match="encoders"):
            board.read_encoders()
        assert len(peer.requests) == sent_before  # an extension is never sent unacknowledged
    stop = b'{"request":["write"],"iface":["motor"],"body":[{"v":0.0,"w":0.0}]}'
    assert peer.requests[-1] == stop


@pytest.mark.timeout(10)
def test_context_manager_stops_and_closes_on_exception(peers: Callable[..., PtyPeer]) -> None:
    peer = peers()
    with pytest.raises(KeyError), Board(peer.path) as board:
        board.set_motor(0.1, 0.0)
        raise KeyError("boom")
    assert json.loads(peer.requests[-1])["body"] == [{"v": 0.0, "w": 0.0}]
    assert not board.is_open
    with pytest.raises(LinkClosed, match="closed"):
        board.read_battery()


@pytest.mark.timeout(10)
def test_bad_arguments_raise_before_anything_is_sent(peers: Callable[..., PtyPeer]) -> None:
    peer = peers()
    with pytest.raises(ValueError, match=r"timeout must be .*, got -0\.1"):
        Board(peer.path, timeout=-0.1)
    with pytest.raises(ValueError, match="retries must be a non-negative integer, got -1"):
        Board(peer.path, retries=-1)
    with pytest.raises(ValueError, match="baudrate must be a positive integer, got 0"):
        Board(peer.path, baudrate=0)
    board = Board(peer.path, extensions=True)
    with pytest.raises(ValueError, match=r"^v must be a finite real number, got nan"):
        board.set_motor(float("nan"), 0.0)
    with pytest.raises(ValueError, match=r"^w must be a finite real number, got inf"):
        board.set_motor(0.0, float("inf"))
    with pytest.raises(ValueError, match=r"^left must be a finite real number, got '1'"):
        board.set_wheels("1", 0.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^right must hold integers 0..255, got \[0, 0, 256\]"):
        board.set_leds(left=[0, 0, 0], right=[0, 0, 256])
    with pytest.raises(ValueError, match="needs left or right"):
        board.set_leds()
    with pytest.raises(ValueError, match="timeout must be a positive number of seconds, got -1"):
        board.read_battery(timeout=-1)
    with pytest.raises(ValueError, match="timeout must be a positive number of seconds, got 0"):
        board.set_motor(0.0, 0.0, timeout=0)
    with pytest.raises(ValueError, match="timeout must be a positive"):
        board.timeout = float("nan")
    time.sleep(0.05)
    assert peer.requests == []
    board.close()


@pytest.mark.timeout(10)
def test_closed_link_is_reopened_through_the_port_provider(
    peers: Callable[..., PtyPeer],
) -> None:
    first, second = peers(), peers(lambda m: firmware()(m).replace(b"4.1", b"3.5"))
    board = Board(first.path, port_provider=lambda: second.path, timeout=0.5)
    assert board.read_battery() == 4.1
    first.close_link()
    assert board.read_battery() == 3.5
    assert (board.port, board.reopen_count) == (second.path, 1)
    board.close()


@pytest.mark.timeout(10)
def test_reopening_is_bounded_with_exponential_backoff(peers: Callable[..., PtyPeer]) -> None:
    peer = peers()
    asked: list[float] = []

    def provider() -> str:
        asked.append(time.monotonic())
        return "/nonexistent/tty-for-nidmpc-tests"

    board = Board(peer.path, port_provider=provider, reopen_attempts=4, backoff=0.02)
    peer.close_link()
    start = time.monotonic()
    with pytest.raises(LinkClosed):
        board.read_battery()
    assert time.monotonic() - start < 0.5  # the reopen runs in the background
    deadline = time.monotonic() + 5.0
    while len(asked) < 4 and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.05)
    with pytest.raises(LinkClosed, match="4 reopen attempts failed"):
        board.read_battery()
    gaps = [b - a for a, b in zip(asked, asked[1:])]
    assert len(asked) >= 4
    assert [round(g, 2) >= d for g, d in zip(gaps, [0.02, 0.04, 0.08])] == [True] * 3
    assert gaps[2] > gaps[0] * 2
    board.close()


@pytest.mark.timeout(10)
def test_a_slow_reopen_never_holds_the_board(peers: Callable[..., PtyPeer]) -> None:
    # A provider that waits 3 s per attempt (as the emulator's does for a link that never
    # comes back): calls fail fast with LinkClosed and close() returns at once.
    peer = peers()
    release = threading.Event()

    def provider() -> str:
        release.wait(3.0)
        return "/nonexistent/tty-for-nidmpc-tests"

    board = Board(peer.path, port_provider=provider, timeout=0.1)
    peer.close_link()
    for _ in range(3):
        start = time.monotonic()
        with pytest.raises(LinkClosed, match="down"):
            board.set_wheels(1.0, 1.0)
        assert time.monotonic() - start < 0.5
    start = time.monotonic()
    board.close()
    assert time.monotonic() - start < 0.5
    release.set()
    with pytest.raises(LinkClosed, match="closed"):
        board.read_battery()


@pytest.mark.timeout(10)
def test_reopen_onto_a_board_without_extensions_never_sends_wheels(
    peers: Callable[..., PtyPeer],
) -> None:
    extended, real = peers(), peers(firmware(extensions=False))
    board = Board(extended.path, port_provider=lambda: real.path, timeout=0.5)
    board.set_wheels(1.0, 2.0)
    assert json.loads(extended.requests[-1])["iface"] == ["wheels"]
    extended.close_link()
    board.set_wheels(1.0, 2.0)  # reopened onto the real board: probed again, sent as motor
    assert board.reopen_count == 1
    ifaces = [json.loads(m)["iface"] for m in real.requests]
    assert ifaces == [["nidmpc_ext"], ["motor"]]
    board.stop()
    assert json.loads(real.requests[-1])["iface"] == ["motor"]
    board.close()


@pytest.mark.timeout(10)
def test_a_damaged_probe_reply_is_asked_again_not_cached(peers: Callable[..., PtyPeer]) -> None:
    good = firmware()
    damaged = [b'{"status":[],"body":[{"nidmpc_ext":1}]}', b'{"status":[1],"body":[{"nidmpc_']

    def respond(message: bytes) -> Reply:
        if b"nidmpc_ext" in message and damaged:
            return damaged.pop(0)
        return good(message)

    peer = peers(respond)
    with Board(peer.path, timeout=0.1) as board:
        assert board.supports_extensions() is True
        assert sum(b"nidmpc_ext" in m for m in peer.requests) == 3


@pytest.mark.timeout(10)
def test_extensions_true_refuses_a_board_that_lacks_them(peers: Callable[..., PtyPeer]) -> None:
    peer = peers(firmware(extensions=False))
    with Board(peer.path, extensions=True) as board:
        with pytest.raises(UnsupportedIface, match="extensions=True"):
            board.set_wheels(1.0, 1.0)
        assert all(b"wheels" not in m for m in peer.requests)


@pytest.mark.timeout(10)
def test_stop_that_is_not_acknowledged_fails_loudly(
    peers: Callable[..., PtyPeer], caplog: pytest.LogCaptureFixture
) -> None:
    peer = peers(lambda m: firmware()(m) if b"motor" not in m else b'{"status":[],"body":[{}]}')
    board = Board(peer.path, timeout=0.1)
    with pytest.raises(UnsupportedIface):
        board.stop()
    assert "NOT confirmed stopped" in caplog.text
    board.close()


@pytest.mark.timeout(10)
def test_prepare_waits_for_a_booting_board(peers: Callable[..., PtyPeer]) -> None:
    up = time.monotonic() + 0.6
    peer = peers(lambda m: firmware()(m) if time.monotonic() > up else None)
    board = Board(peer.path, timeout=0.05)
    assert board.prepare(boot_timeout=3.0) is True
    # It ends with the stop: a zero motor, then the wheel speeds read back (two encoder reads).
    assert [json.loads(m)["iface"] for m in peer.requests[-3:]] == [
        ["motor"],
        ["encoders"],
        ["encoders"],
    ]
    board.close()
    silent = peers(lambda _m: None)
    board = Board(silent.path, timeout=0.05)
    start = time.monotonic()
    with pytest.raises(LinkTimeout, match=r"within 0.5 s.*booting.*fast-charge"):
        board.prepare(boot_timeout=0.5)
    assert 0.5 <= time.monotonic() - start < 1.5
    board.close()


@pytest.mark.timeout(10)
def test_without_reopen_attempts_a_closed_link_raises(peers: Callable[..., PtyPeer]) -> None:
    peer = peers()
    board = Board(peer.path, reopen_attempts=0)
    peer.close_link()
    with pytest.raises(LinkClosed, match="failed"):
        board.read_battery()
    board.close()


@pytest.mark.timeout(20)
def test_concurrent_calls_are_serialised(peers: Callable[..., PtyPeer]) -> None:
    peer = peers()
    board = Board(peer.path, timeout=1.0)
    calls = [board.read_battery, board.read_charge_status, board.read_encoders, board.read_power]
    expected = [4.1, False, (10, 20), 615.0]
    errors: list[BaseException] = []

    def worker(index: int) -> None:
        try:
            for _ in range(40):
                assert calls[index]() == expected[index]
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(len(calls))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    assert len(peer.requests) == 161  # and one extension probe, before the first encoders read
    board.close()


def test_loop_url_is_accepted_and_an_echo_is_not_a_reply() -> None:
    board = Board("loop://", timeout=0.05)
    with pytest.raises(ProtocolError, match=r"missing \['status'\]"):
        board.read_battery()
    board.close()


def held(respond: Responder, gate: threading.Event) -> Responder:
    """``respond``, but a ``wheels`` write is answered only once ``gate`` is set."""

    def answer(message: bytes) -> Reply:
        if b'"wheels"' in message:
            gate.wait(5.0)
        return respond(message)

    return answer


@pytest.mark.timeout(10)
def test_start_wheels_writes_at_once_and_the_reply_is_read_later(
    peers: Callable[..., PtyPeer],
) -> None:
    gate = threading.Event()
    peer = peers(held(firmware(), gate))
    board = Board(peer.path, timeout=1.0)
    assert board.supports_extensions() is True
    began = time.monotonic()
    pending = board.start_wheels(4.0, -2.0)
    assert pending is not None
    assert time.monotonic() - began < 0.05  # written, not waited for
    while len(peer.requests) < 2:
        time.sleep(0.002)
    assert json.loads(peer.requests[1])["body"] == [{"left": 4.0, "right": -2.0}]
    # A second command while the reply is owed is not written at once.
    assert board.start_wheels(1.0, 1.0) is None
    # Another caller waits for the owed reply, so it never takes that reply for its own.
    battery: list[object] = []
    reader = threading.Thread(target=lambda: battery.append(board.read_battery()))
    reader.start()
    time.sleep(0.1)
    assert len(peer.requests) == 2 and battery == []
    gate.set()
    pending.wait()
    reader.join(5.0)
    assert battery == [4.1]
    assert len(peer.requests) == 3
    board.close()


@pytest.mark.timeout(10)
def test_start_wheels_leaves_to_set_wheels_what_cannot_be_written_at_once(
    peers: Callable[..., PtyPeer],
) -> None:
    peer = peers(firmware(extensions=False))
    board = Board(peer.path, timeout=0.5)
    assert board.start_wheels(4.0, 2.0) is None  # the extensions are not probed yet
    assert peer.requests == []
    assert board.supports_extensions() is False
    pending = board.start_wheels(5.0, 3.0)  # as motor on this board, like set_wheels
    assert pending is not None
    pending.wait()
    assert json.loads(peer.requests[-1])["iface"] == ["motor"]
    peer.close_link()
    with pytest.raises(LinkClosed):
        board.start_wheels(1.0, 1.0)  # the port fails on the write
    assert board.start_wheels(1.0, 1.0) is None  # reopening: set_wheels waits for it
    board.close()
    assert board.start_wheels(1.0, 1.0) is None


@pytest.mark.timeout(10)
def test_an_owed_reply_that_never_comes_times_out_and_frees_the_board(
    peers: Callable[..., PtyPeer],
) -> None:
    silent = threading.Event()
    answer = firmware()
    peer = peers(lambda m: None if silent.is_set() and b'"wheels"' in m else answer(m))
    board = Board(peer.path, timeout=0.1)
    assert board.supports_extensions() is True
    silent.set()
    pending = board.start_wheels(4.0, 2.0)
    assert pending is not None
    with pytest.raises(LinkTimeout, match="no complete reply"):
        pending.wait()
    assert board.read_battery() == 4.1
    # Never collected: the board is free again one timeout after the reply was due.
    pending = board.start_wheels(4.0, 2.0)
    assert pending is not None
    began = time.monotonic()
    assert board.read_battery() == 4.1
    assert 0.1 <= time.monotonic() - began < 0.5
    with pytest.raises(LinkTimeout, match=r"was not read within 0\.1 s after it was due"):
        pending.wait()  # the link is fine: the reply was never read
    board.close()


@pytest.mark.timeout(10)
def test_poll_reads_a_reply_piece_by_piece_without_blocking(
    peers: Callable[..., PtyPeer],
) -> None:
    answer = firmware()

    def in_pieces(message: bytes) -> Reply:
        reply = answer(message)
        return [reply[:5], reply[5:]] if b'"wheels"' in message else reply

    peer = peers(in_pieces, chunk_gap=0.2)
    board = Board(peer.path, timeout=1.0)
    assert board.supports_extensions() is True
    pending = board.start_wheels(4.0, 2.0)
    assert pending is not None and pending.fileno is not None
    while pending.received == 0:
        began = time.monotonic()
        assert pending.poll() is False
        assert time.monotonic() - began < 0.05  # never waits for the rest
        time.sleep(0.01)
    assert pending.received == 5 and not pending.done
    while not pending.poll():
        time.sleep(0.01)
    assert pending.done and pending.error is None
    pending.wait()  # done: returns at once
    assert board.read_battery() == 4.1  # the board is free again
    # A reply that does not come is a LinkTimeout once it is due, not before.
    silent = board.start_wheels(1.0, 1.0)
    assert silent is not None
    peer.responder = lambda m: None
    silent.deadline = time.monotonic() + 0.1
    assert silent.poll() is False
    time.sleep(0.15)
    assert silent.poll() is True and isinstance(silent.error, LinkTimeout)
    with pytest.raises(LinkTimeout):
        silent.wait()
    board.close()


@pytest.mark.timeout(10)
def test_a_command_waiting_on_an_owed_reply_is_resolved_again_after_a_reopen(
    peers: Callable[..., PtyPeer],
) -> None:
    # The first board has the extensions and never answers wheels; when its link closes the
    # board reopens onto another without them (a real board): the command that waited for the
    # owed reply must go out as motor there, after the probe, never as wheels.
    answer = firmware()
    first = peers(lambda m: None if b'"wheels"' in m else answer(m))
    second = peers(firmware(extensions=False))
    board = Board(first.path, timeout=0.1, retries=1, port_provider=lambda: second.path)
    assert board.supports_extensions() is True
    pending = board.start_wheels(1.0, 1.0)
    assert pending is not None
    outcome: list[object] = []
    waiting = threading.Thread(target=lambda: outcome.append(board.set_wheels(3.0, 3.0)))
    waiting.start()
    collector = threading.Thread(target=lambda: outcome.append(pending.wait()))
    time.sleep(0.02)
    collector.start()
    time.sleep(0.1)
    first.close_link()
    waiting.join(5.0)
    collector.join(5.0)
    sent = [json.loads(m)["iface"] for m in second.requests]
    assert ["wheels"] not in sent and sent[0] == ["nidmpc_ext"], sent
    assert ["motor"] in sent and None in outcome
    board.close()


@pytest.mark.timeout(10)
def test_start_wheels_never_writes_into_a_full_port(peers: Callable[..., PtyPeer]) -> None:
    peer = peers()
    board = Board(peer.path, timeout=0.1)
    assert board.supports_extensions() is True
    peer._stop.set()  # the board stops reading (a stopped process, a blocked reader)
    peer._thread.join()
    port = board._serial
    port.write_timeout = 0.05
    with pytest.raises(serial.SerialTimeoutException):
        while True:
            port.write(b" " * 64)
    began = time.monotonic()
    assert board.start_wheels(1.0, 1.0) is None  # the write would block: left to set_wheels
    assert time.monotonic() - began < 0.02
    board.close()
