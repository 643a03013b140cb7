"""Preflight against the autopilot: read the parameters that decide whether our commands reach
the thrusters, check them (`service.autopilot.requirements`), say what is wrong.

When. On the autopilot's first HEARTBEAT, and again after every autopilot reboot: its
HEARTBEAT lost for `lost_s` and back, or its boot clock (`time_boot_ms` of its telemetry)
gone backwards. While a reboot is suspected the result is void (state ``waiting``).

How. PARAM_REQUEST_READ by name for every parameter the rules need, several at once, the
unanswered ones again every `retry_s`, at most `attempts` times: a bounded time, and a
parameter this firmware does not have is simply None. Then the rules; every finding is
reported (log, STATUSTEXT through `report`), and `state`, `findings` go to the status file.

Afterwards. A PARAM_VALUE of a watched parameter (the pilot fixing it from the ground station,
or `rovalloc setup-autopilot`) updates the value and the rules run again at once.

`refusal()` is the arming gate: None when nothing fatal was found, else the reason in words.
"""

from __future__ import annotations

import asyncio
import enum
import logging
import time
from collections.abc import Callable
from typing import Any

from mavlink_bridge import Clock, mavlink2
from service.autopilot.requirements import (
    OLDER_NAMES,
    DaemonSettings,
    Finding,
    evaluate,
    fatal,
    gcs_sysid,
    required_parameters,
)

__all__ = ["Preflight", "PreflightState"]

_log = logging.getLogger(__name__)

Report = Callable[[str, int], None]  # (text, MAV_SEVERITY)


class PreflightState(enum.Enum):
    """Where preflight stands."""

    WAITING = "waiting"  # no autopilot HEARTBEAT yet, or it was lost (reboot?)
    READING = "reading"  # reading its parameters
    PASSED = "passed"  # nothing fatal (warnings may remain)
    REFUSED = "refused"  # at least one fatal finding: arming refused


class Preflight:
    """The autopilot check, fed by the daemon's autopilot-link handler; `run()` is its task."""

    def __init__(
        self,
        settings: DaemonSettings,
        *,
        target_system: int,
        target_component: int,
        send: Callable[[Any], None],
        report: Report,
        lost_s: float = 3.0,
        retry_s: float = 0.3,
        attempts: int = 4,
        burst: int = 8,
        clock: Clock = time.monotonic,
    ) -> None:
        """``clock`` (s) times the heartbeat loss and the reads' retries (the daemon's clock;
        ``completed_unix`` stays a wall-clock label)."""
        self.clock = clock
        self.settings = settings
        self.target = (target_system, target_component)
        self.names = required_parameters(settings)
        self._watched = frozenset(self.names)
        self._send = send
        self._report = report
        self._lost_s = lost_s
        self._retry_s = retry_s
        self._attempts = attempts
        self._burst = burst
        self.state = PreflightState.WAITING
        self.values: dict[str, float | None] = {}
        self.findings: list[Finding] = []
        self.autopilot_type: int | None = None
        self.runs = 0  # completed evaluations
        self.restarts = 0  # reboots (or lost heartbeats) seen
        self.completed_unix: float | None = None
        self.listeners: list[Callable[[Preflight], None]] = []  # told after each change
        self._last_heartbeat_s: float | None = None
        self._last_boot_ms = -1
        self._pending: set[str] = set()
        self._answer = asyncio.Event()
        self._start = asyncio.Event()
        self._reported: list[str] | None = None

    # ------------------------------------------------------------------ input (sync)

    def on_heartbeat(self, msg: Any) -> None:
        """The autopilot's HEARTBEAT: starts the first check and the one after a loss."""
        self._last_heartbeat_s = self.clock()
        self.autopilot_type = int(msg.autopilot)
        if self.state is PreflightState.WAITING and not self._start.is_set():
            self._start.set()

    def on_boot_time(self, time_boot_ms: int) -> None:
        """The autopilot's boot clock from its telemetry; backwards by > 1 s means a reboot."""
        if time_boot_ms + 1000 < self._last_boot_ms:
            self._restart(f"the autopilot rebooted (its clock went from "
                          f"{self._last_boot_ms / 1000:.1f} s to {time_boot_ms / 1000:.1f} s)")
        self._last_boot_ms = time_boot_ms

    def on_param_value(self, msg: Any) -> None:
        """A PARAM_VALUE from the autopilot: an answer to our reads, or a change."""
        name = _param_name(msg.param_id)
        if name not in self._watched:
            return
        value = float(msg.param_value)
        if self.state is PreflightState.READING:
            self.values[name] = value
            if name in self._pending:
                self._pending.discard(name)
                # this firmware has the new name: its older one will never answer
                self._pending.difference_update(OLDER_NAMES.get(name, ()))
                self._answer.set()
            return
        done = self.state in (PreflightState.PASSED, PreflightState.REFUSED)
        if done and self.values.get(name) != value:
            _log.info("autopilot parameter %s changed to %g: checking again", name, value)
            self.values[name] = value
            self._evaluate()

    # ------------------------------------------------------------------ gate

    def refusal(self) -> str | None:
        """Why arming must be refused now, in words; None when it may go ahead."""
        if self.state is PreflightState.WAITING:
            return "no autopilot heartbeat yet: cannot check the autopilot"
        if self.state is PreflightState.READING:
            return "still reading the autopilot's parameters"
        bad = fatal(self.findings)
        if not bad:
            return None
        more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
        return bad[0].text() + more

    def resolved_gcs_sysid(self) -> int | None:
        """The autopilot's ground-station system id as read (None: not known)."""
        if self.state not in (PreflightState.PASSED, PreflightState.REFUSED):
            return None
        value = gcs_sysid(self.values)
        return None if value is None else int(value)

    def as_dict(self) -> dict[str, Any]:
        """The status file's ``preflight`` field."""
        return {
            "state": self.state.value,
            "autopilot_type": self.autopilot_type,
            "runs": self.runs,
            "restarts": self.restarts,
            "completed_unix": self.completed_unix,
            "refusal": self.refusal(),
            "findings": [
                {"parameter": f.parameter, "found": f.found, "needed": f.needed,
                 "reason": f.reason, "fatal": f.fatal, "needs_reboot": f.needs_reboot,
                 "text": f.text()}
                for f in self.findings
            ],
        }

    # ------------------------------------------------------------------ task

    async def run(self) -> None:
        """Wait for the autopilot, check it, watch its heartbeat; forever."""
        while True:
            await self._start.wait()
            self._start.clear()
            await self._read()
            while self.state is not PreflightState.WAITING:
                await asyncio.sleep(min(0.5, self._lost_s / 3))
                seen = self._last_heartbeat_s
                if seen is not None and self.clock() - seen > self._lost_s:
                    self._restart(f"autopilot heartbeat lost for {self._lost_s:g} s")

    async def _read(self) -> None:
        self.state = PreflightState.READING
        self.values = {}
        self._pending = set(self.names)
        self._notify()
        started = self.clock()
        for _ in range(self._attempts):
            if not self._pending:
                break
            for i, name in enumerate(sorted(self._pending)):
                if i and i % self._burst == 0:
                    await asyncio.sleep(0.02)  # an autopilot queues only so many requests
                if self.state is not PreflightState.READING:
                    return
                self._send(mavlink2.MAVLink_param_request_read_message(
                    self.target[0], self.target[1], name.encode("ascii"), -1))
            deadline = self.clock() + self._retry_s
            while self._pending and (left := deadline - self.clock()) > 0:
                self._answer.clear()
                try:
                    await asyncio.wait_for(self._answer.wait(), left)
                except TimeoutError:
                    break
            if self.state is not PreflightState.READING:
                return  # restarted meanwhile: the caller's loop begins again
        for name in self.names:
            self.values.setdefault(name, None)
        _log.info("autopilot parameters read in %.2f s (%d of %d answered)",
                  self.clock() - started, sum(v is not None for v in self.values.values()),
                  len(self.names))
        self._pending = set()
        self._evaluate()

    def _evaluate(self) -> None:
        self.findings = evaluate(self.settings, self.values, autopilot_type=self.autopilot_type)
        self.state = PreflightState.REFUSED if fatal(self.findings) else PreflightState.PASSED
        self.runs += 1
        self.completed_unix = time.time()
        self._say()
        self._notify()

    def _restart(self, why: str) -> None:
        if self.state is PreflightState.WAITING:
            return
        self.restarts += 1
        self.state = PreflightState.WAITING
        self.findings = []
        self._pending = set()
        self._reported = None
        self._last_boot_ms = -1
        _log.warning("%s: checking the autopilot again when it is back", why)
        self._report(f"Preflight: {why}; checking again", mavlink2.MAV_SEVERITY_WARNING)
        self._notify()
        if self._last_heartbeat_s is not None and (
            self.clock() - self._last_heartbeat_s < self._lost_s
        ):
            self._start.set()  # a reboot seen while its heartbeat still comes: start at once

    def _say(self) -> None:
        texts = [f.text() for f in self.findings]
        if texts == self._reported:
            return
        self._reported = texts
        for f in self.findings:
            level = logging.ERROR if f.fatal else logging.WARNING
            _log.log(level, "preflight: %s", f.text())
            severity = mavlink2.MAV_SEVERITY_ERROR if f.fatal else mavlink2.MAV_SEVERITY_WARNING
            self._report(f"Preflight: {f.text()}", severity)
        bad = len(fatal(self.findings))
        if bad:
            summary = f"Preflight failed: {bad} problem(s), arming refused"
            _log.error("%s", summary)
            self._report(summary, mavlink2.MAV_SEVERITY_CRITICAL)
        else:
            summary = f"Preflight passed ({self.settings.mode.value} output)"
            _log.info("%s", summary)
            self._report(summary, mavlink2.MAV_SEVERITY_INFO)

    def _notify(self) -> None:
        for listener in self.listeners:
            listener(self)


def _param_name(raw: object) -> str:
    if isinstance(raw, bytes | bytearray):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\0", 1)[0]
