"""An MQTT connection for nidmpc's network parts: paho-mqtt 2.x on its own network thread.

:class:`Connection` wraps ``paho.mqtt.client.Client`` (callback API version 2, MQTT 3.1.1,
clean session, QoS 0 as the Robotarium) with what every part needs: connect in the background
and keep reconnecting with exponential backoff (``min_delay`` .. ``max_delay`` seconds), renew
every subscription after each (re)connect (a clean session forgets them), a connection state
that other threads read without blocking, and the options for a broker with authentication and
TLS (:class:`BrokerOptions`). Callbacks run on paho's network thread: they must be short.
"""

from __future__ import annotations

import logging
import math
import os
import secrets
import ssl
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import paho.mqtt.client as mqtt
from paho.mqtt.enums import CallbackAPIVersion

__all__ = ["BrokerOptions", "Connection", "parse_broker"]

logger = logging.getLogger(__name__)

#: A callback for messages on one subscription: ``(topic, payload, received)``, ``received``
#: the ``time.monotonic()`` at which the message was handed to nidmpc.
MessageHandler = Callable[[str, bytes, float], None]


def parse_broker(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (or ``HOST``, port 1883) as ``(host, port)``; ValueError naming the fault."""
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"broker {text!r}: expected HOST:PORT")
    host, sep, port_text = text.strip().rpartition(":")
    if not sep:
        host, port_text = port_text, "1883"
    host = host.strip("[]")
    if not host:
        raise ValueError(f"broker {text!r}: expected HOST:PORT, the host is empty")
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"broker {text!r}: the port {port_text!r} is not a number") from None
    if not 0 < port < 65536:
        raise ValueError(f"broker {text!r}: the port {port} is not in 1..65535")
    return host, port


@dataclass(frozen=True)
class BrokerOptions:
    """How to reach the broker: address, keep-alive (s), reconnection backoff (s), and the
    security options: ``username`` with ``password`` (or ``password_file``, whose first line is
    the password), ``tls`` with an optional ``ca_file`` (default: the system's CAs) and a client
    certificate ``cert_file``/``key_file``."""

    host: str
    port: int = 1883
    keepalive: int = 5
    min_delay: float = 0.05
    max_delay: float = 2.0
    username: str | None = None
    password: str | None = None
    password_file: str | None = None
    tls: bool = False
    ca_file: str | None = None
    cert_file: str | None = None
    key_file: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.host, str) or not self.host:
            raise ValueError(f"broker host {self.host!r}: expected a host name or address")
        if isinstance(self.port, bool) or not isinstance(self.port, int):
            raise ValueError(f"broker port {self.port!r}: expected an integer")
        if not 0 < self.port < 65536:
            raise ValueError(f"broker port {self.port}: expected 1..65535")
        if isinstance(self.keepalive, bool) or not isinstance(self.keepalive, int):
            raise ValueError(f"keepalive {self.keepalive!r}: expected whole seconds")
        if self.keepalive < 1:
            raise ValueError(f"keepalive {self.keepalive}: expected at least 1 s")
        for name in ("min_delay", "max_delay"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} {value!r}: expected a positive number of seconds")
        if self.password is not None and self.password_file is not None:
            raise ValueError("give password or password_file, not both")
        if (self.password is not None or self.password_file is not None) and not self.username:
            raise ValueError("a password needs a username")
        for name in ("ca_file", "cert_file", "key_file", "password_file"):
            path = getattr(self, name)
            if path is not None and not Path(path).is_file():
                raise ValueError(f"{name} {path!r}: no such file")
        if (self.ca_file or self.cert_file or self.key_file) and not self.tls:
            raise ValueError("ca_file, cert_file and key_file need tls")
        if self.key_file and not self.cert_file:
            raise ValueError("key_file needs cert_file")

    @classmethod
    def parse(cls, address: str, **kwargs: Any) -> BrokerOptions:
        """From ``HOST:PORT`` and keyword options."""
        host, port = parse_broker(address)
        return cls(host, port, **kwargs)

    @property
    def address(self) -> str:
        """``host:port``."""
        return f"{self.host}:{self.port}"

    def secret(self) -> str | None:
        """The password (read from ``password_file`` if given)."""
        if self.password_file is not None:
            lines = Path(self.password_file).read_text(encoding="utf-8").splitlines()
            return lines[0] if lines else ""
        return self.password


class Connection:
    """One MQTT client connected in the background (see the module text).

    ``name`` prefixes the client id (a random suffix makes it unique, so two parts never take
    over each other's session). :meth:`start` returns at once; :attr:`connected` says whether the
    broker is reachable now; :meth:`wait_connected` waits for it. ``on_connection(up, reason)``
    is called on every change (on paho's thread).
    """

    def __init__(
        self,
        options: BrokerOptions,
        name: str = "nidmpc",
        *,
        on_connection: Callable[[bool, str], None] | None = None,
        max_queued: int = 1000,
    ) -> None:
        """Set the client up; nothing connects until :meth:`start`."""
        self.options = options
        self.client_id = f"{name}-{os.getpid()}-{secrets.token_hex(4)}"
        self._listeners: list[Callable[[bool, str], None]] = []
        if on_connection is not None:
            self._listeners.append(on_connection)
        self._handlers: dict[str, MessageHandler] = {}
        self._lock = threading.Lock()
        self._connected = threading.Event()
        self._subscribed = threading.Event()
        self._pending: set[int] = set()
        self._started = False
        self._stopped = False
        self.connects = 0
        self.disconnects = 0
        self.last_reason = "not connected yet"
        self.lost_at: float | None = None
        client = mqtt.Client(
            CallbackAPIVersion.VERSION2,
            client_id=self.client_id,
            clean_session=True,
            protocol=mqtt.MQTTv311,
        )
        client.max_queued_messages_set(max_queued)
        client.reconnect_delay_set(options.min_delay, options.max_delay)  # type: ignore[arg-type]
        if options.username:
            client.username_pw_set(options.username, options.secret())
        if options.tls:
            context = ssl.create_default_context(cafile=options.ca_file)
            if options.cert_file:
                context.load_cert_chain(options.cert_file, options.key_file)
            client.tls_set_context(context)
        client.on_connect = self._connect_callback
        client.on_disconnect = self._disconnect_callback
        client.on_message = self._message_callback
        client.on_connect_fail = self._connect_fail_callback
        client.on_subscribe = self._subscribe_callback
        self._client = client

    # -- paho's callbacks (network thread) ------------------------------------------------

    def _connect_callback(
        self, client: mqtt.Client, userdata: Any, flags: Any, reason: Any, properties: Any
    ) -> None:
        if reason.is_failure:
            self.last_reason = f"broker refused the connection: {reason}"
            logger.error("%s: %s", self.options.address, self.last_reason)
            return
        with self._lock:
            topics = list(self._handlers)
            self._subscribed.clear()
            for topic in topics:
                _, mid = client.subscribe(topic, qos=0)
                if mid is not None:
                    self._pending.add(mid)
            if not self._pending:
                self._subscribed.set()
        self.connects += 1
        self.last_reason = "connected"
        self.lost_at = None
        self._connected.set()
        logger.info("connected to %s (%d subscriptions renewed)", self.options.address, len(topics))
        for listener in self._listeners:
            listener(True, "connected")

    def _disconnect_callback(
        self, client: mqtt.Client, userdata: Any, flags: Any, reason: Any, properties: Any
    ) -> None:
        was_up = self._connected.is_set()
        self._connected.clear()
        if not was_up:
            return
        self.disconnects += 1
        self.lost_at = time.monotonic()
        self.last_reason = f"connection to {self.options.address} lost ({reason})"
        if not self._stopped:
            logger.warning("%s; reconnecting", self.last_reason)
        for listener in self._listeners:
            listener(False, self.last_reason)

    def _subscribe_callback(
        self, client: mqtt.Client, userdata: Any, mid: int, reasons: Any, properties: Any
    ) -> None:
        with self._lock:
            self._pending.discard(mid)
            if not self._pending:
                self._subscribed.set()

    def _connect_fail_callback(self, client: mqtt.Client, userdata: Any) -> None:
        self.last_reason = f"could not connect to {self.options.address}"
        logger.debug("%s", self.last_reason)

    def _message_callback(self, client: mqtt.Client, userdata: Any, message: Any) -> None:
        received = time.monotonic()
        topic = message.topic
        handler = self._handlers.get(topic)
        if handler is None:
            with self._lock:
                for pattern, candidate in self._handlers.items():
                    if mqtt.topic_matches_sub(pattern, topic):
                        handler = candidate
                        break
        if handler is None:
            return
        try:
            handler(topic, message.payload, received)
        except Exception:
            # A handler's bug must not end paho's network thread (and with it every link).
            logger.exception("handler for %s failed on a message", topic)

    # -- use -------------------------------------------------------------------------------

    def add_listener(self, listener: Callable[[bool, str], None]) -> None:
        """Also call ``listener(up, reason)`` on every change of the connection."""
        self._listeners.append(listener)

    def subscribe(self, topic: str, handler: MessageHandler) -> None:
        """Deliver messages on ``topic`` (wildcards allowed) to ``handler``; renewed on every
        reconnect."""
        with self._lock:
            self._handlers[topic] = handler
            if self._connected.is_set():
                _, mid = self._client.subscribe(topic, qos=0)
                if mid is not None:
                    self._pending.add(mid)
                    self._subscribed.clear()

    def unsubscribe(self, topic: str) -> None:
        """Stop delivering ``topic``."""
        with self._lock:
            self._handlers.pop(topic, None)
        if self._connected.is_set():
            self._client.unsubscribe(topic)

    def publish(self, topic: str, payload: bytes | str) -> bool:
        """Publish at QoS 0 without waiting; False if the broker is not connected (the message is
        dropped: QoS 0 is never queued for later)."""
        if not self._connected.is_set():
            return False
        info = self._client.publish(topic, payload, qos=0)
        return bool(info.rc == mqtt.MQTT_ERR_SUCCESS)

    @property
    def connected(self) -> bool:
        """Whether the broker connection is up now."""
        return self._connected.is_set()

    def wait_connected(self, timeout: float) -> bool:
        """Wait up to ``timeout`` seconds for the connection; True if it is up."""
        return self._connected.wait(timeout)

    def wait_subscribed(self, timeout: float) -> bool:
        """Wait up to ``timeout`` seconds until connected with every subscription acknowledged
        by the broker (messages published after that reach this client)."""
        deadline = time.monotonic() + timeout
        if not self._connected.wait(timeout):
            return False
        return self._subscribed.wait(max(0.0, deadline - time.monotonic()))

    def start(self) -> Connection:
        """Start connecting (in the background) and the network thread."""
        if self._started:
            raise RuntimeError("connection already started")
        self._started = True
        self._client.connect_async(self.options.host, self.options.port, self.options.keepalive)
        self._client.loop_start()
        return self

    def stop(self) -> None:
        """Disconnect and end the network thread (stopping twice is harmless)."""
        if self._stopped or not self._started:
            self._stopped = True
            return
        self._stopped = True
        try:
            self._client.disconnect()
        except Exception as exc:  # the socket may already be gone
            logger.debug("disconnect: %s", exc)
        self._client.loop_stop()
        self._connected.clear()

    def __enter__(self) -> Connection:
        """Start (unless started) and return the connection."""
        if not self._started:
            self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        """Stop."""
        self.stop()
