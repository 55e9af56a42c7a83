"""The tracker publisher (nidmpc.network.bridge): the emulator's feed in the real format."""

from __future__ import annotations

import json
import subprocess
import sys
import threading

import numpy as np
import pytest

from conftest import EmulatorFactory
from nidmpc.network import wire
from nidmpc.network.client import BrokerOptions, Connection
from nidmpc.network.launch import Mosquitto, start_bridge

pytestmark = pytest.mark.timeout(60)


@pytest.mark.parametrize("pad", [0, 1500])
def test_frames_are_the_real_trackers_format_at_most_every_16_ms(
    emulator: EmulatorFactory, mosquitto: Mosquitto, pad: int
) -> None:
    emu = emulator(2, 1.0, ["--pose", "0.12345,-0.5,1.0", "--pose", "-1.0,0.25,-3.0"])
    host, port = emu.tracker_address
    frames: list[tuple[float, bytes]] = []
    enough = threading.Event()

    def on_frame(topic: str, payload: bytes, received: float) -> None:
        frames.append((received, payload))
        if len(frames) >= 60:
            enough.set()

    with Connection(BrokerOptions.parse(mosquitto.address), "tracker-client") as client:
        client.subscribe(wire.TRACKER_TOPIC, on_frame)
        assert client.wait_subscribed(5.0)
        bridge = start_bridge(f"{host}:{port}", mosquitto.address, ["3", "7"], "--pad", str(pad))
        try:
            assert enough.wait(10.0)
        finally:
            assert bridge.stop() == 0
    received = np.array([r for r, _ in frames])
    # One frame per 16 ms slot at most (a slot without a new emulator frame, or one the
    # shared machine made the bridge miss, is skipped, never sent in a burst later).
    assert np.median(np.diff(received)) >= 0.012
    for _, payload in frames:
        data = json.loads(payload)
        assert list(data) == ["3", "7"]  # keyed by id string, nothing else (no t, no seq)
        for entry in data.values():
            assert list(entry) == ["x", "y", "theta", "batt_volt", "charge_status"]
        assert data["3"]["x"] == 0.123 and data["3"]["y"] == -0.5 and data["3"]["theta"] == 1.0
        assert data["7"] == {
            "x": -1.0,
            "y": 0.25,
            "theta": -3.0,
            "batt_volt": -1.0,  # no agent answered the status GETs: the robot host's default
            "charge_status": False,
        }
        # Read back and written again, byte for byte (padding included).
        decoded = wire.decode_frame(payload, ["3", "7"])
        assert isinstance(decoded, wire.Frame)
        assert wire.encode_frame(decoded.poses, pad_to=pad) == payload
        if pad:
            assert len(payload) == pad


def test_the_bridge_refuses_bad_options(mosquitto: Mosquitto) -> None:
    for args in (["--ids", "3,3"], ["--ids", "a/b"], ["--ids", "1", "--interval", "0"]):
        done = subprocess.run(
            [sys.executable, "-m", "nidmpc.network.bridge", "--tracker", "127.0.0.1:1",
             "--broker", mosquitto.address, *args],
            capture_output=True,
            text=True,
            timeout=30,
        )  # fmt: skip
        assert done.returncode == 2 and "bridge:" in done.stderr, done.stderr
