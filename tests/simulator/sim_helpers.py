"""Real-socket helpers for the simulator tests: a plain UDP peer speaking pymavlink.

A uniquely named module (not conftest) so that imports cannot pick up another directory's
helpers.
"""

from __future__ import annotations

import asyncio
import socket
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge import Peer, rc_channels_override

REPO = Path(__file__).resolve().parents[2]
SIM_FILE = REPO / "config" / "sim_bluerov2.yaml"

# ArduSub's documented passthrough set-up: output k follows RC channel 8 + k (RCIN9..RCIN14)
PASSTHROUGH: dict[str, float] = {f"SERVO{k}_FUNCTION": 58 + k for k in range(1, 7)}


def servo_values(msg: Any) -> list[int]:
    """servo1_raw..servo16_raw of a SERVO_OUTPUT_RAW."""
    return [int(getattr(msg, f"servo{i}_raw")) for i in range(1, 17)]


def text_of(msg: Any) -> str:
    """A STATUSTEXT's or NAMED_VALUE_FLOAT's text, without padding."""
    raw = msg.text if hasattr(msg, "text") else msg.name
    raw = raw.decode("ascii", errors="replace") if isinstance(raw, bytes) else str(raw)
    return raw.split("\x00", 1)[0]


class GcsPeer:
    """A UDP socket on 127.0.0.1 with a pymavlink encoder and parser; keeps what it received."""

    def __init__(self, target: Peer, src_system: int = 255, src_component: int = 190) -> None:
        self.target = target
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.mav = mavlink2.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
        self.parser = mavlink2.MAVLink(None)
        self.parser.robust_parsing = True
        self.received: list[Any] = []
        self._cursor: dict[str, int] = {}  # per message type: index after the last consumed

    def send(self, msg: Any) -> None:
        """Encode with our ids and send to the simulator."""
        frame: bytes = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.sock.sendto(frame, self.target)

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.target)

    def hello(self) -> None:
        """A GCS heartbeat, so that the simulator (udpin) learns our address."""
        self.send(mavlink2.MAVLink_heartbeat_message(
            mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))

    async def _receive_one(self, timeout_s: float) -> None:
        loop = asyncio.get_running_loop()
        data, _ = await asyncio.wait_for(loop.sock_recvfrom(self.sock, 65536), timeout_s)
        for msg in self.parser.parse_buffer(data) or []:
            if not isinstance(msg, mavlink2.MAVLink_bad_data):
                self.received.append(msg)

    async def wait_for(
        self, kind: str, pred: Callable[[Any], bool] = lambda m: True, timeout_s: float = 5.0
    ) -> Any:
        """The next message of type ``kind`` satisfying ``pred``, after the last one consumed.

        Each type has its own cursor: waiting for one type never skips messages of another.
        """
        async with asyncio.timeout(timeout_s):
            while True:
                i = self._cursor.get(kind, 0)
                while i < len(self.received):
                    msg = self.received[i]
                    i += 1
                    if msg.get_type() == kind and pred(msg):
                        self._cursor[kind] = i
                        return msg
                self._cursor[kind] = i
                await self._receive_one(timeout_s)

    async def collect(self, seconds: float) -> list[Any]:
        """Everything received within ``seconds`` from now (also kept in ``received``)."""
        start = len(self.received)
        loop = asyncio.get_running_loop()
        deadline = loop.time() + seconds
        while (left := deadline - loop.time()) > 0:
            try:
                await self._receive_one(left)
            except TimeoutError:
                break
        return self.received[start:]

    def texts(self) -> list[str]:
        """The text of every STATUSTEXT received so far."""
        return [text_of(m) for m in self.received if m.get_type() == "STATUSTEXT"]

    def close(self) -> None:
        self.sock.close()


ACCEPTED = int(mavlink2.MAV_RESULT_ACCEPTED)
SET_INTERVAL = int(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL)


async def run_periods(peer: Any, periods: int) -> list[Any]:
    """Step the lockstep simulation ``periods`` times; every message that came back."""
    await peer.collect(0.05)
    start = len(peer.received)
    for _ in range(periods):
        peer.send(rc_channels_override(1, 1, {9: 1500}))
        await peer.wait_for("DEBUG_FLOAT_ARRAY")
    await peer.collect(0.2)
    return list(peer.received[start:])


def count_of(msgs: list[Any], kind: str) -> int:
    """How many of ``msgs`` are of type ``kind``."""
    return sum(1 for m in msgs if m.get_type() == kind)


async def set_interval(peer: Any, msg_id: int, interval_us: float) -> int:
    """MAV_CMD_SET_MESSAGE_INTERVAL for ``msg_id``: the COMMAND_ACK's result."""
    peer.send(mavlink2.MAVLink_command_long_message(1, 1, SET_INTERVAL, 0, float(msg_id),
                                                    float(interval_us), 0, 0, 0, 0, 0))
    ack = await peer.wait_for("COMMAND_ACK", lambda m: m.command == SET_INTERVAL)
    return int(ack.result)
