"""The MAVLink parameter protocol of component 191, serving the `ParameterRegistry`.

* PARAM_REQUEST_LIST → every parameter as PARAM_VALUE (REAL32), paced in small bursts so a
  ground station on a lossy link is not flooded, to the requester only. One 10-byte request
  asks for the whole list (about 100 times its bytes), so requests are limited: one list in
  flight per requester (address and ids), a new one per requester at most every
  `LIST_MIN_INTERVAL_S`, at most `LISTS_IN_FLIGHT` at a time and `LIST_RATE_HZ` started per
  second in all; the others are dropped and counted (`lists_refused`). A ground station whose
  list was refused asks again after its own timeout, or reads the missing ones.
* PARAM_REQUEST_READ → one PARAM_VALUE to the requester, by index (param_index ≥ 0) or by id
  (index −1); unknown ids and indices are not answered (the protocol's rule), only counted.
* PARAM_SET → always answered, to every ground station: PARAM_VALUE with the value that set
  put in force. When the registry writes its file in the background (the daemon), an accepted
  set is answered once the file holds it, so an answer still means "saved"; the event loop
  never waits for the disk. A refused value is answered at once with the unchanged value plus a
  STATUSTEXT saying why; an unknown id gets the STATUSTEXT only (there is no value to send).
  A param_type other than REAL32 (every parameter here is REAL32) is refused the same way, as
  ArduPilot refuses a type that is not the parameter's: an INT32 set carries its integer's
  bytes, not a float, so applying it would set a value the ground station never meant.
  MAVLink's PARAM_ERROR (id 345) would say the same in a machine-readable way, but pymavlink
  2.4.49's dialects do not define it, so ground stations built on it could not decode it: the
  STATUSTEXT is the refusal.
* A change made elsewhere (MQTT) is announced with an unsolicited PARAM_VALUE, as the protocol
  expects for parameter changes.

Messages are handled only when addressed to our system and to our component or component 0.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections import OrderedDict, deque
from dataclasses import dataclass
from typing import Any

from mavlink_bridge import Clock, MavlinkEndpoint, Peer, mavlink2, param_value, statustext
from mavlink_bridge.counters import Counters
from mavlink_bridge.ratelimit import RateLimitedLog, RateLimiter
from service.params.registry import ParameterRegistry

__all__ = [
    "LISTS_IN_FLIGHT",
    "LIST_MIN_INTERVAL_S",
    "LIST_RATE_HZ",
    "ParamCounters",
    "ParamProtocol",
]

_log = logging.getLogger(__name__)
_BURST = 10  # PARAM_VALUEs sent back-to-back before yielding
_BURST_PAUSE_S = 0.01
_REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32
LISTS_IN_FLIGHT = 2
LIST_MIN_INTERVAL_S = 1.0  # per requester
LIST_RATE_HZ = 2.0  # lists started per second, all requesters (burst: LISTS_IN_FLIGHT)
_REQUESTERS_KEPT = 64  # per-requester state, least recently heard dropped first

Requester = tuple[Peer | None, int, int]  # address, system id, component id


@dataclass
class ParamCounters(Counters):
    """Parameter-protocol traffic."""

    list_requests: int = 0
    lists_sent: int = 0  # lists started (the others refused by the limits)
    lists_refused: int = 0
    read_requests: int = 0
    unknown_reads: int = 0
    sets_accepted: int = 0
    sets_refused: int = 0


class ParamProtocol:
    """Answers PARAM_* messages from the GCS link using `registry`."""

    def __init__(self, registry: ParameterRegistry, *, system_id: int, component_id: int,
                 clock: Clock = time.monotonic) -> None:
        """``clock`` (s): the time of the list limits (the token bucket, the per-requester
        interval); the daemon's clock."""
        self.clock = clock
        self.registry = registry
        self.system_id = system_id
        self.component_id = component_id
        self.counters = ParamCounters()
        self._names = registry.names()
        self._index = {name: i for i, name in enumerate(self._names)}
        self._endpoint: MavlinkEndpoint | None = None
        self._answering: str | None = None  # the PARAM_SET being answered
        self._lists: dict[Requester, asyncio.Task[None]] = {}
        self._last_list_s: OrderedDict[Requester, float] = OrderedDict()
        self._list_tokens = float(LISTS_IN_FLIGHT)
        self._tokens_at_s = self.clock()
        self._unsaved: deque[tuple[int, Any]] = deque()  # (generation, PARAM_VALUE) to answer
        self._rl = RateLimitedLog(_log, 10.0)
        self._said = RateLimiter(10.0)
        registry.subscribe(self._on_change)

    def attach(self, endpoint: MavlinkEndpoint | None) -> None:
        """Send answers and announcements on `endpoint` (the GCS link)."""
        self._endpoint = endpoint

    def _for_us(self, msg: Any) -> bool:
        return bool(
            msg.target_system == self.system_id and msg.target_component in (0, self.component_id)
        )

    def handle(self, msg: Any, peer: Peer | None = None) -> bool:
        """Handle one PARAM_* message from `peer`; returns whether it was one of ours.

        Replies to a list or a read go to `peer` only (None: to every ground station).
        """
        mtype = msg.get_type()
        if mtype not in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            return False
        if not self._for_us(msg):
            return False
        if mtype == "PARAM_REQUEST_LIST":
            self._on_list((peer, msg.get_srcSystem(), msg.get_srcComponent()))
        elif mtype == "PARAM_REQUEST_READ":
            self._on_read(msg, peer)
        else:
            self._on_set(msg)
        return True

    def _on_list(self, requester: Requester) -> None:
        self.counters.list_requests += 1
        now_s = self.clock()
        self._list_tokens = min(
            float(LISTS_IN_FLIGHT),
            self._list_tokens + (now_s - self._tokens_at_s) * LIST_RATE_HZ,
        )
        self._tokens_at_s = now_s
        last_s = self._last_list_s.get(requester)
        if (
            requester in self._lists
            or (last_s is not None and now_s - last_s < LIST_MIN_INTERVAL_S)
            or len(self._lists) >= LISTS_IN_FLIGHT
            or self._list_tokens < 1.0
        ):
            self.counters.lists_refused += 1
            return
        self._list_tokens -= 1.0
        self._last_list_s[requester] = now_s
        self._last_list_s.move_to_end(requester)
        while len(self._last_list_s) > _REQUESTERS_KEPT:
            self._last_list_s.popitem(last=False)
        self.counters.lists_sent += 1
        task = asyncio.get_running_loop().create_task(
            self._send_all(requester[0]), name="param-list"
        )
        self._lists[requester] = task
        task.add_done_callback(lambda _: self._lists.pop(requester, None))

    def _value_message(self, name: str) -> Any:
        return param_value(
            name, self.registry.get(name), index=self._index[name], count=len(self._names)
        )

    def _send(self, msg: Any, peer: Peer | None = None) -> None:
        if self._endpoint is None:
            return
        if peer is None:
            self._endpoint.send(msg)
        else:
            self._endpoint.send_to(msg, peer)

    def _say(self, text: str, severity: int) -> None:
        for chunk in statustext(text, severity):
            self._send(chunk)

    async def _send_all(self, peer: Peer | None) -> None:
        for i, name in enumerate(self._names):
            self._send(self._value_message(name), peer)
            if (i + 1) % _BURST == 0:
                await asyncio.sleep(_BURST_PAUSE_S)

    def _on_read(self, msg: Any, peer: Peer | None) -> None:
        self.counters.read_requests += 1
        index = int(msg.param_index)
        if index >= 0:
            name = self._names[index] if index < len(self._names) else None
        else:
            name = _param_id(msg.param_id)
            name = name if name in self._index else None
        if name is None:
            self.counters.unknown_reads += 1
            return
        self._send(self._value_message(name), peer)

    def _on_set(self, msg: Any) -> None:
        name = _param_id(msg.param_id)
        if name in self._index and msg.param_type != _REAL32:
            self._refuse(name, f"type {_type_name(msg.param_type)} refused, it is REAL32")
            return
        self._answering = name
        try:
            result = self.registry.set(name, float(msg.param_value))
        finally:
            self._answering = None
        if result.ok:
            self.counters.sets_accepted += 1
            answer = param_value(
                name, result.value, index=self._index[name], count=len(self._names)
            )
            saver = self.registry.saver
            if saver is not None and saver.generation > saver.saved_generation:
                self._unsaved.append((saver.generation, answer))  # answered once on disk
            else:
                self._send(answer)
            return
        self._refuse(name, result.reason or "refused")

    def _refuse(self, name: str, reason: str) -> None:
        self.counters.sets_refused += 1
        if name in self._index:
            self._send(self._value_message(name))
        self._rl.log(logging.WARNING, "refused", "PARAM_SET %s refused: %s", name[:16], reason)
        self._say(f"{name[:16]}: {reason}", mavlink2.MAV_SEVERITY_WARNING)

    def _on_change(self, name: str, value: float) -> None:
        # an accepted PARAM_SET is answered by _on_set; announce the changes made elsewhere,
        # and those it made to other parameters (MOTn_DIR mirrors THRn_FMAX / THRn_FMIN)
        if name != self._answering and name in self._index:
            self._send(self._value_message(name))

    def on_saved(self, generation: int, error: str | None) -> None:
        """The registry's file holds `generation` (or that write failed): send the answers.

        A failed write leaves the values in force until a restart; the pilot is told.
        """
        while self._unsaved and self._unsaved[0][0] <= generation:
            self._send(self._unsaved.popleft()[1])
        if error is not None and self._said.allow("not saved") is not None:
            self._say(f"Parameters not saved: {error}", mavlink2.MAV_SEVERITY_ERROR)

    def close(self) -> None:
        """Cancel list transmissions still in flight."""
        for task in list(self._lists.values()):
            task.cancel()


def _type_name(param_type: int) -> str:
    entry = mavlink2.enums["MAV_PARAM_TYPE"].get(param_type)
    return entry.name.removeprefix("MAV_PARAM_TYPE_") if entry is not None else str(param_type)


def _param_id(raw: object) -> str:
    """A PARAM_* param_id as text: pymavlink gives str (NULs stripped) or bytes."""
    if isinstance(raw, bytes | bytearray):
        raw = bytes(raw).split(b"\0", 1)[0].decode("ascii", errors="replace")
    return str(raw).split("\0", 1)[0]
