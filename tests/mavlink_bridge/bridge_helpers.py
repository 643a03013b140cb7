"""Real-socket helpers for the mavlink_bridge tests: plain UDP peers speaking pymavlink.

A uniquely named module (not conftest) so that `from bridge_helpers import ...` cannot pick up
another directory's conftest.
"""

from __future__ import annotations

import asyncio
import socket
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge import MavlinkEndpoint, Peer, signing_timestamp_now

OUR_SYSTEM = 1
OUR_COMPONENT = 191


class UdpPeer:
    """A plain UDP socket on 127.0.0.1 with its own pymavlink encoder and parser."""

    def __init__(self, src_system: int = 255, src_component: int = 190,
                 key: bytes | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.mav = mavlink2.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = signing_timestamp_now()
        self.parser = mavlink2.MAVLink(None)
        self.parser.robust_parsing = True

    @property
    def address(self) -> Peer:
        host, port = self.sock.getsockname()
        return (host, port)

    def encode(self, msg: Any) -> bytes:
        frame: bytes = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return frame

    def send(self, to: Peer, data: bytes) -> None:
        self.sock.sendto(data, to)

    async def recv(self, timeout_s: float = 5.0) -> bytes:
        loop = asyncio.get_running_loop()
        data, _ = await asyncio.wait_for(loop.sock_recvfrom(self.sock, 65536), timeout_s)
        return data

    async def recv_msg(self, timeout_s: float = 5.0) -> Any:
        msgs = self.parser.parse_buffer(await self.recv(timeout_s))
        assert msgs, "datagram held no MAVLink frame"
        return msgs[0]

    def close(self) -> None:
        self.sock.close()


class Inbox:
    """A message handler that records what it is given."""

    def __init__(self) -> None:
        self.items: list[tuple[Any, Peer, MavlinkEndpoint]] = []

    def __call__(self, msg: Any, peer: Peer, endpoint: MavlinkEndpoint) -> None:
        self.items.append((msg, peer, endpoint))

    @property
    def types(self) -> list[str]:
        return [m.get_type() for m, _, _ in self.items]

    async def wait_for(self, n: int, timeout_s: float = 5.0) -> None:
        async with asyncio.timeout(timeout_s):
            while len(self.items) < n:
                await asyncio.sleep(0.005)


async def wait_until(predicate: Any, timeout_s: float = 5.0) -> None:
    async with asyncio.timeout(timeout_s):
        while not predicate():
            await asyncio.sleep(0.005)


def hb() -> Any:
    return mavlink2.MAVLink_heartbeat_message(
        mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
