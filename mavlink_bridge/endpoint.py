"""One MAVLink link over asyncio UDP: decode, verify, count, hand over; encode, sign, send.

Receive path: one pymavlink parser per remote address (MAVLink sequence and partial-frame
state are per sender), ``parse_buffer`` over the whole datagram because a datagram may hold
several frames, robust parsing so garbage yields BAD_DATA instead of an exception. A frame
never spans datagrams on UDP, so whatever is left in a parser after a datagram is a truncated
frame: it is counted and the parser is replaced, and the next datagram starts clean.

Each datagram carries the time it reached the host (the kernel's receive timestamp, see
`mavlink_bridge.udp`): inside ``on_message``, ``endpoint.rx_time_s`` says how old the frame is,
so input that waited out a stall is not taken for fresh.

Transport: a UDP socket, or a socket of an in-memory network (`mavlink_bridge.memory`, the
twin that lets peers run in one event loop, on simulated time). The endpoint's clock
(``clock``, the monotonic clock by default) dates what the transport does not and expires
silent peers; give it the loop's clock when the loop keeps simulated time.

Send path: one reused ``MAVLink`` encoder with our ids (and signing state,
`mavlink_bridge.outgoing`), then ``sendto`` to each peer (or to one,
:meth:`MavlinkEndpoint.send_to`). Nothing on either path raises into the caller or the event
loop.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge.counters import LinkCounters
from mavlink_bridge.errors import BridgeError
from mavlink_bridge.fast_codec import FrameEncoder, new_parser, parse_datagram
from mavlink_bridge.memory import MemoryNetwork
from mavlink_bridge.outgoing import OutgoingFrames
from mavlink_bridge.ratelimit import RateLimitedLog
from mavlink_bridge.remotes import Remote, RemoteTable
from mavlink_bridge.signing import SignatureCheck, SignatureVerifier, SigningConfig
from mavlink_bridge.udp import TimestampedUdpSocket
from mavlink_bridge.url import EndpointKind, EndpointURL, parse_endpoint_url

__all__ = ["DEFAULT_MAX_REMOTES", "DEFAULT_PEER_TIMEOUT_S", "MavlinkEndpoint", "MessageHandler",
           "Peer"]

_log = logging.getLogger(__name__)

Peer = tuple[str, int]
MessageHandler = Callable[[Any, Peer, "MavlinkEndpoint"], None]
"""Called as ``on_message(msg, peer, endpoint)`` for every accepted frame (msg: MAVLink_message)."""

DEFAULT_MAX_REMOTES = 32
DEFAULT_PEER_TIMEOUT_S = 10.0  # ten missed heartbeats of a ground station
_MAGIC_V2 = 0xFD
_IFLAG_SIGNED = 0x01

Clock = Callable[[], float]
"""Seconds on a monotonic clock (`time.monotonic`, or an event loop's simulated time)."""


class DatagramSocket(Protocol):
    """What the endpoint needs of its transport (a UDP socket or an in-memory one)."""

    kernel_timestamps: bool

    @property
    def local_address(self) -> tuple[str, int]: ...

    @property
    def peer_address(self) -> tuple[str, int]: ...

    def sendto(self, data: bytes | bytearray, address: Any = None) -> OSError | None: ...

    def close(self) -> None: ...


class MavlinkEndpoint:
    """A MAVLink 2 UDP link. Build with :meth:`open`; close with :meth:`close` (idempotent).

    Attributes:
        name: label used in log lines (e.g. ``"gcs"``, ``"autopilot"``).
        url: where it listens (udpin) or sends (udpout).
        counters: :class:`LinkCounters` of this link.
        signing: the signing configuration, or None.
    """

    def __init__(self, url: EndpointURL, *, name: str, source_system: int,
                 source_component: int, on_message: MessageHandler,
                 signing: SigningConfig | None = None,
                 max_remotes: int = DEFAULT_MAX_REMOTES,
                 peer_timeout_s: float | None = DEFAULT_PEER_TIMEOUT_S,
                 clock: Clock = time.monotonic) -> None:
        """Use :meth:`open`; the constructor does no I/O."""
        if not 1 <= source_system <= 255 or not 0 <= source_component <= 255:
            raise BridgeError(f"{name}: source ids must be system 1..255, component 0..255, "
                              f"got {source_system}/{source_component}")
        if max_remotes < 1:
            raise BridgeError(f"{name}: max_remotes must be >= 1, got {max_remotes}")
        if peer_timeout_s is not None and not peer_timeout_s > 0:
            raise BridgeError(f"{name}: peer_timeout_s must be > 0, got {peer_timeout_s}")
        self.name = name
        self.url = url
        self.counters = LinkCounters()
        self.signing = signing
        self.clock = clock
        self.rx_time_s = 0.0
        """Time (``clock``) the datagram being handled reached this host (inside on_message)."""
        self._on_message = on_message
        self._max_remotes = max_remotes
        self._remotes = RemoteTable(new_parser, max_remotes, peer_timeout_s)
        self._fixed_peer: Peer | None = None
        self._socket: DatagramSocket | None = None
        self._expiry: asyncio.TimerHandle | None = None
        self._closed = False
        self._rl = RateLimitedLog(_log)
        self._verifier = SignatureVerifier(signing.key) if signing is not None else None
        self._require_signing = signing is not None and signing.require_signing
        self._out = OutgoingFrames(source_system, source_component, signing)

    @classmethod
    async def open(cls, url: str | EndpointURL, *, name: str, source_system: int,
                   source_component: int, on_message: MessageHandler,
                   signing: SigningConfig | None = None,
                   max_remotes: int = DEFAULT_MAX_REMOTES,
                   peer_timeout_s: float | None = DEFAULT_PEER_TIMEOUT_S,
                   clock: Clock = time.monotonic,
                   network: MemoryNetwork | None = None) -> MavlinkEndpoint:
        """Bind (udpin) or connect (udpout) a UDP socket and start receiving.

        Args:
            url: ``udpin:HOST:PORT`` or ``udpout:HOST:PORT`` (or a parsed :class:`EndpointURL`).
            name: label for log lines.
            source_system, source_component: our ids in frames we encode.
            on_message: called for every accepted frame; its exceptions are caught and counted.
            signing: optional MAVLink 2 signing.
            max_remotes: at most this many remote parsers; the least recently heard goes first
                (remotes that never sent a valid frame before those that did).
            peer_timeout_s: udpin: a remote that sent no accepted frame for this long is no
                longer sent to (None: never expire).
            clock: the time of the datagrams the transport does not date, and of peer expiry.
            network: an in-memory network to open the socket on instead of UDP (its datagrams
                are dated by the loop's clock: pass ``clock=loop.time`` with it).

        Raises:
            EndpointURLError: bad URL text.
            BridgeError: the socket cannot be bound or connected (chained OSError).
        """
        parsed = url if isinstance(url, EndpointURL) else parse_endpoint_url(url)
        endpoint = cls(parsed, name=name, source_system=source_system,
                       source_component=source_component, on_message=on_message,
                       signing=signing, max_remotes=max_remotes, peer_timeout_s=peer_timeout_s,
                       clock=clock)
        udpout = parsed.kind is EndpointKind.UDPOUT
        sock: DatagramSocket
        try:
            if network is not None:
                sock = network.open(parsed.host, parsed.port, connect=udpout,
                                    sink=endpoint._datagram_received,
                                    on_error=endpoint._error_received)
            else:
                sock = await TimestampedUdpSocket.open(
                    parsed.host, parsed.port, connect=udpout, sink=endpoint._datagram_received,
                    on_error=endpoint._error_received)
        except OSError as exc:
            raise BridgeError(f"{name}: cannot open {parsed}: {exc}") from exc
        endpoint._socket = sock
        if udpout:
            endpoint._fixed_peer = sock.peer_address
        elif peer_timeout_s is not None:
            endpoint._schedule_expiry()
        if not sock.kernel_timestamps:
            _log.warning("%s: no kernel receive timestamps: input age counts from its read",
                         name)
        _log.info("%s: opened %s (local %s:%d)", name, parsed, *endpoint.local_address)
        return endpoint

    # ---------------------------------------------------------------- properties

    @property
    def local_address(self) -> Peer:
        """The bound local address (the actual port when the URL asked for port 0)."""
        if self._socket is None:
            raise BridgeError(f"{self.name}: endpoint is not open")
        return self._socket.local_address

    @property
    def peers(self) -> list[Peer]:
        """Where :meth:`send` goes: remotes that sent a valid frame (udpin), or the fixed peer."""
        if self._fixed_peer is not None:
            return [self._fixed_peer]
        return list(self._remotes.reply_peers)

    @property
    def closed(self) -> bool:
        """True once :meth:`close` was called."""
        return self._closed

    def forget_peer(self, peer: Peer) -> None:
        """Stop replying to ``peer`` (e.g. a sender the service rejected). udpin only."""
        if self._fixed_peer is None:
            self._remotes.forget(peer)

    def _schedule_expiry(self) -> None:
        timeout_s = self._remotes.peer_timeout_s
        if self._closed or timeout_s is None:
            return
        loop = asyncio.get_running_loop()
        self._expiry = loop.call_later(min(1.0, timeout_s / 4), self._expire_peers)

    def _expire_peers(self) -> None:
        for peer in self._remotes.expire(self.clock()):
            self.counters.expired_peers += 1
            self._rl.log(logging.INFO, "expire", "%s: %s:%d silent for %.0f s, no longer sent to",
                         self.name, peer[0], peer[1], self._remotes.peer_timeout_s)
        self._schedule_expiry()

    # ---------------------------------------------------------------- sending

    def _encode_failed(self, what: str) -> None:
        self.counters.send_errors += 1
        self._rl.log(logging.ERROR, "encode", "%s: cannot encode %s", self.name, what,
                     exc_info=True)

    def _pack(self, msg: Any) -> bytes | None:
        try:
            return self._out.pack(msg)
        except Exception:
            self._encode_failed(_message_name(msg))
            return None

    def send(self, msg: Any) -> None:
        """Encode ``msg`` (a pymavlink MAVLink_message) with our ids, sign it, send it to all peers.

        Never raises: encode errors and socket errors are counted in ``send_errors``.
        """
        frame = self._pack(msg)
        if frame is not None:
            self.counters.sent += self._sendto_all(frame, None)

    def send_to(self, msg: Any, peer: Peer) -> None:
        """As :meth:`send`, to ``peer`` only (a reply to one requester; udpout: the fixed peer).

        Nothing is sent to an address that is not a current peer. Never raises.
        """
        if self._fixed_peer is None and peer not in self._remotes.reply_peers:
            return
        frame = self._pack(msg)
        if frame is not None:
            self.counters.sent += self._sendto_one(frame, None if self._fixed_peer else peer)

    def send_fields(self, encoder: FrameEncoder, values: Sequence[Any]) -> None:
        """Send one message of ``encoder``'s type from its field values, in field order: the
        same frame as ``send(encoder.message(values))``, built without a message object.

        Never raises: a value the type cannot carry is counted in ``send_errors``.
        """
        try:
            frame = self._out.fields(encoder, values)
        except Exception:
            self._encode_failed(encoder.msg_class.msgname)
            return
        self.counters.sent += self._sendto_all(frame, None)

    def send_as(self, msg: Any, source_system: int, source_component: int,
                seq: int | None = None) -> None:
        """Like :meth:`send`, but the frame names another sender: ``source_system`` /
        ``source_component`` and sequence number ``seq`` (None: ours). For messages relayed on
        another's behalf (a pilot's MANUAL_CONTROL re-encoded; an RC override the autopilot
        takes only from its ground-station id). Our own sequence is not advanced.

        Never raises: errors are counted in ``send_errors``.
        """
        try:
            frame = self._out.pack_as(msg, source_system, source_component, seq)
        except Exception:
            self._encode_failed(_message_name(msg))
            return
        self.counters.sent += self._sendto_all(frame, None)

    def send_fields_as(self, encoder: FrameEncoder, values: Sequence[Any], source_system: int,
                       source_component: int, seq: int | None = None) -> None:
        """:meth:`send_fields` with another sender's ids (see :meth:`send_as`).

        Never raises: a value the type cannot carry is counted in ``send_errors``.
        """
        try:
            frame = self._out.fields_as(encoder, values, source_system, source_component, seq)
        except Exception:
            self._encode_failed(encoder.msg_class.msgname)
            return
        self.counters.sent += self._sendto_all(frame, None)

    def send_raw(self, frame: bytes | bytearray, exclude: Peer | None = None) -> None:
        """Send a complete frame unchanged (forwarding), to all peers except ``exclude``.

        Never raises; counted in ``forwarded`` / ``send_errors``.
        """
        self.counters.forwarded += self._sendto_all(frame, exclude)

    def _sendto_one(self, frame: bytes | bytearray, peer: Peer | None) -> int:
        sock = self._socket
        if sock is None or self._closed:
            self.counters.send_errors += 1
            return 0
        # a full socket drops the frame (counted): never queue behind newer commands
        exc = sock.sendto(frame, peer)
        if exc is None:
            return 1
        self.counters.send_errors += 1
        self._rl.log(logging.WARNING, "send", "%s: send failed: %s", self.name, exc)
        return 0

    def _sendto_all(self, frame: bytes | bytearray, exclude: Peer | None) -> int:
        if self._fixed_peer is not None:
            return 0 if exclude == self._fixed_peer else self._sendto_one(frame, None)
        sent = 0
        for peer in self._remotes.reply_peers:
            if peer != exclude:
                sent += self._sendto_one(frame, peer)
        return sent

    # ---------------------------------------------------------------- receiving

    def _datagram_received(self, data: bytes, addr: Any, rx_time_s: float | None = None) -> None:
        counters = self.counters
        counters.datagrams += 1
        self.rx_time_s = self.clock() if rx_time_s is None else rx_time_s
        peer: Peer = addr if len(addr) == 2 else (addr[0], addr[1])
        remote, evicted = self._remotes.get(peer)
        if evicted is not None:
            counters.evicted_peers += 1
            self._rl.log(logging.WARNING, "evict", "%s: more than %d senders, dropped %s:%d",
                         self.name, self._max_remotes, evicted[0], evicted[1])
        parser = remote.parser
        try:
            msgs = parse_datagram(parser, data)
        except Exception:
            # robust parsing should not raise; if it does, the parser state is suspect
            msgs = None
            counters.bad_frames += 1
            remote.parser = new_parser()
            self._rl.log(logging.WARNING, "parse", "%s: unparsable datagram from %s:%d",
                         self.name, peer[0], peer[1])
        else:
            if parser.buf_len() > 0:
                counters.bad_frames += 1
                remote.parser = new_parser()
                self._rl.log(logging.WARNING, "truncated", "%s: truncated frame from %s:%d",
                             self.name, peer[0], peer[1])
        if not msgs:
            return
        for msg in msgs:
            self._accept(msg, peer, remote)

    def _accept(self, msg: Any, peer: Peer, remote: Remote) -> None:
        counters = self.counters
        if isinstance(msg, mavlink2.MAVLink_bad_data):
            counters.bad_frames += 1
            self._rl.log(logging.WARNING, "bad", "%s: bad frame from %s:%d: %s",
                         self.name, peer[0], peer[1], msg.reason)
            return
        verifier = self._verifier
        if verifier is not None:
            frame = msg.get_msgbuf()
            if frame[0] == _MAGIC_V2 and frame[2] & _IFLAG_SIGNED:
                result = verifier.check(frame)
                if result is not SignatureCheck.OK:
                    counters.rejected_signature += 1
                    self._rl.log(logging.WARNING, "signature", "%s: %s from %s:%d (%s)",
                                 self.name, result.name.lower(), peer[0], peer[1],
                                 msg.get_type())
                    return
                msg._signed = True
                msg._link_id = frame[-13]
            elif self._require_signing:
                counters.rejected_signature += 1
                self._rl.log(logging.WARNING, "unsigned", "%s: unsigned %s from %s:%d dropped",
                             self.name, msg.get_type(), peer[0], peer[1])
                return
        self._remotes.verify(remote, self.rx_time_s)
        counters.received += 1
        try:
            self._on_message(msg, peer, self)
        except Exception:
            counters.handler_errors += 1
            self._rl.log(logging.ERROR, "handler", "%s: message handler failed on %s",
                         self.name, msg.get_type(), exc_info=True)

    def _error_received(self, exc: OSError) -> None:
        self.counters.send_errors += 1
        self._rl.log(logging.WARNING, "socket", "%s: socket error: %s", self.name, exc)

    # ---------------------------------------------------------------- lifecycle

    def close(self) -> None:
        """Close the socket. Idempotent; later sends are counted as send errors."""
        if self._closed:
            return
        self._closed = True
        if self._expiry is not None:
            self._expiry.cancel()
        if self._socket is not None:
            self._socket.close()
        _log.info("%s: closed %s", self.name, self.url)

    async def __aenter__(self) -> MavlinkEndpoint:
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"MavlinkEndpoint(name={self.name!r}, url='{self.url}')"


def _message_name(msg: Any) -> str:
    return str(getattr(msg, "msgname", type(msg).__name__))
