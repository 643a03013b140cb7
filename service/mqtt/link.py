"""MQTT telemetry and live tuning (aiomqtt <-> an MQTT 5 broker such as mosquitto >= 1.6).

Topics under the prefix ``rov/<vehicle>/`` (docs/mqtt.md has the JSON schemas):

- ``state``: retained ``online`` on connect, ``offline`` on clean exit and, through the last
  will, when the connection dies uncleanly;
- ``telemetry/allocation``: the daemon's telemetry snapshot at ``telemetry_rate_hz``, QoS 0;
- ``params``: retained JSON of every parameter, republished after each accepted change, whoever
  made it (MAVLink or MQTT);
- ``tuning/set`` (subscribed): ``{"NAME": value, ...}`` applied through the same
  :class:`~service.params.registry.ParameterRegistry` as MAVLink; the outcome per key on
  ``tuning/result``.

The thrust path never waits for MQTT: the link runs in its own tasks, telemetry goes through a
bounded queue that drops the oldest entry when full (``offer_telemetry`` never blocks), and a
broker that is down or dies only changes counters while the link reconnects with jittered
exponential backoff. A request's work on the shared event loop is bounded: the broker drops
packets over our maximum size (MQTT 5, `service.mqtt.client`), oversized or over-long requests
are refused before or right after parsing (`apply_tuning_request`), and the loop is yielded
between two requests. A retained request is refused even when published while we listen
(retain-as-published), and a session that ends without its ``offline`` goodbye lets the
broker publish the will (`let_will_fire`).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import random
import ssl
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from types import TracebackType

import aiomqtt

from mavlink_bridge.counters import Counters
from mavlink_bridge.ratelimit import RateLimitFilter
from service.config.mqtt_config import MqttConfig, parse_mqtt_config, read_password_file
from service.errors import ConfigError
from service.mqtt.client import RETAIN_AS_PUBLISHED, let_will_fire, session_client
from service.mqtt.messages import MqttTopics, apply_tuning_request, params_payload, to_json_bytes
from service.params.registry import ParameterRegistry

# MqttConfig and parse_mqtt_config are re-exported: docs/interfaces.md names them here.
__all__ = ["MqttConfig", "MqttLink", "MqttTopics", "parse_mqtt_config"]

_log = logging.getLogger(__name__)
# Records that peers or a flapping network can trigger pass a rate-limiting filter.
_noisy_log = logging.getLogger(f"{__name__}.input")
_client_log = logging.getLogger(f"{__name__}.client")

_ONLINE = b"online"
_OFFLINE = b"offline"
_GOODBYE_TIMEOUT_S = 2.0
_RESULT_QUEUE_SIZE = 32


for _logger in (_noisy_log, _client_log):
    _logger.addFilter(RateLimitFilter())


@dataclasses.dataclass
class _Counters(Counters):
    published: int = 0
    dropped: int = 0
    reconnects: int = 0
    rejected_payloads: int = 0
    connects: int = 0
    connect_failures: int = 0
    publish_errors: int = 0
    telemetry_errors: int = 0
    tuning_requests: int = 0
    tuning_accepted: int = 0
    tuning_refused: int = 0


class MqttLink:
    """One vehicle's MQTT connection: telemetry out, parameters out, tuning in.

    ``telemetry`` is called from the event loop at the configured rate and returns a JSON-able
    mapping (numpy arrays, numpy scalars, enums and objects with ``to_json_dict()`` are
    converted; NaN/inf become null). Run it with ``await link.run(stop)`` or ``async with
    link:``. Construction reads the password file and builds the TLS context, raising
    :class:`~service.errors.ConfigError` when they are unusable; afterwards the link raises
    nothing but programming errors.
    """

    def __init__(
        self,
        config: MqttConfig,
        registry: ParameterRegistry,
        telemetry: Callable[[], Mapping[str, object]],
        vehicle_name: str,
    ) -> None:
        self._config = config
        self._registry = registry
        self._telemetry = telemetry
        self.topics = MqttTopics.for_vehicle(config.topic_prefix, vehicle_name)
        slug = self.topics.prefix.rstrip("/").rsplit("/", 1)[-1]
        self.client_id = config.client_id or f"rovalloc-{slug}"
        self._password = read_password_file(config)
        self._tls_context: ssl.SSLContext | None = None
        if config.tls:
            cafile = str(config.ca_file) if config.ca_file is not None else None
            try:
                self._tls_context = ssl.create_default_context(cafile=cafile)
            except (OSError, ssl.SSLError) as exc:
                raise ConfigError(config.source, "mqtt.ca_file", cafile, str(exc)) from exc
        self._counters = _Counters()
        self._telemetry_queue: deque[bytes] = deque()
        self._result_queue: deque[bytes] = deque()
        self._params_dirty = True
        self._wake = asyncio.Event()
        self._connected = False
        self._session_was_up = False
        self._seq = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._loop_thread: int | None = None
        self._own_stop: asyncio.Event | None = None
        self._own_task: asyncio.Task[None] | None = None

    # -- public state ----------------------------------------------------------------------

    @property
    def counters(self) -> dict[str, int]:
        """Snapshot: published, dropped, reconnects, rejected_payloads and finer counts."""
        return self._counters.as_dict()

    @property
    def connected(self) -> bool:
        """True while a broker session is up."""
        return self._connected

    def offer_telemetry(self, snapshot: Mapping[str, object]) -> None:
        """Queue one telemetry message; never blocks (drops the oldest when full).

        Adds ``seq`` and ``t_unix_s`` unless the snapshot has them. Call from the event loop.
        """
        self._seq += 1
        message = dict(snapshot)
        message.setdefault("seq", self._seq)
        message.setdefault("t_unix_s", time.time())
        try:
            payload = to_json_bytes(message)
        except (TypeError, ValueError) as exc:
            self._counters.telemetry_errors += 1
            _noisy_log.warning("telemetry not serialisable: %s", exc)
            return
        if len(self._telemetry_queue) >= self._config.queue_size:
            self._telemetry_queue.popleft()
            self._counters.dropped += 1
        self._telemetry_queue.append(payload)
        self._wake.set()

    # -- running ---------------------------------------------------------------------------

    async def run(self, stop: asyncio.Event) -> None:
        """Sample telemetry and keep a broker session up until ``stop`` is set.

        Publishes ``offline`` (retained) before a clean disconnect. Broker and network
        failures are counted and logged, never raised.
        """
        self._loop = asyncio.get_running_loop()
        self._loop_thread = threading.get_ident()
        unsubscribe = self._registry.subscribe(self._on_param_change)
        try:
            async with asyncio.TaskGroup() as group:
                group.create_task(self._sample_loop(stop), name="mqtt-telemetry")
                group.create_task(self._connection_loop(stop), name="mqtt-connection")
        finally:
            unsubscribe()
            self._connected = False

    async def __aenter__(self) -> MqttLink:
        self._own_stop = asyncio.Event()
        self._own_task = asyncio.create_task(self.run(self._own_stop), name="mqtt-link")
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._own_stop is None or self._own_task is None:
            return
        self._own_stop.set()
        try:
            async with asyncio.timeout(_GOODBYE_TIMEOUT_S * 3):
                await self._own_task
        except TimeoutError:
            _log.warning("MQTT link did not stop in time; cancelled")

    async def _sample_loop(self, stop: asyncio.Event) -> None:
        period_s = 1.0 / self._config.telemetry_rate_hz
        loop = asyncio.get_running_loop()
        deadline = loop.time()
        while not stop.is_set():
            try:
                snapshot = self._telemetry()
            except Exception:  # the producer's fault; the link keeps going
                self._counters.telemetry_errors += 1
                _noisy_log.exception("telemetry snapshot failed")
            else:
                self.offer_telemetry(snapshot)
            now = loop.time()
            deadline = max(deadline + period_s, now)  # a late tick is skipped, not bunched
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(deadline - now):
                    await stop.wait()

    async def _connection_loop(self, stop: asyncio.Event) -> None:
        cfg = self._config
        backoff_s = cfg.reconnect_min_s
        while not stop.is_set():
            self._session_was_up = False
            await self._one_session(stop)
            self._connected = False
            if self._session_was_up:
                backoff_s = cfg.reconnect_min_s
            else:
                self._counters.connect_failures += 1
            if stop.is_set():
                break
            delay_s = random.uniform(backoff_s / 2, backoff_s)  # jitter spreads a fleet's retries
            backoff_s = min(cfg.reconnect_max_s, backoff_s * 2)
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(delay_s):
                    await stop.wait()

    async def _one_session(self, stop: asyncio.Event) -> None:
        """Run one broker session until it fails or ``stop`` is set; MQTT errors are logged."""
        session = asyncio.create_task(self._session(stop), name="mqtt-session")
        stopper = asyncio.create_task(stop.wait(), name="mqtt-stop")
        try:
            await asyncio.wait({session, stopper}, return_when=asyncio.FIRST_COMPLETED)
        except asyncio.CancelledError:
            session.cancel()
            raise
        finally:
            stopper.cancel()
        if not session.done() and not self._connected:
            session.cancel()  # still connecting: there is nobody to say goodbye to
        try:
            async with asyncio.timeout(_GOODBYE_TIMEOUT_S * 2):
                await session
        except aiomqtt.MqttError as exc:
            _noisy_log.warning("MQTT %s:%d: %s", self._config.host, self._config.port, exc)
        except TimeoutError:
            _log.warning("MQTT session did not close in time; dropped")
        except asyncio.CancelledError:
            current = asyncio.current_task()
            if current is not None and current.cancelling():
                raise

    async def _session(self, stop: asyncio.Event) -> None:
        client = session_client(
            self._config,
            password=self._password,
            tls_context=self._tls_context,
            client_id=self.client_id,
            will=aiomqtt.Will(self.topics.state, _OFFLINE, qos=1, retain=True),
            logger=_client_log,
        )
        async with client:
            said_goodbye = False
            try:
                await self._serve(client, stop)
                await client.publish(
                    self.topics.state, _OFFLINE, qos=1, retain=True, timeout=_GOODBYE_TIMEOUT_S
                )
                said_goodbye = True
            finally:
                if not said_goodbye:
                    let_will_fire(client)

    async def _serve(self, client: aiomqtt.Client, stop: asyncio.Event) -> None:
        """Announce, subscribe and run the workers until ``stop`` or a worker's failure."""
        cfg = self._config
        self._connected = True
        self._session_was_up = True
        if self._counters.connects:
            self._counters.reconnects += 1
        self._counters.connects += 1
        _noisy_log.info("MQTT connected to %s:%d as %s", cfg.host, cfg.port, self.client_id)
        await client.publish(self.topics.state, _ONLINE, qos=1, retain=True)
        # a retained request keeps its flag even while we listen: it can be refused
        await client.subscribe(self.topics.tuning_set, options=RETAIN_AS_PUBLISHED)
        self._params_dirty = True
        self._wake.set()
        workers = {
            asyncio.create_task(self._receive(client), name="mqtt-receive"),
            asyncio.create_task(self._publish_pending(client), name="mqtt-publish"),
        }
        stopper = asyncio.create_task(stop.wait(), name="mqtt-session-stop")
        try:
            done, _ = await asyncio.wait({*workers, stopper}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in (*workers, stopper):
                task.cancel()
            await asyncio.wait({*workers, stopper})
        for task in workers & done:
            if (error := task.exception()) is not None:
                raise error

    async def _receive(self, client: aiomqtt.Client) -> None:
        async for message in client.messages:
            reply = self._handle_tuning(message)
            if reply is not None:
                saver = self._registry.saver
                if saver is not None:
                    await saver.wait()  # the file is written off the loop: reply once it holds it
                if len(self._result_queue) >= _RESULT_QUEUE_SIZE:
                    self._result_queue.popleft()
                    self._counters.dropped += 1
                self._result_queue.append(reply)
                self._wake.set()
            # a burst of queued requests is handled one per loop turn, never back to back
            await asyncio.sleep(0)

    async def _publish_pending(self, client: aiomqtt.Client) -> None:
        while True:
            await self._wake.wait()
            self._wake.clear()
            while True:
                if self._params_dirty:
                    self._params_dirty = False
                    topic, payload = self.topics.params, params_payload(self._registry)
                    qos, retain = 1, True
                elif self._result_queue:
                    topic, payload = self.topics.tuning_result, self._result_queue.popleft()
                    qos, retain = 1, False
                elif self._telemetry_queue:
                    topic, payload = self.topics.telemetry, self._telemetry_queue.popleft()
                    qos, retain = 0, False
                else:
                    break
                try:
                    await client.publish(topic, payload, qos=qos, retain=retain)
                except aiomqtt.MqttError:
                    self._counters.publish_errors += 1
                    if topic == self.topics.params:
                        self._params_dirty = True  # sent again on the next session
                    else:
                        self._counters.dropped += 1
                    raise
                self._counters.published += 1

    # -- tuning ----------------------------------------------------------------------------

    def _handle_tuning(self, message: aiomqtt.Message) -> bytes | None:
        """Apply one ``tuning/set`` request; returns the ``tuning/result`` payload."""
        if not message.topic.matches(self.topics.tuning_set):
            return None
        self._counters.tuning_requests += 1
        outcome = apply_tuning_request(
            message.payload,
            self._registry,
            max_payload_bytes=self._config.max_payload_bytes,
            retained=message.retain,
        )
        if outcome.error is not None:
            self._counters.rejected_payloads += 1
            _noisy_log.warning("tuning request rejected: %s", outcome.error)
            return outcome.reply
        self._counters.tuning_accepted += outcome.accepted
        self._counters.tuning_refused += len(outcome.results) - outcome.accepted
        for result in outcome.results:
            if not result.ok:
                _noisy_log.info("tuning refused: %.32s: %s", result.name, result.reason)
        return outcome.reply

    def _on_param_change(self, name: str, value: float) -> None:
        self._params_dirty = True
        loop = self._loop
        if loop is not None and threading.get_ident() != self._loop_thread:
            loop.call_soon_threadsafe(self._wake.set)
        else:
            self._wake.set()

