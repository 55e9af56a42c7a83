"""nidmpc.network.wire: the real formats byte for byte, and bounded, validated decoding."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from nidmpc.network import wire
from nidmpc.network.wire import Command, Rejected, RobotPose

FIXTURES = json.loads(
    (Path(__file__).parents[1] / "data" / "mqtt_fixtures.json").read_text(encoding="utf-8")
)


@pytest.mark.parametrize("name", ["command_spaced", "command_gson", "command_leds"])
def test_commands_in_the_real_formats_are_read(name: str) -> None:
    fixture = FIXTURES[name]
    command = wire.decode_command(fixture["payload"].encode())
    assert isinstance(command, Command)
    assert (command.v, command.w) == (fixture["v"], fixture["w"])
    assert command.stamp is None
    if "left_led" in fixture:
        assert command.left_led == tuple(fixture["left_led"])
        assert command.right_led == tuple(fixture["right_led"])
    assert wire.command_topic(fixture["topic"].split("/")[1]) == fixture["topic"]


def test_a_command_is_written_byte_for_byte_as_the_real_senders_json_dumps() -> None:
    fixture = FIXTURES["command_spaced"]
    assert wire.encode_command(fixture["v"], fixture["w"]) == fixture["payload"].encode()
    stamped = json.loads(wire.encode_command(0.1, -0.2, stamp=12.5))
    assert stamped == {"v": 0.1, "w": -0.2, "t_pub": 12.5}
    with pytest.raises(ValueError, match="finite"):
        wire.encode_command(math.nan, 0.0)


@pytest.mark.parametrize("name", ["tracker_frame", "tracker_frame_padded"])
def test_a_tracker_frame_is_read_and_written_byte_for_byte(name: str) -> None:
    fixture = FIXTURES[name]
    payload = fixture["payload"].encode()
    frame = wire.decode_frame(payload, ["3", "7"])
    assert isinstance(frame, wire.Frame)
    assert not frame.bad and frame.unknown == 0
    expected = {k: RobotPose(**v) for k, v in fixture["poses"].items()}
    assert frame.poses == expected
    assert wire.encode_frame(frame.poses, pad_to=fixture.get("pad_to", 0)) == payload
    assert fixture["topic"] == wire.TRACKER_TOPIC


def test_frames_round_to_three_decimals_and_carry_no_time_or_sequence() -> None:
    payload = wire.encode_frame({"12": RobotPose(0.12345, -1.0006, 3.14159, 4.2, True)})
    data = json.loads(payload)
    assert data == {
        "12": {"x": 0.123, "y": -1.001, "theta": 3.142, "batt_volt": 4.2, "charge_status": True}
    }
    with pytest.raises(ValueError, match="not finite"):
        wire.encode_frame({"1": RobotPose(math.inf, 0.0, 0.0)})


def test_status_and_vizier_messages_match_the_fixtures() -> None:
    fixture = FIXTURES["status"]
    assert wire.encode_status(4.06, False) == fixture["body"]
    assert wire.decode_status(fixture["body"]) == {"batt_volt": 4.06, "charge_status": False}
    assert wire.status_link("3") == fixture["link"]


@pytest.mark.parametrize(
    ("payload", "kind"),
    [
        (b"{not json", "malformed"),
        (b"\xff\xfe", "malformed"),
        (b"[0.1, 0.2]", "malformed"),
        (b'{"v": 0.1}', "invalid"),
        (b'{"v": "0.1", "w": 0}', "invalid"),
        (b'{"v": true, "w": 0}', "invalid"),
        (b'{"v": NaN, "w": 0}', "malformed"),
        (b'{"v": 1e400, "w": 0}', "invalid"),
        (b'{"v": 0.1, "w": 0.0, "v": 5.0}', "duplicate"),
        (b'{"v": 0.1, "w": 0, "left_led": [300, 0, 0]}', "invalid"),
        (b'{"v": 0.0, "w": 0.0, "pad": "' + b"x" * 2000 + b'"}', "oversized"),
        (b"[" * 100000, "oversized"),
        (b'{"v": 5.0, "w": 0}', "invalid"),
    ],
)
def test_bad_commands_are_refused_with_their_kind(payload: bytes, kind: str) -> None:
    result = wire.decode_command(payload, max_v=0.2, max_w=3.8)
    assert isinstance(result, Rejected), result
    assert result.kind == kind
    assert result.reason


def test_deep_nesting_is_malformed_not_a_crash() -> None:
    result = wire.decode_frame(b"[" * 50000 + b"]" * 50000, ["1"])
    assert isinstance(result, Rejected)


def test_bad_frames_and_entries_are_refused_and_unknown_ids_counted() -> None:
    assert wire.decode_frame(b'{"1": {"x": 0, "y": 0, "theta": 0}, "1": {}}', ["1"]) == Rejected(
        "duplicate", "tracker frame: key '1' appears twice"
    )
    big = b"{" + b" " * (wire.MAX_FRAME_BYTES + 1) + b"}"
    oversized = wire.decode_frame(big, ["1"])
    assert isinstance(oversized, Rejected) and oversized.kind == "oversized"
    frame = wire.decode_frame(
        b'{"1": {"x": 0.5, "y": 0, "theta": 0}, "2": {"x": "a"}, "99": {"x": 0}}', ["1", "2"]
    )
    assert isinstance(frame, wire.Frame)
    assert list(frame.poses) == ["1"] and list(frame.bad) == ["2"] and frame.unknown == 1
    counters = wire.Counters()
    counters.reject(Rejected("malformed", "x"))
    assert counters.refused == 1 and counters.as_dict()["malformed"] == 1


@pytest.mark.parametrize("bad", ["", "a/b", "+", "#", " 3", "x" * 65, True, 1.5])
def test_robot_ids_that_cannot_name_a_topic_are_refused(bad: object) -> None:
    with pytest.raises(ValueError, match="robot id"):
        wire.check_robot_id(bad)
