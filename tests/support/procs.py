"""Helpers to run the real `rovalloc run` daemon process and talk to it over loopback UDP.

Everything binds 127.0.0.1 with OS-chosen ports, so tests can run in parallel with each other
and with a real daemon on the default ports.

Typical use (pytest puts the repository root on sys.path, so every suite imports it by its
full name)::

    from tests.support.procs import MavPeer, running_daemon

    def test_something(tmp_path):
        with MavPeer(system=1, component=1) as autopilot, running_daemon(
            tmp_path, autopilot_port=autopilot.port, config={"arming": {"start_armed": True}}
        ) as daemon, MavPeer(system=255, component=190, remote=daemon.gcs_address) as gcs:
            gcs.send(gcs.mav.manual_control_encode(1, 500, 0, 500, 0, 0))
            msg = autopilot.recv("RC_CHANNELS_OVERRIDE", timeout_s=5)
            ...

* `write_daemon_config(tmp_path, config)` writes a daemon YAML (deep-merged over
  `BASE_CONFIG`: the shipped `config/bluerov2.yaml`, deadzone 0, pilot gain 1 (full stick is
  the full-stick wrench), failsafe 1 s) and returns it.
* `start_daemon(...)` launches ``python -m service.cli.main run --config F --gcs udpin:127.0.0.1:0
  --autopilot udpout:127.0.0.1:PORT --status-file S`` (`demo.stack.daemon_command`, the command
  line the demo's `LoopbackStack` starts too) and waits until the status file shows the bound
  GCS port (`DaemonProcess.gcs_address`). `running_daemon(...)` is the same as a context
  manager that always stops the process (SIGTERM, then SIGKILL) and closes its log.
* `DaemonProcess.status()` reads the status JSON (counters, state; see `service.daemon.status`);
  `wait_status(pred)` polls it; `stop()` sends SIGTERM and returns the exit status;
  `log_text()` is the daemon's stderr so far.
* `MavPeer` is a pymavlink MAVLink 2 peer on its own UDP socket: `send(msg)` encodes with its
  ids (and signing key, if any), `send_bytes()` sends raw datagrams, `recv(types, ...)` waits
  for a matching message, `collect(seconds)` gathers everything for a while. A peer without
  `remote` replies to whoever last sent to it (how an autopilot peer answers the daemon).
* `manual_control(peer, x, y, z, r)` sends the pilot's sticks; `expected_allocation(vehicle,
  tau)` is what the daemon should command for a wrench, computed through the public allocator
  API (an independent path from the daemon's own).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import struct
import subprocess
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml
from pymavlink.dialects.v20 import common as mavlink2

from allocator import Allocation, Allocator, Distribution, Feasibility, Vehicle
from demo.stack import daemon_command, merge_config, read_status

__all__ = [
    "BASE_CONFIG",
    "REPO_ROOT",
    "VEHICLE_FILE",
    "DaemonProcess",
    "MavPeer",
    "daemon_command",
    "expected_allocation",
    "manual_control",
    "running_daemon",
    "start_daemon",
    "statustexts",
    "thruster_pwm",
    "write_daemon_config",
]

REPO_ROOT = Path(__file__).resolve().parents[2]
VEHICLE_FILE = REPO_ROOT / "config" / "bluerov2.yaml"
BASE_CONFIG: dict[str, Any] = {
    "vehicle": str(VEHICLE_FILE),
    "pilot": {"deadzone": 0.0, "gain": {"default": 1.0}},
    "failsafe": {"timeout_s": 1.0},
    "telemetry": {"counters_log_s": 5.0},
    "log_level": "INFO",
}


def write_daemon_config(
    directory: Path, config: dict[str, Any] | None = None, name: str = "daemon.yaml"
) -> Path:
    """Write `BASE_CONFIG` deep-merged with `config` as YAML in `directory`; return its path."""
    path = directory / name
    path.write_text(yaml.safe_dump(merge_config(BASE_CONFIG, config or {}), sort_keys=False))
    return path


@dataclass
class DaemonProcess:
    """A running daemon started by `start_daemon`."""

    proc: subprocess.Popen[bytes]
    config_path: Path
    status_path: Path
    log_path: Path
    gcs_address: tuple[str, int] = ("127.0.0.1", 0)
    _log_file: IO[bytes] | None = field(default=None, repr=False)

    def status(self) -> dict[str, Any]:
        """The latest status JSON ({} before the first write)."""
        return read_status(self.status_path)

    def wait_status(
        self, predicate: Callable[[dict[str, Any]], bool], timeout_s: float = 10.0
    ) -> dict[str, Any]:
        """Poll the status file until `predicate(status)` holds; AssertionError on timeout."""
        deadline = time.monotonic() + timeout_s
        status: dict[str, Any] = {}
        while time.monotonic() < deadline:
            status = self.status()
            if status and predicate(status):
                return status
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f"status condition not met; last status {status}\n{self.log_text()}")

    def log_text(self) -> str:
        """The daemon's stderr so far."""
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    def stop(self, timeout_s: float = 10.0) -> int:
        """SIGTERM, wait up to `timeout_s`, SIGKILL if needed; returns the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        if self._log_file is not None:
            self._log_file.close()
            self._log_file = None
        return self.proc.returncode


def start_daemon(
    directory: Path,
    *,
    autopilot_port: int,
    config: dict[str, Any] | None = None,
    extra_args: Iterable[str] = (),
    timeout_s: float = 20.0,
    env: dict[str, str] | None = None,
) -> DaemonProcess:
    """Write a config, start the daemon, wait until its GCS port is known.

    Raises AssertionError (with the daemon's log) if it exits or stalls first.
    """
    config_path = write_daemon_config(directory, config)
    status_path = directory / "status.json"
    status_path.unlink(missing_ok=True)
    log_path = directory / f"daemon-{time.monotonic_ns()}.log"
    log_file = log_path.open("wb")
    argv = [*daemon_command(config_path, autopilot_port, status_path), *extra_args]
    proc = subprocess.Popen(
        argv,
        cwd=REPO_ROOT,
        stdout=log_file,
        stderr=subprocess.STDOUT,
        env={**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})},
    )
    daemon = DaemonProcess(proc, config_path, status_path, log_path, _log_file=log_file)
    try:
        status = daemon.wait_status(lambda s: "gcs" in s.get("links", {}), timeout_s)
    except AssertionError:
        daemon.stop()
        raise
    host, port = status["links"]["gcs"]["local_address"]
    daemon.gcs_address = (host, int(port))
    return daemon


@contextmanager
def running_daemon(directory: Path, **kwargs: Any) -> Iterator[DaemonProcess]:
    """`start_daemon` as a context manager that always stops the process."""
    daemon = start_daemon(directory, **kwargs)
    try:
        yield daemon
    finally:
        daemon.stop()


# Linux's SO_TIMESTAMPNS (the same number on x86 and the generic ABI of arm64): the kernel
# stamps each datagram with its receive time (the socket module does not name it)
_SO_TIMESTAMPNS = 35


def receive_stamped(sock: socket.socket) -> tuple[float, bytes, tuple[str, int]]:
    """One datagram from `sock` (its timeout applies) and when the kernel received it, on the
    monotonic clock; the time of the read where the kernel gives no stamp (not Linux)."""
    with contextlib.suppress(OSError):  # idempotent; not Linux: the read's time is the stamp
        sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
    data, ancillary, _, addr = sock.recvmsg(65535, 64)
    now_s, wall_s = time.monotonic(), time.time()
    for level, kind, payload in ancillary:
        if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and len(payload) >= 16:
            sec, nsec = struct.unpack_from("qq", payload)  # struct timespec, wall clock
            return now_s - max(0.0, wall_s - (sec + nsec * 1e-9)), data, addr
    return now_s, data, addr


class MavPeer:
    """A MAVLink 2 peer on a UDP socket bound to 127.0.0.1 (ground station or autopilot)."""

    def __init__(
        self,
        *,
        system: int,
        component: int,
        remote: tuple[str, int] | None = None,
        signing_key: bytes | None = None,
        link_id: int = 0,
    ) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port: int = self.sock.getsockname()[1]
        self._init_codec(system, component, remote, signing_key, link_id)

    def _init_codec(self, system: int, component: int, remote: tuple[str, int] | None,
                    signing_key: bytes | None, link_id: int) -> None:
        self.remote = remote
        self.last_sender: tuple[str, int] | None = None
        self.mav = mavlink2.MAVLink(None, srcSystem=system, srcComponent=component)
        self.mav.robust_parsing = True
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.link_id = link_id
            self.mav.signing.sign_outgoing = True
            # 10 µs units since 2015-01-01, as the MAVLink signing spec says
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 100_000)
        self._parser = mavlink2.MAVLink(None)
        self._parser.robust_parsing = True
        # one sender, one sequence counter: threads sending through the same peer (a pilot
        # thread and the test) take turns, so no two frames carry the same number
        self._send_lock = threading.Lock()

    def __enter__(self) -> MavPeer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()

    def now(self) -> float:
        """The clock the peer's timeouts are on (the simulated time of an in-process stack)."""
        return time.monotonic()

    def _target(self) -> tuple[str, int]:
        target = self.remote or self.last_sender
        if target is None:
            raise AssertionError("peer has nobody to send to yet")
        return target

    def send(self, msg: Any) -> bytes:
        """Encode `msg` with this peer's ids (and signature) and send it; returns the frame."""
        with self._send_lock:
            frame: bytes = msg.pack(self.mav)
            self.mav.seq = (self.mav.seq + 1) % 256
            self.sock.sendto(frame, self._target())
        return frame

    def send_bytes(self, data: bytes) -> None:
        """Send one raw datagram."""
        self.sock.sendto(data, self._target())

    def _read(self, timeout_s: float) -> list[Any]:
        self.sock.settimeout(max(timeout_s, 0.001))
        try:
            data, addr = self.sock.recvfrom(65535)
        except (TimeoutError, BlockingIOError):
            return []
        return self._parse(data, addr)

    def read_stamped(self, timeout_s: float) -> tuple[float, list[Any]]:
        """The valid messages of the next datagram and when the kernel received it (monotonic
        s), so that a reader the machine kept waiting still sees when each datagram came.
        ([] and now if nothing came.)"""
        self.sock.settimeout(max(timeout_s, 0.001))
        try:
            arrived_s, data, addr = receive_stamped(self.sock)
        except (TimeoutError, BlockingIOError):
            return time.monotonic(), []
        return arrived_s, self._parse(data, addr)

    def _parse(self, data: bytes, addr: tuple[str, int]) -> list[Any]:
        self.last_sender = addr
        msgs = self._parser.parse_buffer(data) or []
        return [m for m in msgs if not isinstance(m, mavlink2.MAVLink_bad_data)]

    def read_datagram(self, timeout_s: float) -> list[Any]:
        """The valid messages of the next datagram (waits up to `timeout_s`; [] if none)."""
        return self._read(timeout_s)

    def recv(
        self,
        types: str | Iterable[str],
        timeout_s: float = 5.0,
        predicate: Callable[[Any], bool] | None = None,
    ) -> Any:
        """The next message of one of `types` satisfying `predicate`, or None on timeout."""
        wanted = {types} if isinstance(types, str) else set(types)
        deadline = self.now() + timeout_s
        while (left := deadline - self.now()) > 0:
            for msg in self._read(left):
                if msg.get_type() in wanted and (predicate is None or predicate(msg)):
                    return msg
        return None

    def collect(self, duration_s: float, types: str | Iterable[str] | None = None) -> list[Any]:
        """Every message (of `types`, if given) received during `duration_s`."""
        wanted = None if types is None else ({types} if isinstance(types, str) else set(types))
        out: list[Any] = []
        deadline = self.now() + duration_s
        while (left := deadline - self.now()) > 0:
            out += [m for m in self._read(left) if wanted is None or m.get_type() in wanted]
        return out

    def drain(self) -> None:
        """Discard everything already queued on the socket."""
        self.collect(0.02)

    def discard_queued(self) -> int:
        """Discard every datagram already queued, without waiting; how many."""
        self.sock.setblocking(False)
        dropped = 0
        try:
            while dropped < 1_000_000:
                self.sock.recvfrom(65535)
                dropped += 1
        except (BlockingIOError, InterruptedError):
            pass
        return dropped


def expected_allocation(
    vehicle: Vehicle,
    tau: list[float],
    feasibility: Feasibility = Feasibility.EXACT,
    **kwargs: Any,
) -> Allocation:
    """The allocation the daemon should command for tau, via the public allocator API
    (with the daemon's default cross-coupling compensation unless told otherwise)."""
    kwargs.setdefault("compensate_coupling", True)
    allocator = Allocator(vehicle, feasibility, Distribution.MIN_NORM, **kwargs)
    return allocator.allocate(np.asarray(tau, dtype=float))


def statustexts(msgs: Iterable[Any]) -> list[str]:
    """The STATUSTEXTs among `msgs`, their 50-character chunks joined again (MAVLink 2
    id/chunk_seq: a text of one chunk has id 0; the last chunk of a longer one is short)."""
    out: list[str] = []
    chunks: dict[int, list[str]] = {}
    for m in msgs:
        if m.get_type() != "STATUSTEXT":
            continue
        if m.id == 0:
            out.append(m.text)
            continue
        chunks.setdefault(m.id, []).append(m.text)
        if len(m.text) < 50:
            out.append("".join(chunks.pop(m.id)))
    return out


THRUSTER_OUTPUTS = range(1, 7)  # the vehicle file's channels: the script mode's chan1..6


def thruster_pwm(msg: Any, channels: Iterable[int] = THRUSTER_OUTPUTS) -> list[int]:
    """The six thruster PWMs of an RC_CHANNELS_OVERRIDE (script mode: servo outputs 1..6)."""
    return [int(getattr(msg, f"chan{i}_raw")) for i in channels]


def manual_control(peer: MavPeer, x: int = 0, y: int = 0, z: int = 500, r: int = 0,
                   target: int = 1, **ext: int) -> None:
    """Send one MANUAL_CONTROL (z in ArduSub's 0..1000, 500 neutral)."""
    peer.send(peer.mav.manual_control_encode(target, x, y, z, r, 0, **ext))
