"""MqttLink against hostile or careless MQTT peers and abrupt ends, with a real mosquitto.

* A retained ``tuning/set`` published while the link is subscribed is refused (MQTT 5
  retain-as-published; under MQTT 3.1.1 the broker clears the flag for live subscribers).
* A session that ends without its ``offline`` goodbye (the link's task cancelled, as when the
  daemon's goodbye deadline passes or another task crashes) leaves ``offline`` retained: the
  broker publishes the will.
* A 63 KB request of 7,200 unknown names, and a full valid request, each take at most 5 ms of
  the event loop's thread at a stretch (measured with the thread's CPU clock, which other
  processes on a loaded machine do not inflate).
"""

from __future__ import annotations

import asyncio
import json
import time
from pathlib import Path

import aiomqtt
import pytest

from allocator import load_vehicle
from service.config.daemon_config import load_service_config
from service.mqtt.link import MqttLink
from service.params.registry import ParameterRegistry
from service.params.table import build_specs, make_validator
from tests.support.brokers import MosquittoBroker, mosquitto_broker, wait_for_message
from tests.support.mqtt_link import SPECS, link_config, payload, recording, running

__all__ = ["mosquitto_broker"]  # the fixture, imported for pytest

pytestmark = pytest.mark.timeout(60)

REPO = Path(__file__).resolve().parents[2]
LOOP_BUDGET_S = 0.005  # of the event loop's thread, per request


async def test_retained_request_while_subscribed_is_refused(
    mosquitto_broker: MosquittoBroker,
) -> None:
    registry = ParameterRegistry(SPECS, None)
    link = MqttLink(link_config(mosquitto_broker), registry, dict, "rov")
    async with (
        recording(mosquitto_broker, "rov/rov/tuning/result") as rec,
        running(link),
        aiomqtt.Client(mosquitto_broker.host, mosquitto_broker.port) as tuner,
    ):
        await wait_for_message(mosquitto_broker, link.topics.state, lambda m: m.retain)
        await tuner.publish(link.topics.tuning_set, b'{"GAIN": 0.1, "_id": 5}', qos=1, retain=True)
        await rec.wait(lambda: len(rec.messages) == 1)
        reply = payload(rec.messages[0])
        # clean up the broker's copy so it does not outlive the test's meaning
        await tuner.publish(link.topics.tuning_set, b"", qos=1, retain=True)
        await rec.wait(lambda: len(rec.messages) == 2)
    assert reply["ok"] is False and reply["id"] == 5, reply  # type: ignore[index]
    assert "retained" in reply["error"] and "retain off" in reply["error"]  # type: ignore[index]
    assert registry.get("GAIN") == 0.5
    assert link.counters["rejected_payloads"] == 2 and link.counters["tuning_accepted"] == 0


async def test_session_cancelled_without_goodbye_lets_the_will_fire(
    mosquitto_broker: MosquittoBroker,
) -> None:
    link = MqttLink(link_config(mosquitto_broker), ParameterRegistry(SPECS, None), dict, "rov")
    task = asyncio.create_task(link.run(asyncio.Event()))
    try:
        state = link.topics.state
        await wait_for_message(mosquitto_broker, state, lambda m: m.payload == b"online")
        online = await wait_for_message(mosquitto_broker, link.topics.state, lambda m: m.retain)
        assert online.payload == b"online"
    finally:
        task.cancel()  # no stop event: the goodbye is never published
        await asyncio.wait({task}, timeout=10)
    assert task.done()
    state = await wait_for_message(
        mosquitto_broker, link.topics.state, lambda m: m.retain and m.payload == b"offline",
        timeout_s=5,
    )
    assert state.payload == b"offline"


class LoopProbe:
    """The longest stretch of the event loop's thread CPU time between two 1 ms wake-ups."""

    def __init__(self) -> None:
        self.longest_s = 0.0
        self._stop = asyncio.Event()
        self._task: asyncio.Task[None] | None = None

    async def __aenter__(self) -> LoopProbe:
        self._task = asyncio.create_task(self._run())
        await asyncio.sleep(0.01)
        return self

    async def __aexit__(self, *exc: object) -> None:
        self._stop.set()
        assert self._task is not None
        await self._task

    def reset(self) -> None:
        self.longest_s = 0.0

    async def _run(self) -> None:
        last = time.thread_time()
        while not self._stop.is_set():
            await asyncio.sleep(0.001)
            now = time.thread_time()
            self.longest_s = max(self.longest_s, now - last)
            last = now


def daemon_registry() -> ParameterRegistry:
    config = load_service_config(REPO / "config" / "daemon.yaml")
    vehicle = load_vehicle(config.vehicle_path)
    return ParameterRegistry(build_specs(config, vehicle), None, validator=make_validator(vehicle))


def unknown_names_request() -> bytes:
    body = ",".join(f'"{i}":0' for i in range(7200))
    return ("{" + body + "}").encode()


@pytest.mark.alone  # a CPU budget: beside other workers on two cores it measures them too
async def test_a_request_takes_at_most_5_ms_of_the_loop(
    mosquitto_broker: MosquittoBroker,
) -> None:
    registry = daemon_registry()
    n = len(registry.names())
    hostile = unknown_names_request()
    assert 60_000 <= len(hostile) <= 64_000  # the 63 KB request of the issue
    full = json.dumps({name: registry.get(name) for name in registry.names()}).encode()
    full = full.replace(b'"PILOT_EXPO": 0.0', b'"PILOT_EXPO": 0.25')
    link = MqttLink(link_config(mosquitto_broker), registry, dict, "rov")
    async with (
        recording(mosquitto_broker, "rov/rov/tuning/result") as rec,
        running(link),
        aiomqtt.Client(mosquitto_broker.host, mosquitto_broker.port) as tuner,
        LoopProbe() as probe,
    ):
        await wait_for_message(mosquitto_broker, link.topics.state, lambda m: m.retain)
        await asyncio.sleep(0.3)  # let the connect-time publications pass
        stretches: dict[str, float] = {}
        for label, body in (("hostile", hostile), ("full", full)):
            seen = len(rec.messages)
            probe.reset()
            await tuner.publish(link.topics.tuning_set, body, qos=1)
            await rec.wait(lambda seen=seen: len(rec.messages) > seen)  # type: ignore[misc]
            await asyncio.sleep(0.1)  # the params republication after the full request
            stretches[label] = probe.longest_s
        replies = [payload(m) for m in rec.messages]
        sizes = [len(m.payload) for m in rec.messages]  # type: ignore[arg-type]
    print(f"\nloop stretch per request (thread CPU): hostile {stretches['hostile'] * 1e3:.2f} ms "
          f"(reply {sizes[0]} B), full {n}-key request {stretches['full'] * 1e3:.2f} ms")
    limit = 1024 + 256 * n  # 1 KiB + 256 B per parameter (docs/mqtt.md)
    assert replies[0]["error"] == f"payload over {limit} bytes", replies[0]  # type: ignore[index]
    assert sizes[0] < 100  # not a 445 KB list of refusals
    assert replies[1]["ok"] is True and len(replies[1]["results"]) == n  # type: ignore[index]
    assert registry.get("PILOT_EXPO") == 0.25
    assert stretches["hostile"] <= LOOP_BUDGET_S, stretches
    assert stretches["full"] <= LOOP_BUDGET_S, stretches
