"""An MqttLink against a real broker: its configuration, running it, recording what it publishes."""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field, replace

import aiomqtt

from service.config.mqtt_config import MqttConfig
from service.mqtt.link import MqttLink
from service.params.registry import ParamSpec
from tests.support.brokers import MosquittoBroker

__all__ = ["SPECS", "Recorder", "link_config", "payload", "recording", "running"]

SPECS = [
    ParamSpec("GAIN", 0.5, 0.0, 1.0, "A fraction"),
    ParamSpec("MODE", 1, 0, 2, "Mode", choices={0: "off", 1: "on", 2: "auto"}),
]


def link_config(broker: MosquittoBroker, **overrides: object) -> MqttConfig:
    base = MqttConfig(
        enabled=True,
        host=broker.host,
        port=broker.port,
        telemetry_rate_hz=20.0,
        keepalive_s=5,
        reconnect_min_s=0.05,
        reconnect_max_s=0.3,
    )
    return replace(base, **overrides)  # type: ignore[arg-type]


@dataclass
class Recorder:
    """Everything published under a prefix, kept across broker restarts."""

    broker: MosquittoBroker
    topic: str
    messages: list[aiomqtt.Message] = field(default_factory=list)
    subscribed: asyncio.Event = field(default_factory=asyncio.Event)

    async def run(self) -> None:
        while True:
            try:
                async with aiomqtt.Client(self.broker.host, self.broker.port) as client:
                    await client.subscribe(self.topic, qos=1)
                    self.subscribed.set()
                    async for message in client.messages:
                        self.messages.append(message)
            except aiomqtt.MqttError:
                await asyncio.sleep(0.05)

    def on(self, suffix: str) -> list[aiomqtt.Message]:
        return [m for m in self.messages if m.topic.value.endswith(suffix)]

    async def wait(self, condition: Callable[[], bool], timeout_s: float = 10.0) -> None:
        async with asyncio.timeout(timeout_s):
            while not condition():
                await asyncio.sleep(0.02)


def payload(message: aiomqtt.Message) -> object:
    assert isinstance(message.payload, bytes)
    return json.loads(message.payload)


@contextlib.asynccontextmanager
async def running(link: MqttLink) -> AsyncIterator[asyncio.Event]:
    stop = asyncio.Event()
    task = asyncio.create_task(link.run(stop))
    try:
        yield stop
    finally:
        stop.set()
        async with asyncio.timeout(10):
            await task


@contextlib.asynccontextmanager
async def recording(broker: MosquittoBroker, topic: str) -> AsyncIterator[Recorder]:
    recorder = Recorder(broker, topic)
    task = asyncio.create_task(recorder.run())
    try:
        async with asyncio.timeout(10):
            await recorder.subscribed.wait()
        yield recorder
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
