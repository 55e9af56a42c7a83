"""nidmpc.network.client and vizier against a real mosquitto on 127.0.0.1."""

from __future__ import annotations

import gc
import json
import subprocess
import threading
import time
from pathlib import Path

import pytest

from nidmpc.network import vizier
from nidmpc.network.client import BrokerOptions, Connection, parse_broker
from nidmpc.network.launch import Mosquitto

pytestmark = pytest.mark.timeout(60)

FIXTURES = json.loads(
    (Path(__file__).parents[1] / "data" / "mqtt_fixtures.json").read_text(encoding="utf-8")
)


def _collector() -> tuple[list[bytes], threading.Event, object]:
    got: list[bytes] = []
    event = threading.Event()

    def handler(topic: str, payload: bytes, received: float) -> None:
        got.append(payload)
        event.set()

    return got, event, handler


def test_parse_broker_names_what_is_wrong() -> None:
    assert parse_broker("10.0.0.8:1884") == ("10.0.0.8", 1884)
    assert parse_broker("broker.lab") == ("broker.lab", 1883)
    for bad, what in [(":1883", "host is empty"), ("h:x", "not a number"), ("h:0", "1..65535")]:
        with pytest.raises(ValueError, match=what):
            parse_broker(bad)


def test_broker_options_refuse_inconsistent_security_settings(tmp_path: Path) -> None:
    secret = tmp_path / "secret"
    secret.write_text("s3cret\n")
    assert BrokerOptions("h", username="u", password_file=str(secret)).secret() == "s3cret"
    with pytest.raises(ValueError, match="needs a username"):
        BrokerOptions("h", password="x")
    with pytest.raises(ValueError, match="need tls"):
        BrokerOptions("h", ca_file=str(secret))
    with pytest.raises(ValueError, match="no such file"):
        BrokerOptions("h", tls=True, ca_file=str(tmp_path / "missing.pem"))


def test_a_restarted_broker_is_reconnected_and_the_subscriptions_renewed(
    mosquitto: Mosquitto,
) -> None:
    options = BrokerOptions.parse(mosquitto.address)
    got, event, handler = _collector()
    with Connection(options, "sub") as sub, Connection(options, "pub") as pub:
        sub.subscribe("matlab_api/1", handler)  # type: ignore[arg-type]
        assert sub.wait_subscribed(5.0) and pub.wait_connected(5.0)
        assert pub.publish("matlab_api/1", b"one") and event.wait(5.0)
        mosquitto.kill()
        deadline = time.monotonic() + 5.0
        while (sub.connected or pub.connected) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert not sub.connected and "lost" in sub.last_reason
        assert not pub.publish("matlab_api/1", b"dropped")  # QoS 0: never queued for later
        mosquitto.start()
        assert sub.wait_subscribed(10.0) and pub.wait_connected(10.0)
        event.clear()
        assert pub.publish("matlab_api/1", b"two") and event.wait(5.0)
        assert got == [b"one", b"two"] and sub.connects == 2 and sub.disconnects == 1


def test_a_dataserver_answers_vizier_gets_in_vizier_s_format(mosquitto: Mosquitto) -> None:
    options = BrokerOptions.parse(mosquitto.address)
    fixture = FIXTURES["vizier_get"]
    with Connection(options, "robot") as robot, Connection(options, "host") as host:
        server = vizier.DataServer(robot, "3")
        server.put("3/status", FIXTURES["status"]["body"])
        got, event, handler = _collector()
        host.subscribe(fixture["response_topic"], handler)  # type: ignore[arg-type]
        assert robot.wait_subscribed(5.0) and host.wait_subscribed(5.0)
        # A request written byte for byte as vizier writes it gets vizier's answer.
        host.publish(fixture["topic"], fixture["payload"].encode())
        assert event.wait(5.0)
        assert got == [fixture["response"].encode()]
        # Bad requests are counted and get no answer; the server keeps serving.
        for bad in [b"{", b"[]", b'{"id": 5}', b'{"id": "a/+", "method": "GET"}', b"x" * 5000]:
            host.publish("3/requests", bad)
        host.publish("3/requests", b'{"id": "h/1", "method": "GET", "link": "3/nothing"}')
        assert vizier.get(host, "3/status") == FIXTURES["status"]["body"]
        counts = server.requests.as_dict()
        assert counts["malformed"] == 4 and counts["oversized"] == 1
        assert counts["unknown_id"] == 1 and counts["accepted"] == 2
        assert vizier.get(host, "9/status", timeout=0.05, attempts=2) is None


def test_a_status_poller_gets_every_robot_with_one_subscription(mosquitto: Mosquitto) -> None:
    options = BrokerOptions.parse(mosquitto.address)
    with Connection(options, "robots") as robots, Connection(options, "host") as host:
        for robot_id in ("3", "7"):
            vizier.DataServer(robots, robot_id).put(f"{robot_id}/status", f'"{robot_id}"')
        assert robots.wait_subscribed(5.0) and host.wait_connected(5.0)
        poller = vizier.StatusPoller(host, ["3", "7", "8"], interval=0.05).start()
        try:
            deadline = time.monotonic() + 5.0
            while poller.answered[1] is None and time.monotonic() < deadline:
                time.sleep(0.01)
        finally:
            poller.stop()
        assert poller.status[:2] == ['"3"', '"7"'] and poller.status[2] is None
        assert poller.age(0) < 1.0 and poller.age(2) == float("inf")


def test_a_broker_with_a_password_file_admits_only_the_right_password(
    mosquitto: Mosquitto, tmp_path: Path
) -> None:
    passwords = tmp_path / "passwd"
    subprocess.run(
        ["mosquitto_passwd", "-b", "-c", str(passwords), "robot", "right"],
        check=True,
        capture_output=True,
    )
    (tmp_path / "right").write_text("right\n")
    (tmp_path / "wrong").write_text("wrong\n")
    with Mosquitto(password_file=str(passwords)) as broker:
        good = BrokerOptions.parse(
            broker.address, username="robot", password_file=str(tmp_path / "right")
        )
        bad = BrokerOptions.parse(
            broker.address, username="robot", password_file=str(tmp_path / "wrong")
        )
        with (
            Connection(good) as ok,
            Connection(bad) as no,
            Connection(BrokerOptions.parse(broker.address)) as anonymous,
        ):
            assert ok.wait_connected(5.0)
            time.sleep(0.5)
            assert not no.connected and not anonymous.connected
            assert "refused" in no.last_reason


# paho leaves the socket of a failed TLS handshake to the garbage collector (collected below).
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_tls_broker_is_reached_with_its_ca_and_refused_without(
    mosquitto: Mosquitto, tmp_path: Path
) -> None:
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(
        ["openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
         "-nodes", "-days", "1", "-subj", "/CN=127.0.0.1",
         "-addext", "subjectAltName=IP:127.0.0.1", "-keyout", str(key), "-out", str(cert)],
        check=True,
        capture_output=True,
    )  # fmt: skip
    with Mosquitto(tls=(str(cert), str(key))) as broker:
        trusted = BrokerOptions.parse(broker.address, tls=True, ca_file=str(cert))
        untrusted = BrokerOptions.parse(broker.address, tls=True)  # the system CAs only
        plain = BrokerOptions.parse(broker.address)
        with Connection(trusted) as ok, Connection(untrusted) as no, Connection(plain) as bare:
            assert ok.wait_connected(5.0)
            _got, event, handler = _collector()
            ok.subscribe("matlab_api/3", handler)  # type: ignore[arg-type]
            assert ok.wait_subscribed(5.0)
            assert ok.publish("matlab_api/3", b'{"v": 0.0, "w": 0.0}') and event.wait(5.0)
            time.sleep(0.5)
            assert not no.connected and not bare.connected
    gc.collect()
