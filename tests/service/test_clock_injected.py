"""Time is given, not taken: every timing decision of the daemon runs on the clock it is given.

Over the source: no call of ``time.monotonic()`` anywhere in ``service/`` but in the
synchronous command-line tools that talk to an autopilot with blocking sockets and no event
loop (``service/autopilot/param_client.py``, ``tool_link.py``, ``ftp_client.py``,
``setup_run.py``): they run once, against a real autopilot, on real time, and the daemon never
builds them. ``time.monotonic`` written as a default (``clock: Clock = time.monotonic``, no
call) is what production runs on, and allowed. Not checked here: ``mavlink_bridge`` (the
transport dates UDP datagrams by the kernel, and its log rate limiting is not a control
decision), and wall-clock labels (``time.time()``: status ``time_unix``, tlog stamps).

In behaviour: a `Daemon` on a hand-advanced clock trips the pilot-input failsafe exactly when
that clock passes FS_TIMEOUT after the last accepted input, and not before, while the real
clock barely moves; and the same daemon, run whole on a virtual-time event loop over an
in-memory network, loses its pilot exactly FS_TIMEOUT of simulated time after the last frame.
"""

from __future__ import annotations

import ast
import asyncio
import gc
import time
from pathlib import Path
from typing import Any

import pytest
import yaml
from pymavlink.dialects.v20 import common as mavlink2

from allocator import load_vehicle
from mavlink_bridge import MavlinkEndpoint
from mavlink_bridge.memory import MemoryNetwork
from service.config.daemon_config import load_service_config
from service.daemon.control import FailsafeEvent
from service.daemon.daemon import Daemon
from service.daemon.live_view import daemon_live_message
from service.params.registry import ParameterRegistry
from service.params.table import build_specs, make_validator
from simulator.virtual_time import VirtualTimeLoop

REPO = Path(__file__).resolve().parents[2]
SERVICE = REPO / "service"
# synchronous CLI tools on blocking sockets, never built by the daemon (see the docstring)
WALL_TIME_TOOLS = frozenset(
    SERVICE / "autopilot" / name
    for name in ("param_client.py", "tool_link.py", "ftp_client.py", "setup_run.py"))
TIMEOUT_S = 2.0
_GCS = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)


def _monotonic_calls(path: Path) -> list[int]:
    """Lines of ``path`` that call ``time.monotonic()`` (or a ``monotonic`` imported from time)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    imported = {alias.asname or alias.name for node in ast.walk(tree)
                if isinstance(node, ast.ImportFrom) and node.module == "time"
                for alias in node.names if alias.name == "monotonic"}
    lines = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        if (isinstance(func, ast.Attribute) and func.attr == "monotonic"
                and isinstance(func.value, ast.Name) and func.value.id == "time") \
                or (isinstance(func, ast.Name) and func.id in imported):
            lines.append(node.lineno)
    return lines


def test_no_component_of_the_daemon_reads_the_monotonic_clock_itself() -> None:
    sources = sorted(SERVICE.rglob("*.py"))
    assert SERVICE / "daemon" / "control.py" in sources  # the walk sees the daemon
    found = {f"{path.relative_to(REPO)}:{line}" for path in sources
             if path not in WALL_TIME_TOOLS for line in _monotonic_calls(path)}
    assert not found, f"time.monotonic() called instead of the given clock: {sorted(found)}"
    # the check itself finds a call where there is one
    assert _monotonic_calls(SERVICE / "autopilot" / "tool_link.py")


class FakeClock:
    """A clock that moves only when told (s)."""

    def __init__(self, start_s: float = 1000.0) -> None:
        self.now_s = start_s

    def __call__(self) -> float:
        return self.now_s

    def advance(self, dt_s: float) -> None:
        self.now_s += dt_s


def _daemon(tmp_path: Path, **kwargs: Any) -> Daemon:
    path = tmp_path / "daemon.yaml"
    path.write_text(yaml.safe_dump({
        "vehicle": str(REPO / "config" / "bluerov2.yaml"),
        "links": {"gcs": "udpin:127.0.0.1:14550", "autopilot": "udpout:127.0.0.1:14555"},
        "failsafe": {"timeout_s": TIMEOUT_S},
        "parameters": {"file": None},
    }), encoding="utf-8")
    config = load_service_config(path)
    vehicle = load_vehicle(config.vehicle_path)
    registry = ParameterRegistry(build_specs(config, vehicle), None,
                                 validator=make_validator(vehicle))
    return Daemon(config, vehicle, registry, **kwargs)


def _manual_control(x: int = 500) -> Any:
    """A MANUAL_CONTROL of the pilot (system 255) through pymavlink's codec, next in sequence."""
    data = _GCS.manual_control_encode(1, x, 0, 500, 0, 0).pack(_GCS)
    _GCS.seq = (_GCS.seq + 1) % 256
    return mavlink2.MAVLink(None).parse_char(data)


def test_every_part_of_the_daemon_has_its_clock(tmp_path: Path) -> None:
    clock = FakeClock()
    daemon = _daemon(tmp_path, clock=clock)
    control = daemon.control
    parts = (daemon, control, control.assists, control.battery, daemon.link,
             daemon.link.preflight, daemon.link.buttons, daemon.params)
    assert all(part.clock is clock for part in parts)
    clock.advance(12.5)
    assert daemon.status()["uptime_s"] == pytest.approx(12.5)
    live = daemon_live_message(daemon, clock())
    assert live.time_usec == 12_500_000  # since the daemon started, on its clock


def test_the_failsafe_trips_when_the_given_clock_passes_the_timeout(tmp_path: Path) -> None:
    clock = FakeClock()
    daemon = _daemon(tmp_path, clock=clock)
    control = daemon.control
    assert control.timeout_s == TIMEOUT_S
    wall_start_s = time.monotonic()

    assert control.on_manual_control(_manual_control(), None)  # dated now, on the fake clock
    assert not control.failsafe
    assert control.tick(clock()) == FailsafeEvent.RESUMED  # the daemon starts in failsafe
    last_input_s = clock()
    # the output loop is asked back by the failsafe's deadline at the latest
    assert control.next_tick_s() <= last_input_s + TIMEOUT_S + 1e-3
    for _ in range(8):  # a silence as long as the timeout (steps exact in binary), no longer
        clock.advance(TIMEOUT_S / 8)
        assert control.tick(clock()) == FailsafeEvent.NONE
    assert clock() == last_input_s + TIMEOUT_S
    assert not control.failsafe and control.counters.failsafe_events == 0

    # a frame before the timeout starts it afresh
    assert control.on_manual_control(_manual_control(), None)
    last_input_s = clock()
    clock.advance(TIMEOUT_S)
    assert control.tick(clock()) == FailsafeEvent.NONE and not control.failsafe
    clock.advance(1e-3)  # now older than the timeout
    assert control.tick(clock()) == FailsafeEvent.LOST
    assert control.failsafe and control.counters.failsafe_events == 1
    assert control.command is control.neutral
    assert clock() - last_input_s == pytest.approx(TIMEOUT_S + 1e-3)

    clock.advance(100.0)  # a frame dated by the fake clock is fresh: the pilot is back
    assert control.on_manual_control(_manual_control(), None)
    assert control.tick(clock()) == FailsafeEvent.RESUMED and not control.failsafe
    # some 104 s of the daemon's time went by, next to no real time
    assert time.monotonic() - wall_start_s < 2.0


async def _fly_and_go_silent(daemon: Daemon, network: MemoryNetwork) -> tuple[float, float]:
    """Run the daemon, send the pilot's frames for a while, stop; (last frame, failsafe) times."""
    loop = asyncio.get_running_loop()
    run = asyncio.ensure_future(daemon.run())
    try:
        while daemon.gcs is None:
            await asyncio.sleep(0.01)
        gcs = await MavlinkEndpoint.open(
            f"udpout:127.0.0.1:{daemon.gcs.local_address[1]}", name="pilot", source_system=255,
            source_component=190, on_message=lambda msg, peer, endpoint: None,
            clock=loop.time, network=network)
        try:
            for _ in range(50):  # 5 s of pilot input at 10 Hz
                gcs.send(mavlink2.MAVLink_manual_control_message(1, 300, 0, 500, 0, 0))
                await asyncio.sleep(0.1)
            last_sent_s = loop.time() - 0.1
            assert not daemon.control.failsafe
            while not daemon.control.failsafe:
                await asyncio.sleep(0.001)
            return last_sent_s, loop.time()
        finally:
            gcs.close()
    finally:
        daemon.request_stop()
        await run


def test_the_daemon_flies_on_the_virtual_loops_clock(tmp_path: Path) -> None:
    loop = VirtualTimeLoop()
    network = MemoryNetwork()
    try:
        daemon = _daemon(tmp_path, clock=loop.time, network=network)
        last_sent_s, lost_s = loop.run_until_complete(_fly_and_go_silent(daemon, network))
    finally:
        loop.close()
        gc.unfreeze()  # the daemon freezes what it built (service.daemon.daemon._serve)
    assert daemon.control.counters.manual_control == 50
    assert daemon.control.counters.failsafe_events == 1
    # the failsafe's own deadline: just past the timeout after the last frame, on loop time
    assert lost_s - last_sent_s == pytest.approx(TIMEOUT_S, abs=2e-3)
