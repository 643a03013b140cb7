"""The loopback stack of `rovalloc demo`: simulator and daemon as separate processes on 127.0.0.1.

`LoopbackStack(options, work_dir).start()` writes a simulation config and a daemon config into
`work_dir`, starts ``python -m simulator`` on a free UDP port and ``python -m service.cli.main run``
with its autopilot link pointed at it and its ground-station link on an OS-chosen port (read
back from the daemon's status file). `stop()` ends them in the order that leaves the thrusters
neutral: the daemon first (SIGTERM or SIGINT: it commands neutral on the way out), then the
simulator. The end-to-end tests start the same stack.

Both children run in their own session, so a Ctrl-C at the terminal reaches only the demo,
which then stops them in that order instead of racing them.

The simulator is as strict as ArduSub, so its ArduSub flavour is set up the way a real ArduSub
must be for the daemon's output mode, with the least change to a stock ArduSub (written into the
simulation config's `autopilot`; `StackOptions.sim_params` adds to the parameters):

- `script` (the default): `SCR_ENABLE = 1` and our script installed (the simulator models its
  contract); `SERVOn_FUNCTION` stay Motor1..6, `MAV_GCS_SYSID` stays 255; `RVA_FALLBACK` as the
  daemon's `autopilot.fallback`.
- `rc_override`: the passthrough set-up, `SERVOn_FUNCTION` of each thruster's output = RCIN of the
  RC channel the daemon sends it on (RC 9.. by default: RCIN9..); `MAV_GCS_SYSID` stays 255 and
  the daemon sends as that id (`output.source_system: auto`).
- `servo`: the thruster outputs Disabled (0), free for DO_SET_SERVO.
"""

from __future__ import annotations

import copy
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import IO, Any

import yaml

from allocator import Feasibility, load_vehicle
from allocator.yaml_loading import ConfigFileError, load_yaml_file
from mavlink_bridge import mavlink2
from service.config.daemon_config import Fallback, OutputMode
from service.data import shipped_file
from service.errors import ServiceError
from simulator.telemetry import Flavour

__all__ = [
    "DEFAULT_SIM_CONFIG",
    "DEFAULT_VEHICLE",
    "LoopbackStack",
    "StackError",
    "StackOptions",
    "child_env",
    "daemon_command",
    "end_process",
    "free_udp_port",
    "merge_config",
    "read_status",
]

_PROBE_COMPONENT = 26  # the readiness probe's MAVLink component id

DEFAULT_SIM_CONFIG = shipped_file("sim_bluerov2.yaml")
DEFAULT_VEHICLE = shipped_file("bluerov2.yaml")
# the children import the same packages as the demo, from wherever they are (source tree or
# site-packages), whatever the working directory
_IMPORT_ROOT = Path(__file__).resolve().parents[1]
_STOP_TIMEOUT_S = 10.0


class StackError(ServiceError):
    """A process of the stack could not be started; the message carries its log tail."""


@dataclass(frozen=True)
class StackOptions:
    """What to start. Times are wall-clock seconds unless the name says simulation time."""

    vehicle_path: Path
    sim_config_path: Path = DEFAULT_SIM_CONFIG
    output_mode: OutputMode = OutputMode.SCRIPT
    feasibility: Feasibility = Feasibility.EXACT
    flavour: Flavour = Flavour.ARDUPILOT
    lockstep: bool = False
    sim_speed: float = 1.0
    sim_telemetry_rate_hz: float | None = None  # None: the simulation config's rate
    sim_override_timeout_s: float | None = None  # simulation time; None: the config's
    failsafe_timeout_s: float = 1.0
    output_rate_hz: float = 50.0
    telemetry_rate_hz: float = 10.0
    start_armed: bool = False
    log_level: str = "WARNING"
    # deep-merged last into the daemon YAML (any key of config/daemon.yaml)
    daemon_overrides: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    # ArduSub flavour: autopilot parameters set after the output mode's set-up
    sim_params: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    # whether our rovalloc.lua is installed on the simulated ArduSub (it runs when SCR_ENABLE is
    # 1); None: in the script output mode only
    sim_script_installed: bool | None = None
    wait_preflight: bool = True  # start() returns once the daemon's preflight has a result


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago (bind to port 0, read, close)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
    return port


def merge_config(base: Mapping[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """`base` deep-merged with `extra` (mappings key by key, anything else replaced), copied."""
    out = copy.deepcopy(dict(base))
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = merge_config(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def daemon_command(config_path: Path, autopilot_port: int, status_path: Path) -> list[str]:
    """The daemon's command line: the ground-station link on a port the OS chooses (read it
    back from the status file, `read_status`), the autopilot link to 127.0.0.1:`autopilot_port`."""
    return [sys.executable, "-m", "service.cli.main", "run",
            "--config", str(config_path), "--gcs", "udpin:127.0.0.1:0",
            "--autopilot", f"udpout:127.0.0.1:{autopilot_port}",
            "--status-file", str(status_path)]


def child_env() -> dict[str, str]:
    """The environment of a child process of the stack: unbuffered, this tree importable."""
    path = os.pathsep.join(p for p in (str(_IMPORT_ROOT), os.environ.get("PYTHONPATH")) if p)
    return {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": path}


def end_process(proc: subprocess.Popen[bytes] | None, sig: signal.Signals,
                timeout_s: float) -> int | None:
    """Signal `proc` (when still running) and wait; SIGKILL after `timeout_s`. Its exit status
    (None: no process)."""
    if proc is None:
        return None
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()  # it ignored the signal: do not leave it behind
            proc.wait(5.0)
    return proc.returncode


def read_status(path: Path) -> dict[str, Any]:
    """The daemon's latest status JSON ({} before the first write, or when unreadable)."""
    try:
        data: dict[str, Any] = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data


class LoopbackStack:
    """Simulator + daemon processes; `start()`, then `stop()` (or use it as a context manager)."""

    def __init__(self, options: StackOptions, work_dir: Path) -> None:
        self.options = options
        self.work_dir = work_dir = work_dir.resolve()
        self.vehicle_path = options.vehicle_path.resolve()
        self.sim_port = 0
        self.gcs_address: tuple[str, int] = ("127.0.0.1", 0)
        self.sim: subprocess.Popen[bytes] | None = None
        self.daemon: subprocess.Popen[bytes] | None = None
        self.sim_log = work_dir / "sim.log"
        self.daemon_log = work_dir / "daemon.log"
        self.status_path = work_dir / "status.json"
        self.daemon_config_path = work_dir / "daemon.yaml"
        self.sim_config_path = work_dir / "sim.yaml"
        self.daemon_exit: int | None = None
        self.sim_exit: int | None = None
        self._logs: list[IO[bytes]] = []

    # ------------------------------------------------------------------ configs

    def daemon_config(self) -> dict[str, Any]:
        """The daemon YAML as a dict (links are given on the command line)."""
        o = self.options
        base: dict[str, Any] = {
            "vehicle": str(self.vehicle_path),
            "identity": {"system_id": 1, "component_id": 191},
            # full authority (ArduSub's gain starts at 0.5): the scripted sticks reach saturation
            "pilot": {"gcs_system_ids": [255], "gain": {"default": 1.0}},
            "allocation": {"feasibility": o.feasibility.value, "distribution": "min_norm"},
            "output": {"mode": o.output_mode.value, "rate_hz": o.output_rate_hz},
            "failsafe": {"timeout_s": o.failsafe_timeout_s},
            "arming": {"start_armed": o.start_armed},
            "parameters": {"file": None},
            "telemetry": {"rate_hz": o.telemetry_rate_hz, "status_file": str(self.status_path)},
            "log_level": o.log_level,
        }
        return merge_config(base, o.daemon_overrides)

    def sim_params(self) -> dict[str, float]:
        """The ArduSub parameters that let the daemon's commands reach the thrusters in its
        output mode (see the module docstring), then `StackOptions.sim_params`."""
        if self.options.flavour is not Flavour.ARDUPILOT:
            return {}
        daemon = self.daemon_config()
        output = daemon["output"]
        mode = OutputMode(output["mode"])
        outputs = [t.channel for t in load_vehicle(self.vehicle_path).thrusters]
        channels = output.get("channels")
        if channels and mode is not OutputMode.RC_OVERRIDE:  # the channels are the outputs
            outputs = list(channels)
        params: dict[str, float] = {}
        if mode is OutputMode.SCRIPT:
            fallback = Fallback(daemon.get("autopilot", {}).get("fallback", "neutral"))
            params = {"SCR_ENABLE": 1, "RVA_FALLBACK": fallback.script_value}
        elif mode is OutputMode.RC_OVERRIDE:
            rc_channels = list(channels or range(9, 9 + len(outputs)))
            for out, rc in zip(outputs, rc_channels, strict=False):
                params[f"SERVO{out}_FUNCTION"] = 50 + rc  # RCIN1 = 51
        elif mode is OutputMode.SERVO:
            params = {f"SERVO{out}_FUNCTION": 0 for out in outputs}  # Disabled
        params.update(self.options.sim_params)
        return params

    def sim_config(self) -> dict[str, Any]:
        """The simulation config, with its vehicle replaced by the one the daemon allocates for
        and the ArduSub set-up of :meth:`sim_params` added to its ``autopilot.params``."""
        try:
            raw = load_yaml_file(self.options.sim_config_path)
        except ConfigFileError as exc:
            raise StackError(str(exc)) from exc
        if not isinstance(raw, dict):
            raise StackError(f"{self.options.sim_config_path}: not a mapping")
        raw["vehicle"] = str(self.vehicle_path)
        params = self.sim_params()
        if params:
            autopilot = raw.setdefault("autopilot", {})
            autopilot["params"] = {**(autopilot.get("params") or {}), **params}
        installed = self.options.sim_script_installed
        if installed is None:
            installed = self.options.output_mode is OutputMode.SCRIPT
        if installed:
            raw.setdefault("autopilot", {})["script"] = True
        return raw

    # ------------------------------------------------------------------ processes

    def _spawn(self, argv: list[str], log_path: Path) -> subprocess.Popen[bytes]:
        log = log_path.open("ab")
        self._logs.append(log)
        return subprocess.Popen(
            argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
            cwd=self.work_dir, start_new_session=True, env=self._child_env(),
        )

    @staticmethod
    def _child_env() -> dict[str, str]:
        return child_env()

    def sim_argv(self) -> list[str]:
        """The simulator's command line."""
        o = self.options
        argv = [sys.executable, "-m", "simulator", "--sim-config", str(self.sim_config_path),
                "--listen", f"udpin:127.0.0.1:{self.sim_port}", "--flavour", o.flavour.value,
                "--speed", repr(o.sim_speed), "--log-level", o.log_level]
        if o.lockstep:
            argv.append("--lockstep")
        if o.sim_telemetry_rate_hz is not None:
            argv += ["--telemetry-rate", repr(o.sim_telemetry_rate_hz)]
        if o.sim_override_timeout_s is not None:
            argv += ["--override-timeout", repr(o.sim_override_timeout_s)]
        return argv

    def daemon_argv(self) -> list[str]:
        """The daemon's command line."""
        return daemon_command(self.daemon_config_path, self.sim_port, self.status_path)

    def start(self, timeout_s: float = 20.0) -> LoopbackStack:
        """Write the configs, start both processes, wait for the daemon's GCS port.

        Raises:
            StackError: a process exited or the daemon did not report its port in time
                (both are stopped first; the message has the log tail).
        """
        self.work_dir.mkdir(parents=True, exist_ok=True)
        self.daemon_config_path.write_text(yaml.safe_dump(self.daemon_config(), sort_keys=False))
        self.sim_config_path.write_text(yaml.safe_dump(self.sim_config(), sort_keys=False))
        self.status_path.unlink(missing_ok=True)
        self.sim_port = free_udp_port()
        try:
            self.sim = self._spawn(self.sim_argv(), self.sim_log)
            deadline = time.monotonic() + timeout_s
            # the simulator answers only peers it has heard, and a hello sent before it has
            # bound its port is lost: start the daemon once the simulator is answering
            self._wait_sim_answers(deadline)
            self.daemon = self._spawn(self.daemon_argv(), self.daemon_log)
            self._wait_ready(max(deadline - time.monotonic(), 1.0))
            if self.options.wait_preflight:
                self.wait_preflight(max(deadline - time.monotonic(), 1.0))
        except BaseException:
            self.stop()
            raise
        return self

    def _wait_sim_answers(self, deadline: float) -> None:
        mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=_PROBE_COMPONENT)
        hello = mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID,
                                     0, 0, mavlink2.MAV_STATE_ACTIVE).pack(mav)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind(("127.0.0.1", 0))
            sock.settimeout(0.2)
            while time.monotonic() < deadline:
                if self.sim is not None and self.sim.poll() is not None:
                    raise StackError(f"simulator exited with status {self.sim.returncode}:\n"
                                     f"{self.log_tail(self.sim_log)}")
                try:
                    sock.sendto(hello, self.sim_address)
                    if sock.recv(65535):
                        return
                except OSError:  # not bound yet (refused) or nothing within the poll
                    continue
        raise StackError(f"simulator did not answer on port {self.sim_port}:\n"
                         f"{self.log_tail(self.sim_log)}")

    def _wait_ready(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for name, proc, log in (("simulator", self.sim, self.sim_log),
                                    ("daemon", self.daemon, self.daemon_log)):
                if proc is not None and proc.poll() is not None:
                    raise StackError(f"{name} exited with status {proc.returncode}:\n"
                                     f"{self.log_tail(log)}")
            status = self.status()
            address = status.get("links", {}).get("gcs", {}).get("local_address")
            if address:
                self.gcs_address = (str(address[0]), int(address[1]))
                return
            time.sleep(0.05)
        raise StackError(f"daemon did not report its GCS port within {timeout_s:.0f} s:\n"
                         f"{self.log_tail(self.daemon_log)}")

    def wait_preflight(self, timeout_s: float = 10.0) -> dict[str, Any]:
        """Wait until the daemon's autopilot preflight has a result (passed or refused: a
        refused set-up is a result too); returns that status.

        Raises:
            StackError: no result in time (with the daemon's log tail).
        """
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            status = self.status()
            if status.get("preflight", {}).get("state") in ("passed", "refused"):
                return status
            time.sleep(0.05)
        raise StackError(f"the daemon's autopilot preflight gave no result within "
                         f"{timeout_s:.0f} s:\n{self.log_tail(self.daemon_log)}")

    @property
    def sim_address(self) -> tuple[str, int]:
        """Where the simulator listens."""
        return ("127.0.0.1", self.sim_port)

    def status(self) -> dict[str, Any]:
        """The daemon's latest status JSON ({} before the first write)."""
        return read_status(self.status_path)

    @staticmethod
    def log_tail(path: Path, lines: int = 20) -> str:
        """The last lines of a process log."""
        try:
            return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""

    @staticmethod
    def _end(proc: subprocess.Popen[bytes] | None, sig: signal.Signals,
             timeout_s: float) -> int | None:
        return end_process(proc, sig, timeout_s)

    def stop_daemon(self, sig: signal.Signals = signal.SIGTERM,
                    timeout_s: float = _STOP_TIMEOUT_S) -> int | None:
        """Signal the daemon (it commands neutral, then exits); returns its exit status."""
        self.daemon_exit = self._end(self.daemon, sig, timeout_s)
        return self.daemon_exit

    def stop_sim(self, timeout_s: float = _STOP_TIMEOUT_S) -> int | None:
        """SIGTERM the simulator; returns its exit status."""
        self.sim_exit = self._end(self.sim, signal.SIGTERM, timeout_s)
        return self.sim_exit

    def stop(self) -> None:
        """Daemon first (neutral), then the simulator; close the logs. Idempotent."""
        self.stop_daemon()
        self.stop_sim()
        for log in self._logs:
            log.close()
        self._logs.clear()

    def __enter__(self) -> LoopbackStack:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
