"""The live frame: one DEBUG_FLOAT_ARRAY carrying what a ground station's live view draws.

A stock ground station shows the daemon's NAMED_VALUE_FLOAT and ACTUATOR_OUTPUT_STATUS; a view
that draws the whole allocation (sticks, the demanded, feasible and achieved wrenches, every
thruster's thrust and PWM, the assists' targets) needs it as one sample, taken at one instant.
The daemon sends it to its ground-station peers at `LIVE_RATE_HZ` from its own task, off the
thrust path (`rovalloc web` reads it; anyone may). Name ``RVA_LIVE``, ``array_id`` the layout
version `LAYOUT`; ``data`` (float32, NaN where a value is absent):

====== =====================================================================================
index  value
====== =====================================================================================
0-5    sticks in [-1, 1]: forward, lateral, throttle (+ up), yaw (+ right), roll, pitch
6-11   tau_demanded [X Y Z K M N] (N, N·m)
12-17  tau_feasible
18-23  tau_achieved
24     scale (final fraction of the demand, [0, 1])
25-28  subsystem scales (the vehicle's subsystem order; NaN past the last)
29     flags: 1 armed, 2 failsafe (no pilot input), 4 stopping, 8 thruster test running
30     assist mode (HEARTBEAT custom_mode: 19 MANUAL, 0 STABILIZE, 2 DEPTH HOLD)
31-34  depth (m, + down), depth target (m), heading (rad), heading target (rad)
35-36  supply voltage in use (V), battery measurement (V)
37     preflight: 0 waiting, 1 reading, 2 passed, 3 refused
38     n, the number of thrusters (at most `MAX_THRUSTERS`)
39-40  saturation bit masks (bit i: thruster i+1), at the upper and at the lower bound
41..   thrust_n (n values), then pwm_us (n values)
====== =====================================================================================
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from allocator import Allocation
from mavlink_bridge import mavlink2

__all__ = ["LAYOUT", "LIVE_NAME", "LIVE_RATE_HZ", "MAX_THRUSTERS", "LiveSample",
           "daemon_live_message", "live_loop", "live_message"]

LIVE_NAME = "RVA_LIVE"
LAYOUT = 1
LIVE_RATE_HZ = 20.0
_HEAD = 41
_DATA_LEN = 58
MAX_THRUSTERS = (_DATA_LEN - _HEAD) // 2
_PREFLIGHT = ("waiting", "reading", "passed", "refused")


def _opt(value: float | None) -> float:
    return math.nan if value is None else float(value)


def _mask(flags: Sequence[bool]) -> float:
    return float(sum(1 << i for i, on in enumerate(flags) if on))


@dataclass(frozen=True)
class LiveSample:
    """One decoded live frame (units as in the module docstring; None where absent)."""

    sticks: tuple[float, ...]
    tau_demanded: tuple[float, ...]
    tau_feasible: tuple[float, ...]
    tau_achieved: tuple[float, ...]
    scale: float
    subsystem_scales: tuple[float, ...]
    armed: bool
    failsafe: bool
    stopping: bool
    motor_test: bool
    custom_mode: int
    depth_m: float | None
    depth_target_m: float | None
    heading_rad: float | None
    heading_target_rad: float | None
    supply_v: float
    measured_v: float | None
    preflight: str
    thrust_n: tuple[float, ...]
    pwm_us: tuple[int, ...]
    saturated_upper: tuple[bool, ...]
    saturated_lower: tuple[bool, ...]

    @classmethod
    def decode(cls, data: Sequence[float]) -> LiveSample | None:
        """The sample in a frame's ``data`` (None: not a frame of this layout)."""
        if len(data) < _HEAD or not 0 < data[38] <= MAX_THRUSTERS:
            return None
        n = int(data[38])

        def opt(i: int) -> float | None:
            return None if math.isnan(data[i]) else float(data[i])

        flags = int(data[29])
        upper, lower = int(data[39]), int(data[40])
        state = int(data[37])
        return cls(
            sticks=tuple(data[0:6]), tau_demanded=tuple(data[6:12]),
            tau_feasible=tuple(data[12:18]), tau_achieved=tuple(data[18:24]),
            scale=float(data[24]),
            subsystem_scales=tuple(v for v in data[25:29] if not math.isnan(v)),
            armed=bool(flags & 1), failsafe=bool(flags & 2), stopping=bool(flags & 4),
            motor_test=bool(flags & 8), custom_mode=int(data[30]),
            depth_m=opt(31), depth_target_m=opt(32), heading_rad=opt(33),
            heading_target_rad=opt(34), supply_v=float(data[35]), measured_v=opt(36),
            preflight=_PREFLIGHT[state] if 0 <= state < len(_PREFLIGHT) else "unknown",
            thrust_n=tuple(data[_HEAD:_HEAD + n]),
            pwm_us=tuple(round(v) for v in data[_HEAD + n:_HEAD + 2 * n]),
            saturated_upper=tuple(bool(upper >> i & 1) for i in range(n)),
            saturated_lower=tuple(bool(lower >> i & 1) for i in range(n)),
        )


def live_message(command: Allocation, sticks: Sequence[float], *, flags: int, custom_mode: int,
                 depth: tuple[float | None, float | None],
                 heading: tuple[float | None, float | None],
                 supply: tuple[float, float | None], preflight: str,
                 uptime_s: float = 0.0) -> Any:
    """The DEBUG_FLOAT_ARRAY of one sample (``depth``, ``heading``: value and target;
    ``supply``: in use and measured; ``uptime_s``: the sender's time since it started, its
    ``time_usec``)."""
    n = min(len(command.thrust_n), MAX_THRUSTERS)
    scales = [float(s) for s in command.subsystem_scales[:4]]
    data = [*(float(v) for v in sticks[:6]), *command.tau_demanded.tolist(),
            *command.tau_feasible.tolist(), *command.tau_achieved.tolist(),
            float(command.scale), *scales, *([math.nan] * (4 - len(scales))),
            float(flags), float(custom_mode), _opt(depth[0]), _opt(depth[1]), _opt(heading[0]),
            _opt(heading[1]), float(supply[0]), _opt(supply[1]),
            float(_PREFLIGHT.index(preflight)) if preflight in _PREFLIGHT else math.nan,
            float(n), _mask(command.saturated_upper.tolist()[:n]),
            _mask(command.saturated_lower.tolist()[:n]),
            *command.thrust_n.tolist()[:n], *(float(p) for p in command.pwm_list()[:n])]
    data += [0.0] * (_DATA_LEN - len(data))
    time_usec = int(max(uptime_s, 0.0) * 1e6)
    return mavlink2.MAVLink_debug_float_array_message(
        time_usec, LIVE_NAME.encode(), LAYOUT, data)


def daemon_live_message(daemon: Any, now_s: float) -> Any:
    """The live frame of a running `service.daemon.Daemon` at ``now_s`` (its clock)."""
    control = daemon.control
    assists = control.assists
    sticks = assists.sticks
    snap = assists.estimate.snapshot(now_s)
    test = control.motor_test
    flags = (1 * control.arming.armed) | (2 * control.failsafe) | (4 * control.stopped) \
        | (8 * (test is not None and test.active(now_s)))
    return live_message(
        control.command,
        (sticks.forward, sticks.lateral, sticks.throttle, sticks.yaw, sticks.roll, sticks.pitch),
        flags=flags, custom_mode=int(assists.mode),
        depth=(snap.depth_m, assists.last_depth_target_m),
        heading=(None if snap.attitude is None else snap.attitude.yaw_rad,
                 assists.last_heading_target_rad),
        supply=(control.battery.in_use_v, control.battery.filter.current(now_s)),
        preflight=daemon.link.preflight.state.value, uptime_s=now_s - daemon.started_s)


async def live_loop(daemon: Any) -> None:
    """Send the live frame to the ground-station peers at `LIVE_RATE_HZ` (deadlines, no drift);
    nothing while no ground station is there."""
    period_s = 1.0 / LIVE_RATE_HZ
    clock = daemon.clock
    due_s = clock()
    while True:
        due_s += period_s
        now_s = clock()
        if due_s < now_s:  # a stall: start again from now rather than send a burst
            due_s = now_s + period_s
        await asyncio.sleep(due_s - now_s)
        gcs = daemon.gcs
        if gcs is not None and gcs.peers:
            gcs.send(daemon_live_message(daemon, clock()))
