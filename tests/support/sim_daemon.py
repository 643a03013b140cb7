"""The daemon in this process on simulated time, against an ArduSub stand-in on the same loop.

`SimDaemon` is what the real-process fixtures (`tests.support.daemon_fixtures`: `start`,
`autopilot`, `gcs_for`) give a test, in one `VirtualTimeLoop` over a `MemoryNetwork`: the same
daemon configuration (`tests.support.procs.write_daemon_config`, deep-merged over `BASE_CONFIG`),
loaded by the same loaders as ``rovalloc run``, a `Daemon` given the loop's clock; `SimArduSub`
answers its preflight as `FakeArduSub` does (the same `ArduSubBehaviour`), heartbeats every
``heartbeat_s`` of simulated time and records every RC_CHANNELS_OVERRIDE with its arrival time
(`outputs`); ground stations are `SimPeer`s, a pilot's stream a `SimPilot`, the autopilot's
sensors a `SimSensorFeed`. The loop runs only while a test waits (`recv`, `collect`, `run_for`,
`run_until`, `wait_status`), as fast as the machine computes, so a rate, a ramp or a timeout is
measured on the daemon's own clock: exact, and the same on a loaded machine as on an idle one.

What is not here is the operating system (a process, signals, sockets, the status file): the
suite in tests/integration keeps proving that wiring with the real process. As in `SimStack`
(`tests.support.simstack`), whose `SimPeer` and `SimPilot` take this harness as their stack
(`network`, `loop`, `now`, `wake`, `run_until`).

Typical use (the ``sim`` fixture of tests/service/conftest.py is an unstarted `SimDaemon`)::

    def test_something(sim: SimDaemon) -> None:
        sim.start({"arming": {"start_armed": True}})
        gcs = sim.gcs()
        manual_control(gcs, x=600)
        assert sim.autopilot.recv("RC_CHANNELS_OVERRIDE", 1.0) is not None
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import gc
import itertools
import logging
from collections import deque
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from pymavlink.dialects.v20 import common as mavlink2

from allocator import Vehicle, load_vehicle
from service.config.daemon_config import ServiceConfig, load_service_config, parse_link_url
from service.daemon.daemon import Daemon
from service.params.registry import ParameterRegistry
from service.params.table import build_specs, make_validator
from tests.support.fake_autopilot import SENSOR_PERIOD_S, ArduSubBehaviour, sensor_messages
from tests.support.procs import thruster_pwm, write_daemon_config
from tests.support.simstack import SimLoop, SimPeer, SimPilot

__all__ = ["GCS_COMPONENT", "GCS_SYSTEM", "OutputLog", "SimArduSub", "SimDaemon",
           "SimSensorFeed"]

_T = TypeVar("_T")
GCS_SYSTEM = 255
GCS_COMPONENT = 190
_GCS_PORT = 14550
_POLL_S = 0.01  # a condition that no datagram announces is looked at this often (sim time)
_STOP_S = 5.0
_LOGGERS = ("service", "mavlink_bridge")


class SimDaemonError(AssertionError):
    """The simulated daemon did not do what the harness waited for (fails the test)."""


@dataclasses.dataclass
class OutputLog:
    """The thruster PWMs of every RC_CHANNELS_OVERRIDE received, with its arrival time (s of
    simulated time); the surface of `tests.support.harness.OutputRecorder`."""

    samples: list[tuple[float, tuple[int, ...]]] = dataclasses.field(default_factory=list)

    def between(self, t0: float, t1: float) -> list[tuple[float, tuple[int, ...]]]:
        """Samples received in [t0, t1]."""
        return [s for s in self.samples if t0 <= s[0] <= t1]

    def rate_hz(self, t0: float, t1: float) -> float:
        """Mean output rate in [t0, t1]."""
        return len(self.between(t0, t1)) / (t1 - t0)

    def max_gap_s(self, t0: float, t1: float) -> float:
        """The longest silence between outputs in [t0, t1] (edges included)."""
        times = [t0, *(s[0] for s in self.between(t0, t1)), t1]
        return max(b - a for a, b in itertools.pairwise(times))


class SimArduSub(ArduSubBehaviour, SimPeer):
    """`FakeArduSub` on the harness's loop: the same answers, its heartbeat a loop task."""

    def __init__(self, harness: SimDaemon, params: dict[str, float] | None = None, *,
                 heartbeat_s: float = 0.5,
                 arm_result: int = mavlink2.MAV_RESULT_ACCEPTED) -> None:
        self._messages: deque[Any] = deque()
        self._init_ardusub(params, heartbeat_s, arm_result)
        SimPeer.__init__(self, harness, system=1, component=1)
        self.outputs = OutputLog()
        # called with every message received while alive, after ArduSub's own answer
        self.also_answer: Callable[[Any], None] | None = None

    def _arrived(self, data: bytes, addr: Any, rx_time_s: float) -> None:
        for msg in self._parse(data, (str(addr[0]), int(addr[1]))):
            if self.alive:
                self._answer(msg)
                if self.also_answer is not None:
                    self.also_answer(msg)
            if msg.get_type() == "RC_CHANNELS_OVERRIDE":
                self.outputs.samples.append((rx_time_s, tuple(thruster_pwm(msg))))
            self._messages.append(msg)
        self._stack.wake()

    def send(self, msg: Any) -> bytes:
        """Encode and send; counted in `sent`."""
        frame = SimPeer.send(self, msg)
        self.sent += 1
        return frame

    def _read(self, timeout_s: float) -> list[Any]:
        if not self._messages:
            self._stack.run_until(lambda: bool(self._messages), max(timeout_s, 0.001))
        return [self._messages.popleft()] if self._messages else []

    def discard_queued(self) -> int:
        """Discard every message already received, without running the loop; how many."""
        dropped = len(self._messages)
        self._messages.clear()
        return dropped

    async def beat(self) -> None:
        """HEARTBEAT every `heartbeat_s` to whoever last sent to it, while `alive` (a task)."""
        while True:
            if self.alive and (self.remote or self.last_sender):
                self.send(self.heartbeat_message())
                await asyncio.sleep(self.heartbeat_s)
            else:
                await asyncio.sleep(_POLL_S)


class SimSensorFeed:
    """`SensorFeed` as a task of the harness's loop: ATTITUDE and SCALED_PRESSURE2 (2 m) at 25 Hz
    of simulated time while entered (``with sim.sensors() as feed:``); `depth_on`,
    `roll_rocking_rad`, `roll_rocking_hz` as there."""

    def __init__(self, harness: SimDaemon) -> None:
        self.harness = harness
        self.depth_on = True
        self.roll_rocking_rad = 0.0
        self.roll_rocking_hz = 3.0
        self._task: asyncio.Task[None] | None = None

    async def _run(self) -> None:
        t0 = self.harness.now()
        while True:
            await asyncio.sleep(SENSOR_PERIOD_S)
            for msg in sensor_messages(self.harness.now() - t0, depth_on=self.depth_on,
                                       roll_rocking_rad=self.roll_rocking_rad,
                                       roll_rocking_hz=self.roll_rocking_hz):
                self.harness.autopilot.send(msg)

    def __enter__(self) -> SimSensorFeed:
        self._task = self.harness.loop.create_task(self._run(), name="sensors")
        return self

    def __exit__(self, *exc: object) -> None:
        if self._task is not None:
            self._task.cancel()
            self._task = None


class _Records(logging.Handler):
    """The daemon's log lines, as its process would write them to stderr (level and up)."""

    def __init__(self) -> None:
        super().__init__()
        self.lines: list[str] = []
        self.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))

    def emit(self, record: logging.LogRecord) -> None:
        self.lines.append(self.format(record))


class SimDaemon(SimLoop):
    """The daemon and an ArduSub stand-in in one loop on simulated time; `start()`, `stop()`."""

    task_error = SimDaemonError

    def __init__(self, work_dir: Path, *, params: dict[str, float] | None = None,
                 heartbeat_s: float = 0.5, arm_result: int = mavlink2.MAV_RESULT_ACCEPTED,
                 latency_s: float = 0.0) -> None:
        """``params``, ``heartbeat_s``, ``arm_result``: the autopilot's, as `FakeArduSub`'s;
        ``latency_s``: every datagram's delay on the memory network (simulated time)."""
        super().__init__(latency_s)
        self.work_dir = work_dir
        self.autopilot = SimArduSub(self, params, heartbeat_s=heartbeat_s, arm_result=arm_result)
        self.config: ServiceConfig | None = None
        self.config_path: Path | None = None
        self.vehicle: Vehicle | None = None
        self.gcs_address: tuple[str, int] = ("127.0.0.1", _GCS_PORT)
        self.peers: list[SimPeer] = [self.autopilot]
        self._records = _Records()
        self._levels: dict[str, int] = {}
        self._stopped = False

    # ------------------------------------------------------------------ lifecycle

    def start(self, config: dict[str, Any] | None = None, timeout_s: float = 20.0) -> SimDaemon:
        """Write `config` over `BASE_CONFIG` as the process fixtures do, load it, start the daemon
        (links: the ground station on the memory network, the autopilot to `autopilot`); with
        ``arming.start_armed``, run until it armed (after the preflight), as `start` does.

        Raises:
            SimDaemonError: the links did not open, or no arming, within `timeout_s`.
            ConfigError: a config the loader refuses (as ``rovalloc run`` would).
        """
        self.config_path = write_daemon_config(self.work_dir, config)
        loaded = load_service_config(self.config_path)
        links = dataclasses.replace(
            loaded.links,
            gcs=parse_link_url(f"udpin:127.0.0.1:{_GCS_PORT}", "sim", "gcs"),
            autopilot=parse_link_url(f"udpout:127.0.0.1:{self.autopilot.port}", "sim",
                                     "autopilot"))
        self.config = loaded = loaded.replace(links=links)
        self.vehicle = vehicle = load_vehicle(loaded.vehicle_path)
        registry = ParameterRegistry(build_specs(loaded, vehicle), loaded.parameters.file,
                                     validator=make_validator(vehicle))
        self._capture_logs(loaded.log_level)
        self.daemon = daemon = Daemon(loaded, vehicle, registry, clock=self.loop.time,
                                      network=self.network)
        self._tasks = [
            self.loop.create_task(self.autopilot.beat(), name="ardusub-heartbeat"),
            self.loop.create_task(daemon.run(), name="daemon"),
        ]
        if not self.run_until(lambda: daemon.gcs is not None, 1.0):
            raise SimDaemonError("the daemon's links did not open")
        assert daemon.gcs is not None
        self.gcs_address = daemon.gcs.local_address
        if (config or {}).get("arming", {}).get("start_armed"):
            self.wait_status(lambda s: s["armed"], timeout_s)
        return self

    def _capture_logs(self, level: str) -> None:
        for name in _LOGGERS:
            logger = logging.getLogger(name)
            self._levels[name] = logger.level
            logger.setLevel(level)
            logger.addHandler(self._records)

    def stop(self) -> None:
        """The daemon first (its neutral goodbye), then the stand-in; close the loop. Idempotent."""
        if self._stopped:
            return
        self._stopped = True
        try:
            if self.daemon is not None and len(self._tasks) > 1:
                self.daemon.request_stop()
                self.loop.run_until_complete(asyncio.wait({self._tasks[1]}, timeout=_STOP_S))
            for task in self._tasks:
                task.cancel()
            self.loop.run_until_complete(asyncio.sleep(0))
        finally:
            for peer in self.peers:
                peer.close()
            for name, level in self._levels.items():
                logging.getLogger(name).removeHandler(self._records)
                logging.getLogger(name).setLevel(level)
            self.loop.close()
            gc.unfreeze()  # the daemon froze what it had built at start: let a test's go

    def __enter__(self) -> SimDaemon:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ what a test reads

    def wait_status(self, predicate: Callable[[dict[str, Any]], bool],
                    timeout_s: float = 10.0) -> dict[str, Any]:
        """Run until `predicate(status)` holds; that status. SimDaemonError (an AssertionError)
        after `timeout_s` of simulated time, as `DaemonProcess.wait_status`."""
        found: list[dict[str, Any]] = [{}]

        def holds() -> bool:
            found[0] = self.status()
            return bool(found[0]) and predicate(found[0])
        if not self.run_until(holds, timeout_s):
            raise SimDaemonError(f"status condition not met; last status {found[0]}\n"
                                 f"{self.log_text()}")
        return found[0]

    def log_text(self) -> str:
        """The daemon's log so far (its loggers at the configured level), one record a line."""
        return "\n".join(self._records.lines)

    # ------------------------------------------------------------------ peers

    def gcs(self, system: int = GCS_SYSTEM, *, hello: bool = True) -> SimPeer:
        """A ground station (component 190) to the daemon's GCS link that said hello (a
        HEARTBEAT), as the `gcs_for` fixture."""
        peer = SimPeer(self, system=system, component=GCS_COMPONENT,
                       remote=self.gcs_address)
        self.peers.append(peer)
        if hello:
            peer.send(peer.mav.heartbeat_encode(6, 8, 0, 0, 4))  # MAV_TYPE_GCS, AUTOPILOT_INVALID
        return peer

    def pilot(self, peer: SimPeer, rate_hz: float = 20.0, x: int = 0) -> SimPilot:
        """MANUAL_CONTROL from `peer` at `rate_hz` of simulated time while entered."""
        pilot = SimPilot(self, peer, rate_hz)
        pilot.x = x
        return pilot

    def sensors(self) -> SimSensorFeed:
        """The autopilot's ATTITUDE and SCALED_PRESSURE2 at 25 Hz while entered."""
        return SimSensorFeed(self)

    @contextlib.contextmanager
    def every(self, period_s: float, action: Callable[[], None]) -> Iterator[None]:
        """`action()` every `period_s` of simulated time (first after one period) while entered."""
        async def repeat() -> None:
            while True:
                await asyncio.sleep(period_s)
                action()
        task = self.loop.create_task(repeat(), name="every")
        try:
            yield
        finally:
            task.cancel()
