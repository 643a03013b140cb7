"""Hostile and careless configuration files: each refused within 2 s of CPU, exit status 2, one
line on stderr naming the file, never a traceback, never the whole offending value.

Every program that reads a configuration runs as a real process: `rovalloc run` (daemon
config, vehicle file and its thrust table), `rovalloc sim` (simulation config) and
`rovalloc allocate` (vehicle file). The bound is on the process's CPU time (user + system, from
its start, so the interpreter and the imports count: 0.4-0.8 s of it on the development machine),
not on the wall clock, which a loaded machine stretches; the wall clock only bounds the suite.
"""

from __future__ import annotations

import resource
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from tests.support.procs import REPO_ROOT, VEHICLE_FILE, daemon_command, write_daemon_config

CURVE_FILE = REPO_ROOT / "config" / "t200-performance-10-20V.csv"
SIM_FILE = REPO_ROOT / "config" / "sim_bluerov2.yaml"
TIME_LIMIT_S = 2.0
KILL_AFTER_S = 15.0  # the old code never finished some of these: bound the suite, then fail
MAX_LINE_CHARS = 600


def _children_cpu_s() -> float:
    """CPU seconds (user + system) of every child process waited for so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _bomb(levels: int = 9) -> str:
    """Nine lines of nested aliases ("billion laughs"): 9**9 = 387 million strings."""
    rows = ['  - &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for k in range(1, levels):
        rows.append(f"  - &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]")
    return "\n".join(rows) + "\n"


def _deep(depth: int = 5000) -> str:
    return "[" * depth + "]" * depth


def _vehicle_text() -> str:
    raw = yaml.safe_load(VEHICLE_FILE.read_text())
    raw["curve_table"] = str(CURVE_FILE)
    return yaml.safe_dump(raw, sort_keys=False)


@dataclass(frozen=True)
class Case:
    """What to run and which file the one error line must name."""

    argv: list[str]
    file: Path
    fragment: str  # part of the reason


def _run_daemon(tmp: Path, config: Path, file: Path, fragment: str) -> Case:
    return Case(daemon_command(config, 9, tmp / "status.json"), file, fragment)


def _daemon_file(tmp: Path, text: str | bytes, fragment: str) -> Case:
    config = tmp / "daemon.yaml"
    data = text if isinstance(text, bytes) else text.encode()
    config.write_bytes(f"vehicle: {VEHICLE_FILE}\n".encode() + data)
    return _run_daemon(tmp, config, config, fragment)


def _vehicle_file(tmp: Path, text: str | bytes, fragment: str) -> Case:
    vehicle = tmp / "vehicle.yaml"
    if isinstance(text, bytes):
        vehicle.write_bytes(text)
    else:
        vehicle.write_text(text)
    config = write_daemon_config(tmp, {"vehicle": str(vehicle)})
    return _run_daemon(tmp, config, vehicle, fragment)


def _sim_file(tmp: Path, text: str, fragment: str) -> Case:
    sim = tmp / "sim.yaml"
    sim.write_text(f"vehicle: {VEHICLE_FILE}\n{text}")
    argv = [sys.executable, "-m", "service.cli.main", "sim", "--sim-config", str(sim),
            "--listen", "udpin:127.0.0.1:0"]
    return Case(argv, sim, fragment)


def _big_vehicle(tmp: Path) -> Case:
    # 50 MB of plausible YAML: the old loader read all of it and spent minutes building it
    row = "  - {name: t, r_b_m: [0.1, 0.2, 0.3], d_b: [1, 0, 0], f_max_n: 40, f_min_n: -30}\n"
    vehicle = tmp / "vehicle.yaml"
    with vehicle.open("w") as out:
        out.write("name: big\nthrusters:\n")
        out.write(row * (50_000_000 // len(row)))
    config = write_daemon_config(tmp, {"vehicle": str(vehicle)})
    return _run_daemon(tmp, config, vehicle, "limit for a config file")


def _nan_table(tmp: Path) -> Case:
    lines = CURVE_FILE.read_text().splitlines()
    header = lines[0].split(",")
    row = lines[5].split(",")
    row[header.index("force_kgf")] = "nan"
    lines[5] = ",".join(row)
    table = tmp / "table.csv"
    table.write_text("\n".join(lines) + "\n")
    vehicle = tmp / "vehicle.yaml"
    raw = yaml.safe_load(VEHICLE_FILE.read_text())
    raw["curve_table"] = str(table)
    vehicle.write_text(yaml.safe_dump(raw, sort_keys=False))
    return Case([], table, "finite")  # argv filled in by the two cases below


def _nan_daemon(tmp: Path) -> Case:
    case = _nan_table(tmp)
    config = write_daemon_config(tmp, {"vehicle": str(tmp / "vehicle.yaml")})
    return _run_daemon(tmp, config, case.file, case.fragment)


def _nan_allocate(tmp: Path) -> Case:
    case = _nan_table(tmp)
    argv = [sys.executable, "-m", "service.cli.main", "allocate", "--vehicle",
            str(tmp / "vehicle.yaml"), "10", "0", "0", "0", "0", "0"]
    return Case(argv, case.file, case.fragment)


def _servo_channel_19(tmp: Path) -> Case:
    raw = yaml.safe_load(VEHICLE_FILE.read_text())
    raw["curve_table"] = str(CURVE_FILE)
    raw["thrusters"][0]["channel"] = 19
    vehicle = tmp / "vehicle.yaml"
    vehicle.write_text(yaml.safe_dump(raw, sort_keys=False))
    config = write_daemon_config(tmp, {"vehicle": str(vehicle), "output": {"mode": "servo"}})
    case = _run_daemon(tmp, config, vehicle, "thrusters[0].channel")
    return Case(case.argv, vehicle, "got 19")


CASES: dict[str, Callable[[Path], Case]] = {
    "daemon config alias bomb": lambda t: _daemon_file(t, "lol:\n" + _bomb(), "and aliases"),
    "daemon config 5000-deep nesting": lambda t: _daemon_file(t, f"lol: {_deep()}\n", "deeper"),
    "daemon config not UTF-8": lambda t: _daemon_file(t, b"log_level: \xffINFO\n", "UTF-8"),
    "vehicle alias bomb": lambda t: _vehicle_file(t, "bomb:\n" + _bomb(), "and aliases"),
    "vehicle 5000-deep nesting": lambda t: _vehicle_file(t, f"name: {_deep()}\n", "deeper"),
    "vehicle 50 MB": _big_vehicle,
    "vehicle not UTF-8": lambda t: _vehicle_file(
        t, _vehicle_text().encode().replace(b"name: ", b"name: \xff\xfe", 1), "UTF-8"
    ),
    "vehicle huge value": lambda t: _vehicle_file(
        t, _vehicle_text() + "colour: " + "x" * 900_000 + "\n", "unknown key, got 'xxx"
    ),
    "vehicle 100,000 numbers": lambda t: _vehicle_file(
        t, "colour: [" + ", ".join(["1"] * 100_000) + "]\n", "YAML nodes"
    ),
    "sim config alias bomb": lambda t: _sim_file(t, "body:\n" + _bomb(), "and aliases"),
    "sim config 5000-deep nesting": lambda t: _sim_file(t, f"body: {_deep()}\n", "deeper"),
    "thrust table NaN (run)": _nan_daemon,
    "thrust table NaN (allocate)": _nan_allocate,
    "servo mode channel 19": _servo_channel_19,
    "failsafe timeout clamped": lambda t: _daemon_file(
        t,
        "failsafe:\n  timeout_s: 30\n",
        "failsafe.timeout_s: must be in [0.1, 3] (the range of parameter FS_TIMEOUT), got 30",
    ),
}


@pytest.mark.parametrize("name", list(CASES), ids=list(CASES))
def test_refused_fast_with_one_line(name: str, tmp_path: Path) -> None:
    case = CASES[name](tmp_path)
    started = time.monotonic()
    cpu_before_s = _children_cpu_s()
    proc = subprocess.run(case.argv, cwd=REPO_ROOT, capture_output=True, timeout=KILL_AFTER_S,
                          check=False)
    cpu_s = _children_cpu_s() - cpu_before_s
    elapsed_s = time.monotonic() - started
    stderr = proc.stderr.decode(errors="replace")
    output = proc.stdout.decode(errors="replace") + stderr
    print(f"\n{name}: exit {proc.returncode} after {elapsed_s:.2f} s ({cpu_s:.2f} s CPU)")
    assert "Traceback" not in output, output[-3000:]
    assert proc.returncode == 2, output[-3000:]
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, output[-3000:]
    line = lines[0]
    assert str(case.file) in line, line
    assert case.fragment in line, line
    assert len(line) <= MAX_LINE_CHARS + len(str(case.file)), line[:1000]
    assert cpu_s < TIME_LIMIT_S, f"{cpu_s:.2f} s CPU ({elapsed_s:.2f} s wall): {line}"
    assert not (tmp_path / "status.json").exists()  # it never started serving
