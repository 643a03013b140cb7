"""The page's MAVLink side: a ground-station component on the daemon's link.

`DaemonLink` asks the daemon for one parameter once a second (PARAM_REQUEST_READ addressed to
it), so the daemon counts it as a peer and sends it what every ground station gets: HEARTBEAT,
STATUSTEXT, PARAM_VALUE, COMMAND_ACK and the live frame (`service.daemon.live_view`). It sends
what a ground station sends: PARAM_REQUEST_LIST, PARAM_SET and COMMAND_LONG (DO_MOTOR_TEST), all
addressed to the daemon, from system `WEB_SYSTEM_ID` (the daemon takes tuning and commands only
from its `pilot.gcs_system_ids`). It never sends HEARTBEAT: the daemon would pass it on to the
autopilot, which takes any HEARTBEAT from its ground station's system id as that ground station
being there (ArduPilot's GCS failsafe, MAV_GCS_SYSID 255), and the page must not hide the
pilot's absence. Nothing it does waits on the daemon's event loop: a lost frame is a timeout
here, never a stall there.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mavlink_bridge import Clock, MavlinkEndpoint, command_long, mavlink2
from service.daemon.live_view import LIVE_NAME, LiveSample

__all__ = ["WEB_COMPONENT_ID", "WEB_SYSTEM_ID", "DaemonLink", "ParamOutcome", "StatusLine"]

WEB_SYSTEM_ID = 255
WEB_COMPONENT_ID = 27  # MAV_COMP_ID_USER3: not the pilot's ground station (190)
_TEXTS_KEPT = 50


@dataclass(frozen=True)
class StatusLine:
    """One STATUSTEXT of the daemon: wall-clock time, severity, text."""

    time_unix: float
    severity: int
    text: str


@dataclass(frozen=True)
class ParamOutcome:
    """What the daemon said to a PARAM_SET: its PARAM_VALUE (None: nothing in time) and the
    reason it gave in a STATUSTEXT meanwhile, if any."""

    value: float | None
    reason: str | None


class DaemonLink:
    """Our view of one daemon: the latest live sample, its parameters, its words."""

    def __init__(self, url: str, *, system_id: int, component_id: int = 191,
                 clock: Clock = time.monotonic) -> None:
        """``clock`` (s): the time of the live frames' freshness, and of the link's datagrams."""
        self.clock = clock
        self.url = url
        self.target = (system_id, component_id)
        self.endpoint: MavlinkEndpoint | None = None
        self.sample: LiveSample | None = None
        self.sample_time_s = 0.0  # on `clock`, of the last live frame
        self.samples = 0
        self.heartbeat: Any = None
        self.params: dict[str, float] = {}
        self.param_count = 0
        self.texts: collections.deque[StatusLine] = collections.deque(maxlen=_TEXTS_KEPT)
        self.listeners: list[Callable[[LiveSample], None]] = []
        self._param_waiters: dict[str, asyncio.Future[float]] = {}
        self._ack_waiters: dict[int, asyncio.Future[int]] = {}
        self._task: asyncio.Task[None] | None = None
        self._chunks: dict[int, list[str]] = {}

    async def open(self) -> None:
        """Open the socket and start the keepalive (raises BridgeError)."""
        self.endpoint = await MavlinkEndpoint.open(
            self.url, name="daemon", source_system=WEB_SYSTEM_ID,
            source_component=WEB_COMPONENT_ID, on_message=self._on_message, clock=self.clock)
        self._task = asyncio.get_running_loop().create_task(self._keepalive(), name="keepalive")

    def close(self) -> None:
        """Stop the keepalive, close the socket (idempotent)."""
        if self._task is not None:
            self._task.cancel()
        if self.endpoint is not None:
            self.endpoint.close()

    @property
    def connected(self) -> bool:
        """A live frame came in the last second."""
        return self.samples > 0 and self.clock() - self.sample_time_s < 1.0

    async def _keepalive(self) -> None:
        # addressed to the daemon, so its router keeps it (a HEARTBEAT would reach the autopilot)
        msg = mavlink2.MAVLink_param_request_read_message(*self.target, b"", 0)
        asked = False
        while True:
            if self.endpoint is not None:
                self.endpoint.send(msg)
                if not asked or (self.param_count and len(self.params) < self.param_count):
                    self.request_params()
                    asked = True
            await asyncio.sleep(1.0)

    # ------------------------------------------------------------------ input

    def _on_message(self, msg: Any, peer: Any, endpoint: MavlinkEndpoint) -> None:
        if (msg.get_srcSystem(), msg.get_srcComponent()) != self.target:
            return
        mtype = msg.get_type()
        if mtype == "DEBUG_FLOAT_ARRAY":
            if msg.name != LIVE_NAME:
                return
            sample = LiveSample.decode(msg.data)
            if sample is not None:
                self.sample, self.sample_time_s = sample, self.clock()
                self.samples += 1
                for listener in list(self.listeners):
                    listener(sample)
        elif mtype == "PARAM_VALUE":
            name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else \
                msg.param_id.decode(errors="replace").rstrip("\x00")
            self.params[name] = float(msg.param_value)
            self.param_count = int(msg.param_count)
            waiter = self._param_waiters.pop(name, None)
            if waiter is not None and not waiter.done():
                waiter.set_result(float(msg.param_value))
        elif mtype == "COMMAND_ACK":
            ack = self._ack_waiters.pop(int(msg.command), None)
            if ack is not None and not ack.done():
                ack.set_result(int(msg.result))
        elif mtype == "STATUSTEXT":
            self._on_text(msg)
        elif mtype == "HEARTBEAT":
            self.heartbeat = msg

    def _on_text(self, msg: Any) -> None:
        # MAVLink 2 chunks: a text longer than 50 characters comes in pieces of one id, the
        # last one shorter (id 0: a text of one piece)
        raw = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
        text = raw.rstrip("\x00")
        chunk_id = int(getattr(msg, "id", 0))
        if chunk_id:
            parts = self._chunks.setdefault(chunk_id, [])
            parts.append(text)
            if len(raw) >= 50 and len(parts) < 8:
                return
            text = "".join(self._chunks.pop(chunk_id))
        self.texts.append(StatusLine(time.time(), int(msg.severity), text))

    # ------------------------------------------------------------------ output

    def request_params(self) -> None:
        """PARAM_REQUEST_LIST to the daemon."""
        if self.endpoint is not None:
            self.endpoint.send(mavlink2.MAVLink_param_request_list_message(*self.target))

    async def set_param(self, name: str, value: float, timeout_s: float = 2.0) -> ParamOutcome:
        """PARAM_SET, then the daemon's PARAM_VALUE for it (resent once after half the time)."""
        assert self.endpoint is not None
        loop = asyncio.get_running_loop()
        waiter: asyncio.Future[float] = loop.create_future()
        self._param_waiters[name] = waiter
        seen = len(self.texts)
        msg = mavlink2.MAVLink_param_set_message(*self.target, name.encode(), float(value),
                                                 mavlink2.MAV_PARAM_TYPE_REAL32)
        got: float | None = None
        for _ in range(2):
            self.endpoint.send(msg)
            with contextlib.suppress(TimeoutError):
                got = await asyncio.wait_for(asyncio.shield(waiter), timeout_s / 2)
                break
        self._param_waiters.pop(name, None)
        await asyncio.sleep(0.05)  # a refusal's STATUSTEXT follows its PARAM_VALUE
        reasons = [t.text for t in list(self.texts)[seen:] if name in t.text]
        return ParamOutcome(got, reasons[-1] if reasons else None)

    async def command(self, command: int, params: list[float], timeout_s: float = 1.5
                      ) -> int | None:
        """COMMAND_LONG to the daemon; its COMMAND_ACK result (None: none in time)."""
        assert self.endpoint is not None
        waiter: asyncio.Future[int] = asyncio.get_running_loop().create_future()
        self._ack_waiters[command] = waiter
        self.endpoint.send(command_long(*self.target, command, params))
        try:
            return await asyncio.wait_for(waiter, timeout_s)
        except TimeoutError:
            return None
        finally:
            self._ack_waiters.pop(command, None)
