"""The pilot of the SITL assist flights and what it records (tests/sitl/assist_flights.py).

`Pilot` is one ground station (system 255) flying either the daemon or ArduSub itself: sticks
at 20 Hz, mode changes, commanded depths, ArduSub's parameters, while recording ArduSub's
telemetry into a `Record` per manoeuvre; `Figures` is what a whole flight measured.
"""

from __future__ import annotations

import bisect
import math
import select
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from tests.sitl.sitl_link import (
    MAV_CMD_DO_SET_MODE,
    Sitl,
)
from tests.support.procs import MavPeer

__all__ = ["CENTRED", "DAEMON_COMPONENT", "Figures", "Pilot", "Record"]

DAEMON_COMPONENT = 191
CENTRED = (0, 0, 500, 0)  # MANUAL_CONTROL x, y, z, r
STICK_PERIOD_S = 0.05  # 20 Hz, a ground station's joystick rate
PROBE_PERIOD_S = 0.5
Z_ONLY = 0b0000_1101_1111_1011  # POSITION_TARGET_TYPEMASK: every field ignored but z
FRAME_GLOBAL_RELATIVE_ALT_INT = 6


@dataclass
class Record:
    """ArduSub's telemetry during one manoeuvre (times from its start, s)."""

    depth: list[tuple[float, float]] = field(default_factory=list)  # (t, depth m, down +)
    attitude: list[tuple[float, float, float, float]] = field(default_factory=list)  # rad
    servos: list[tuple[float, tuple[int, ...]]] = field(default_factory=list)
    acks: list[tuple[int, int]] = field(default_factory=list)  # (command, result)
    modes: set[int] = field(default_factory=set)  # the pilot's HEARTBEAT custom_mode seen
    status: list[tuple[float, Any]] = field(default_factory=list)  # (t, the daemon's `assist`)

    def series(self, period_s: float = 0.1) -> list[dict[str, Any]]:
        """Depth (m), roll, pitch, yaw (deg) and outputs, the last sample at or before each
        multiple of `period_s`: a trace to read an oscillation from."""
        def at(samples: list[Any], t: float) -> Any:
            i = bisect.bisect_right([s[0] for s in samples], t)
            return samples[i - 1] if i else None

        end = max((x[-1][0] for x in (self.depth, self.attitude, self.servos) if x), default=0.0)
        rows: list[dict[str, Any]] = []
        for k in range(int(end / period_s) + 1):
            t = k * period_s
            row: dict[str, Any] = {"t": round(t, 2)}
            if (d := at(self.depth, t)) is not None:
                row["depth_m"] = round(d[1], 4)
            if (a := at(self.attitude, t)) is not None:
                row["rpy_deg"] = [round(math.degrees(v), 2) for v in a[1:]]
            if (o := at(self.servos, t)) is not None:
                row["pwm"] = list(o[1])
            rows.append(row)
        return rows

    def depths(self, after_s: float = 0.0) -> list[float]:
        return [d for t, d in self.depth if t >= after_s]

    def headings(self) -> list[float]:
        """Yaw, unwrapped (rad)."""
        out: list[float] = []
        for _, _, _, psi in self.attitude:
            if out:
                psi = out[-1] + math.remainder(psi - out[-1], math.tau)
            out.append(psi)
        return out


@dataclass
class Figures:
    """What one flight measured (m, m/s, deg, fraction); `None` where a manoeuvre failed."""

    pilot: str
    dive_s: float | None = None
    working_depth_m: float | None = None
    descent_rate_m_s: float | None = None
    hold_p2p_m: float | None = None
    thrash_fraction: float | None = None
    forward_err_m: float | None = None
    forward_yaw_err_m: float | None = None
    buoyancy_err_m: float | None = None
    step_err_after_5s_m: float | None = None
    step_steady_err_m: float | None = None
    step_moved_m: float | None = None
    step_overshoot_m: float | None = None
    stabilize_tilt_deg: float | None = None
    stabilize_heading_drift_deg: float | None = None
    yaw_past_release_deg: float | None = None
    notes: list[str] = field(default_factory=list)  # what went wrong in the flight itself
    log: list[str] = field(default_factory=list)  # the daemon's assist and link lines
    # per manoeuvre: depth first/min/max/last (m), roll/pitch peak (deg), mean |output - 1500|
    trace: dict[str, list[float]] = field(default_factory=dict)


class Pilot:
    """Where the sticks, modes and depth targets go; telemetry always comes from `sitl`."""

    def __init__(self, sitl: Sitl, n_outputs: int, gcs: MavPeer | None = None,
                 probe: Callable[[], Any] | None = None) -> None:
        self.sitl = sitl
        self.n_outputs = n_outputs
        self.gcs = gcs  # the daemon's ground-station port; None: ArduSub's own
        self.probe = probe  # read at 2 Hz into Record.status (the daemon's status, say)
        self.target = (1, DAEMON_COMPONENT) if gcs is not None else (1, 1)
        self._next_heartbeat = 0.0

    @property
    def _peer(self) -> MavPeer:
        return self.gcs if self.gcs is not None else self.sitl.peer

    def sticks(self, xyzr: tuple[int, int, int, int]) -> None:
        self._peer.send(self._peer.mav.manual_control_encode(1, *xyzr, 0))
        now = time.monotonic()
        if self.gcs is not None and now >= self._next_heartbeat:
            self._next_heartbeat = now + 1.0
            self.gcs.send(self.gcs.mav.heartbeat_encode(6, 8, 0, 0, 4))

    def command(self, command: int, *params: float) -> None:
        args = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        self._peer.send(self._peer.mav.command_long_encode(*self.target, command, 0, *args))

    def set_sim_param(self, name: str, value: float) -> None:
        """PARAM_SET to ArduSub, in flight (its PARAM_VALUE is not waited for)."""
        peer = self.sitl.peer
        peer.send(peer.mav.param_set_encode(1, 1, name.encode(), value, 9))

    def depth_target(self, depth_m: float) -> None:
        """SET_POSITION_TARGET_GLOBAL_INT, z only: alt (up) relative to home, the surface."""
        self._peer.send(self._peer.mav.set_position_target_global_int_encode(
            0, *self.target, FRAME_GLOBAL_RELATIVE_ALT_INT, Z_ONLY, 0, 0, -depth_m,
            0, 0, 0, 0, 0, 0, 0, 0))

    def fly(self, xyzr: tuple[int, int, int, int], duration_s: float,
            first: Callable[[], object] | None = None,
            until: Callable[[Record], bool] | None = None) -> Record:
        """Hold the sticks at `xyzr` for `duration_s` (after `first()`), or until `until` holds
        for what was recorded; ArduSub's telemetry."""
        record = Record()
        t0 = time.monotonic()
        if first is not None:
            first()
        next_send = next_probe = t0
        deadline = t0 + duration_s
        socks = [self.sitl.peer.sock] + ([self.gcs.sock] if self.gcs is not None else [])
        while (now := time.monotonic()) < deadline:
            if now >= next_send:
                next_send += STICK_PERIOD_S
                self.sticks(xyzr)
            if self.probe is not None and now >= next_probe:
                next_probe += PROBE_PERIOD_S
                record.status.append((round(now - t0, 2), self.probe()))
            ready, _, _ = select.select(socks, [], [],
                                        max(0.0, min(next_send, deadline) - time.monotonic()))
            if self.gcs is not None and self.gcs.sock in ready:
                for msg in self.gcs.read_datagram(0.0):
                    if msg.get_type() == "COMMAND_ACK":
                        record.acks.append((msg.command, msg.result))
                    elif (msg.get_type() == "HEARTBEAT"
                          and msg.get_srcComponent() == DAEMON_COMPONENT):
                        record.modes.add(msg.custom_mode)
            if self.sitl.peer.sock in ready:
                for msg in self.sitl.read(0.0):
                    self._take(msg, time.monotonic() - t0, record)
                if until is not None and until(record):
                    break
        assert self.sitl.proc.poll() is None, f"SITL exited\n{self.sitl.console()[-3000:]}"
        return record

    def _take(self, msg: Any, t: float, record: Record) -> None:
        kind = msg.get_type()
        if kind == "GLOBAL_POSITION_INT" and abs(msg.relative_alt) < 100_000:
            record.depth.append((t, -msg.relative_alt / 1000.0))
        elif kind == "ATTITUDE":
            record.attitude.append((t, msg.roll, msg.pitch, msg.yaw))
        elif kind == "SERVO_OUTPUT_RAW" and msg.port == 0:
            record.servos.append(
                (t, tuple(getattr(msg, f"servo{n}_raw") for n in range(1, self.n_outputs + 1))))
        elif kind == "COMMAND_ACK" and self.gcs is None:
            record.acks.append((msg.command, msg.result))
        elif (kind == "HEARTBEAT" and self.gcs is None and msg.get_srcSystem() == 1
              and msg.get_srcComponent() == 1):
            record.modes.add(msg.custom_mode)

    def fly_in(self, mode: int, what: str, notes: list[str],
               xyzr: tuple[int, int, int, int], duration_s: float,
               first: Callable[[], object] | None = None,
               until: Callable[[Record], bool] | None = None) -> Record:
        """`fly`, noting (and undoing) a drop out of `mode` during the manoeuvre `what`."""
        record = self.fly(xyzr, duration_s, first, until)
        if record.modes - {mode}:
            notes.append(f"{what}: left mode {mode} (modes seen {sorted(record.modes)})")
            self.set_mode(mode)
        return record

    def set_mode(self, mode: int, tries: int = 10) -> bool:
        """MAV_CMD_DO_SET_MODE (custom mode `mode`), sticks centred meanwhile; accepted?"""
        for _ in range(tries):
            record = self.fly(CENTRED, 0.5,
                              first=lambda: self.command(MAV_CMD_DO_SET_MODE, 1, mode))
            results = [result for command, result in record.acks
                       if command == MAV_CMD_DO_SET_MODE]
            if results and results[0] == 0:
                return True
        return False
