"""Assist flights on ArduSub SITL: the daemon's DEPTH HOLD / STABILIZE and ArduSub's own
ALT_HOLD / STABILIZE, flown the same way and measured the same way on the same SITL.

ArduSub SITL (``ARDUSUB_SITL``, sitl_link.py) is the plant. It dials two links: SERIAL0 to our
ground-station peer (system 255), on which it streams what we measure, and SERIAL1 to the
daemon. `rovalloc setup-autopilot --apply` (script mode, the daemon's own config) prepares it on
the daemon's port before the daemon takes that port over, as on a vehicle.

The pilot moves the sticks at 20 Hz (MANUAL_CONTROL from system 255): to the daemon's
ground-station port when the daemon flies, straight to ArduSub when ArduSub flies. The pilot
gain is 0.5 on both (the shipped ``pilot.gain.default``, ArduSub's ``JS_GAIN_DEFAULT``). Every
figure comes from ArduSub's own telemetry on SERIAL0: depth from GLOBAL_POSITION_INT
``relative_alt`` (the EKF's), attitude from ATTITUDE, outputs from SERVO_OUTPUT_RAW, each at
50 Hz. The flight (`fly_assists`) is one sequence of manoeuvres, `Figures` what it measured:
a dive on full down stick to 3 m, below SITL's surface layer (where its buoyancy is partial),
then the holds there. SITL starts at sea level, as ArduPilot's own Sub autotest does, so that
relative_alt is the depth from the surface.

Real time at SITL speed-up 1: the daemon steps its loops on its own clock.
"""

from __future__ import annotations

import functools
import math
import subprocess
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from tests.sitl.assist_pilot import CENTRED, Figures, Pilot, Record
from tests.sitl.sitl_link import (
    FORCE_ARM,
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_SET_MESSAGE_INTERVAL,
    Sitl,
    booted_sitl,
)
from tests.support.procs import REPO_ROOT, DaemonProcess, MavPeer, start_daemon

__all__ = [
    "DEPTH_STEP_M",
    "FRAMES",
    "TARGETS",
    "WORKING_DEPTH_M",
    "Figures",
    "Frame",
    "Record",
    "fly_ardusub",
    "fly_daemon",
    "plant",
    "shortfalls",
]

# ArduPilot's own Sub autotest start (Tools/autotest/ardusub.py SITL_START_LOCATION): at sea
# level. SITL's water-pressure sensor reads 101325 Pa + rho·g·(-altitude), so at its default
# home (584 m up) it reads -5.6e6 Pa, the EKF's height never follows the dive and
# GLOBAL_POSITION_INT.relative_alt stays near 0 (or, once GPS sets the origin, jumps to +584 m).
# From sea level relative_alt is the depth throughout, GPS origin or not.
SEA_LEVEL_HOME = "33.810313,-118.393867,0,185"
STABILIZE, DEPTH_HOLD, MANUAL = 0, 2, 19  # ArduSub's mode numbers, the daemon's too
FORWARD = (1000, 0, 500, 0)
FORWARD_YAW = (1000, 0, 500, 1000)
FORWARD_SWAY = (1000, 1000, 500, 0)
YAW = (0, 0, 500, 1000)
DOWN = (0, 0, 0, 0)
STREAMS_US = {33: 20_000, 30: 20_000, 36: 20_000}  # GLOBAL_POSITION_INT, ATTITUDE, SERVO_OUT
PWM_LIMITS = (1100, 1900)
PWM_LIMIT_TOL = 5
BUOYANCY_STEP_N = 10.0
DEPTH_STEP_M = 0.5
WORKING_DEPTH_M = 3.0  # below SITL's surface layer (buoyancy partial above 0.254 m)
DIVE_TIMEOUT_S = 40.0
STEP_S = 12.0
STEP_STEADY_S = (9.0, 12.0)

# The targets (m, deg, fraction), and how far the daemon may trail ArduSub's own.
TARGETS: dict[str, float] = {
    "hold_p2p_m": 0.04,
    "forward_err_m": 0.05,
    "forward_yaw_err_m": 0.05,
    "buoyancy_err_m": 0.05,
    "step_err_after_5s_m": 0.02,
    "stabilize_tilt_deg": 2.0,
    "stabilize_heading_drift_deg": 1.0,
    "yaw_past_release_deg": 5.0,
    "thrash_fraction": 0.01,
}
MARGIN = {"m": 0.02, "deg": 1.0}


@dataclass(frozen=True)
class Frame:
    """One SITL frame and the vehicle file the daemon allocates for."""

    model: str
    defaults_name: str
    vehicle_file: Path
    n_outputs: int


FRAMES = {
    "vectored": Frame("vectored", "sub.parm", REPO_ROOT / "config" / "bluerov2.yaml", 6),
    "vectored_6dof": Frame("vectored_6dof", "sub-6dof.parm",
                           REPO_ROOT / "config" / "bluerov2_heavy.yaml", 8),
}


def _worst(values: list[float], reference: float) -> float:
    return max(abs(v - reference) for v in values)


def _mean(values: list[float]) -> float:
    return sum(values) / len(values)


def _rate(samples: list[tuple[float, float]]) -> float:
    """Least-squares slope of (t, value)."""
    n = len(samples)
    mt = sum(t for t, _ in samples) / n
    mv = sum(v for _, v in samples) / n
    num = sum((t - mt) * (v - mv) for t, v in samples)
    den = sum((t - mt) ** 2 for t, _ in samples)
    return num / den


def _at_limit(outputs: tuple[int, ...]) -> bool:
    return any(abs(pwm - limit) <= PWM_LIMIT_TOL for pwm in outputs for limit in PWM_LIMITS)


def fly_assists(pilot: Pilot, figures: Figures, depth_mode: int,
                records: dict[str, Record] | None = None) -> Figures:
    """The manoeuvres, in order, filling `figures` (`depth_mode`: the depth-hold mode's number;
    STABILIZE is 0 on both). First a dive on full down stick in `depth_mode` to
    `WORKING_DEPTH_M`, below SITL's surface layer; every hold is flown there. A drop out of the
    mode is noted and the mode asked for again. `records`, when given, gets each manoeuvre's
    telemetry under its trace name."""
    notes = figures.notes

    def fly(what: str, xyzr: tuple[int, int, int, int], duration_s: float,
            first: Callable[[], object] | None = None, mode: int = depth_mode,
            until: Callable[[Record], bool] | None = None) -> Record:
        record = pilot.fly_in(mode, what, notes, xyzr, duration_s, first, until)
        depths = record.depths() or [math.nan]
        tilt = max((max(abs(r), abs(p)) for _, r, p, _ in record.attitude), default=math.nan)
        drive = [sum(abs(pwm - 1500) for pwm in out) / len(out) for _, out in record.servos]
        name = f"{len(figures.trace):02d} {what}"
        if records is not None:
            records[name] = record
        figures.trace[name] = [
            round(v, 4) for v in (depths[0], min(depths), max(depths), depths[-1],
                                  math.degrees(tilt), _mean(drive) if drive else math.nan)]
        return record

    def held(settle_s: float) -> float:
        """Sticks centred for `settle_s`; the mean depth over its last second (m)."""
        return _mean(fly("settle", CENTRED, settle_s).depths(after_s=settle_s - 1.0))

    if not pilot.set_mode(depth_mode):
        notes.append("depth-hold mode refused")
        return figures
    fly("engage", CENTRED, 2.0)
    dive = fly("dive", DOWN, DIVE_TIMEOUT_S,
               until=lambda r: bool(r.depth) and r.depth[-1][1] >= WORKING_DEPTH_M)
    if not dive.depth or dive.depth[-1][1] < WORKING_DEPTH_M:
        notes.append(f"dive: full down stick in mode {depth_mode} did not reach "
                     f"{WORKING_DEPTH_M} m within {DIVE_TIMEOUT_S} s (depth "
                     f"{dive.depth[-1][1] if dive.depth else math.nan:.3f} m)")
        return figures
    figures.dive_s = dive.depth[-1][0]
    fly("settle", CENTRED, 2.0)
    # 1. Sticks centred: depth peak to peak over 12 s; outputs at their limits.
    hold = fly("hold", CENTRED, 12.0)
    depths = hold.depths()
    figures.working_depth_m = _mean(depths)
    figures.hold_p2p_m = max(depths) - min(depths)
    figures.thrash_fraction = (sum(_at_limit(out) for _, out in hold.servos)
                               / max(1, len(hold.servos)))
    # 2. Full forward, against the depth held over the last second.
    figures.forward_err_m = _worst(fly("forward", FORWARD, 6.0).depths(),
                                   _mean(hold.depths(after_s=11.0)))
    # 3. Full forward + full yaw.
    reference = held(5.0)
    figures.forward_yaw_err_m = _worst(fly("forward+yaw", FORWARD_YAW, 6.0).depths(), reference)
    # 4. SIM_BUOYANCY +10 N, then -10 N, sticks centred; then its value before (default 1).
    reference = held(6.0)
    buoyancy_n = pilot.sitl.param("SIM_BUOYANCY")
    errors = []
    for value in (BUOYANCY_STEP_N, -BUOYANCY_STEP_N):
        record = fly(f"buoyancy {value:+g} N", CENTRED, 6.0,
                     first=functools.partial(pilot.set_sim_param, "SIM_BUOYANCY", value))
        errors.append(_worst(record.depths(), reference))
    pilot.sitl.param("SIM_BUOYANCY", buoyancy_n)
    figures.buoyancy_err_m = max(errors)
    # 5. A commanded depth 0.5 m deeper: the worst error from 5 s on, the mean over 9-12 s.
    start = held(6.0)
    goal = start + DEPTH_STEP_M
    step = fly("commanded step", CENTRED, STEP_S, first=lambda: pilot.depth_target(goal))
    steady = _mean([d for t, d in step.depth if STEP_STEADY_S[0] <= t <= STEP_STEADY_S[1]])
    figures.step_err_after_5s_m = _worst(step.depths(after_s=5.0), goal)
    figures.step_steady_err_m = steady - goal
    figures.step_moved_m = steady - start
    figures.step_overshoot_m = max(0.0, max(step.depths()) - goal)
    if figures.step_moved_m < DEPTH_STEP_M / 2:
        notes.append(f"commanded step: moved {figures.step_moved_m:.3f} m of {DEPTH_STEP_M} m")
    # 6. STABILIZE: full forward + full sway.
    if not pilot.set_mode(STABILIZE):
        notes.append("STABILIZE refused")
        return figures
    psi0 = fly("settle", CENTRED, 3.0, mode=STABILIZE).attitude[-1][3]
    run = fly("forward+sway", FORWARD_SWAY, 13.0, mode=STABILIZE)
    figures.stabilize_tilt_deg = math.degrees(
        max(max(abs(roll), abs(pitch)) for _, roll, pitch, _ in run.attitude))
    figures.stabilize_heading_drift_deg = math.degrees(
        max(abs(math.remainder(psi - psi0, math.tau)) for *_, psi in run.attitude))
    # 7. Full yaw for 2 s, released.
    fly("settle", CENTRED, 4.0, mode=STABILIZE)
    fly("yaw", YAW, 2.0, mode=STABILIZE)
    psi = fly("yaw release", CENTRED, 5.0, mode=STABILIZE).headings()
    figures.yaw_past_release_deg = math.degrees(max(abs(p - psi[0]) for p in psi))
    # 8. Full down stick in the depth-hold mode: the descent rate once up to speed.
    if not pilot.set_mode(depth_mode):
        notes.append("depth-hold mode refused after STABILIZE")
        return figures
    fly("settle", CENTRED, 2.0)
    descent = fly("descent", DOWN, 6.0)
    figures.descent_rate_m_s = _rate([(t, d) for t, d in descent.depth if t >= 3.0])
    return figures


# --- the plant and the two pilots ---------------------------------------------------------


def _setup_autopilot(config_path: Path, port: int) -> str:
    """`rovalloc setup-autopilot --apply` on the daemon's port; its output (AssertionError on
    a non-zero exit)."""
    run = subprocess.run(
        [sys.executable, "-m", "service.cli.main", "setup-autopilot", "--autopilot",
         f"udpin:127.0.0.1:{port}", "--config", str(config_path), "--timeout", "15",
         "--apply"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=180)
    assert run.returncode == 0, (
        f"setup-autopilot: exit {run.returncode}\n{run.stdout}\n{run.stderr}")
    return run.stdout


def daemon_config(frame: Frame, directory: Path) -> dict[str, Any]:
    """The shipped config/daemon.yaml (pilot gain 0.5 and all), for `frame`'s vehicle file;
    its parameter file in `directory`."""
    config: dict[str, Any] = yaml.safe_load((REPO_ROOT / "config" / "daemon.yaml").read_text())
    config["vehicle"] = str(frame.vehicle_file)
    config["parameters"] = {"file": str(directory / "params.json")}
    config["output"] = {**config["output"], "mode": "script"}
    return config


@contextmanager
def plant(work: Path, frame: Frame) -> Iterator[Sitl]:
    """ArduSub SITL on `frame`, set up for the daemon by `setup-autopilot --apply`, streaming
    what the flights measure to its ground-station peer; stopped after."""
    with booted_sitl(work, model=frame.model, defaults_name=frame.defaults_name,
                     install_script=False, home=SEA_LEVEL_HOME) as sitl:
        config_path = work / "setup.yaml"
        config_path.write_text(yaml.safe_dump(daemon_config(frame, work)))
        _setup_autopilot(config_path, sitl.daemon_port)
        # Its "running" text came while nobody read (setup-autopilot checked RVA_VER itself).
        sitl.peer.collect(0.5)
        assert sitl.param("RVA_VER") > 0
        for message, interval_us in STREAMS_US.items():
            assert sitl.command(MAV_CMD_SET_MESSAGE_INTERVAL, message, interval_us) == 0
        yield sitl


def fly_daemon(sitl: Sitl, frame: Frame, directory: Path,
               records: dict[str, Record] | None = None) -> tuple[Figures, dict[str, Any]]:
    """The daemon (shipped config, script mode) flies the manoeuvres; its figures and its last
    status (the assist's depth sources among them). `records`: see `fly_assists`; each also
    holds the status file's ``assist`` section at 2 Hz, and ``"log"`` the daemon's log lines."""
    figures = Figures("daemon")
    assert sitl.param("RVA_FALLBACK", 0) == 0
    daemon: DaemonProcess = start_daemon(
        directory, autopilot_port=sitl.daemon_port, config=daemon_config(frame, directory),
        extra_args=["--autopilot", f"udpin:127.0.0.1:{sitl.daemon_port}"])
    gcs = MavPeer(system=255, component=190, remote=daemon.gcs_address)
    status: dict[str, Any] = {}
    try:
        status = daemon.wait_status(
            lambda s: s.get("preflight", {}).get("state") in ("passed", "refused"), 30.0)
        assert status["preflight"]["state"] == "passed", status["preflight"]["findings"]
        pilot = Pilot(sitl, frame.n_outputs, gcs,
                      probe=(lambda: _assist_status(daemon)) if records is not None else None)
        pilot.fly(CENTRED, 1.0)
        armed = pilot.fly(CENTRED, 1.0, first=lambda: pilot.command(
            MAV_CMD_COMPONENT_ARM_DISARM, 1))
        assert (MAV_CMD_COMPONENT_ARM_DISARM, 0) in armed.acks, armed.acks
        pilot.fly(CENTRED, 2.0)
        fly_assists(pilot, figures, DEPTH_HOLD, records)
        status = daemon.status()
        pilot.set_mode(MANUAL)
        pilot.fly(CENTRED, 0.5, first=lambda: pilot.command(MAV_CMD_COMPONENT_ARM_DISARM, 0))
    finally:
        daemon.stop()
        gcs.close()
        log = daemon.log_text()
        figures.log.extend(_log_notes(log))
        if records is not None:
            records["log"] = Record(status=[(0.0, line) for line in log.splitlines()])
    return figures, status


def _assist_status(daemon: DaemonProcess) -> Any:
    try:
        return daemon.status().get("assist")
    except (OSError, ValueError) as exc:  # written as we read it
        return repr(exc)


def _log_notes(log: str) -> list[str]:
    """The daemon's warnings about its assists and links, for the report."""
    keys = ("ASSIST", "stale", "WARNING", "ERROR", "oscillat")
    lines = [line for line in log.splitlines()
             if any(key in line for key in keys) and "counters" not in line]
    return lines[:40]


def fly_ardusub(sitl: Sitl, frame: Frame, records: dict[str, Record] | None = None) -> Figures:
    """ArduSub's own ALT_HOLD and STABILIZE fly the manoeuvres, the script handing the outputs
    back to ArduSub's mixer (RVA_FALLBACK 1) since no daemon commands them."""
    figures = Figures("ardusub")
    assert sitl.param("RVA_FALLBACK", 1) == 1
    pilot = Pilot(sitl, frame.n_outputs)
    try:
        pilot.fly(CENTRED, 1.0)
        if not pilot.set_mode(MANUAL):
            figures.notes.append("MANUAL refused")
        armed = pilot.fly(CENTRED, 1.0, first=lambda: pilot.command(
            MAV_CMD_COMPONENT_ARM_DISARM, 1, FORCE_ARM))
        assert (MAV_CMD_COMPONENT_ARM_DISARM, 0) in armed.acks, armed.acks
        pilot.fly(CENTRED, 2.0)
        fly_assists(pilot, figures, DEPTH_HOLD, records)
    finally:
        pilot.fly(CENTRED, 0.5, first=lambda: pilot.command(
            MAV_CMD_COMPONENT_ARM_DISARM, 0, FORCE_ARM))
        sitl.param("RVA_FALLBACK", 0)
    return figures


def shortfalls(ours: Figures, theirs: Figures) -> list[str]:
    """Where the daemon misses a target, or trails ArduSub by more than the margin."""
    out = []
    for name, target in TARGETS.items():
        value = getattr(ours, name)
        if value is None:
            out.append(f"{name}: not measured")
            continue
        if value > target:
            out.append(f"{name}: {value:.4f} > target {target:g}")
        other = getattr(theirs, name)
        margin = MARGIN["deg"] if name.endswith("_deg") else MARGIN["m"]
        if other is not None and name.endswith(("_m", "_deg")) and value > other + margin:
            out.append(f"{name}: {value:.4f} trails ArduSub's {other:.4f} by more than {margin:g}")
    return out
