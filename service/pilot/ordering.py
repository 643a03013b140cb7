"""The pilot's commands in the order the pilot sent them, by MAVLink sequence number.

Every MAVLink frame carries its sender's sequence number: one uint8 per sender and link, shared
by all the sender's message types, one up per frame, wrapping at 256 (MAVLink serialization,
``seq``). A link that loses, duplicates and delays frames by different amounts (WiFi
retransmissions, a radio modem's buffer, two routes) hands them over out of that order; applied
in arrival order, an overtaken frame takes the thrusters back to where the stick was a frame or
more earlier. `FrameOrder` applies a command-bearing frame only when it is newer than every one
already applied from the same (system, component); an older frame or a copy is dropped and
counted (`OrderCounters`).

Per sender it keeps the sequence number of the last command applied and when it arrived. A
frame is newer when (seq − last) mod 256 is in 1..127 (serial-number arithmetic, RFC 1982: half
the circle each way), the same frame again at 0, older otherwise. Only command-bearing frames are
compared: another instance of the same ids elsewhere on the network (a configuration error, but
two ground stations at 255/190 happen) sending only HEARTBEATs cannot move the pilot's place.

What resets a stream: **a silence longer than** ``gap_s``, the pilot-input timeout, since the
last command applied from the sender. Then the next frame is taken whatever its number. That one
rule covers (`docs/robustness.md` argues it):

* **a restarted sender**, whose counter starts again anywhere: its frames are dropped as older
  until the silence since the last applied one passes the timeout, the moment the failsafe has
  commanded neutral anyway; a restart that takes longer than the timeout (any ground station
  application) is taken at once;
* **a pilot who paused** for longer than the timeout and comes back;
* **a change of pilot**: streams are per sender; a new pilot has its own, and can only take
  control after the active one fell silent for the timeout.

Without a silence nothing resets: a second route that delivers every frame again a second later
must not be taken for a new stream.

No sequence number can tell a live pilot from a frame that a link held for longer than the
timeout and that is newer than everything applied: MANUAL_CONTROL carries no send time.

The hot path (`admit`) does no I/O and no logging; `report` gives the daemon a line
to log, at most every `REPORT_INTERVAL_S`, when frames were dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

from mavlink_bridge.counters import Counters

__all__ = ["MAX_SENDERS", "REPORT_INTERVAL_S", "FrameOrder", "OrderCounters"]

SEQ_MODULO = 256
NEWER_SPAN = 127  # (seq − last) mod 256 in 1..127: newer
MAX_SENDERS = 16
"""Streams kept; one more evicts the one applied longest ago (the pilot in control is applied
every frame)."""
REPORT_INTERVAL_S = 10.0

Sender = tuple[int, int]  # (system id, component id)


@dataclass
class OrderCounters(Counters):
    """Command-bearing frames of the pilot, by their place in the sender's stream.

    Attributes:
        older: older than a command already applied from the same sender: dropped.
        duplicate: the same sequence number as the last applied (a copy the link made): dropped.
        resets: frames taken after a silence longer than the timeout although their number
            was not newer (a sender that restarted, a pilot back after a pause).
        evicted_senders: streams dropped because more than `MAX_SENDERS` senders were heard.
    """

    older: int = 0
    duplicate: int = 0
    resets: int = 0
    evicted_senders: int = 0


class _Stream:
    """One sender's last applied command: its sequence number and when it arrived (s)."""

    __slots__ = ("applied_s", "seq")

    def __init__(self, seq: int, applied_s: float) -> None:
        self.seq = seq
        self.applied_s = applied_s


class FrameOrder:
    """The order filter for the pilot's command-bearing frames (see the module docstring)."""

    def __init__(self, gap_s: float) -> None:
        """``gap_s``: the silence, s, after which a sender's stream starts afresh (the
        pilot-input timeout; set `gap_s` when it changes)."""
        self.gap_s = gap_s
        self.counters = OrderCounters()
        self._streams: dict[Sender, _Stream] = {}
        self._reported = (0, 0, 0)
        self._next_report_s = 0.0

    def admit(self, sender: Sender, seq: int, rx_s: float) -> bool:
        """Whether a command-bearing frame of `sender` (sequence `seq`, received at `rx_s`, s
        on the monotonic clock) is newer than every command applied from it; if so it counts
        as applied now."""
        stream = self._streams.get(sender)
        if stream is None:
            self._new_stream(sender, seq, rx_s)
            return True
        ahead = (seq - stream.seq) % SEQ_MODULO
        if not 0 < ahead <= NEWER_SPAN:
            if rx_s - stream.applied_s <= self.gap_s:
                if ahead == 0:
                    self.counters.duplicate += 1
                else:
                    self.counters.older += 1
                return False
            self.counters.resets += 1
        stream.seq = seq
        stream.applied_s = rx_s
        return True

    def report(self, now_s: float) -> str | None:
        """A summary of the frames dropped since the last one, at most every
        `REPORT_INTERVAL_S` and only when there were any (for the daemon's log)."""
        if now_s < self._next_report_s:
            return None
        c = self.counters
        now = (c.older, c.duplicate, c.resets)
        older, duplicate, resets = (a - b for a, b in zip(now, self._reported, strict=True))
        if not (older or duplicate or resets):
            return None
        self._reported = now
        self._next_report_s = now_s + REPORT_INTERVAL_S
        return (f"pilot frames out of order: {older} older and {duplicate} duplicate dropped, "
                f"{resets} streams started afresh (totals {now[0]}, {now[1]}, {now[2]})")

    def _new_stream(self, sender: Sender, seq: int, rx_s: float) -> None:
        if len(self._streams) >= MAX_SENDERS:
            stalest = min(self._streams, key=lambda s: self._streams[s].applied_s)
            del self._streams[stalest]
            self.counters.evicted_senders += 1
        self._streams[sender] = _Stream(seq, rx_s)
