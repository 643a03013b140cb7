"""A crash of any daemon task ends in neutral thrust before the links close.

The daemon runs in-process here, on real UDP sockets, so a fault can be injected into each of
its tasks in turn (the output loop first); everything else (config, vehicle, registry,
allocator, links) is the real thing. The tasks are the ones the daemon itself starts (MQTT
enabled, towards a port where no broker listens, so its task runs and keeps reconnecting), so a
task added to the daemon is crashed here too without touching this file.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
import time
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import yaml
from pymavlink.dialects.v20 import common as mavlink2

from allocator import load_vehicle
from service.config.daemon_config import load_service_config
from service.daemon.daemon import Daemon
from service.params.registry import ParameterRegistry
from service.params.table import build_specs, make_validator
from tests.support.fake_autopilot import FakeArduSub

REPO = Path(__file__).resolve().parents[2]
NEUTRAL = [1500] * 6
# The daemon's tasks as its module docstring names them; each one must be crashed below.
DOCUMENTED = {"output", "preflight", "heartbeat", "telemetry", "live", "dives", "status", "rebuild",
              "mqtt", "stop"}

TaskFactory = Callable[[], Awaitable[None]]


class _InjectedFault(RuntimeError):
    pass


def _thruster_pwm(msg: Any) -> list[int]:
    return [getattr(msg, f"chan{i}_raw") for i in range(1, 7)]  # script mode: outputs 1..6


def _recv_overrides(autopilot: FakeArduSub, seconds: float) -> list[list[int]]:
    return [_thruster_pwm(m) for m in autopilot.collect(seconds, "RC_CHANNELS_OVERRIDE")]


def _free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _daemon(tmp_path: Path, autopilot: FakeArduSub) -> Daemon:
    config_path = tmp_path / "daemon.yaml"
    config_path.write_text(yaml.safe_dump({
        "vehicle": str(REPO / "config" / "bluerov2.yaml"),
        "links": {"gcs": "udpin:127.0.0.1:0",
                  "autopilot": f"udpout:127.0.0.1:{autopilot.port}"},
        "arming": {"start_armed": True},
        "pilot": {"deadzone": 0.0},
        "parameters": {"file": None},
        "mqtt": {"enabled": True, "port": _free_tcp_port(),
                 "reconnect_min_s": 0.05, "reconnect_max_s": 0.2},
    }))
    config = load_service_config(config_path)
    vehicle = load_vehicle(config.vehicle_path)
    registry = ParameterRegistry(build_specs(config, vehicle), None,
                                 validator=make_validator(vehicle))
    return Daemon(config, vehicle, registry)


def _with_fault(daemon: Daemon, target: str, fault: asyncio.Event, seen: set[str]) -> None:
    """Make the daemon's task `target` raise once `fault` is set (its work cancelled first)."""
    original_tasks = daemon._tasks

    def tasks_with_fault() -> dict[str, TaskFactory]:
        tasks = original_tasks()
        seen.update(tasks)
        work = tasks[target]

        async def faulty() -> None:
            runner = asyncio.ensure_future(work())
            await fault.wait()
            runner.cancel()
            with contextlib.suppress(BaseException):
                await runner
            raise _InjectedFault(target)

        tasks[target] = faulty
        return tasks

    daemon._tasks = tasks_with_fault  # type: ignore[method-assign]


async def _crash(tmp_path: Path, target: str, seen: set[str]) -> list[list[int]]:
    """Fly, crash task `target`, and return every thruster command the autopilot got."""
    tmp_path.mkdir(exist_ok=True)
    autopilot = FakeArduSub()
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    run: asyncio.Future[None] | None = None
    try:
        daemon = _daemon(tmp_path, autopilot)
        fault = asyncio.Event()
        _with_fault(daemon, target, fault, seen)
        run = asyncio.ensure_future(daemon.run())
        deadline = time.monotonic() + 10.0
        while not (daemon.gcs is not None and daemon.control.arming.armed):
            assert time.monotonic() < deadline, f"{target}: the daemon never armed"
            await asyncio.sleep(0.01)
        gcs_mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        frame = gcs_mav.manual_control_encode(1, 800, 0, 500, 0, 0).pack(gcs_mav)
        gcs.sendto(frame, daemon.gcs.local_address)
        thrusting = await asyncio.to_thread(_recv_overrides, autopilot, 0.4)
        assert any(p != NEUTRAL for p in thrusting), f"{target}: never thrust before the fault"

        # keep flying while the fault strikes: without the guard the last demand would persist
        gcs.sendto(frame, daemon.gcs.local_address)
        fault.set()
        try:
            await asyncio.wait_for(run, 5.0)
        except ExceptionGroup as group:
            assert group.subgroup(_InjectedFault) is not None, f"{target}: {group!r}"
        else:
            raise AssertionError(f"{target}: the daemon's run ended without the crash")
        after = await asyncio.to_thread(_recv_overrides, autopilot, 0.3)
        assert daemon.gcs.closed and daemon.autopilot is not None and daemon.autopilot.closed
        return thrusting + after
    finally:
        if run is not None and not run.done():
            run.cancel()
            with contextlib.suppress(BaseException):
                await run
        autopilot.close()
        gcs.close()


async def test_a_crash_of_every_task_the_output_loop_first_ends_in_neutral(
        tmp_path: Path) -> None:
    seen: set[str] = set()
    received = await _crash(tmp_path / "output", "output", seen)
    # the last frames the autopilot got are neutral, and nothing thrusting came after them
    assert received[-1] == NEUTRAL, "output"
    assert seen >= DOCUMENTED, f"tasks the daemon no longer starts: {DOCUMENTED - seen}"
    crashed = {"output"}
    for target in sorted(seen - crashed):
        received = await _crash(tmp_path / target, target, seen)
        assert received[-1] == NEUTRAL, target
        crashed.add(target)
    assert crashed == seen and len(crashed) >= len(DOCUMENTED)
