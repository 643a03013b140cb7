"""The loopback stack in one process, on simulated time: simulator, daemon and ground stations.

`SimStack` builds the same configs as `demo.stack.LoopbackStack` (the same options, files and
loaders), then runs the simulated autopilot (`SimAutopilot`) and the daemon (`Daemon`, given the
loop's clock) as tasks of one `VirtualTimeLoop`, linked by a `MemoryNetwork` instead of UDP. The
loop runs only while a test waits (`SimPeer.recv`, `collect`, `read_datagram`, `run_for`,
`run_until`), and then as fast as the machine computes: a 20 s flight takes about a second.
Frames, parsers, routing, the output pacer, the failsafe, the assists and the physics are the
production code; what is not here is the operating system (processes, signals, sockets), which
the real-process suites (tests/e2e with `LoopbackStack`, tests/integration) keep proving.

`SimPeer` is a `MavPeer` on the memory network: the same `send`, `recv`, `collect`,
`read_datagram` and `mav` encoder, on the stack's clock (`now()`), so a flight written for
processes (`tests.e2e.e2e_helpers.fly`) flies here unchanged.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import gc
import json
from collections import deque
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any, TypeVar

import yaml

from allocator import load_vehicle
from demo.stack import LoopbackStack, StackError, StackOptions
from mavlink_bridge import MemoryNetwork
from service.config.daemon_config import load_service_config, parse_link_url
from service.daemon.daemon import Daemon
from service.params.registry import ParameterRegistry
from service.params.table import build_specs, make_validator
from simulator import load_sim_config
from simulator.autopilot import AutopilotOptions, SimAutopilot
from simulator.config import check_rates
from simulator.virtual_time import VirtualTimeLoop
from tests.support.procs import MavPeer

__all__ = ["SimLoop", "SimPeer", "SimPilot", "SimStack"]

_T = TypeVar("_T")
_SIM_PORT = 14555
_GCS_PORT = 14550
_POLL_S = 0.01  # a condition that no datagram announces is looked at this often (sim time)
_STOP_S = 5.0


class SimLoop:
    """One event loop on simulated time with an in-memory network, and a daemon on it: what a
    test's peers and pilots run on (`SimStack`, `tests.support.sim_daemon.SimDaemon`)."""

    task_error: type[Exception] = StackError  # what a crashed task of the loop is raised as

    def __init__(self, latency_s: float = 0.0) -> None:
        """``latency_s``: every datagram's delay on the memory network (simulated time)."""
        self.loop = VirtualTimeLoop()
        self.network = MemoryNetwork(latency_s, loop=self.loop)
        self.daemon: Daemon | None = None
        self._wake = asyncio.Event()
        self._tasks: list[asyncio.Task[None]] = []

    def now(self) -> float:
        """Simulated time, s (the daemon's clock and the loop's)."""
        return self.loop.time()

    def wake(self) -> None:
        """A datagram reached a test's peer: a waiting condition is looked at now."""
        self._wake.set()

    def _run(self, awaitable: Awaitable[_T]) -> _T:
        result = self.loop.run_until_complete(awaitable)
        for task in self._tasks:  # a crashed daemon or simulator fails the test here
            if task.done() and not task.cancelled() and task.exception() is not None:
                raise self.task_error(f"task {task.get_name()} ended") from task.exception()
        return result

    async def _until(self, condition: Callable[[], bool], timeout_s: float) -> bool:
        deadline = self.loop.time() + timeout_s
        while not condition():
            left = deadline - self.loop.time()
            if left <= 0.0:
                return False
            self._wake.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), min(left, _POLL_S))
        return True

    def run_until(self, condition: Callable[[], bool], timeout_s: float) -> bool:
        """Run until `condition()` holds (True) or `timeout_s` of simulated time passed
        (False)."""
        return self._run(self._until(condition, timeout_s))

    def run_for(self, duration_s: float) -> None:
        """Run for `duration_s` of simulated time."""
        self._run(asyncio.sleep(duration_s))

    def status(self) -> dict[str, Any]:
        """The daemon's status as its status file would hold it now (JSON types; {} before
        the daemon is built)."""
        if self.daemon is None:
            return {}
        data: dict[str, Any] = json.loads(json.dumps(self.daemon.status()))
        return data


class SimStack(SimLoop):
    """Simulator + daemon in one event loop on simulated time; `start()`, then `stop()`."""

    def __init__(self, options: StackOptions, work_dir: Path, *, latency_s: float = 0.0) -> None:
        """``latency_s``: every datagram's delay on the memory network (simulated time)."""
        super().__init__(latency_s)
        self.options = options
        self.layout = LoopbackStack(options, work_dir)  # its configs and files, not processes
        self.autopilot: SimAutopilot | None = None
        self.gcs_address: tuple[str, int] = ("127.0.0.1", _GCS_PORT)
        self.sim_address: tuple[str, int] = ("127.0.0.1", _SIM_PORT)
        self.peers: list[SimPeer] = []
        self._sim_stop = asyncio.Event()
        self._stopped = False

    @property
    def daemon_config_path(self) -> Path:
        """The daemon YAML the stack wrote (and loaded)."""
        return self.layout.daemon_config_path

    # ------------------------------------------------------------------ lifecycle

    def _sim_options(self) -> AutopilotOptions:
        o = self.options
        return AutopilotOptions(
            listen=f"udpin:127.0.0.1:{_SIM_PORT}", flavour=o.flavour, lockstep=o.lockstep,
            speed=o.sim_speed, telemetry_rate_hz=o.sim_telemetry_rate_hz,
            override_timeout_s=o.sim_override_timeout_s)

    def start(self, timeout_s: float = 20.0) -> SimStack:
        """Write and load the configs, open the simulator and the daemon, start them.

        Raises:
            StackError: the daemon's links did not open, or no preflight result in time.
            ConfigError, SimConfigError: a config the loaders refuse (as `rovalloc` would).
        """
        layout = self.layout
        layout.work_dir.mkdir(parents=True, exist_ok=True)
        layout.daemon_config_path.write_text(
            yaml.safe_dump(layout.daemon_config(), sort_keys=False))
        layout.sim_config_path.write_text(yaml.safe_dump(layout.sim_config(), sort_keys=False))
        sim_config = load_sim_config(layout.sim_config_path)
        if self.options.sim_telemetry_rate_hz is not None:
            timing = dataclasses.replace(sim_config.timing,
                                         telemetry_rate_hz=self.options.sim_telemetry_rate_hz)
            check_rates(timing, "stack options", "sim_telemetry_rate_hz")
        self.autopilot = self._run(
            SimAutopilot.open(sim_config, self._sim_options(), network=self.network))
        self.sim_address = self.autopilot.local_address

        config = load_service_config(layout.daemon_config_path)
        links = dataclasses.replace(
            config.links,
            gcs=parse_link_url(f"udpin:127.0.0.1:{_GCS_PORT}", "stack", "gcs"),
            autopilot=parse_link_url(f"udpout:127.0.0.1:{self.sim_address[1]}", "stack",
                                     "autopilot"))
        config = config.replace(links=links)
        vehicle = load_vehicle(config.vehicle_path)
        registry = ParameterRegistry(build_specs(config, vehicle), config.parameters.file,
                                     validator=make_validator(vehicle))
        self.daemon = Daemon(config, vehicle, registry, clock=self.loop.time,
                             network=self.network)
        self._tasks = [
            self.loop.create_task(self.autopilot.run(self._sim_stop), name="simulator"),
            self.loop.create_task(self.daemon.run(), name="daemon"),
        ]
        daemon = self.daemon
        if not self.run_until(lambda: daemon.gcs is not None, 1.0):
            raise StackError("the daemon's links did not open")
        assert daemon.gcs is not None
        self.gcs_address = daemon.gcs.local_address
        if self.options.wait_preflight:
            self.wait_preflight(timeout_s)
        return self

    def wait_preflight(self, timeout_s: float = 10.0) -> dict[str, Any]:
        """Run until the daemon's preflight has a result (passed or refused); that status."""
        def done() -> bool:
            return self.status().get("preflight", {}).get("state") in ("passed", "refused")
        if not self.run_until(done, timeout_s):
            raise StackError(f"no preflight result within {timeout_s:.0f} s of simulated time")
        return self.status()

    def peer(self, *, system: int, component: int, remote: tuple[str, int]) -> SimPeer:
        """A pymavlink peer of this stack (a ground station, or a direct peer of the sim)."""
        peer = SimPeer(self, system=system, component=component, remote=remote)
        self.peers.append(peer)
        return peer

    def pilot(self, peer: SimPeer, rate_hz: float = 20.0) -> SimPilot:
        """A ground station's MANUAL_CONTROL stream from `peer` while the stack runs (enter it:
        `with stack.pilot(gcs) as pilot: ...`)."""
        return SimPilot(self, peer, rate_hz)

    def stop(self) -> None:
        """The daemon first (neutral), then the simulator; close the loop. Idempotent."""
        if self._stopped:
            return
        self._stopped = True
        try:
            if self.daemon is not None and len(self._tasks) > 1:
                self.daemon.request_stop()
                self.loop.run_until_complete(asyncio.wait({self._tasks[1]}, timeout=_STOP_S))
            self._sim_stop.set()
            if self._tasks:
                self.loop.run_until_complete(asyncio.wait({self._tasks[0]}, timeout=_STOP_S))
            for task in self._tasks:
                task.cancel()
            self.loop.run_until_complete(asyncio.sleep(0))
        finally:
            for peer in self.peers:
                peer.close()
            if self.autopilot is not None:
                self.autopilot.close()
            self.loop.close()
            gc.unfreeze()  # the daemon froze what it had built at start: let a test's go

    def __enter__(self) -> SimStack:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


class SimPeer(MavPeer):
    """A `MavPeer` on the stack's memory network, its timeouts on the stack's clock."""

    def __init__(self, stack: SimLoop, *, system: int, component: int,
                 remote: tuple[str, int] | None = None, signing_key: bytes | None = None,
                 link_id: int = 0) -> None:
        self._stack = stack
        self._inbox: deque[tuple[bytes, tuple[str, int]]] = deque()
        self._socket = stack.network.open("127.0.0.1", 0, connect=False, sink=self._arrived,
                                          on_error=lambda exc: None)
        self.port = self._socket.local_address[1]
        self._init_codec(system, component, remote, signing_key, link_id)

    def _arrived(self, data: bytes, addr: Any, rx_time_s: float) -> None:
        self._inbox.append((data, (str(addr[0]), int(addr[1]))))
        self._stack.wake()

    def now(self) -> float:
        """The stack's simulated time."""
        return self._stack.now()

    def close(self) -> None:
        """Unbind from the memory network."""
        self._socket.close()

    def send(self, msg: Any) -> bytes:
        """Encode `msg` with this peer's ids and send it; returns the frame."""
        frame: bytes = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self._socket.sendto(frame, self._target())
        return frame

    def send_bytes(self, data: bytes) -> None:
        """Send one raw datagram."""
        self._socket.sendto(data, self._target())

    def read_stamped(self, timeout_s: float) -> tuple[float, list[Any]]:
        """The next datagram's messages, stamped with the simulated time they were read."""
        msgs = self._read(timeout_s)
        return self.now(), msgs

    def _read(self, timeout_s: float) -> list[Any]:
        if not self._inbox:
            self._stack.run_until(lambda: bool(self._inbox), max(timeout_s, 0.001))
        if not self._inbox:
            return []
        data, addr = self._inbox.popleft()
        return self._parse(data, addr)

    def discard_queued(self) -> int:
        """Discard every datagram already delivered, without running the stack; how many."""
        dropped = len(self._inbox)
        self._inbox.clear()
        return dropped


class SimPilot:
    """MANUAL_CONTROL at `rate_hz` of simulated time from a task on the stack's loop, sticks and
    the 32 buttons settable (as `tests.support.harness.Pilot`, whose thread keeps wall time)."""

    def __init__(self, stack: SimLoop, peer: SimPeer, rate_hz: float) -> None:
        self.stack = stack
        self.peer = peer
        self.rate_hz = rate_hz
        self.x = 0
        self.buttons = 0
        self.sent = 0
        self._task: asyncio.Task[None] | None = None

    async def _run(self) -> None:
        period_s = 1.0 / self.rate_hz
        while True:
            buttons = self.buttons
            self.peer.send(self.peer.mav.manual_control_encode(
                1, self.x, 0, 500, 0, buttons & 0xFFFF, buttons >> 16 & 0xFFFF))
            self.sent += 1
            await asyncio.sleep(period_s)

    def __enter__(self) -> SimPilot:
        self._task = self.stack.loop.create_task(self._run(), name="pilot")
        return self

    def __exit__(self, *exc: object) -> None:
        if self._task is not None:
            self._task.cancel()
            self._task = None
