"""The real daemon under a fake systemd: READY=1, WATCHDOG=1 from the loop, STOPPING=1."""

from __future__ import annotations

import socket
from pathlib import Path
from typing import Any


def test_notify_protocol(start: Any, tmp_path: Path) -> None:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    path = tmp_path / "notify.sock"
    sock.bind(str(path))
    sock.settimeout(10.0)
    try:
        daemon = start(env={"NOTIFY_SOCKET": str(path), "WATCHDOG_USEC": "400000"})
        seen: list[bytes] = []
        while not any(m.startswith(b"WATCHDOG=1") for m in seen[1:]):
            seen.append(sock.recv(200))
        assert seen[0].startswith(b"READY=1")
        assert daemon.stop() == 0
        rest = []
        sock.settimeout(1.0)
        try:
            while True:
                rest.append(sock.recv(200))
        except TimeoutError:
            pass
        assert b"STOPPING=1" in rest
    finally:
        sock.close()
