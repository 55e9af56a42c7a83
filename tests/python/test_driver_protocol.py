"""The wire protocol without a board: encoding, framing and reply validation."""

from __future__ import annotations

import json
import math
import time

import pytest
from hypothesis import given
from hypothesis import strategies as st

from nidmpc.driver.errors import ProtocolError, UnsupportedIface
from nidmpc.driver.protocol import (
    MAX_MESSAGE_BYTES,
    PLAUSIBLE_RANGES,
    READ_IFACES,
    Entry,
    Framer,
    decode_reply,
    encode_request,
    led_entry,
    motor_entry,
    read_entry,
    wheels_entry,
)

BATTERY = [read_entry("batt_volt")]
MOTOR = [motor_entry(0.1, 0.0)]


def test_encoding_is_compact_with_keys_in_contract_order() -> None:
    data = encode_request([read_entry("batt_volt"), motor_entry(0.1, 0)])
    assert data == (
        b'{"request":["read","write"],"iface":["batt_volt","motor"],"body":[{},{"v":0.1,"w":0.0}]}'
    )


def test_encoding_rejects_empty_and_oversized_requests() -> None:
    with pytest.raises(ValueError, match="at least one entry"):
        encode_request([])
    too_many = [read_entry("batt_volt")] * 100
    with pytest.raises(ValueError, match=rf"at most {MAX_MESSAGE_BYTES}"):
        encode_request(too_many)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "0.1", None, True, [0.1]])
def test_motor_arguments_must_be_finite_reals(bad: object) -> None:
    with pytest.raises(ValueError, match=r"^v must be a finite real number, got ") as info:
        motor_entry(bad, 0.0)
    assert repr(bad) in str(info.value)
    with pytest.raises(ValueError, match=r"^right must be"):
        wheels_entry(0.0, bad)


def test_numpy_scalars_are_accepted_as_numbers() -> None:
    np = pytest.importorskip("numpy")
    entry = motor_entry(np.float32(0.5), np.int64(2))
    assert entry.body == {"v": 0.5, "w": 2.0}
    assert led_entry("left", np.array([1, 2, 3])).body == {"rgb": [1, 2, 3]}


@pytest.mark.parametrize("bad", [[256, 0, 0], [-1, 0, 0], [1.5, 2, 3], [1, 2], "abc", [True, 0, 0]])
def test_led_colours_must_be_three_bytes(bad: object) -> None:
    with pytest.raises(ValueError, match=r"^left must .*0\.\.255, got ") as info:
        led_entry("left", bad)
    assert repr(bad) in str(info.value)


def test_framer_frames_a_message_split_at_every_point() -> None:
    message = b'{"status":[1],"body":[{"batt_volt":4.1}]}'
    for cut in range(len(message) + 1):
        framer = Framer()
        assert framer.feed(message[:cut]) == ([] if cut < len(message) else [message])
        if cut < len(message):
            assert framer.feed(message[cut:]) == [message]
        assert framer.pending == 0


def test_framer_byte_by_byte_and_glued_messages() -> None:
    first = b'{"status":[1],"body":[{}]}'
    second = b'{"status":[],"body":[]}'
    framer = Framer()
    out: list[bytes] = []
    for byte in first + second + first[:5]:
        out += framer.feed(bytes([byte]))
    assert out == [first, second]
    assert framer.in_message and framer.pending == 5


def test_framer_skips_garbage_and_stray_braces_before_a_message() -> None:
    message = b'{"a":1}'
    framer = Framer()
    assert framer.feed(b"\x00\xff}}]\r\n xyz" + message + b"\n}") == [message]
    assert framer.discarded == 13
    assert not framer.in_message


@pytest.mark.parametrize(
    "message",
    [
        b'{"iface":["}{}"]}',
        b'{"iface":["a\\"}"]}',
        b'{"iface":["a\\\\"],"x":{}}',
        b'{"s":"{{{{","t":"\\\\\\"}"}',
        b'{"nested":{"deeper":{"x":[{},{}]}}}',
    ],
)
def test_framer_respects_strings_escapes_and_nesting(message: bytes) -> None:
    framer = Framer()
    assert framer.feed(message + b'{"next":0}') == [message, b'{"next":0}']
    json.loads(message)


def test_framer_buffer_is_bounded_and_resynchronises() -> None:
    framer = Framer(max_bytes=MAX_MESSAGE_BYTES)
    huge = b'{"pad":"' + b"}{" * 5000 + b'","x":{"y":{}}}'
    assert framer.feed(huge[:3000]) == []
    assert framer.pending <= MAX_MESSAGE_BYTES
    assert framer.overflows == 1
    assert framer.feed(huge[3000:] + b'{"ok":1}') == [b'{"ok":1}']
    assert framer.pending == 0
    with pytest.raises(ValueError, match="max_bytes must be at least 2048, got 100"):
        Framer(max_bytes=100)


def test_framer_reset_forgets_a_partial_message() -> None:
    framer = Framer()
    framer.feed(b'{"status":[1],"bo')
    framer.reset()
    assert framer.feed(b'dy":[1]}{"a":"b"}') == [b'{"a":"b"}']


def test_decode_returns_typed_values_in_order() -> None:
    entries = [
        read_entry("batt_volt"),
        read_entry("charge_status"),
        read_entry("bus_volt"),
        read_entry("encoders"),
        motor_entry(0.0, 0.0),
    ]
    reply = (
        b'{"status":[1,1,1,1,1],"body":[{"batt_volt":4},{"charge_status":true},'
        b'{"bus_volt":4187.5},{"encoders":[2810,-3]},{}]}'
    )
    values = decode_reply(reply, entries)
    assert values == [4.0, True, 4187.5, (2810, -3), None]
    assert isinstance(values[0], float)


@pytest.mark.parametrize(
    ("reply", "entries", "message"),
    [
        (b"{batt_volt:4.1}", BATTERY, "not ASCII JSON"),
        (b'{"status":[1],"body":[{"batt_volt":4.1}]}\xff', BATTERY, "not ASCII JSON"),
        (b'{"body":[{}]}', MOTOR, r"missing \['status'\]"),
        (b'{"status":[1],"body":[{}],"x":1}', MOTOR, r"unexpected \['x'\]"),
        (b'{"status":1,"body":{"bat_volt":4.3}}', BATTERY, "status is 1, expected an array"),
        (b'{"status":[],"body":[]}', MOTOR, "could not parse the request"),
        (b'{"status":[1,1],"body":[{},{}]}', MOTOR, "body has 2 entries for 1 requested"),
        (b'{"status":[1,1],"body":[{}]}', MOTOR, "status has 2 entries for 1"),
        (b'{"status":[0],"body":[{}]}', MOTOR, r"status\[0\] is 0, expected 1"),
        (b'{"status":[true],"body":[{}]}', MOTOR, r"status\[0\] is True, expected 1"),
        (b'{"status":[1],"body":[5]}', MOTOR, r"body\[0\] is 5, expected an object"),
        (b'{"status":[1],"body":[{"x":1}]}', MOTOR, r"for write motor is \{'x': 1\}"),
        (b'{"status":[1],"body":[{}]}', BATTERY, r"has keys \[\], expected \['batt_volt'\]"),
        (b'{"status":[1],"body":[{"batt_volt":"4.1"}]}', BATTERY, "'4.1', expected a number"),
        (b'{"status":[1],"body":[{"batt_volt":NaN}]}', BATTERY, "expected a finite number"),
        (
            b'{"status":[1],"body":[{"charge_status":1}]}',
            [read_entry("charge_status")],
            "expected true or false",
        ),
        (
            b'{"status":[1],"body":[{"encoders":[1]}]}',
            [read_entry("encoders")],
            "expected two integer counts",
        ),
    ],
)
def test_decode_names_what_is_wrong(reply: bytes, entries: list[Entry], message: str) -> None:
    with pytest.raises(ProtocolError, match=message):
        decode_reply(reply, entries)


def test_short_status_means_an_unsupported_iface() -> None:
    with pytest.raises(UnsupportedIface, match=r"did not recognise 1 of them.*'encoders'"):
        decode_reply(b'{"status":[],"body":[{}]}', [read_entry("encoders")])
    with pytest.raises(UnsupportedIface):
        decode_reply(
            b'{"status":[1],"body":[{"batt_volt":4.1},{}]}',
            [read_entry("batt_volt"), wheels_entry(1, 1)],
        )


# Replies that once raised RecursionError or OverflowError, which are not driver errors.
DEEP_OR_HUGE = {
    "body nested 990 deep": b'{"status":[1],"body":[' + b"[" * 990 + b"]" * 990 + b"]}",
    "body nested 2000 deep": b'{"status":[1],"body":[' + b"[" * 2000 + b"]" * 2000 + b"]}",
    "status nested 600 deep": b'{"status":' + b"[" * 600 + b"]" * 600 + b',"body":[{}]}',
    "battery a 310-digit integer": b'{"status":[1],"body":[{"batt_volt":' + b"4" * 310 + b"}]}",
    "battery a 4000-digit integer": b'{"status":[1],"body":[{"batt_volt":' + b"4" * 4000 + b"}]}",
    "status a 400-digit integer": b'{"status":[' + b"1" * 400 + b'],"body":[{"batt_volt":4.1}]}',
}


@pytest.mark.parametrize("reply", list(DEEP_OR_HUGE.values()), ids=list(DEEP_OR_HUGE))
def test_deep_nesting_and_huge_integers_are_protocol_errors(reply: bytes) -> None:
    framer = Framer()
    assert framer.feed(reply) == [reply]  # each fits the framer, so it reaches decode_reply
    with pytest.raises(ProtocolError, match=r"not ASCII JSON \((nested deeper|integer)"):
        decode_reply(reply, BATTERY)


def test_nesting_within_the_limit_still_decodes_to_a_clear_error() -> None:
    reply = b'{"status":[1],"body":[{"batt_volt":' + b"[" * 10 + b"]" * 10 + b"}]}"
    with pytest.raises(ProtocolError, match=r"batt_volt is \[\[\[\[\[\[.*expected a number"):
        decode_reply(reply, BATTERY)


ENCODERS = [read_entry("encoders")]


@pytest.mark.parametrize(
    ("reply", "entries", "message"),
    [
        (b'{"status":[1],"body":[{"batt_volt":-5.0}]}', BATTERY, r"-5\.0, outside the plausible 0"),
        (b'{"status":[1],"body":[{"batt_volt":1e308}]}', BATTERY, r"outside the plausible 0\.\.10"),
        (b'{"status":[1],"body":[{"batt_volt":10.5}]}', BATTERY, r"outside the plausible 0\.\.10"),
        (
            b'{"status":[1],"body":[{"bus_volt":-1.0}]}',
            [read_entry("bus_volt")],
            r"outside the plausible 0\.\.10000",
        ),
        (
            b'{"status":[1],"body":[{"encoders":[9223372036854775808,0]}]}',
            ENCODERS,
            r"expected two integer counts \(signed 64-bit\)",
        ),
        (
            b'{"status":[1],"body":[{"encoders":[0,' + b"9" * 19 + b"]}]}",
            ENCODERS,
            r"expected two integer counts \(signed 64-bit\)",
        ),
        (
            b'{"status":[1.0],"body":[{"batt_volt":4.1}]}',
            BATTERY,
            r"1\.0, expected 1 \(an integer\)",
        ),
        (
            b'{"status":[1e0],"body":[{"batt_volt":4.1}]}',
            BATTERY,
            r"1\.0, expected 1 \(an integer\)",
        ),
    ],
)
def test_implausible_values_and_inexact_status_are_protocol_errors(
    reply: bytes, entries: list[Entry], message: str
) -> None:
    with pytest.raises(ProtocolError, match=message):
        decode_reply(reply, entries)


def test_plausible_extremes_are_accepted() -> None:
    assert decode_reply(b'{"status":[1],"body":[{"batt_volt":0}]}', BATTERY) == [0.0]
    assert decode_reply(b'{"status":[1],"body":[{"batt_volt":10.0}]}', BATTERY) == [10.0]
    low, high = -(2**63), 2**63 - 1
    reply = f'{{"status":[1],"body":[{{"encoders":[{low},{high}]}}]}}'.encode()
    assert decode_reply(reply, ENCODERS) == [(low, high)]


def test_of_a_key_given_twice_the_first_counts_as_on_the_board() -> None:
    # docs/protocol.md section 3: the board takes the first occurrence; so does the driver.
    ok_then_short = b'{"status":[1],"body":[{"batt_volt":4.1}],"status":[]}'
    assert decode_reply(ok_then_short, BATTERY) == [4.1]
    short_then_ok = b'{"status":[],"body":[{"batt_volt":4.1}],"status":[1]}'
    with pytest.raises(UnsupportedIface):
        decode_reply(short_then_ok, BATTERY)
    twice_in_body = b'{"status":[1],"body":[{"batt_volt":4.1,"batt_volt":-1}]}'
    assert decode_reply(twice_in_body, BATTERY) == [4.1]


SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(),
    st.text(max_size=4),
)
IFACE_KEYS = st.sampled_from([*READ_IFACES, "motor", "x"])
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(IFACE_KEYS, inner, max_size=3),
    max_leaves=6,
)
REPLIES = st.fixed_dictionaries(
    {
        "status": st.lists(st.one_of(st.just(1), SCALARS), max_size=3),
        "body": st.lists(st.dictionaries(IFACE_KEYS, VALUES, max_size=2), max_size=3),
    },
    optional={"x": VALUES},
)
REQUESTS = st.lists(
    st.one_of(st.sampled_from(list(READ_IFACES)).map(read_entry), st.just(motor_entry(0.1, 0.0))),
    min_size=1,
    max_size=4,
)
# Byte strings that broke or stress a JSON decoder: deep nesting (3500: hypothesis raises the
# recursion limit while it runs a test), huge integers and exponents, lone quotes and escapes,
# non-ASCII and NUL bytes, stray structure.
HAZARDS = st.sampled_from(
    [
        *(b"[" * 3500, b'{"a":' * 40, b"4" * 400, b"-" + b"1" * 310, b"1e999", b"-1e-999", b"NaN"),
        *(b'"', b"\\", b"\\u", b"\xff\xfe", b"\x00", b"{", b"}", b"]", b",", b":", b"[[[[", b"1.0"),
    ]
)


def value_starts(data: bytes) -> list[int]:
    """Positions where a JSON value may start (after ``:``, ``,`` or ``[``), where a hazard
    reaches the decoder instead of failing the syntax one byte earlier."""
    return [0] + [i + 1 for i, byte in enumerate(data) if byte in b":,["]


@st.composite
def byte_streams(draw: st.DrawFn) -> tuple[bytes, list[int]]:
    """A reply with up to two hazards inserted, or random bytes; and where to split it."""
    if draw(st.booleans()):
        data = json.dumps(draw(REPLIES), separators=(",", ":")).encode()
        for _ in range(draw(st.integers(0, 2))):
            at = draw(st.one_of(st.integers(0, len(data)), st.sampled_from(value_starts(data))))
            data = data[:at] + draw(HAZARDS) + data[at:]
    else:
        data = draw(st.binary(max_size=512))
    cuts = sorted(draw(st.lists(st.integers(0, len(data)), max_size=4)))
    return data, cuts


@given(byte_streams(), REQUESTS)
def test_any_reply_bytes_give_values_or_a_protocol_error_in_bounded_time(
    stream: tuple[bytes, list[int]], entries: list[Entry]
) -> None:
    data, cuts = stream
    start = time.perf_counter()
    framer = Framer()
    messages: list[bytes] = []
    for lo, hi in zip([0, *cuts], [*cuts, len(data)]):
        messages += framer.feed(data[lo:hi])
        assert framer.pending <= framer.max_bytes
    for message in messages:
        try:
            values = decode_reply(message, entries)
        except ProtocolError:  # UnsupportedIface is one
            continue
        assert len(values) == len(entries)
        for entry, value in zip(entries, values):
            if isinstance(value, float):
                low, high = PLAUSIBLE_RANGES[entry.iface]
                assert low <= value <= high
    assert time.perf_counter() - start < 0.5
