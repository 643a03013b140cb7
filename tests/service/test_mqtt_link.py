"""MqttLink against a real mosquitto started on a free port (tests/support/brokers.py)."""

from __future__ import annotations

import asyncio
import itertools
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import aiomqtt
import numpy as np
import pytest

from service.mqtt.link import MqttLink
from service.params.registry import ParameterRegistry
from tests.support.brokers import MosquittoBroker, mosquitto_broker, wait_for_message
from tests.support.mqtt_link import SPECS, link_config, payload, recording, running

__all__ = ["mosquitto_broker"]  # the fixture, imported for pytest

pytestmark = pytest.mark.timeout(60)


async def test_publish_subscribe_round_trip(
    mosquitto_broker: MosquittoBroker, tmp_path: Path
) -> None:
    registry = ParameterRegistry(SPECS, tmp_path / "params.json")
    snapshot = {
        "thrust_n": np.array([1.5, -2.0]),
        "scale": np.float64(0.5),
        "armed": True,
        "bad": float("nan"),
    }
    link = MqttLink(link_config(mosquitto_broker), registry, lambda: snapshot, "Blue ROV#1")
    assert link.topics.prefix == "rov/Blue_ROV_1/"
    async with recording(mosquitto_broker, "rov/#") as rec, running(link):
        await rec.wait(lambda: len(rec.on("telemetry/allocation")) >= 3 and bool(rec.on("params")))
        assert [m.payload for m in rec.on("/state")][-1] == b"online"
        telemetry = [payload(m) for m in rec.on("telemetry/allocation")]
        assert telemetry[0]["thrust_n"] == [1.5, -2.0]  # type: ignore[index]
        assert telemetry[0]["scale"] == 0.5 and telemetry[0]["bad"] is None  # type: ignore[index]
        seqs = [t["seq"] for t in telemetry]  # type: ignore[index]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        params = payload(rec.on("params")[-1])
        assert params["values"] == {"GAIN": 0.5, "MODE": 1}  # type: ignore[index]
        assert params["specs"]["MODE"]["choices"] == {"0": "off", "1": "on", "2": "auto"}  # type: ignore[index]

        # tuning over MQTT: applied, persisted, reported, republished
        async with aiomqtt.Client(mosquitto_broker.host, mosquitto_broker.port) as tuner:
            await tuner.publish(
                link.topics.tuning_set, b'{"GAIN": 0.25, "NOPE": 1, "_id": "r1"}', qos=1
            )
        await rec.wait(lambda: bool(rec.on("tuning/result")))
        result = payload(rec.on("tuning/result")[0])
        assert result == {
            "ok": False,
            "id": "r1",
            "results": {
                "GAIN": {"ok": True, "value": 0.25},
                "NOPE": {"ok": False, "value": None, "reason": "unknown parameter"},
            },
        }
        assert registry.get("GAIN") == 0.25
        assert json.loads((tmp_path / "params.json").read_text()) == {"GAIN": 0.25}
        await rec.wait(lambda: payload(rec.on("params")[-1])["values"]["GAIN"] == 0.25)  # type: ignore[index]

        # a change made elsewhere (MAVLink) shows in params too
        assert registry.set("MODE", 2).ok
        await rec.wait(lambda: payload(rec.on("params")[-1])["values"]["MODE"] == 2)  # type: ignore[index]
        retained = await wait_for_message(mosquitto_broker, link.topics.params, lambda m: m.retain)
        assert payload(retained)["values"] == {"GAIN": 0.25, "MODE": 2}  # type: ignore[index]
    # clean exit: offline, retained
    state = await wait_for_message(mosquitto_broker, link.topics.state, lambda m: m.retain)
    assert state.payload == b"offline"
    counters = link.counters
    assert counters["published"] >= 6 and counters["tuning_accepted"] == 1
    assert counters["tuning_refused"] == 1 and counters["reconnects"] == 0


async def test_refused_tuning_changes_nothing(mosquitto_broker: MosquittoBroker) -> None:
    registry = ParameterRegistry(SPECS, None)
    link = MqttLink(link_config(mosquitto_broker, max_payload_bytes=256), registry, dict, "rov")
    bad = [
        (b"{not json", "not valid JSON"),
        (b"[0.1]", "JSON object"),
        (b"{}", "no parameters"),
        (b'{"GAIN": ' + b"1" * 300 + b"}", "over 256 bytes"),
        (b"\xff\xfe", "not valid JSON"),
        (b"[" * 100 + b"]" * 100, "JSON object"),
    ]
    async with aiomqtt.Client(mosquitto_broker.host, mosquitto_broker.port) as tuner:
        # a stale retained request must not be applied on (re)connect
        await tuner.publish(link.topics.tuning_set, b'{"GAIN": 0.1}', qos=1, retain=True)
        async with recording(mosquitto_broker, "rov/rov/tuning/result") as rec, running(link):
            await rec.wait(lambda: len(rec.messages) == 1)
            await tuner.publish(link.topics.tuning_set, b"", qos=1, retain=True)  # clears it
            await rec.wait(lambda: len(rec.messages) == 2)
            for body, _ in bad:
                await tuner.publish(link.topics.tuning_set, body, qos=1)
            await tuner.publish(link.topics.tuning_set, b'{"GAIN": NaN, "MODE": 1.5}', qos=1)
            await rec.wait(lambda: len(rec.messages) == len(bad) + 3)
            replies = [payload(m) for m in rec.messages]
    assert "retained" in replies[0]["error"]  # type: ignore[index]
    for reply, (_, fragment) in zip(replies[2:], bad, strict=False):
        assert reply["ok"] is False and reply["results"] == {}  # type: ignore[index]
        assert fragment in reply["error"]  # type: ignore[index]
    per_key = replies[-1]["results"]  # type: ignore[index]
    assert "finite" in per_key["GAIN"]["reason"] and "whole" in per_key["MODE"]["reason"]
    assert registry.snapshot() == {"GAIN": 0.5, "MODE": 1.0}
    assert link.counters["rejected_payloads"] == len(bad) + 2
    assert link.counters["tuning_refused"] == 2


async def test_broker_killed_and_restarted(mosquitto_broker: MosquittoBroker) -> None:
    """The link reconnects and publishes again; a producer in the same loop keeps its rate."""
    registry = ParameterRegistry(SPECS, None)
    samples = 0

    def telemetry() -> dict[str, object]:
        nonlocal samples
        samples += 1
        return {"n": samples}

    link = MqttLink(link_config(mosquitto_broker, queue_size=4), registry, telemetry, "rov")
    period_s = 0.01
    ticks: list[float] = []

    async def producer(stop: asyncio.Event) -> None:  # the thrust loop's shape: sync work
        loop = asyncio.get_running_loop()
        deadline = loop.time()
        while not stop.is_set():
            ticks.append(time.monotonic())
            np.linalg.pinv(np.eye(6) * 2.0)
            link.offer_telemetry({"tick": len(ticks)})
            deadline += period_s
            await asyncio.sleep(max(0.0, deadline - loop.time()))

    async with recording(mosquitto_broker, "rov/rov/#") as rec, running(link) as stop:
        producing = asyncio.create_task(producer(stop))
        await rec.wait(lambda: len(rec.on("telemetry/allocation")) >= 5)
        mosquitto_broker.kill()
        down_at = time.monotonic()
        await rec.wait(lambda: not link.connected)
        samples_at_kill = samples
        await asyncio.sleep(1.5)
        up_at = time.monotonic()
        during = [t for t in ticks if down_at <= t <= up_at]
        assert len(during) >= 0.6 * (up_at - down_at) / period_s
        assert max(b - a for a, b in itertools.pairwise(during)) < 0.5
        assert samples > samples_at_kill  # the telemetry side kept sampling
        assert link.counters["dropped"] > 0  # queue_size 4: the oldest went
        seen_before = len(rec.messages)
        mosquitto_broker.start()
        await rec.wait(lambda: link.connected and link.counters["reconnects"] >= 1)
        await rec.wait(lambda: len(rec.on("telemetry/allocation")) > seen_before)
        # the restarted broker lost its retained messages; the link restored them
        state = await wait_for_message(mosquitto_broker, link.topics.state, lambda m: m.retain)
        assert state.payload == b"online"
        params = await wait_for_message(mosquitto_broker, link.topics.params, lambda m: m.retain)
        assert payload(params)["values"]["GAIN"] == 0.5  # type: ignore[index]
        stop.set()
        await producing


async def test_broker_down_at_start(tmp_path: Path) -> None:
    broker = MosquittoBroker(tmp_path / "late")  # not started yet
    link = MqttLink(link_config(broker), ParameterRegistry(SPECS, None), dict, "rov")
    async with running(link):
        await asyncio.sleep(0.6)
        assert not link.connected and link.counters["connect_failures"] >= 2
        broker.start()
        try:
            await wait_for_message(broker, link.topics.state, lambda m: m.payload == b"online")
            state = await wait_for_message(broker, link.topics.state, lambda m: m.retain)
            assert state.payload == b"online"
            assert link.counters["connects"] == 1 and link.counters["reconnects"] == 0
        finally:
            broker.kill()


async def test_stop_while_connecting_returns_promptly(tmp_path: Path) -> None:
    broker = MosquittoBroker(tmp_path / "never")
    link = MqttLink(
        link_config(broker, reconnect_min_s=5.0, reconnect_max_s=5.0),
        ParameterRegistry(SPECS, None),
        dict,
        "rov",
    )
    start = time.monotonic()
    async with running(link):
        await asyncio.sleep(0.2)
    assert time.monotonic() - start < 5.0  # did not sit out the 5 s backoff


async def test_context_manager_and_password(tmp_path: Path) -> None:
    broker = MosquittoBroker(tmp_path / "auth", users={"rov1": "pw one"})
    password_file = tmp_path / "mqtt.pass"
    password_file.write_text("pw one\n")
    password_file.chmod(0o600)
    good = link_config(broker, username="rov1", password_file=password_file)
    with broker:
        async with MqttLink(good, ParameterRegistry(SPECS, None), dict, "rov") as link:
            state = await wait_for_message_auth(broker, link.topics.state)
            assert state == b"online"
        assert await wait_for_message_auth(broker, link.topics.state) == b"offline"
        password_file.write_text("wrong\n")
        async with MqttLink(good, ParameterRegistry(SPECS, None), dict, "rov") as refused:
            await asyncio.sleep(0.5)
            assert not refused.connected and refused.counters["connect_failures"] >= 1


async def wait_for_message_auth(broker: MosquittoBroker, topic: str) -> bytes:
    async with (
        asyncio.timeout(10),
        aiomqtt.Client(broker.host, broker.port, username="rov1", password="pw one") as client,
    ):
        await client.subscribe(topic, qos=1)
        async for message in client.messages:
            assert isinstance(message.payload, bytes)
            return message.payload
    raise AssertionError("no message")


_CHILD = textwrap.dedent(
    """
    import asyncio, sys
    from service.mqtt.link import MqttLink
    from service.config.mqtt_config import MqttConfig
    from service.params.registry import ParameterRegistry, ParamSpec
    cfg = MqttConfig(enabled=True, host="127.0.0.1", port=int(sys.argv[1]), keepalive_s=5)
    reg = ParameterRegistry([ParamSpec("GAIN", 0.5, 0.0, 1.0, "g")], None)
    asyncio.run(MqttLink(cfg, reg, dict, "child").run(asyncio.Event()))
    """
)


async def test_unclean_death_leaves_offline_retained(mosquitto_broker: MosquittoBroker) -> None:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    child = subprocess.Popen([sys.executable, "-c", _CHILD, str(mosquitto_broker.port)], env=env)
    try:
        await wait_for_message(
            mosquitto_broker, "rov/child/state", lambda m: m.payload == b"online", timeout_s=20
        )
        retained = await wait_for_message(mosquitto_broker, "rov/child/state", lambda m: m.retain)
        assert retained.payload == b"online"
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=10)
    # the broker publishes the last will once it sees the connection die
    await wait_for_message(mosquitto_broker, "rov/child/state", lambda m: m.payload == b"offline")
    state = await wait_for_message(mosquitto_broker, "rov/child/state", lambda m: m.retain)
    assert state.payload == b"offline"
