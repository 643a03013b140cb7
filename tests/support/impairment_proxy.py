"""A real-UDP impairment proxy on 127.0.0.1: two `ImpairedPath`s between a client and a server.

The client (a ground station) sends to `ImpairmentProxy.address`; the proxy forwards each
datagram to the server (the daemon's ground-station port) from its own upstream socket, at the
times the client-to-server path says, and forwards what the server sends back to the client's
last address through the server-to-client path. One thread owns both sockets and a heap of
pending deliveries; nothing is parsed, so the bytes (MAVLink sequence numbers, signatures) are
the sender's.

`sent_log` keeps (time, datagram) of everything the client sent, so a test can tell what was
sent from what was delivered. Times are `time.monotonic()`, the clock the test stamps with.
"""

from __future__ import annotations

import heapq
import itertools
import select
import socket
import threading
import time
from types import TracebackType

from tests.support.impairment import CLEAN, ImpairedPath, Impairment

__all__ = ["ImpairmentProxy"]

_TO_SERVER, _TO_CLIENT = 0, 1


class ImpairmentProxy:
    """Client ⇄ proxy ⇄ server over loopback UDP, each way impaired on its own."""

    def __init__(self, server: tuple[str, int], *, up: Impairment = CLEAN,
                 down: Impairment = CLEAN, seed: int = 0) -> None:
        """``up``: client → server; ``down``: server → client; ``seed`` makes a run repeatable."""
        self.server = server
        self.up = ImpairedPath(up, seed)
        self.down = ImpairedPath(down, seed + 1)
        self.sent_log: list[tuple[float, bytes]] = []
        self._front = self._socket()
        self._back = self._socket()
        self._client: tuple[str, int] | None = None
        self._pending: list[tuple[float, int, int, bytes]] = []
        self._order = itertools.count()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="impairment-proxy", daemon=True)

    @staticmethod
    def _socket() -> socket.socket:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        sock.bind(("127.0.0.1", 0))
        sock.setblocking(False)
        return sock

    @property
    def address(self) -> tuple[str, int]:
        """Where the client sends."""
        host, port = self._front.getsockname()
        return (host, port)

    def set_up(self, impairment: Impairment) -> None:
        """Change the client → server impairment from now on."""
        self.up.impairment = impairment

    def __enter__(self) -> ImpairmentProxy:
        self._thread.start()
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        """Stop forwarding (what is still pending is lost) and close both sockets."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self._front.close()
        self._back.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            now = time.monotonic()
            self._deliver_due(now)
            wait_s = 0.05
            if self._pending:
                wait_s = min(wait_s, max(0.0, self._pending[0][0] - now))
            readable, _, _ = select.select([self._front, self._back], [], [], wait_s)
            for sock in readable:
                self._receive(sock)

    def _receive(self, sock: socket.socket) -> None:
        while True:
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, OSError):
                return
            now = time.monotonic()
            if sock is self._front:
                self._client = addr
                self.sent_log.append((now, data))
                direction, path = _TO_SERVER, self.up
            else:
                direction, path = _TO_CLIENT, self.down
            for at_s in path.deliveries(now):
                heapq.heappush(self._pending, (at_s, next(self._order), direction, data))

    def _deliver_due(self, now: float) -> None:
        while self._pending and self._pending[0][0] <= now:
            _, _, direction, data = heapq.heappop(self._pending)
            try:
                if direction == _TO_SERVER:
                    self._back.sendto(data, self.server)
                elif self._client is not None:
                    self._front.sendto(data, self._client)
            except OSError:
                pass  # the peer is gone: what a link does then
