"""Stage timers for bench/e2e_stages.py, loaded into the daemon through PYTHONPATH.

Wraps the functions one MANUAL_CONTROL passes through (receive, decode, route, order, pilot,
assists, allocation, encode and send) with `time.perf_counter_ns` pairs and, per datagram,
records the nanoseconds spent in each, with the kernel's receive time, the handler's start
and the start of its first send (CLOCK_MONOTONIC, the bench's clock too). Written as JSON to
$ROVALLOC_STAGE_FILE at exit. The wrappers cost about 0.2 µs each; nothing here runs unless
the bench puts it on the path.
"""

from __future__ import annotations

import atexit
import json
import os
import time
from collections.abc import Callable
from typing import Any

_now = time.perf_counter_ns
_rows: list[dict[str, int]] = []
_row: dict[str, int] | None = None


def _timed(owner: Any, name: str, stage: str) -> None:
    inner: Callable[..., Any] = getattr(owner, name)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = _now()
        try:
            return inner(*args, **kwargs)
        finally:
            if _row is not None:
                _row[stage] = _row.get(stage, 0) + _now() - t0
                if stage == "sendto" and "send_ns" not in _row:
                    _row["send_ns"] = t0  # the first send: the thruster command

    setattr(owner, name, wrapper)


def _install() -> None:
    from mavlink_bridge import endpoint, router, udp
    from service.assist import controller, signals
    from service.daemon import assists, buttons, control, output, pacing
    from service.pilot import mapping, shaping

    _timed(endpoint, "parse_datagram", "decode")
    _timed(router.Router, "route", "route")
    _timed(control.ThrustControl, "on_manual_control", "on_manual_control")
    _timed(mapping.PilotMapper, "wrench_values", "pilot")
    _timed(buttons.PilotButtons, "on_frame", "buttons")
    _timed(signals.PilotSticks, "from_manual_control", "sticks")
    _timed(shaping.SlewLimiter, "shape", "shape")
    _timed(pacing.OutputPacer, "input_send_at", "pacer")
    _timed(controller.AssistController, "update", "assist_update")
    _timed(assists.DaemonAssists, "allocate", "assists_allocate")
    from allocator import Allocator
    _timed(Allocator, "allocate", "allocate")
    _timed(Allocator, "allocate_priority", "allocate")
    _timed(output.OutputSender, "send", "output_send")
    _timed(udp.TimestampedUdpSocket, "sendto", "sendto")
    try:
        from service.pilot import ordering
        _timed(ordering.FrameOrder, "admit", "order")
    except ImportError:
        pass

    received = endpoint.MavlinkEndpoint._datagram_received

    def datagram_received(self: Any, data: bytes, addr: Any,
                          rx_time_s: float | None = None) -> None:
        global _row
        entry = _now()
        _row = {"rx_ns": round((rx_time_s or 0.0) * 1e9), "entry_ns": entry}
        try:
            received(self, data, addr, rx_time_s)
        finally:
            row, _row = _row, None
            row["handler"] = _now() - entry
            if "on_manual_control" in row:
                _rows.append(row)

    endpoint.MavlinkEndpoint._datagram_received = datagram_received  # type: ignore[method-assign]

    def dump() -> None:
        with open(os.environ["ROVALLOC_STAGE_FILE"], "w") as f:
            json.dump(_rows, f)

    atexit.register(dump)


if os.environ.get("ROVALLOC_STAGE_FILE"):
    _install()
