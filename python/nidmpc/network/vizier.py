"""vizier's DATA links over MQTT: serving a link and GETting it, in vizier's message format.

A node ``<node>`` answers requests published on ``<node>/requests``::

    {"id": "<requester>/<40 hex>", "method": "GET", "link": "<node>/status", "body": {}}

with ``{"status": 200, "body": "<the link's text>", "type": "DATA"}`` on
``<node>/responses/<request id>``. A request for a link the node does not hold, or that is not
a GET, gets no answer (as vizier). Requests are decoded with the same bounds as every other
message: a malformed one is counted and ignored.
"""

from __future__ import annotations

import binascii
import json
import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from nidmpc.network.client import Connection
from nidmpc.network.wire import Counters, Rejected, check_robot_id

__all__ = [
    "MAX_REQUEST_BYTES",
    "DataServer",
    "Response",
    "StatusPoller",
    "get",
    "make_request",
    "request_topic",
]

logger = logging.getLogger(__name__)

MAX_REQUEST_BYTES = 4096
MAX_RESPONSE_BYTES = 16384


def request_topic(node: str) -> str:
    """``<node>/requests``."""
    return check_robot_id(node) + "/requests"


def make_request(requester: str, link: str) -> tuple[str, str, bytes]:
    """A GET of ``link``: ``(request id, topic to publish on, payload)``."""
    node = link.split("/", 1)[0]
    request_id = requester + "/" + binascii.hexlify(os.urandom(20)).decode()
    payload = json.dumps({"id": request_id, "method": "GET", "link": link, "body": {}})
    return request_id, request_topic(node), payload.encode("utf-8")


@dataclass(frozen=True)
class Response:
    """A decoded response: vizier's ``status`` (200), the link's ``body`` text and ``type``."""

    status: int
    body: str
    type: str


def decode_response(payload: bytes) -> Response | Rejected:
    """Decode a response payload (bounded; never raises)."""
    if len(payload) > MAX_RESPONSE_BYTES:
        return Rejected("oversized", f"response of {len(payload)} bytes")
    try:
        data = json.loads(bytes(payload).decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        return Rejected("malformed", f"response is not JSON ({exc})")
    if not isinstance(data, dict):
        return Rejected("malformed", "response is not an object")
    status, body, kind = data.get("status"), data.get("body"), data.get("type")
    if isinstance(status, bool) or not isinstance(status, int) or not isinstance(body, str):
        return Rejected("malformed", f"response status {status!r} / body {body!r}")
    return Response(status, body, str(kind))


class DataServer:
    """Serves DATA links of node ``node`` on ``connection``: :meth:`put` sets a link's text."""

    def __init__(self, connection: Connection, node: str) -> None:
        """Subscribe ``<node>/requests`` (renewed on reconnect)."""
        self.node = check_robot_id(node)
        self.connection = connection
        self.requests = Counters()
        self._links: dict[str, str | Callable[[], str]] = {}
        self._lock = threading.Lock()
        connection.subscribe(request_topic(self.node), self._on_request)

    def put(self, link: str, text: str) -> None:
        """Set the text of ``link`` (``<node>/...``) served to GETs."""
        if not link.startswith(self.node + "/"):
            raise ValueError(f"link {link!r} is not under node {self.node!r}")
        with self._lock:
            self._links[link] = text

    def provide(self, link: str, source: Callable[[], str]) -> None:
        """Serve ``link`` with the text ``source()`` returns at each request (on paho's
        thread: it must be quick)."""
        if not link.startswith(self.node + "/"):
            raise ValueError(f"link {link!r} is not under node {self.node!r}")
        with self._lock:
            self._links[link] = source

    def _on_request(self, topic: str, payload: bytes, received: float) -> None:
        if len(payload) > MAX_REQUEST_BYTES:
            self.requests.oversized += 1
            return
        try:
            data = json.loads(bytes(payload).decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError):
            self.requests.malformed += 1
            return
        if not isinstance(data, dict):
            self.requests.malformed += 1
            return
        request_id, method, link = data.get("id"), data.get("method"), data.get("link")
        if not isinstance(request_id, str) or not request_id or len(request_id) > 256:
            self.requests.malformed += 1
            return
        if any(c in request_id for c in "+#\x00"):
            self.requests.malformed += 1
            return
        with self._lock:
            held = self._links.get(link) if isinstance(link, str) else None
        text = held() if callable(held) else held
        if method != "GET" or text is None:
            self.requests.unknown_id += 1
            return
        self.requests.accepted += 1
        response = json.dumps({"status": 200, "body": text, "type": "DATA"})
        self.connection.publish(f"{self.node}/responses/{request_id}", response)


def get(
    connection: Connection, link: str, *, timeout: float = 0.2, attempts: int = 5
) -> str | None:
    """GET ``link`` (as vizier's ``Node.get``: up to ``attempts`` requests, each waiting
    ``timeout`` seconds); the body text, or None if no answer came."""
    node = link.split("/", 1)[0]
    answer: list[str] = []
    done = threading.Event()
    request_id, topic, payload = make_request("nidmpc_get_" + os.urandom(4).hex(), link)
    response_topic = f"{node}/responses/{request_id}"

    def on_response(topic: str, data: bytes, received: float) -> None:
        response = decode_response(data)
        if isinstance(response, Response) and response.status == 200:
            answer.append(response.body)
            done.set()

    connection.subscribe(response_topic, on_response)
    try:
        for _ in range(attempts):
            connection.publish(topic, payload)
            if done.wait(timeout):
                return answer[0]
        return None
    finally:
        connection.unsubscribe(response_topic)


class StatusPoller:
    """GETs ``<id>/status`` of every robot each ``interval`` seconds on a background thread, and
    keeps each robot's newest status and the time of its last answer (``time.monotonic()``).

    One wildcard subscription (``+/responses/<poller>/+``) takes every answer, so a round of N
    requests costs N publishes and no subscription changes. ``on_status(index, text)`` is called
    for each answer (on paho's thread).
    """

    def __init__(
        self,
        connection: Connection,
        robot_ids: list[str],
        *,
        interval: float = 1.0,
        on_status: Callable[[int, str], None] | None = None,
    ) -> None:
        """Poll ``robot_ids`` over ``connection`` (call :meth:`start`)."""
        self.connection = connection
        self.robot_ids = [check_robot_id(i) for i in robot_ids]
        self.interval = interval
        self.name = "nidmpc_status_" + os.urandom(4).hex()
        self.responses = Counters()
        self.status: list[str | None] = [None] * len(self.robot_ids)
        self.answered: list[float | None] = [None] * len(self.robot_ids)
        self._index = {robot_id: i for i, robot_id in enumerate(self.robot_ids)}
        self._on_status = on_status
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        connection.subscribe(f"+/responses/{self.name}/+", self._on_response)

    def _on_response(self, topic: str, payload: bytes, received: float) -> None:
        index = self._index.get(topic.split("/", 1)[0])
        if index is None:
            self.responses.unknown_id += 1
            return
        response = decode_response(payload)
        if isinstance(response, Rejected):
            self.responses.reject(response)
            return
        self.responses.accepted += 1
        self.status[index] = response.body
        self.answered[index] = received
        if self._on_status is not None:
            self._on_status(index, response.body)

    def poll_once(self) -> None:
        """Send one GET to every robot."""
        for robot_id in self.robot_ids:
            _, topic, payload = make_request(self.name, robot_id + "/status")
            self.connection.publish(topic, payload)

    def _run(self) -> None:
        while not self._stop.is_set():
            if self.connection.connected:
                self.poll_once()
            self._stop.wait(self.interval)

    def start(self) -> StatusPoller:
        """Start polling."""
        self._thread = threading.Thread(target=self._run, name="nidmpc-status", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop polling."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def age(self, index: int, now: float | None = None) -> float:
        """Seconds since robot ``index`` last answered (inf if never)."""
        answered = self.answered[index]
        if answered is None:
            return float("inf")
        return (time.monotonic() if now is None else now) - answered
