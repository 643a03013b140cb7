"""Our MAVLink FTP client against the simulator's ArduSub FTP server, over real UDP.

The blocking client runs in a worker thread while the simulator answers in the test's event
loop. One test puts a lossy relay between them: every third FTP reply from the autopilot is
dropped, so requests must be re-sent and the server must answer a repeated request again.
"""

from __future__ import annotations

import asyncio
import socket
from collections.abc import AsyncIterator
from typing import Any

import pytest

from service.autopilot.errors import FtpError
from service.autopilot.ftp_client import ERR_FILE_NOT_FOUND, FtpClient, ap_crc32
from service.autopilot.tool_link import ToolLink
from simulator.autopilot import AutopilotOptions, SimAutopilot
from simulator.config import load_sim_config
from tests.autopilot.setup_helpers import REPO_ROOT

CONTENT = bytes(range(256)) * 20 + b"-- tail, not a multiple of 239 bytes\n"
SMALL = CONTENT[-1500:]  # seven chunks: each lost reply costs a re-send period


@pytest.fixture
async def ardusub() -> AsyncIterator[SimAutopilot]:
    """The simulated ArduSub on a free port."""
    sim = await SimAutopilot.open(load_sim_config(REPO_ROOT / "config" / "sim_bluerov2.yaml"),
                                  AutopilotOptions(listen="udpin:127.0.0.1:0", start_armed=False))
    stop = asyncio.Event()
    task = asyncio.create_task(sim.run(stop), name="ardusub")
    yield sim
    stop.set()
    await asyncio.wait_for(task, 5.0)
    sim.close()


def _is_ftp(frame: bytes) -> bool:
    """A MAVLink 2 frame of FILE_TRANSFER_PROTOCOL (the message id: bytes 7..9, little-endian)."""
    return len(frame) > 10 and frame[0] == 0xFD and int.from_bytes(frame[7:10], "little") == 110


class _LossyRelay(asyncio.DatagramProtocol):
    """Forwards client <-> autopilot; drops every `every`-th FTP reply of the autopilot.

    Counted among the FTP replies only: counted among all its datagrams, the drops would
    follow the phase of its periodic telemetry, and on a loaded machine the answer to each
    re-sent request could land on a dropped count every time.
    """

    def __init__(self, autopilot: tuple[str, int], every: int) -> None:
        self.autopilot = autopilot
        self.every = every
        self.client: tuple[str, int] | None = None
        self.ftp_replies = 0
        self.dropped = 0
        self.transport: Any = None

    def connection_made(self, transport: Any) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        if addr == self.autopilot:
            self.ftp_replies += _is_ftp(data)
            if _is_ftp(data) and self.ftp_replies % self.every == 0:
                self.dropped += 1
            elif self.client is not None:
                self.transport.sendto(data, self.client)
        else:
            self.client = addr
            self.transport.sendto(data, self.autopilot)


def _session(url: str, work: Any) -> Any:
    with ToolLink(url) as link:
        link.wait_heartbeat(5.0)
        return work(FtpClient(link, timeout_s=5.0))


async def test_write_read_crc_list_and_missing_files(ardusub: SimAutopilot) -> None:
    url = f"udpout:127.0.0.1:{ardusub.local_address[1]}"

    def work(ftp: FtpClient) -> dict[str, Any]:
        ftp.reset_sessions()
        ftp.create_directory("scripts")  # exists already: fine
        ftp.create_directory("scripts/new")
        ftp.write_file("scripts/new/a.lua", CONTENT)
        out: dict[str, Any] = {
            "crc": ftp.crc32("scripts/new/a.lua"),
            "read": ftp.read_file("scripts/new/a.lua"),
            "listing": ftp.list_dir("scripts/new"),
            "scripts": ftp.list_dir("/scripts"),
        }
        for op in ("crc32", "read_file"):
            try:
                getattr(ftp, op)("scripts/none.lua")
            except FtpError as exc:
                out[op] = exc.code
        out["no_dir"] = ftp.is_dir("no/such/dir")
        out["retries"] = ftp.retries
        return out

    got = await asyncio.to_thread(_session, url, work)
    assert got["read"] == CONTENT
    assert got["crc"] == ap_crc32(CONTENT)
    assert [(e.name, e.is_dir, e.size_b) for e in got["listing"]] == [
        ("a.lua", False, len(CONTENT))]
    assert ("new", True) in [(e.name, e.is_dir) for e in got["scripts"]]
    assert got["crc32"] == ERR_FILE_NOT_FOUND and got["read_file"] == ERR_FILE_NOT_FOUND
    assert got["no_dir"] is False
    assert got["retries"] == 0
    assert ardusub.ardusub_parts is not None
    fs = ardusub.ardusub_parts.fs
    assert fs.read("scripts/new/a.lua", 0, len(CONTENT) + 10) == CONTENT


async def test_lost_replies_are_asked_again_and_the_file_still_arrives_whole(
        ardusub: SimAutopilot) -> None:
    loop = asyncio.get_running_loop()
    transport, relay = await loop.create_datagram_endpoint(
        lambda: _LossyRelay(ardusub.local_address, every=3), local_addr=("127.0.0.1", 0),
        family=socket.AF_INET)
    try:
        url = f"udpout:127.0.0.1:{transport.get_extra_info('sockname')[1]}"

        def work(ftp: FtpClient) -> tuple[int, bytes, int]:
            ftp.write_file("scripts/lossy.lua", SMALL)
            return ftp.crc32("scripts/lossy.lua"), ftp.read_file("scripts/lossy.lua"), ftp.retries

        crc, content, retries = await asyncio.to_thread(_session, url, work)
    finally:
        transport.close()
    assert relay.dropped > 0 and retries > 0
    assert content == SMALL and crc == ap_crc32(SMALL)
