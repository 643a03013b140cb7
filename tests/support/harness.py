"""Tools of the robustness suite: hostile frame generators, a background pilot, an output
recorder on the autopilot side, and readings of the daemon process (RSS, kernel UDP drops).

Everything talks to the real daemon over 127.0.0.1; nothing here imports the service.
"""

from __future__ import annotations

import itertools
import random
import socket
import struct
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from tests.support.procs import MavPeer

__all__ = [
    "NEUTRAL_PWM",
    "OutputRecorder",
    "Pilot",
    "accepted_by_parser",
    "mutated_frames",
    "random_datagrams",
    "rss_kb",
    "send_paced",
    "udp_drops",
]

NEUTRAL_PWM = (1500,) * 6
THRUSTER_CHANNELS = range(1, 7)  # script mode (the default): servo outputs 1..6


def rss_kb(pid: int) -> int:
    """Resident set size of process `pid` in kB (VmRSS from /proc/<pid>/status)."""
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise AssertionError(f"no VmRSS for pid {pid}")


def udp_drops(port: int) -> int:
    """Datagrams the kernel dropped for the UDP socket bound to `port` (full receive buffer).

    /proc/net/udp: local_address is "HEX_IP:HEX_PORT", the last column is the drop count.
    """
    total = 0
    with open("/proc/net/udp", encoding="ascii") as f:
        next(f)
        for line in f:
            cols = line.split()
            if int(cols[1].split(":")[1], 16) == port:
                total += int(cols[-1])
    return total


def accepted_by_parser(datagram: bytes) -> bool:
    """Whether a fresh pymavlink parser (as the daemon's) decodes any valid frame from it."""
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    try:
        msgs = parser.parse_buffer(datagram) or []
    except Exception:
        return False
    return any(not isinstance(m, mavlink2.MAVLink_bad_data) for m in msgs)


def random_datagrams(rng: random.Random, count: int) -> list[bytes]:
    """`count` random non-empty datagrams that hold no valid frame (checked, not assumed).

    A third start with a MAVLink magic byte so the parser goes past its first byte.
    """
    out: list[bytes] = []
    while len(out) < count:
        size = rng.choice((rng.randint(1, 12), rng.randint(1, 300), rng.randint(250, 1400)))
        data = bytearray(rng.randbytes(size))
        if rng.random() < 0.33:
            data[0] = rng.choice((0xFD, 0xFE))
        if not accepted_by_parser(bytes(data)):
            out.append(bytes(data))
    return out


def _with_crc_extra(frame: bytes, extra: int) -> bytes:
    """A MAVLink 2 frame re-checksummed with a wrong CRC_EXTRA (another dialect's message)."""
    from pymavlink.generator.mavcrc import x25crc

    body = frame[1:-2]
    crc = x25crc(body)
    crc.accumulate(struct.pack("B", extra))
    return frame[:-2] + struct.pack("<H", crc.crc)


def mutated_frames(rng: random.Random, bases: Sequence[bytes], count: int) -> list[bytes]:
    """`count` corrupted versions of valid frames: bit flips, truncation, wrong length byte,
    wrong CRC_EXTRA, a header glued to garbage. Each is checked to hold no valid frame."""
    out: list[bytes] = []
    kinds = ("flip", "truncate", "length", "crc_extra", "splice")
    while len(out) < count:
        base = bytearray(rng.choice(bases))
        kind = kinds[len(out) % len(kinds)]
        if kind == "flip":
            for _ in range(rng.randint(1, 3)):
                bit = rng.randrange(len(base) * 8)
                base[bit // 8] ^= 1 << (bit % 8)
        elif kind == "truncate":
            base = base[: rng.randrange(1, len(base))]
        elif kind == "length":
            base[1] = (base[1] + rng.randint(1, 255)) & 0xFF
        elif kind == "crc_extra":
            base = bytearray(_with_crc_extra(bytes(base), rng.randrange(256)))
        else:
            base = base[: rng.randint(3, 10)] + rng.randbytes(rng.randint(1, 60))
        if not accepted_by_parser(bytes(base)):
            out.append(bytes(base))
    return out


def send_paced(
    sock: socket.socket, target: tuple[str, int], datagrams: Iterable[bytes], rate_hz: float
) -> int:
    """Send datagrams at about `rate_hz` (bursts of 50); returns how many were sent."""
    sent = 0
    start = time.monotonic()
    for data in datagrams:
        sock.sendto(data, target)
        sent += 1
        if sent % 50 == 0:
            ahead_s = sent / rate_hz - (time.monotonic() - start)
            if ahead_s > 0:
                time.sleep(ahead_s)
    return sent


def _pwm(msg: Any) -> tuple[int, ...]:
    return tuple(int(getattr(msg, f"chan{c}_raw")) for c in THRUSTER_CHANNELS)


@dataclass
class OutputRecorder:
    """Records every RC_CHANNELS_OVERRIDE the autopilot peer receives, in a thread, at the time
    the kernel received it."""

    peer: MavPeer
    samples: list[tuple[float, tuple[int, ...]]] = field(default_factory=list)
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None

    def __enter__(self) -> OutputRecorder:
        self._thread = threading.Thread(target=self._run, name="output-recorder", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)

    def _run(self) -> None:
        while not self._stop.is_set():
            # the kernel's receive time of each datagram: rates and gaps of what the daemon
            # sent, to the millisecond, however long this thread waited for a CPU or the GIL
            arrived_s, msgs = self.peer.read_stamped(0.05)
            for msg in msgs:
                if msg.get_type() == "RC_CHANNELS_OVERRIDE":
                    self.samples.append((arrived_s, _pwm(msg)))

    def between(self, t0: float, t1: float) -> list[tuple[float, tuple[int, ...]]]:
        """Samples received in [t0, t1]."""
        return [s for s in list(self.samples) if t0 <= s[0] <= t1]

    def rate_hz(self, t0: float, t1: float) -> float:
        """Mean output rate in [t0, t1]."""
        return len(self.between(t0, t1)) / (t1 - t0)

    def max_gap_s(self, t0: float, t1: float) -> float:
        """The longest silence between outputs in [t0, t1] (edges included)."""
        times = [t0, *(s[0] for s in self.between(t0, t1)), t1]
        return max(b - a for a, b in itertools.pairwise(times))


@dataclass
class Pilot:
    """The real ground station: MANUAL_CONTROL at `rate_hz` from a thread, sticks and the 32
    buttons settable (`buttons` bit n = button n: bits 16..31 go out as ``buttons2``)."""

    peer: MavPeer
    rate_hz: float = 20.0
    x: int = 0
    buttons: int = 0
    sent: int = 0
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None

    def __enter__(self) -> Pilot:
        self._thread = threading.Thread(target=self._run, name="pilot", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)

    def _run(self) -> None:
        period_s = 1.0 / self.rate_hz
        next_s = time.monotonic()
        while not self._stop.is_set():
            buttons = self.buttons
            self.peer.send(self.peer.mav.manual_control_encode(
                1, self.x, 0, 500, 0, buttons & 0xFFFF, buttons >> 16 & 0xFFFF))
            self.sent += 1
            next_s += period_s
            self._stop.wait(max(0.0, next_s - time.monotonic()))
