"""Faults: SIGKILL during parameter writes, autopilot link gone and back, ground station gone and
back, and the daemon restarted by its supervisor keeping its tuned parameters.

The 100 SIGKILLs run against a small child process (param_writer.py) that uses the real
`service.params.registry` registry on the same kind of file; 10 more run against the real daemon
while a ground station streams PARAM_SETs over MAVLink. After every kill the file must load with
the daemon's full parameter set and hold the last acknowledged value (or the one in flight).
"""

from __future__ import annotations

import json
import os
import random
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from allocator import Vehicle
from service.config.daemon_config import load_service_config
from service.params.registry import ParameterRegistry
from service.params.table import build_specs, make_validator
from tests.support.harness import NEUTRAL_PWM, OutputRecorder, Pilot
from tests.support.procs import (
    REPO_ROOT,
    MavPeer,
    daemon_command,
    expected_allocation,
    write_daemon_config,
)

WRITER = Path(__file__).with_name("param_writer.py")
CHILD_KILLS = 100
DAEMON_KILLS = 10


def _real_registry(tmp_path: Path, params: Path, vehicle: Vehicle) -> ParameterRegistry:
    """The daemon's own parameter set over `params` (raises ConfigError if the file is bad)."""
    config = load_service_config(write_daemon_config(tmp_path, name="check.yaml"))
    return ParameterRegistry(
        build_specs(config, vehicle), params, validator=make_validator(vehicle)
    )


def _read_lines(proc: subprocess.Popen[str], until_s: float, limit: int = 1 << 30) -> list[str]:
    """Lines of the child's stdout until `until_s` (monotonic), at most `limit` of them."""
    assert proc.stdout is not None
    lines: list[str] = []
    while len(lines) < limit and (left := until_s - time.monotonic()) > 0:
        ready, _, _ = select.select([proc.stdout], [], [], left)
        if not ready:
            break
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.strip())
    return lines


@pytest.mark.timeout(90)
def test_sigkill_during_parameter_writes_child(tmp_path: Path, vehicle: Vehicle) -> None:
    rng = random.Random(20_201)
    params = tmp_path / "params.json"
    in_flight = acked_exact = stale_temps = no_ack = 0
    previous = (1.0, 2**20)  # defaults: SCALE_Y 1, SCALE_X 1
    writer = subprocess.Popen(
        [sys.executable, str(WRITER), str(params)],
        cwd=REPO_ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1,
    )  # fmt: skip
    assert writer.stdin is not None and writer.stdout is not None
    try:
        for cycle in range(1, CHILD_KILLS + 1):
            writer.stdin.write(f"{cycle}\n")
            writer.stdin.flush()
            lines = _read_lines(writer, time.monotonic() + 10.0, limit=1)
            # it loaded the previous file
            assert len(lines) == 1 and lines[0].startswith("ready "), f"cycle {cycle}: {lines}"
            pid = int(lines[0].split()[1])
            kill_at = time.monotonic() + rng.uniform(0.005, 0.08)
            lines = _read_lines(writer, kill_at)
            os.kill(pid, signal.SIGKILL)
            while not (line := writer.stdout.readline().strip()).startswith("exit "):
                assert line, f"cycle {cycle}: the writer's parent ended"
                lines.append(line)
            assert int(line.split()[1]) == -signal.SIGKILL, f"cycle {cycle}: {line}"
            acks = [int(line.split()[1]) for line in lines if line.startswith("ack ")]
            stale_temps += len(list(tmp_path.glob(".params.json.*.tmp")))
            data = json.loads(params.read_text()) if params.exists() else {}  # complete JSON
            registry = _real_registry(tmp_path, params, vehicle)  # and valid for the daemon
            state = (registry.get("SCALE_Y"), round(registry.get("SCALE_X") * 2**20))
            if acks:
                assert state in ((cycle / 1024, acks[-1]), (cycle / 1024, acks[-1] + 1)), data
                acked_exact += state[1] == acks[-1]
                in_flight += state[1] == acks[-1] + 1
            else:  # killed before its first acknowledgement: the old file, or the first write
                assert state in (previous, (cycle / 1024, 1)), (cycle, previous, data)
                no_ack += 1
            previous = state
        writer.stdin.close()
        assert writer.wait(10) == 0
    finally:
        if writer.poll() is None:
            writer.kill()
            writer.wait(5)
    print(
        f"child: {CHILD_KILLS} SIGKILLs, file held the last ack {acked_exact} times, the write "
        f"in flight {in_flight} times, {no_ack} kills before the first ack; "
        f"{stale_temps} temp files left behind (removed at load)"
    )
    assert acked_exact + in_flight > CHILD_KILLS // 2
    assert not list(tmp_path.glob(".params.json.*.tmp"))  # the last load removed them


def _start_daemon(tmp_path: Path, config: Path, autopilot_port: int) -> tuple[Any, tuple[str, int]]:
    status = tmp_path / "status.json"
    status.unlink(missing_ok=True)
    log = (tmp_path / "daemon.log").open("ab")
    proc = subprocess.Popen(
        daemon_command(config, autopilot_port, status), cwd=REPO_ROOT, stdout=log, stderr=log
    )
    log.close()
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        try:
            address = json.loads(status.read_text())["links"]["gcs"]["local_address"]
            return proc, (str(address[0]), int(address[1]))
        except (OSError, ValueError, KeyError):
            assert proc.poll() is None, (tmp_path / "daemon.log").read_text()
            time.sleep(0.02)
    proc.kill()
    raise AssertionError("daemon did not start")


def _param_value(gcs: MavPeer, name: str) -> float:
    gcs.send(gcs.mav.param_request_read_encode(1, 191, name.encode(), -1))
    reply = gcs.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == name)
    assert reply is not None
    return float(reply.param_value)


@pytest.mark.timeout(120)
def test_sigkill_real_daemon_during_param_sets(
    tmp_path: Path, autopilot: MavPeer, vehicle: Vehicle
) -> None:
    rng = random.Random(20_202)
    params = tmp_path / "params.json"
    config = write_daemon_config(tmp_path, {"parameters": {"file": str(params)}})
    kept = 0
    for cycle in range(1, DAEMON_KILLS + 2):
        proc, gcs_address = _start_daemon(tmp_path, config, autopilot.port)
        try:
            with MavPeer(system=255, component=190, remote=gcs_address) as gcs:
                if cycle > 1:  # the supervisor's restart kept what was tuned before the kill
                    assert _param_value(gcs, "SCALE_Y") == (cycle - 1) / 64
                    assert round(_param_value(gcs, "SCALE_X") * 1024) == kept
                if cycle == DAEMON_KILLS + 1:
                    break
                gcs.send(gcs.mav.param_set_encode(1, 191, b"SCALE_Y", cycle / 64, 9))
                assert gcs.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == "SCALE_Y")
                kill_at = time.monotonic() + rng.uniform(0.05, 0.4)
                sent = acked = 0
                while time.monotonic() < kill_at and sent < 1023:
                    sent += 1
                    gcs.send(gcs.mav.param_set_encode(1, 191, b"SCALE_X", sent / 1024, 9))
                    for m in gcs.collect(0.004, "PARAM_VALUE"):
                        if m.param_id == "SCALE_X":
                            acked = max(acked, round(m.param_value * 1024))
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait(5)
            registry = _real_registry(tmp_path, params, vehicle)
            kept = round(registry.get("SCALE_X") * 1024)
            assert registry.get("SCALE_Y") == cycle / 64
            assert acked > 0 and acked <= kept <= sent, (cycle, acked, kept, sent)
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                proc.wait(10)
    print(f"daemon: {DAEMON_KILLS} SIGKILLs during PARAM_SET streams, every restart kept them")


def _rebind(peer: MavPeer, port: int) -> None:
    """Give `peer` a fresh socket on `port` (the autopilot coming back where it was)."""
    peer.sock.close()
    peer.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.sock.bind(("127.0.0.1", port))


def test_autopilot_link_gone_and_back(start: Any, autopilot: MavPeer, vehicle: Vehicle) -> None:
    daemon = start({"arming": {"start_armed": True}})
    want = tuple(int(p) for p in expected_allocation(vehicle, [60.0, 0, 0, 0, 0, 0]).pwm_us)
    port = autopilot.port
    with MavPeer(system=255, component=190, remote=daemon.gcs_address) as gcs, Pilot(gcs, x=600):
        with OutputRecorder(autopilot) as out:
            daemon.wait_status(lambda s: not s["failsafe"])
            time.sleep(0.3)
            assert out.samples and out.samples[-1][1] == want
        errors0 = daemon.status()["links"]["autopilot"]["send_errors"]
        autopilot.sock.close()  # the autopilot is gone: ICMP port unreachable on every send
        status = daemon.wait_status(
            lambda s: s["links"]["autopilot"]["send_errors"] > errors0, timeout_s=5.0
        )
        assert status["failsafe"] is False and daemon.proc.poll() is None
        _rebind(autopilot, port)
        with OutputRecorder(autopilot) as out:
            back = time.monotonic()
            time.sleep(1.0)
            after = out.between(back, time.monotonic())
        assert len(after) > 25 and all(pwm == want for _, pwm in after)
    assert daemon.proc.poll() is None


def test_ground_station_gone_and_back(start: Any, autopilot: MavPeer, vehicle: Vehicle) -> None:
    daemon = start({"arming": {"start_armed": True}, "failsafe": {"timeout_s": 0.5}})
    want = tuple(int(p) for p in expected_allocation(vehicle, [60.0, 0, 0, 0, 0, 0]).pwm_us)
    with OutputRecorder(autopilot) as out:
        with (
            MavPeer(system=255, component=190, remote=daemon.gcs_address) as gcs,
            Pilot(gcs, x=600),
        ):
            daemon.wait_status(lambda s: not s["failsafe"])
            time.sleep(0.3)
            assert out.samples[-1][1] == want
        gone = time.monotonic()  # the ground station's socket is closed: it is gone
        status = daemon.wait_status(lambda s: s["failsafe"], timeout_s=5.0)
        assert status["daemon"]["failsafe_events"] == 1
        time.sleep(0.5)
        tail = out.between(gone + 1.0, time.monotonic())
        assert tail and all(pwm == NEUTRAL_PWM for _, pwm in tail)
        # a ground station comes back (new port, same system id) and flies again
        with (
            MavPeer(system=255, component=190, remote=daemon.gcs_address) as gcs,
            Pilot(gcs, x=600),
        ):
            daemon.wait_status(lambda s: not s["failsafe"])
            back = time.monotonic()
            time.sleep(0.5)
            resumed = out.between(back, time.monotonic())
            assert resumed and all(pwm == want for _, pwm in resumed)
    status = daemon.wait_status(lambda s: s["daemon"]["manual_control"] > 0)
    assert status["daemon"]["failsafe_events"] == 1 and daemon.proc.poll() is None
