"""The in-memory network: MAVLink endpoints in one loop, datagrams dated on the loop's clock."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from mavlink_bridge import BridgeError, MavlinkEndpoint, MemoryNetwork, mavlink2
from simulator.virtual_time import VirtualTimeLoop


def _heartbeat() -> Any:
    return mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)


@pytest.mark.parametrize("latency_s", [0.0, 0.05])
def test_frames_arrive_in_order_dated_by_the_loop_after_the_latency(latency_s: float) -> None:
    loop = VirtualTimeLoop()
    net = MemoryNetwork(latency_s, loop=loop)
    got: list[tuple[float, int, Any]] = []
    replies: list[float] = []

    async def body() -> None:
        server = await MavlinkEndpoint.open(
            "udpin:0.0.0.0:14550", name="server", source_system=1, source_component=1,
            on_message=lambda m, p, e: got.append((e.rx_time_s, m.get_seq(), p)),
            clock=loop.time, network=net)
        client = await MavlinkEndpoint.open(
            "udpout:127.0.0.1:14550", name="client", source_system=255, source_component=190,
            on_message=lambda m, p, e: replies.append(e.rx_time_s), clock=loop.time,
            network=net)
        for _ in range(5):
            client.send(_heartbeat())
        sent_s = loop.time()
        await asyncio.sleep(0.2)
        server.send(_heartbeat())  # to every peer that sent a valid frame: the client
        await asyncio.sleep(0.2)
        assert [seq for _, seq, _ in got] == [0, 1, 2, 3, 4]
        assert all(t == pytest.approx(sent_s + latency_s) for t, _, _ in got)
        assert got[0][2] == client.local_address
        assert len(replies) == 1
        client.close()
        server.close()

    loop.run_until_complete(body())
    loop.close()
    assert net.delivered == 6 and net.dropped == 0


def test_nobody_bound_drops_and_a_taken_port_is_refused() -> None:
    loop = VirtualTimeLoop()
    net = MemoryNetwork(loop=loop)

    async def body() -> None:
        lonely = await MavlinkEndpoint.open(
            "udpout:127.0.0.1:9", name="lonely", source_system=1, source_component=1,
            on_message=lambda m, p, e: None, clock=loop.time, network=net)
        lonely.send(_heartbeat())
        first = await MavlinkEndpoint.open(
            "udpin:127.0.0.1:14560", name="first", source_system=1, source_component=1,
            on_message=lambda m, p, e: None, clock=loop.time, network=net)
        with pytest.raises(BridgeError, match="already in use"):
            await MavlinkEndpoint.open(
                "udpin:127.0.0.1:14560", name="second", source_system=1, source_component=1,
                on_message=lambda m, p, e: None, clock=loop.time, network=net)
        first.close()  # the port is free again
        again = await MavlinkEndpoint.open(
            "udpin:127.0.0.1:14560", name="again", source_system=1, source_component=1,
            on_message=lambda m, p, e: None, clock=loop.time, network=net)
        again.close()
        lonely.close()

    loop.run_until_complete(body())
    loop.close()
    assert net.dropped == 1


def test_a_negative_latency_is_refused() -> None:
    with pytest.raises(BridgeError, match="latency"):
        MemoryNetwork(-0.1)
