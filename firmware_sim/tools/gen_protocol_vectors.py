#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Regenerate tests/data/protocol_vectors.json from the rules in docs/protocol.md.

The replies are those of the real firmwares (GRITSbot X, X3, GTernal) as docs/protocol.md
describes them; a vector's "board" says which variants it holds for ("variants", default all)
and whether the board has nidmpc's extensions ("extensions", default false: a real board).

Usage: python3 firmware_sim/tools/gen_protocol_vectors.py [OUTPUT]
(default OUTPUT: tests/data/protocol_vectors.json relative to the repository root).
"""

import json
import pathlib
import sys

X, X3, GT = "gritsbot-x", "gritsbot-x3", "gternal"
ALL = [X, X3, GT]
UART = [X3, GT]
INA = [X3, GT]  # boards with the INA260 reads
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
        chunks=None, driver=None, board=None, reply_after_idle=False, variants=None,
        extensions=None, split_invariant=True, fresh_board=False):
    if variants is not None or extensions is not None:
        board = dict(board or {})
        if variants is not None:
            board["variants"] = variants
        if extensions is not None:
            board["extensions"] = extensions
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
    if not split_invariant:
        v["split_invariant"] = False  # the replies depend on how the bytes fall into reads
    if fresh_board:
        v["fresh_board"] = True  # the replies hold only on a board that has served nothing yet
    if board is not None:
        v["board"] = board
    if driver is not None:
        v["driver"] = driver
    vectors.append(v)


# --- every iface, one at a time, with the driver's typed call -------------------------------
# Readings are ArduinoJson 5 floats: "<number>" (an integral reading has no decimal point).
NUM = "<number>"
add("read_batt_volt", "Battery voltage in volts.", enc(req(read("batt_volt"))),
    {"status": [1], "body": [{"batt_volt": NUM}]},
    driver={"call": "read_battery", "kwargs": {}})
add("read_charge_status", "Charger present (bool).", enc(req(read("charge_status"))),
    {"status": [1], "body": [{"charge_status": "<bool>"}]},
    driver={"call": "read_charge_status", "kwargs": {}})
add("read_bus_volt", "INA260 bus voltage in millivolts (multiples of 1.25).",
    enc(req(read("bus_volt"))), {"status": [1], "body": [{"bus_volt": NUM}]},
    driver={"call": "read_bus_voltage", "kwargs": {}}, variants=INA)
add("read_bus_current", "INA260 bus current in milliamperes (multiples of 1.25).",
    enc(req(read("bus_current"))), {"status": [1], "body": [{"bus_current": NUM}]},
    driver={"call": "read_bus_current", "kwargs": {}}, variants=INA)
add("read_power", "INA260 power in milliwatts: multiples of 10, written without a point.",
    enc(req(read("power"))), {"status": [1], "body": [{"power": "<int>"}]},
    driver={"call": "read_power", "kwargs": {}}, variants=INA)
add("read_bus_volt_on_gritsbot_x", "The GRITSbot X has no INA260: bus_volt is unknown.",
    enc(req(read("bus_volt"))), UNRECOGNISED1, variants=[X])
add("read_distances_gternal", "GTernal: seven time-of-flight ranges (m).",
    enc(req(read("distances"))), {"status": [1], "body": [{"distances": [NUM] * 7}]},
    variants=[GT])
add("read_orientation_gternal", "GTernal: BNO055 Euler angles (degrees).",
    enc(req(read("orientation"))), {"status": [1], "body": [{"orientation": [NUM] * 3}]},
    variants=[GT])
add("read_encoders", "Extension: cumulative encoder counts [left, right].",
    enc(req(read("encoders"))), {"status": [1], "body": [{"encoders": ["<int>", "<int>"]}]},
    driver={"call": "read_encoders", "kwargs": {}}, extensions=True)
add("probe_extended", "Extension probe: an extended board answers its extensions' version.",
    enc(req(read("nidmpc_ext"))), {"status": [1], "body": [{"nidmpc_ext": 1}]},
    driver={"call": "supports_extensions", "kwargs": {}}, extensions=True)
add("probe_real_board", "Extension probe: a real board answers it as an unknown iface.",
    enc(req(read("nidmpc_ext"))), UNRECOGNISED1)
add("write_motor", "Unicycle set-point v (m/s), w (rad/s).",
    enc(req(write("motor", {"v": 0.1, "w": 0.0}))), OK1,
    driver={"call": "set_motor", "kwargs": {"v": 0.1, "w": 0.0}})
add("write_motor_turning", "Unicycle set-point with rotation.",
    enc(req(write("motor", {"v": 0.05, "w": -1.5}))), OK1,
    driver={"call": "set_motor", "kwargs": {"v": 0.05, "w": -1.5}})
add("write_wheels", "Extension: wheel set-points left, right (rad/s).",
    enc(req(write("wheels", {"left": 2.5, "right": -2.5}))), OK1,
    driver={"call": "set_wheels", "kwargs": {"left": 2.5, "right": -2.5}}, extensions=True)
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
     "body": [{"batt_volt": NUM}, {"charge_status": "<bool>"}, {}]},
    driver={"call": "batch", "calls": [
        {"call": "read_battery", "kwargs": {}},
        {"call": "read_charge_status", "kwargs": {}},
        {"call": "set_motor", "kwargs": {"v": 0.1, "w": 0.0}}]})
add("batch_encoders_and_wheels", "Extension batch: read encoders, then write wheels.",
    enc(req(read("encoders"), write("wheels", {"left": 1.0, "right": 1.0}))),
    {"status": [1, 1], "body": [{"encoders": ["<int>", "<int>"]}, {}]},
    driver={"call": "batch", "calls": [
        {"call": "read_encoders", "kwargs": {}},
        {"call": "set_wheels", "kwargs": {"left": 1.0, "right": 1.0}}]}, extensions=True)
add("batch_all_reads", "Every read iface of an INA260 board in one request.",
    enc(req(read("batt_volt"), read("charge_status"), read("bus_volt"), read("bus_current"),
            read("power"), read("encoders"))),
    {"status": [1, 1, 1, 1, 1, 1],
     "body": [{"batt_volt": NUM}, {"charge_status": "<bool>"}, {"bus_volt": NUM},
              {"bus_current": NUM}, {"power": "<int>"},
              {"encoders": ["<int>", "<int>"]}]}, variants=INA, extensions=True)
add("batch_empty", "Zero entries: an empty reply.", enc(req()), EMPTY)

# --- framing -------------------------------------------------------------------------------
r = enc(req(write("motor", {"v": 0.1, "w": 0.0})))
add("split_in_three", "One request arriving in three reads; one reply after the last brace.",
    r, OK1, chunks=[r[:7], r[7:40], r[40:]])
r = enc(req(read("batt_volt")))
add("split_inside_string", "Split inside a string and inside the body object.",
    r, {"status": [1], "body": [{"batt_volt": NUM}]},
    chunks=[r[:30], r[30:len(r) - 2], r[len(r) - 2:]])
a = enc(req(write("motor", {"v": 0.0, "w": 0.0})))
b = enc(req(read("batt_volt")))
add("glued_two_requests_usb", "USB board: two requests in one read, two replies in order.",
    a + b, replies=[OK1, {"status": [1], "body": [{"batt_volt": NUM}]}], variants=[X])
add("glued_two_requests_uart", "UART board: the input still buffered when the first parse "
    "returns is cleared before the next read; the second request is lost.",
    a + b, OK1, variants=UART, split_invariant=False)
c = enc(req(read("charge_status")))
add("glued_across_chunks", "USB board: the second request starts in the chunk that ends the "
    "first; both are answered.",
    a + c, replies=[OK1, {"status": [1], "body": [{"charge_status": "<bool>"}]}],
    chunks=[a[:-5], a[-5:] + c[:10], c[10:]], variants=[X])
add("newline_after_request_usb", "USB board: a trailing newline starts a parse that waits for "
    "the Stream timeout (1 s), then fails: a second, empty reply.",
    c + "\r\n", replies=[{"status": [1], "body": [{"charge_status": "<bool>"}]}, EMPTY],
    reply_after_idle=True, variants=[X])
add("newline_after_request_uart", "UART board: a trailing newline read with the request is "
    "cleared.", c + "\r\n", {"status": [1], "body": [{"charge_status": "<bool>"}]},
    variants=UART, split_invariant=False)
add("pretty_printed", "Whitespace anywhere JSON allows it is accepted (json.dumps default).",
    json.dumps(req(read("batt_volt"))), {"status": [1], "body": [{"batt_volt": NUM}]})
add("leading_garbage_usb", "USB board: every byte that cannot start a message fails one parse: "
    "one empty reply each (x, y, z, NUL); whitespace is skipped.",
    "xyz\n\x00 " + c,
    replies=[EMPTY] * 4 + [{"status": [1], "body": [{"charge_status": "<bool>"}]}],
    variants=[X])
add("leading_garbage_uart", "UART board: one empty reply for the first stray byte; the rest of "
    "the read, the request with it, is cleared.", "xyz\n\x00 " + c, EMPTY, variants=UART,
    split_invariant=False)
add("braces_inside_strings", "Braces inside a string do not end the message; unknown iface.",
    enc(req(("read", "}{}", {}))), UNRECOGNISED1)
add("escaped_quote_inside_string", "An escaped quote does not end a string.",
    enc(req(("read", 'a"}', {}))), UNRECOGNISED1)

# --- bad input -----------------------------------------------------------------------------
add("unknown_iface", "An iface the board lacks: body {} but no status entry.",
    enc(req(read("distances"))), UNRECOGNISED1, variants=[X, X3])
add("unknown_iface_in_batch", "Unknown iface in the middle: status shorter than body.",
    enc(req(read("batt_volt"), read("no_such_iface"), write("motor", {"v": 0.0, "w": 0.0}))),
    {"status": [1, 1], "body": [{"batt_volt": NUM}, {}, {}]})
add("wheels_on_real_board", "A real board answers wheels as unknown (and, being a write, it "
    "still feeds the watchdog).",
    enc(req(write("wheels", {"left": 1.0, "right": 1.0}))), UNRECOGNISED1)
add("encoders_on_real_board", "A real board answers encoders as unknown.",
    enc(req(read("encoders"))), UNRECOGNISED1)
add("fast_charge_on_gritsbot_x", "Only the GTernal knows fast_charge.",
    enc(req(write("fast_charge", {}))), UNRECOGNISED1, variants=[X, X3])
add("write_to_read_iface", "Writing a read iface is unrecognised.",
    enc(req(write("batt_volt", {"batt_volt": 3.0}))), UNRECOGNISED1)
add("read_of_write_iface", "Reading a write iface is unrecognised.",
    enc(req(read("motor"))), UNRECOGNISED1)
add("read_body_ignored", "A read's body is ignored, whatever it holds.",
    enc(req(("read", "charge_status", {"x": [1, 2]}))),
    {"status": [1], "body": [{"charge_status": "<bool>"}]})
add("sticky_method", "A method other than read/write reuses the previous entry's method.",
    enc(req(read("batt_volt"), ("fetch", "charge_status", {}))),
    {"status": [1, 1], "body": [{"batt_volt": NUM}, {"charge_status": "<bool>"}]})
add("sticky_method_across_messages", "The method is kept from the previous message.",
    c + enc(req(("get", "charge_status", {}))),
    replies=[{"status": [1], "body": [{"charge_status": "<bool>"}]}] * 2,
    chunks=[c, enc(req(("get", "charge_status", {})))], variants=[X])
add("no_method_since_boot", "No read/write since boot: no case of the switch, no body entry.",
    enc(req(("get", "batt_volt", {}))), EMPTY, fresh_board=True)
add("method_not_a_string", "A non-string method counts as 'other than read/write'.",
    '{"request":[1],"iface":["batt_volt"],"body":[{}]}', EMPTY, fresh_board=True)
add("iface_not_a_string", "A non-string iface is unknown.",
    '{"request":["read"],"iface":[7],"body":[{}]}', UNRECOGNISED1)
add("short_iface_array", "The loop runs over the request array; a missing iface is unknown.",
    '{"request":["read","read"],"iface":["batt_volt"],"body":[{},{}]}',
    {"status": [1], "body": [{"batt_volt": NUM}, {}]})
add("missing_body_array", "A read needs no body array.",
    '{"request":["read"],"iface":["batt_volt"]}', {"status": [1], "body": [{"batt_volt": NUM}]})
add("arrays_not_arrays", "Scalars instead of arrays: no entries.",
    '{"request":"read","iface":"batt_volt","body":{}}', EMPTY)
add("empty_object", "An empty object is a request with no entries.", "{}", EMPTY)
add("unparseable_trailing_comma", "Not valid JSON: empty reply.",
    '{"request":["read"],"iface":["batt_volt"],"body":[{}],}', EMPTY)
add("too_deep", "Nesting deeper than ArduinoJson 5's limit of 10: unparseable.",
    '{"request":' + "[" * 12 + "]" * 12 + ',"iface":[],"body":[]}', EMPTY)
add("motor_missing_w", "A missing value reads as 0: v 0.1, w 0.",
    enc(req(write("motor", {"v": 0.1}))), OK1)
add("motor_string_value", "A string value is converted (parseFloat).",
    '{"request":["write"],"iface":["motor"],"body":[{"v":"0.1","w":0.0}]}', OK1)
add("motor_nan", "NaN is taken (the emulator then drives with 0; a real board's PWM is "
    "undefined).", '{"request":["write"],"iface":["motor"],"body":[{"v":NaN,"w":0.0}]}', OK1)
add("motor_body_not_object", "A write body that is not an object reads as v = w = 0.",
    '{"request":["write"],"iface":["motor"],"body":[5]}', OK1)
add("motor_huge_v_clipped", "A huge finite v is accepted; each wheel is clipped to its limit.",
    '{"request":["write"],"iface":["motor"],"body":[{"v":1e300,"w":0.0}]}', OK1)
add("wheels_infinity", "Extension: a non-finite wheel speed is rejected.",
    '{"request":["write"],"iface":["wheels"],"body":[{"left":Infinity,"right":0.0}]}',
    UNRECOGNISED1, extensions=True)
add("led_out_of_range", "An rgb value is taken modulo 256 (setPixelColor's uint8_t).",
    enc(req(write("left_led", {"rgb": [256, 0, 0]}))), OK1)
add("led_wrong_length", "A missing rgb entry reads as 0.",
    enc(req(write("right_led", {"rgb": [1, 2]}))), OK1)
add("pool_overflow_long_string", "A string that does not fit the 2048-byte parse pool: the "
    "parse fails, empty reply.",
    enc({"request": ["read"], "iface": ["batt_volt"], "body": [{}], "pad": "x" * 2100}), EMPTY)
add("pool_overflow_many_entries", "60 entries in 1.6 kB overflow the pool (16 bytes a slot): "
    "the pool, not the byte count, is the limit.",
    enc(req(*[read("charge_status")] * 60)), EMPTY)
add("pool_whitespace_is_free", "3000 bytes of whitespace cost no pool: served.",
    '{"request":["read"],' + " " * 3000 + '"iface":["charge_status"],"body":[{}]}',
    {"status": [1], "body": [{"charge_status": "<bool>"}]})
add("pool_overflow_then_valid", "USB board: after a message the pool could not hold, the next "
    "request is served.",
    enc({"request": [], "iface": [], "body": [], "pad": "{" * 2100}) + c,
    replies=[EMPTY, {"status": [1], "body": [{"charge_status": "<bool>"}]}], variants=[X])
add("truncated_then_idle", "A message cut short: after 1 s of silence the board answers empty.",
    '{"request":["read"],"iface":["batt', EMPTY, reply_after_idle=True)
add("binary_garbage_usb", "USB board: eight bytes that cannot start a message, eight empty "
    "replies; the CR LF then waits out the Stream timeout: a ninth.",
    None, replies=[EMPTY] * 9, request_hex="fffe00017f80c3a90d0a", reply_after_idle=True,
    variants=[X])
add("binary_garbage_uart", "UART board: one empty reply, the rest of the read is cleared.",
    None, EMPTY, request_hex="fffe00017f80c3a90d0a", variants=UART, split_invariant=False)
add("binary_garbage_in_braces", "Non-ASCII bytes inside a message make it unparseable.",
    None, EMPTY, request_hex="7bfffe7d")
add("stray_close_braces_usb", "USB board: each stray byte fails a parse; the newline then "
    "waits out the Stream timeout.", "}}]" + "\n", replies=[EMPTY] * 4, reply_after_idle=True,
    variants=[X])
add("stray_close_braces_uart", "UART board: one empty reply, the rest cleared.", "}}]" + "\n",
    EMPTY, variants=UART, split_invariant=False)
add("non_ascii_in_string", "The emulator rejects bytes >= 0x80 (ArduinoJson 5 would copy them "
    "into the iface name: an unknown iface; nothing is served either way).",
    None, EMPTY,
    request_hex=('{"request":["read"],"iface":["batt_volt\u00e9"],"body":[{}]}')
    .encode("utf-8").hex())

# --- bad replies the driver must reject ----------------------------------------------------
bv = enc(req(read("batt_volt")))
bv_reply = {"status": [1], "body": [{"batt_volt": NUM}]}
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
    ("reply_probe_damaged", "A probe reply whose status lost its 1: asked again, then an error.",
     enc(req(read("nidmpc_ext"))), {"status": [1], "body": [{"nidmpc_ext": 1}]},
     "supports_extensions", {}, '{"status":[],"body":[{"nidmpc_ext":1}]}'),
]:
    add(name, desc, request, reply,
        driver={"call": call, "kwargs": kwargs, "reply_bytes": bad, "error": "ProtocolError"},
        extensions=True if ("encoders" in request or "nidmpc_ext" in request) else None)

# Typed calls decode good replies into values.
add("driver_decodes_battery", "read_battery returns batt_volt in volts.", bv, bv_reply,
    driver={"call": "read_battery", "kwargs": {},
            "reply_bytes": '{"status":[1],"body":[{"batt_volt":4.02}]}', "result": 4.02})
add("driver_decodes_encoders", "read_encoders returns [left, right] counts.",
    enc(req(read("encoders"))), {"status": [1], "body": [{"encoders": ["<int>", "<int>"]}]},
    driver={"call": "read_encoders", "kwargs": {},
            "reply_bytes": '{"status":[1],"body":[{"encoders":[2810,-5]}]}',
            "result": [2810, -5]}, extensions=True)
add("driver_decodes_integral_power", "An integral reading, written without a decimal point as "
    "ArduinoJson 5 writes it, is a number.",
    enc(req(read("power"))), {"status": [1], "body": [{"power": "<int>"}]},
    driver={"call": "read_power", "kwargs": {},
            "reply_bytes": '{"status":[1],"body":[{"power":2410}]}', "result": 2410.0},
    variants=INA)

for v in vectors:
    for key in ("request",):
        if key in v and v[key] is not None:
            assert all(ord(ch) < 128 for ch in v[key]), v["name"]

doc = {
    "version": 2,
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
