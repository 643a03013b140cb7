"""An in-memory datagram network: the UDP transport's twin inside one event loop.

A `MemoryNetwork` stands for one host's loopback: a socket binds a port (``udpin``, port 0 takes
a free one) or connects to one (``udpout``, from a free port of its own), and a datagram sent to
a bound port is handed to that socket's reader on the event loop (``call_soon``, or
``call_later`` with the network's ``latency_s``), stamped with the loop's time when it arrives.
Datagrams to a port nobody bound are dropped and counted (UDP's lost datagram). The host part of
an address is kept for what a socket reports and ignored for delivery: every address is local.

It lets the daemon, the simulator and a ground station run in one event loop without a socket
(`MavlinkEndpoint.open(..., network=...)`); on a loop whose clock is the simulation's
(`simulator.virtual_time`) they fly on simulated time, faster than real time, with the same
frames, parsers, signing and routing as over UDP.
"""

from __future__ import annotations

import asyncio
import itertools
from collections import deque
from collections.abc import Callable
from typing import Any

from mavlink_bridge.errors import BridgeError

__all__ = ["MemoryNetwork", "MemorySocket"]

_FIRST_FREE_PORT = 40000
_PORT_MAX = 65535


class MemorySocket:
    """One bound or connected socket of a `MemoryNetwork` (the surface of the UDP socket)."""

    kernel_timestamps = True  # every datagram is stamped when it is handed over

    def __init__(self, network: MemoryNetwork, address: tuple[str, int],
                 peer: tuple[str, int] | None, sink: Callable[[bytes, Any, float], None],
                 on_error: Callable[[OSError], None]) -> None:
        """Use `MemoryNetwork.open`."""
        self._network = network
        self._address = address
        self._peer = peer
        self._sink = sink
        self._on_error = on_error
        self._closed = False

    @property
    def local_address(self) -> tuple[str, int]:
        """The bound address (host, port)."""
        return self._address

    @property
    def peer_address(self) -> tuple[str, int]:
        """The connected peer (connected sockets only)."""
        if self._peer is None:
            raise BridgeError(f"memory socket {self._address} is not connected")
        return self._peer

    @property
    def closed(self) -> bool:
        """True once `close` was called."""
        return self._closed

    def sendto(self, data: bytes | bytearray, address: Any = None) -> OSError | None:
        """Send one datagram (to the connected peer when ``address`` is None)."""
        if self._closed:
            return OSError("memory socket is closed")
        target = self._peer if address is None else (str(address[0]), int(address[1]))
        if target is None:
            return OSError("no destination: the socket is not connected")
        self._network.deliver(bytes(data), self._address, target)
        return None

    def receive(self, data: bytes, source: tuple[str, int], rx_time_s: float) -> None:
        """Hand one datagram to the reader (the network calls this on the event loop)."""
        if not self._closed:
            self._sink(data, source, rx_time_s)

    def close(self) -> None:
        """Unbind the port (idempotent)."""
        if not self._closed:
            self._closed = True
            self._network.release(self._address[1], self)


class MemoryNetwork:
    """Datagram delivery between the sockets of one event loop.

    Args:
        latency_s: each datagram arrives this long after it was sent (0: on the next pass of the
            loop, still after the sender's callback returns, as over a socket).
        loop: the event loop the datagrams travel on (None: the loop running at the first
            `open`); a peer may send while the loop is not running, the datagram waits.
    """

    def __init__(self, latency_s: float = 0.0,
                 loop: asyncio.AbstractEventLoop | None = None) -> None:
        if not latency_s >= 0.0:
            raise BridgeError(f"memory network latency must be >= 0 s, got {latency_s!r}")
        self.latency_s = latency_s
        self._loop = loop
        self.delivered = 0
        self.dropped = 0  # sent to a port nobody bound
        self._bound: dict[int, MemorySocket] = {}
        self._free = itertools.count(_FIRST_FREE_PORT)
        # in flight, in the order sent: a constant latency keeps it sorted by arrival (timers of
        # one deadline would run in any order; a datagram never overtakes an earlier one)
        self._in_flight: deque[tuple[float, MemorySocket, bytes, tuple[str, int]]] = deque()

    def open(self, host: str, port: int, *, connect: bool,
             sink: Callable[[bytes, Any, float], None],
             on_error: Callable[[OSError], None]) -> MemorySocket:
        """Bind ``host:port`` (``connect`` False) or connect to it from a free port.

        Raises:
            OSError: the port is taken or out of range (as ``bind`` would).
        """
        if not 0 <= port <= _PORT_MAX:
            raise OSError(f"port {port} out of range")
        if self._loop is None:
            self._loop = asyncio.get_running_loop()
        if connect:
            address, peer = ("127.0.0.1", self._free_port()), (host, port)
        else:
            if port != 0 and port in self._bound:
                raise OSError(f"address {host}:{port} already in use")
            address, peer = (host, port or self._free_port()), None
        sock = MemorySocket(self, address, peer, sink, on_error)
        self._bound[address[1]] = sock
        return sock

    def _free_port(self) -> int:
        for port in self._free:
            if port > _PORT_MAX:
                break
            if port not in self._bound:
                return port
        raise OSError("no free port left on the memory network")

    def release(self, port: int, sock: MemorySocket) -> None:
        """Forget a closed socket's port."""
        if self._bound.get(port) is sock:
            del self._bound[port]

    def deliver(self, data: bytes, source: tuple[str, int], target: tuple[str, int]) -> None:
        """Queue one datagram for the socket bound to ``target``'s port (dropped if none)."""
        receiver = self._bound.get(target[1])
        if receiver is None:
            self.dropped += 1
            return
        loop = self._loop
        assert loop is not None, "a socket is open, so the loop is known"
        if self.latency_s > 0.0:
            arrival_s = loop.time() + self.latency_s
            self._in_flight.append((arrival_s, receiver, data, source))
            loop.call_at(arrival_s, self._land)
        else:
            loop.call_soon(self._arrive, receiver, data, source)

    def _land(self) -> None:
        assert self._loop is not None
        now_s = self._loop.time()
        while self._in_flight and self._in_flight[0][0] <= now_s:
            _, receiver, data, source = self._in_flight.popleft()
            self._arrive(receiver, data, source)

    def _arrive(self, receiver: MemorySocket, data: bytes, source: tuple[str, int]) -> None:
        self.delivered += 1
        assert self._loop is not None
        receiver.receive(data, source, self._loop.time())
