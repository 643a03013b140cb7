"""A reader of one vehicle's MQTT telemetry: what a ground-station page takes from the broker.

`TelemetryWatch(config, vehicle_name).run(stop)` subscribes to the vehicle's ``state`` and
``telemetry/allocation`` topics (`docs/mqtt.md`) with the daemon's own broker settings (host,
port, TLS, login), keeps the latest telemetry snapshot and the state, and reconnects with the
same jittered backoff bounds as the daemon's link. It never publishes. A payload larger than
``max_payload_bytes`` or not a JSON object is counted and dropped.
"""

from __future__ import annotations

import asyncio
import json
import logging
import random
import ssl
import time
from typing import Any

import aiomqtt

from mavlink_bridge import Clock
from service.config.mqtt_config import MqttConfig, read_password_file
from service.mqtt.messages import MqttTopics

__all__ = ["TelemetryWatch"]

_log = logging.getLogger(__name__)


class TelemetryWatch:
    """The latest ``telemetry/allocation`` snapshot and ``state`` of one vehicle."""

    def __init__(self, config: MqttConfig, vehicle_name: str, *, client_id: str,
                 clock: Clock = time.monotonic) -> None:
        """Raises ConfigError for an unreadable password file (as the daemon's link does);
        ``clock`` (s) is the time of the snapshots' freshness."""
        self.clock = clock
        self.config = config
        self.topics = MqttTopics.for_vehicle(config.topic_prefix, vehicle_name)
        self.client_id = client_id
        self.password = read_password_file(config)
        self.telemetry: dict[str, Any] | None = None
        self.telemetry_time_s = 0.0  # on `clock`, of the last snapshot
        self.state: str | None = None  # "online" / "offline", retained by the daemon
        self.connected = False
        self.counters = {"messages": 0, "dropped": 0, "connects": 0, "failures": 0}

    def fresh(self, max_age_s: float = 3.0) -> dict[str, Any] | None:
        """The latest snapshot when it is younger than ``max_age_s``."""
        if self.telemetry is None or self.clock() - self.telemetry_time_s > max_age_s:
            return None
        return self.telemetry

    async def run(self, stop: asyncio.Event) -> None:
        """Read until ``stop`` is set, reconnecting after every failure."""
        backoff_s = self.config.reconnect_min_s
        while not stop.is_set():
            reader = asyncio.ensure_future(self._session())
            waiter = asyncio.ensure_future(stop.wait())
            await asyncio.wait({reader, waiter}, return_when=asyncio.FIRST_COMPLETED)
            waiter.cancel()
            if stop.is_set():
                reader.cancel()
                await asyncio.gather(reader, return_exceptions=True)
                break
            if reader.exception() is not None:
                self.counters["failures"] += 1
                _log.warning("MQTT %s:%d: %s", self.config.host, self.config.port,
                             reader.exception())
            self.connected = False
            await asyncio.sleep(random.uniform(backoff_s / 2, backoff_s))
            backoff_s = min(backoff_s * 2, self.config.reconnect_max_s)
        self.connected = False

    async def _session(self) -> None:
        cfg = self.config
        tls = None
        if cfg.tls:
            tls = ssl.create_default_context(
                cafile=None if cfg.ca_file is None else str(cfg.ca_file))
        async with aiomqtt.Client(cfg.host, cfg.port, username=cfg.username,
                                  password=self.password, identifier=self.client_id,
                                  protocol=aiomqtt.ProtocolVersion.V5, keepalive=cfg.keepalive_s,
                                  tls_context=tls, timeout=10.0,
                                  max_queued_incoming_messages=64) as client:
            self.connected = True
            self.counters["connects"] += 1
            await client.subscribe(self.topics.state, qos=1)
            await client.subscribe(self.topics.telemetry, qos=0)
            async for message in client.messages:
                self._take(str(message.topic), message.payload)

    def _take(self, topic: str, payload: Any) -> None:
        self.counters["messages"] += 1
        if not isinstance(payload, bytes | bytearray) or len(payload) > \
                self.config.max_payload_bytes:
            self.counters["dropped"] += 1
            return
        if topic == self.topics.state:
            self.state = payload.decode(errors="replace")[:16]
            return
        try:
            data = json.loads(payload)
        except (UnicodeDecodeError, ValueError):
            data = None
        if not isinstance(data, dict):
            self.counters["dropped"] += 1
            return
        self.telemetry, self.telemetry_time_s = data, self.clock()
