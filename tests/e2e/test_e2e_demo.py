"""`rovalloc demo` as a user runs it: to completion, and interrupted with Ctrl-C (SIGINT)."""

from __future__ import annotations

import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest

from allocator import Allocator, Vehicle
from demo.run import SCRIPT
from service.config.daemon_config import load_service_config
from service.pilot.mapping import PilotMapper
from tests.support.procs import REPO_ROOT, VEHICLE_FILE, MavPeer

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _demo(out: Path, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "service.cli.main", "demo", "--vehicle", str(VEHICLE_FILE),
         "--out", str(out), "--web", "127.0.0.1:0", *args],
        cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1", "TERM": "xterm"})


def test_demo_runs_to_completion_and_writes_the_plot(tmp_path: Path, vehicle: Vehicle) -> None:
    out = tmp_path / "plots" / "demo.png"
    proc = _demo(out, "--duration-scale", "0.2")
    output: list[str] = []
    try:
        lines, pump = _lines(proc)
        deadline = time.monotonic() + 30
        found = _first_line(lines, output, r"vehicle page: (http://127\.0\.0\.1:\d+/)$")
        assert found is not None, "".join(output)
        url = found.group(1)
        # the page answers while the demo flies, and shows this vehicle
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200
            assert b"<html" in response.read().lower()
        with urllib.request.urlopen(url + "api/info", timeout=10) as response:
            assert json.load(response)["vehicle"]["name"] == vehicle.name
        # and it hears the demo's daemon
        connected = False
        while not connected and time.monotonic() < deadline:
            with urllib.request.urlopen(url + "api/status", timeout=10) as response:
                connected = json.load(response)["connected"]
            time.sleep(0.2)
        assert connected, "the page never heard the demo's daemon"
        assert proc.poll() is None, "the demo ended before the page was read"
        proc.wait(90)
    finally:
        proc.kill()
        proc.wait(10)
    pump.join(10)
    while not lines.empty():
        output.append(lines.get())
    text = "".join(output)
    print(text)
    assert proc.returncode == 0, text
    # not a terminal: one line per phase, in order
    phase_lines = [line for line in text.splitlines() if re.match(r"\[\s*[\d.]+ s\] ", line)]
    assert [line.split("] ", 1)[1].split(":")[0] for line in phase_lines] == [
        p.name for p in SCRIPT]
    assert "thrusters neutral" in text
    assert out.read_bytes()[:8] == PNG_MAGIC and out.stat().st_size > 20_000
    assert f"plot: {out}" in text
    # the saturating phase reports the scale the allocator gives for those sticks
    pilot = load_service_config(out.parent / "demo-run" / "daemon.yaml").pilot
    saturating = next(k for k, p in enumerate(SCRIPT) if p.x == 1000 and p.r == 1000)
    p = SCRIPT[saturating]
    tau_d = PilotMapper(pilot).wrench(p.x, p.y, p.z, p.r).copy()
    want = Allocator(vehicle, compensate_coupling=True).allocate(tau_d)
    assert want.scale < 0.95
    shown = re.search(r"scale ([\d.]+)", phase_lines[saturating])
    assert shown is not None and float(shown.group(1)) == pytest.approx(want.scale, abs=0.006)
    assert "dir.err" in phase_lines[saturating]  # MANUAL: the sticks' direction is the measure
    # in DEPTH HOLD the assist's corrections join the demand: no direction error against the sticks
    held = [line for p, line in zip(SCRIPT, phase_lines, strict=True) if "DEPTH HOLD" in p.name]
    assert held and all("(+ assist)" in line and "dir.err" not in line for line in held)


def _lines(proc: subprocess.Popen[str]) -> tuple[queue.Queue[str], threading.Thread]:
    lines: queue.Queue[str] = queue.Queue()

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.put(line)

    thread = threading.Thread(target=pump, daemon=True)
    thread.start()
    return lines, thread


def _first_line(lines: queue.Queue[str], output: list[str], pattern: str,
                timeout_s: float = 30.0) -> re.Match[str] | None:
    """The first line of the demo's output (kept in ``output``) that ``pattern`` matches from
    its start, within ``timeout_s``; None if none did."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        output.append(lines.get(timeout=timeout_s))
        if found := re.match(pattern, output[-1]):
            return found
    return None


def test_ctrl_c_ends_the_demo_with_thrusters_neutral(tmp_path: Path, vehicle: Vehicle) -> None:
    # the simulator's own command timeout is made long, so neutral can only come from the daemon
    proc = _demo(tmp_path / "demo.png", "--duration-scale", "0.5",
                 "--sim-override-timeout", "60")
    output: list[str] = []
    try:
        lines, pump = _lines(proc)
        deadline = time.monotonic() + 30
        found = _first_line(lines, output, r".*simulator udpin:127\.0\.0\.1:(\d+)")
        assert found is not None, "".join(output)
        port = int(found.group(1))
        neutral = [vehicle.pwm_neutral_us] * vehicle.n_thrusters

        def thrusters(msg: object) -> list[int]:
            return [int(getattr(msg, f"servo{t.channel}_raw")) for t in vehicle.thrusters]

        with MavPeer(system=255, component=25, remote=("127.0.0.1", port)) as sim:
            sim.send(sim.mav.heartbeat_encode(6, 8, 0, 0, 4))  # a peer of the simulator
            # driven: off neutral with a pulse on every thruster (0 = not yet commanded)
            driven = sim.recv("SERVO_OUTPUT_RAW", 30,
                              lambda m: thrusters(m) != neutral and 0 not in thrusters(m))
            assert driven is not None, "".join(output)
            proc.send_signal(signal.SIGINT)  # what Ctrl-C does (the children have their session)
            last = None
            while proc.poll() is None and time.monotonic() < deadline + 30:
                msg = sim.recv("SERVO_OUTPUT_RAW", 0.2)
                last = msg or last
            assert last is not None
            assert thrusters(last) == neutral  # what the simulator applied as it went away
        proc.wait(30)
    finally:
        proc.kill()
        proc.wait(10)
    pump.join(10)
    while not lines.empty():
        output.append(lines.get())
    text = "".join(output)
    print(text)
    assert proc.returncode == 130, text
    assert "daemon stopped (exit 0); thrusters neutral" in text
    assert (tmp_path / "demo.png").read_bytes()[:8] == PNG_MAGIC  # what was recorded so far
