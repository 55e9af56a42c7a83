"""The tracker client against a real TCP feed on 127.0.0.1: frames, failures, bounded parsing."""

from __future__ import annotations

import json
import math
import socket
import threading
import time
from collections.abc import Iterator

import pytest
from hypothesis import given
from hypothesis import strategies as st

import nidmpc.driver.tracker as tracker_module
from conftest import EmulatorFactory
from nidmpc.driver import LinkTimeout, Tracker, TrackerError
from nidmpc.driver.tracker import Frame, parse_frame


class FeedServer:
    """A one-client TCP server that sends the lines it is given."""

    def __init__(self) -> None:
        self._listener = socket.create_server(("127.0.0.1", 0))
        self.port = self._listener.getsockname()[1]
        self._accepted = threading.Event()
        self._conn: socket.socket | None = None
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        self._conn, _ = self._listener.accept()
        self._accepted.set()

    def send(self, data: bytes) -> None:
        assert self._accepted.wait(5.0)
        assert self._conn is not None
        self._conn.sendall(data)

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
        self._listener.close()


@pytest.fixture
def feed() -> Iterator[FeedServer]:
    server = FeedServer()
    yield server
    server.close()


def frame_line(seq: int, t: float) -> bytes:
    return json.dumps({"t": t, "seq": seq, "poses": [[0.1, 0.2, 0.3]]}).encode() + b"\n"


@pytest.mark.timeout(10)
def test_tracker_gives_the_newest_frame_with_its_receive_time(feed: FeedServer) -> None:
    with Tracker("127.0.0.1", feed.port, history=10) as tracker:
        assert tracker.newest() is None
        with pytest.raises(LinkTimeout, match=r"no tracker frame within 0\.05 s"):
            tracker.wait_for_frame(0.05)
        before = time.monotonic()
        feed.send(frame_line(1, 0.01) + frame_line(2, 0.02)[:10])
        frame, received = tracker.wait_for_frame(2.0, min_t=0.0)
        assert (frame.seq, frame.t, frame.wheels) == (1, 0.01, None)
        assert frame.poses == ((0.1, 0.2, 0.3),)
        assert before <= received <= time.monotonic()
        feed.send(frame_line(2, 0.02)[10:] + frame_line(3, 0.03))
        third, _ = tracker.wait_for_frame(2.0, min_t=0.03)
        assert third.seq == 3
        newest = tracker.newest()
        assert newest is not None and newest[0].seq == 3
        assert [f.seq for f, _ in tracker.frames()] == [1, 2, 3]


@pytest.mark.timeout(10)
def test_tracker_surfaces_a_malformed_frame(feed: FeedServer) -> None:
    with Tracker("127.0.0.1", feed.port) as tracker:
        feed.send(b'{"t": 0.1, "seq": 1, "poses": [[0.1, 0.2]]}\n')
        with pytest.raises(TrackerError, match=r"poses\[0\] is \[0.1, 0.2\], expected \[x, y"):
            tracker.wait_for_frame(2.0)
        with pytest.raises(TrackerError):
            tracker.newest()


@pytest.mark.timeout(10)
def test_tracker_surfaces_a_closed_feed_and_shuts_down_cleanly(feed: FeedServer) -> None:
    with Tracker("127.0.0.1", feed.port) as tracker:
        feed.send(frame_line(1, 0.0))
        tracker.wait_for_frame(2.0, min_t=0.0)
        feed.close()
        with pytest.raises(TrackerError, match="closed"):
            tracker.wait_for_frame(2.0)
        tracker.close()
    with pytest.raises(TrackerError, match="could not connect"):
        Tracker("127.0.0.1", feed.port, connect_timeout=0.5)


# Lines that once raised RecursionError or OverflowError inside the reader thread, which then
# died silently while newest() kept serving the last good frame.
BAD_LINES = {
    "poses nested 2000 deep": b'{"t":0.2,"seq":2,"poses":' + b"[" * 2000 + b"]" * 2000 + b"}",
    "t a 400-digit integer": b'{"t":' + b"9" * 400 + b',"seq":2,"poses":[[0.1,0.2,0.3]]}',
    "pose x a 400-digit integer": b'{"t":0.2,"seq":2,"poses":[[' + b"1" * 400 + b",0.2,0.3]]}",
    "seq a 400-digit integer": b'{"t":0.2,"seq":' + b"7" * 400 + b',"poses":[[0.1,0.2,0.3]]}',
}


@pytest.mark.timeout(20)
@pytest.mark.parametrize("line", list(BAD_LINES.values()), ids=list(BAD_LINES))
def test_a_malformed_frame_fails_the_feed_and_is_never_silent(
    feed: FeedServer, line: bytes
) -> None:
    with Tracker("127.0.0.1", feed.port) as tracker:
        feed.send(frame_line(1, 0.1))
        tracker.wait_for_frame(2.0, min_t=0.1)
        # A good frame after the bad one must not be served: the feed has failed.
        feed.send(line + b"\n" + frame_line(3, 0.3))
        with pytest.raises(TrackerError, match=r"tracker frame is not JSON \((nested|integer)"):
            tracker.wait_for_frame(5.0, min_t=0.3)
        with pytest.raises(TrackerError, match="not JSON"):
            tracker.newest()


@pytest.mark.timeout(20)
def test_any_error_in_the_reader_thread_is_recorded_as_the_feeds_failure(
    feed: FeedServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    def exhausted(line: bytes) -> Frame:
        raise MemoryError("no memory for this frame")

    with Tracker("127.0.0.1", feed.port) as tracker:
        feed.send(frame_line(1, 0.1))
        first, _ = tracker.wait_for_frame(2.0, min_t=0.1)
        assert first.seq == 1
        monkeypatch.setattr(tracker_module, "parse_frame", exhausted)
        feed.send(frame_line(2, 0.2))
        with pytest.raises(TrackerError, match=r"failed: MemoryError: no memory for this frame"):
            tracker.wait_for_frame(5.0, min_t=0.2)
        with pytest.raises(TrackerError, match="MemoryError"):
            tracker.newest()


@pytest.mark.timeout(60)
def test_idle_connections_cannot_lock_a_client_out_of_the_emulators_feed(
    emulator: EmulatorFactory,
) -> None:
    emu = emulator(robots=1)
    idle: list[socket.socket] = []
    try:
        for _ in range(64):  # the emulator's client limit, filled by connections that never read
            idle.append(socket.create_connection(emu.tracker_address, timeout=10.0))
        with emu.tracker() as tracker:
            frame, _ = tracker.wait_for_frame(5.0)
            later, _ = tracker.wait_for_frame(5.0, min_t=frame.t + 0.1)
            assert later.seq > frame.seq
        # The longest-connected idle client made room: its connection ends after what it was sent.
        oldest = idle[0]
        while oldest.recv(65536):
            pass
    finally:
        for conn in idle:
            conn.close()


SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(),
    st.text(max_size=4),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: (
        st.lists(inner, max_size=3)
        | st.dictionaries(st.sampled_from(["t", "seq", "poses", "wheels", "x"]), inner, max_size=4)
    ),
    max_leaves=6,
)
FRAMES = st.fixed_dictionaries(
    {
        "t": st.one_of(st.floats(0, 1e3), VALUES),
        "seq": st.one_of(st.integers(0, 10**6), VALUES),
        "poses": st.lists(st.lists(st.one_of(st.floats(-2, 2), SCALARS), max_size=4), max_size=3),
    },
    optional={"wheels": VALUES, "sample_t": VALUES},
)
# Byte strings that broke or stress a JSON decoder: deep nesting (3500: hypothesis raises the
# recursion limit while it runs a test), huge integers and exponents, lone quotes and escapes,
# non-ASCII and NUL bytes, stray structure.
HAZARDS = st.sampled_from(
    [
        *(b"[" * 3500, b'{"a":' * 40, b"9" * 400, b"-" + b"1" * 310, b"1e999", b"-1e-999", b"NaN"),
        *(b'"', b"\\", b"\\u", b"\xff\xfe", b"\x00", b"}", b"]", b",", b":", b"[[[[", b"0.1"),
    ]
)


def value_starts(data: bytes) -> list[int]:
    """Positions where a JSON value may start (after ``:``, ``,`` or ``[``), where a hazard
    reaches the decoder instead of failing the syntax one byte earlier."""
    return [0] + [i + 1 for i, byte in enumerate(data) if byte in b":,["]


@st.composite
def mutated(draw: st.DrawFn, documents: st.SearchStrategy[object]) -> bytes:
    """A JSON document with up to two hazards inserted at drawn positions."""
    data = json.dumps(draw(documents)).encode()
    for _ in range(draw(st.integers(0, 2))):
        at = draw(st.one_of(st.integers(0, len(data)), st.sampled_from(value_starts(data))))
        data = data[:at] + draw(HAZARDS) + data[at:]
    return data


@given(st.one_of(mutated(FRAMES), st.binary(max_size=512)))
def test_any_line_gives_a_valid_frame_or_a_tracker_error_in_bounded_time(line: bytes) -> None:
    start = time.perf_counter()
    try:
        frame = parse_frame(line)
    except TrackerError:
        pass
    else:
        assert isinstance(frame.seq, int) and math.isfinite(frame.t)
        assert all(len(pose) == 3 and all(map(math.isfinite, pose)) for pose in frame.poses)
    assert time.perf_counter() - start < 0.5
