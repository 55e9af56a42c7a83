#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Regenerate tests/data/protocol_vectors.json from the rules in docs/protocol.md.

Usage: python3 firmware_sim/tools/gen_protocol_vectors.py [OUTPUT]
(default OUTPUT: tests/data/protocol_vectors.json relative to the repository root).
"""

import json
import pathlib
import sys

EMPTY = {"status": [], "body": []}
OK1 = {"status": [1], "body": [{}]}
UNRECOGNISED1 = {"status": [], "body": [{}]}


def enc(obj):
    """Encode a request exactly as the driver does."""
    return json.dumps(obj, separators=(",", ":"))


def req(*entries):
    """entries: (method, iface, body) triples -> request dict."""
    return {
        "request": [e[0] for e in entries],
        "iface": [e[1] for e in entries],
        "body": [e[2] for e in entries],
    }


def read(iface):
    return ("read", iface, {})


def write(iface, body):
    return ("write", iface, body)


vectors = []


def add(name, description, request=None, reply=None, *, replies=None, request_hex=None,
        chunks=None, driver=None, board=None, reply_after_idle=False):
    v = {"name": name, "description": description}
    if request_hex is not None:
        v["request_hex"] = request_hex
    else:
        v["request"] = request
    if chunks is not None:
        assert "".join(chunks) == request, name
        v["chunks"] = chunks
    if replies is None:
        replies = [] if reply is None else [reply]
    v["reply"] = replies[0] if replies else None
    v["replies"] = replies
    if reply_after_idle:
        v["reply_after_idle"] = True
    if board is not None:
        v["board"] = board
    if driver is not None:
        v["driver"] = driver
    vectors.append(v)


# --- every iface, one at a time, with the driver's typed call -------------------------------
add("read_batt_volt", "Battery voltage in volts.", enc(req(read("batt_volt"))),
    {"status": [1], "body": [{"batt_volt": "<float>"}]},
    driver={"call": "read_battery", "kwargs": {}})
add("read_charge_status", "Charger present (bool).", enc(req(read("charge_status"))),
    {"status": [1], "body": [{"charge_status": "<bool>"}]},
    driver={"call": "read_charge_status", "kwargs": {}})
add("read_bus_volt", "INA260 bus voltage in millivolts.", enc(req(read("bus_volt"))),
    {"status": [1], "body": [{"bus_volt": "<float>"}]},
    driver={"call": "read_bus_voltage", "kwargs": {}})
add("read_bus_current", "INA260 bus current in milliamperes.", enc(req(read("bus_current"))),
    {"status": [1], "body": [{"bus_current": "<float>"}]},
    driver={"call": "read_bus_current", "kwargs": {}})
add("read_power", "INA260 power in milliwatts.", enc(req(read("power"))),
    {"status": [1], "body": [{"power": "<float>"}]},
    driver={"call": "read_power", "kwargs": {}})
add("read_encoders", "Extension: cumulative encoder counts [left, right].",
    enc(req(read("encoders"))), {"status": [1], "body": [{"encoders": ["<int>", "<int>"]}]},
    driver={"call": "read_encoders", "kwargs": {}})
add("write_motor", "Unicycle set-point v (m/s), w (rad/s).",
    enc(req(write("motor", {"v": 0.1, "w": 0.0}))), OK1,
    driver={"call": "set_motor", "kwargs": {"v": 0.1, "w": 0.0}})
add("write_motor_turning", "Unicycle set-point with rotation.",
    enc(req(write("motor", {"v": 0.05, "w": -1.5}))), OK1,
    driver={"call": "set_motor", "kwargs": {"v": 0.05, "w": -1.5}})
add("write_wheels", "Extension: wheel set-points left, right (rad/s).",
    enc(req(write("wheels", {"left": 2.5, "right": -2.5}))), OK1,
    driver={"call": "set_wheels", "kwargs": {"left": 2.5, "right": -2.5}})
add("write_left_led", "Left LED colour.", enc(req(write("left_led", {"rgb": [255, 0, 0]}))), OK1,
    driver={"call": "set_leds", "kwargs": {"left": [255, 0, 0]}})
add("write_right_led", "Right LED colour.", enc(req(write("right_led", {"rgb": [0, 0, 255]}))),
    OK1, driver={"call": "set_leds", "kwargs": {"right": [0, 0, 255]}})
add("write_both_leds", "Both LEDs in one request, left first.",
    enc(req(write("left_led", {"rgb": [0, 128, 0]}), write("right_led", {"rgb": [10, 20, 30]}))),
    {"status": [1, 1], "body": [{}, {}]},
    driver={"call": "set_leds", "kwargs": {"left": [0, 128, 0], "right": [10, 20, 30]}})

# --- batching --------------------------------------------------------------------------------
add("batch_status_and_motor", "The real host's batch: two reads and a motor write.",
    enc(req(read("batt_volt"), read("charge_status"), write("motor", {"v": 0.1, "w": 0.0}))),
    {"status": [1, 1, 1],
     "body": [{"batt_volt": "<float>"}, {"charge_status": "<bool>"}, {}]},
    driver={"call": "batch", "calls": [
        {"call": "read_battery", "kwargs": {}},
        {"call": "read_charge_status", "kwargs": {}},
        {"call": "set_motor", "kwargs": {"v": 0.1, "w": 0.0}}]})
add("batch_encoders_and_wheels", "Extension batch: read encoders, then write wheels.",
    enc(req(read("encoders"), write("wheels", {"left": 1.0, "right": 1.0}))),
    {"status": [1, 1], "body": [{"encoders": ["<int>", "<int>"]}, {}]},
    driver={"call": "batch", "calls": [
        {"call": "read_encoders", "kwargs": {}},
        {"call": "set_wheels", "kwargs": {"left": 1.0, "right": 1.0}}]})
add("batch_all_reads", "Every read iface in one request.",
    enc(req(read("batt_volt"), read("charge_status"), read("bus_volt"), read("bus_current"),
            read("power"), read("encoders"))),
    {"status": [1, 1, 1, 1, 1, 1],
     "body": [{"batt_volt": "<float>"}, {"charge_status": "<bool>"}, {"bus_volt": "<float>"},
              {"bus_current": "<float>"}, {"power": "<float>"},
              {"encoders": ["<int>", "<int>"]}]})
add("batch_empty", "Zero entries: an empty reply.", enc(req()), EMPTY)

# --- framing -------------------------------------------------------------------------------
r = enc(req(write("motor", {"v": 0.1, "w": 0.0})))
add("split_in_three", "One request arriving in three reads; one reply after the last brace.",
    r, OK1, chunks=[r[:7], r[7:40], r[40:]])
r = enc(req(read("batt_volt")))
add("split_inside_string", "Split inside a string and inside the body object.",
    r, {"status": [1], "body": [{"batt_volt": "<float>"}]},
    chunks=[r[:30], r[30:len(r) - 2], r[len(r) - 2:]])
a = enc(req(write("motor", {"v": 0.0, "w": 0.0})))
b = enc(req(read("batt_volt")))
add("glued_two_requests", "Two requests in one read: two replies, in order.", a + b,
    replies=[OK1, {"status": [1], "body": [{"batt_volt": "<float>"}]}])
c = enc(req(read("charge_status")))
add("glued_across_chunks", "The second request starts in the chunk that ends the first.",
    a + c, replies=[OK1, {"status": [1], "body": [{"charge_status": "<bool>"}]}],
    chunks=[a[:-5], a[-5:] + c[:10], c[10:]])
add("newline_terminated", "A trailing newline (or CR LF) is ignored between messages.",
    enc(req(read("charge_status"))) + "\r\n", {"status": [1], "body": [{"charge_status": "<bool>"}]})
add("pretty_printed", "Whitespace anywhere JSON allows it is accepted (json.dumps default).",
    json.dumps(req(read("batt_volt"))), {"status": [1], "body": [{"batt_volt": "<float>"}]})
add("leading_garbage_skipped", "Bytes before the first '{' are discarded.",
    "xyz\n\x00 " + enc(req(read("charge_status"))),
    {"status": [1], "body": [{"charge_status": "<bool>"}]})
add("braces_inside_strings", "Braces inside a string do not end the message; unknown iface.",
    enc(req(("read", "}{}", {}))), UNRECOGNISED1)
add("escaped_quote_inside_string", "An escaped quote does not end a string.",
    enc(req(("read", 'a"}', {}))), UNRECOGNISED1)

# --- bad input -----------------------------------------------------------------------------
add("unknown_iface", "GTernal-only iface: body {} but no status entry.",
    enc(req(read("distances"))), UNRECOGNISED1)
add("unknown_iface_in_batch", "Unknown iface in the middle: status shorter than body.",
    enc(req(read("batt_volt"), read("orientation"), write("motor", {"v": 0.0, "w": 0.0}))),
    {"status": [1, 1], "body": [{"batt_volt": "<float>"}, {}, {}]})
add("wheels_on_unextended_board", "A board without extensions answers wheels as unknown.",
    enc(req(write("wheels", {"left": 1.0, "right": 1.0}))), UNRECOGNISED1,
    board={"extensions": False})
add("encoders_on_unextended_board", "A board without extensions answers encoders as unknown.",
    enc(req(read("encoders"))), UNRECOGNISED1, board={"extensions": False})
add("write_to_read_iface", "Writing a read iface is unrecognised.",
    enc(req(write("batt_volt", {"batt_volt": 3.0}))), UNRECOGNISED1)
add("read_of_write_iface", "Reading a write iface is unrecognised.",
    enc(req(read("motor"))), UNRECOGNISED1)
add("read_body_ignored", "A read's body is ignored, whatever it holds.",
    enc(req(("read", "charge_status", {"x": [1, 2]}))),
    {"status": [1], "body": [{"charge_status": "<bool>"}]})
add("sticky_method", "A method other than read/write reuses the previous entry's method.",
    enc(req(read("batt_volt"), ("fetch", "charge_status", {}))),
    {"status": [1, 1], "body": [{"batt_volt": "<float>"}, {"charge_status": "<bool>"}]})
add("sticky_method_initially_ignore", "A bad first method: the entry is ignored.",
    enc(req(("get", "batt_volt", {}))), UNRECOGNISED1)
add("method_not_a_string", "A non-string method counts as 'other than read/write'.",
    '{"request":[1],"iface":["batt_volt"],"body":[{}]}', UNRECOGNISED1)
add("iface_not_a_string", "A non-string iface is unknown.",
    '{"request":["read"],"iface":[7],"body":[{}]}', UNRECOGNISED1)
add("mismatched_lengths_prefix", "Arrays of different lengths: only the common prefix is served.",
    '{"request":["read","read"],"iface":["batt_volt"],"body":[{},{}]}',
    {"status": [1], "body": [{"batt_volt": "<float>"}]})
add("missing_body_array", "No body array: common prefix is empty.",
    '{"request":["read"],"iface":["batt_volt"]}', EMPTY)
add("arrays_not_arrays", "Scalars instead of arrays count as empty arrays.",
    '{"request":"read","iface":"batt_volt","body":{}}', EMPTY)
add("empty_object", "An empty object is a request with no entries.", "{}", EMPTY)
add("unparseable_trailing_comma", "Not valid JSON: empty reply.",
    '{"request":["read"],"iface":["batt_volt"],"body":[{}],}', EMPTY)
add("unparseable_unquoted_keys", "Not valid JSON: empty reply.",
    '{request:["read"],iface:["batt_volt"],body:[{}]}', EMPTY)
add("too_deep", "Nesting deeper than 16 levels: unparseable.",
    '{"request":' + "[" * 40 + "]" * 40 + ',"iface":[],"body":[]}', EMPTY)
add("motor_missing_w", "A motor body without w is rejected: no status, no effect.",
    enc(req(write("motor", {"v": 0.1}))), UNRECOGNISED1)
add("motor_string_value", "A motor value that is a string is rejected.",
    '{"request":["write"],"iface":["motor"],"body":[{"v":"0.1","w":0.0}]}', UNRECOGNISED1)
add("motor_nan", "NaN (as Python's json.dumps writes it) is rejected.",
    '{"request":["write"],"iface":["motor"],"body":[{"v":NaN,"w":0.0}]}', UNRECOGNISED1)
add("motor_infinity_overflow", "A number that overflows a double (1e999) is rejected.",
    '{"request":["write"],"iface":["motor"],"body":[{"v":1e999,"w":0.0}]}', UNRECOGNISED1)
add("motor_huge_v_clipped", "A huge finite v is accepted; each wheel is clipped to its limit.",
    '{"request":["write"],"iface":["motor"],"body":[{"v":1e300,"w":0.0}]}', OK1)
add("motor_body_not_object", "A write body that is not an object is rejected.",
    '{"request":["write"],"iface":["motor"],"body":[5]}', UNRECOGNISED1)
add("wheels_infinity", "Infinity is rejected.",
    '{"request":["write"],"iface":["wheels"],"body":[{"left":Infinity,"right":0.0}]}',
    UNRECOGNISED1)
add("led_out_of_range", "An rgb value outside 0..255 is rejected.",
    enc(req(write("left_led", {"rgb": [256, 0, 0]}))), UNRECOGNISED1)
add("led_wrong_length", "rgb must have exactly three entries.",
    enc(req(write("right_led", {"rgb": [1, 2]}))), UNRECOGNISED1)
add("led_fraction", "rgb entries must be integers.",
    enc(req(write("right_led", {"rgb": [1.5, 2, 3]}))), UNRECOGNISED1)
add("oversize_message", "A message longer than 2048 bytes is discarded: empty reply.",
    enc({"request": ["read"], "iface": ["batt_volt"], "body": [{}], "pad": "x" * 2100}), EMPTY)
add("oversize_then_valid", "After an oversize message the next request is served normally.",
    enc({"request": [], "iface": [], "body": [], "pad": "{" * 2100})
    + enc(req(read("charge_status"))),
    replies=[EMPTY, {"status": [1], "body": [{"charge_status": "<bool>"}]}])
add("truncated_then_idle", "A message cut short: after 1 s of silence the board answers empty.",
    '{"request":["read"],"iface":["batt', EMPTY, reply_after_idle=True)
add("binary_garbage_no_brace", "Binary garbage without '{' is discarded silently.",
    None, None, request_hex="fffe00017f80c3a90d0a")
add("binary_garbage_in_braces", "Non-ASCII bytes inside a message make it unparseable.",
    None, EMPTY, request_hex="7bfffe7d")
add("stray_close_braces", "Close braces outside a message are discarded.", "}}]" + "\n", None)
add("non_ascii_in_string", "Bytes >= 0x80 are not ASCII: unparseable.",
    None, EMPTY,
    request_hex=('{"request":["read"],"iface":["batt_volt\u00e9"],"body":[{}]}')
    .encode("utf-8").hex())

# --- bad replies the driver must reject ----------------------------------------------------
bv = enc(req(read("batt_volt")))
bv_reply = {"status": [1], "body": [{"batt_volt": "<float>"}]}
mo = enc(req(write("motor", {"v": 0.0, "w": 0.0})))
for name, desc, request, reply, call, kwargs, bad in [
    ("reply_not_json", "A brace-balanced reply that is not JSON.", bv, bv_reply,
     "read_battery", {}, '{status:[1],body:[{batt_volt:4.1}]}'),
    ("reply_length_mismatch", "status and body lengths differ.", mo, OK1,
     "set_motor", {"v": 0.0, "w": 0.0}, '{"status":[],"body":[{}]}'),
    ("reply_wrong_entry_count", "status/body agree but not with the entries sent.", mo, OK1,
     "set_motor", {"v": 0.0, "w": 0.0}, '{"status":[1,1],"body":[{},{}]}'),
    ("reply_missing_status", "No status key.", mo, OK1,
     "set_motor", {"v": 0.0, "w": 0.0}, '{"body":[{}]}'),
    ("reply_missing_body", "No body key.", bv, bv_reply,
     "read_battery", {}, '{"status":[1]}'),
    ("reply_scalar_form", "The stale scalar form from old host comments.", bv, bv_reply,
     "read_battery", {}, '{"status":1,"body":{"bat_volt":4.3}}'),
    ("reply_missing_value_key", "A read body without the iface key.", bv, bv_reply,
     "read_battery", {}, '{"status":[1],"body":[{}]}'),
    ("reply_value_wrong_type", "batt_volt as a string.", bv, bv_reply,
     "read_battery", {}, '{"status":[1],"body":[{"batt_volt":"4.1"}]}'),
    ("reply_status_not_one", "A status entry other than 1.", mo, OK1,
     "set_motor", {"v": 0.0, "w": 0.0}, '{"status":[0],"body":[{}]}'),
    ("reply_encoders_wrong_shape", "encoders must be two integers.",
     enc(req(read("encoders"))), {"status": [1], "body": [{"encoders": ["<int>", "<int>"]}]},
     "read_encoders", {}, '{"status":[1],"body":[{"encoders":[1]}]}'),
]:
    add(name, desc, request, reply,
        driver={"call": call, "kwargs": kwargs, "reply_bytes": bad, "error": "ProtocolError"})

# Typed calls decode good replies into values.
add("driver_decodes_battery", "read_battery returns batt_volt in volts.", bv, bv_reply,
    driver={"call": "read_battery", "kwargs": {},
            "reply_bytes": '{"status":[1],"body":[{"batt_volt":4.02}]}', "result": 4.02})
add("driver_decodes_encoders", "read_encoders returns [left, right] counts.",
    enc(req(read("encoders"))), {"status": [1], "body": [{"encoders": ["<int>", "<int>"]}]},
    driver={"call": "read_encoders", "kwargs": {},
            "reply_bytes": '{"status":[1],"body":[{"encoders":[2810,-5]}]}',
            "result": [2810, -5]})

for v in vectors:
    for key in ("request",):
        if key in v and v[key] is not None:
            assert all(ord(ch) < 128 for ch in v[key]), v["name"]

doc = {
    "version": 1,
    "spec": "docs/protocol.md",
    "generator": "firmware_sim/tools/gen_protocol_vectors.py",
    "vectors": vectors,
}
names = [v["name"] for v in vectors]
assert len(names) == len(set(names))
root = pathlib.Path(__file__).resolve().parents[2]
out = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else root / "tests/data/protocol_vectors.json"
# One vector per line keeps diffs readable.
lines = ",\n  ".join(json.dumps(v, ensure_ascii=True) for v in vectors)
head = json.dumps({k: doc[k] for k in ("version", "spec", "generator")}, ensure_ascii=True)[:-1]
text = head + ',\n "vectors": [\n  ' + lines + "\n ]\n}\n"
assert json.loads(text) == doc
out.write_text(text, encoding="ascii")
print(f"{len(vectors)} vectors -> {out}")
