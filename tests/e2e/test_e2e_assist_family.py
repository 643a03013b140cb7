"""The plant family through the whole daemon: plants it was not tuned on, on simulated time.

`bench/assist_family.py` flies the family of plants (docs/assist.md §6) through a closed loop
that calls the daemon's parts without the daemon. Here members of it fly through the daemon
itself (`start_sim_stack`: the daemon, the simulated ArduSub and a ground station in one event
loop on the simulation's clock), with the daemon's shipped allocation for its vehicle file:
sensing as the daemon asks for it, pacing, the assists' wiring, the oscillation guard. On each
member DEPTH HOLD and STABILIZE must hold as on the real vehicle they stand for: depth within
the SITL targets of docs/assist.md §7 (centred ≤ 4 cm peak to peak, full forward ≤ 5 cm), no
thruster at its limit with the sticks centred, the guard never tripped, the mode kept, and a
full sway in STABILIZE that does not tip the vehicle (≤ 5°: the family's worst roll with
these sensors is 3.5°, §6).

Members: mass and added mass ×2, inertia ×3, thrust per PWM ×0.5 (the plant's `plant:`
section), 50 ms of latency on every datagram each way (the memory network's), ArduPilot SITL's
vectored vehicle under the standard file, and SITL's vectored_6dof under the Heavy's.

SITL's vehicle also flies twice with one parameter file: what its first diagonal flight taught
the assists (its thrusters push harder in reverse than the file's T200s; the horizontals' arm)
is kept in ``AS_LRN_*`` and holds the heading of the second flight, after a restart.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from demo.stack import DEFAULT_SIM_CONFIG, StackOptions
from tests.e2e.e2e_helpers import (
    DEPTH_HOLD,
    NEUTRAL,
    STABILIZE,
    Flight,
    arm,
    depths,
    fly,
    set_mode,
)
from tests.support.procs import REPO_ROOT, VEHICLE_FILE
from tests.support.simstack import SimStack

CONFIG = REPO_ROOT / "config"
HOLD_PP_M = 0.04
FORWARD_M = 0.05
TILT_DEG = 5.0

MEMBERS: dict[str, dict[str, Any]] = {
    "mass_x2": {"plant": {"mass_scale": 2.0, "added_mass_scale": 2.0}},
    "inertia_x3": {"plant": {"inertia_scale": 3.0}},
    "thrust_x0.5": {"plant": {"thrust_scale": 0.5}},
    "latency_50ms_each_way": {"latency_s": 0.05},
    "sitl": {"sim_file": CONFIG / "sim_sitl_vectored.yaml",
             "plant_vehicle": CONFIG / "sitl_vectored.yaml"},
    "sitl_heavy": {"sim_file": CONFIG / "sim_sitl_vectored_6dof.yaml",
                   "plant_vehicle": CONFIG / "sitl_vectored_6dof.yaml",
                   "daemon_vehicle": CONFIG / "bluerov2_heavy.yaml",
                   # the Heavy's eight Motor outputs, as `rovalloc setup-autopilot` sets them
                   "sim_params": {"FRAME_CONFIG": 2, "RVA_OUT_MASK": 255,
                                  "SERVO7_FUNCTION": 39, "SERVO8_FUNCTION": 40}},
}


def _sim_file(tmp_path: Path, base: Path, plant: dict[str, float]) -> Path:
    """`base` with its vehicle path made absolute and a `plant:` section."""
    raw = yaml.safe_load(base.read_text())
    raw["vehicle"] = str((base.parent / raw["vehicle"]).resolve())
    if plant:
        raw["plant"] = {**(raw.get("plant") or {}), **plant}
    path = tmp_path / f"plant-{base.stem}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def _start(member: dict[str, Any], tmp_path: Path, params_file: Path | None = None,
           stack_dir: str = "stack") -> SimStack:
    base = member.get("sim_file", DEFAULT_SIM_CONFIG)
    plant_vehicle = member.get("plant_vehicle", VEHICLE_FILE)
    daemon_vehicle = member.get("daemon_vehicle", VEHICLE_FILE)
    # the shipped pilot gain (0.5), at which docs/assist.md states the targets
    overrides: dict[str, Any] = {"vehicle": str(daemon_vehicle),
                                 "pilot": {"gain": {"default": 0.5}}}
    if params_file is not None:
        overrides["parameters"] = {"file": str(params_file)}
    options = StackOptions(
        vehicle_path=plant_vehicle, sim_config_path=_sim_file(tmp_path, base,
                                                              member.get("plant", {})),
        sim_telemetry_rate_hz=50.0, daemon_overrides=overrides,
        sim_params=member.get("sim_params", {}))
    return SimStack(options, tmp_path / stack_dir,
                    latency_s=member.get("latency_s", 0.0)).start()


def _saturated(flight: Flight, vehicle_bounds: tuple[float, float]) -> int:
    """Output periods in which a thruster sat at a bound of its thrust."""
    low, high = vehicle_bounds
    return sum(1 for s in flight.states
               if np.any(s.thrust_n >= high - 0.5) or np.any(s.thrust_n <= low + 0.5))


def _armed_in(stack: SimStack, mode: int) -> tuple[Any, int]:
    """A ground station that armed the daemon and set ``mode`` (retried: the telemetry the
    mode needs arrives once the daemon has asked for it); the peer and the thruster count."""
    assert stack.daemon is not None
    n = stack.daemon.vehicle.n_thrusters
    gcs = stack.peer(system=255, component=190, remote=stack.gcs_address)
    gcs.send(gcs.mav.heartbeat_encode(6, 8, 0, 0, 4))
    stack.wait_preflight()
    arm(gcs)
    fly(gcs, n, NEUTRAL, 1.0)
    for _ in range(20):
        result, texts = set_mode(gcs, mode)
        if result == 0:
            break
    assert result == 0, texts
    return gcs, n


@pytest.mark.parametrize("name", list(MEMBERS))
def test_the_assists_hold_through_the_daemon_on_a_plant_they_were_not_tuned_on(
        name: str, tmp_path: Path) -> None:
    stack = _start(MEMBERS[name], tmp_path)
    try:
        gcs, n = _armed_in(stack, DEPTH_HOLD)
        fly(gcs, n, NEUTRAL, 4.0)
        target = stack.status()["assist"]["depth_target_m"]
        hold = fly(gcs, n, NEUTRAL, 8.0)
        depth = depths(hold)
        pp = float(depth.max() - depth.min())
        bounds = (float(min(t.f_min_n for t in stack.daemon.vehicle.thrusters)),
                  float(max(t.f_max_n for t in stack.daemon.vehicle.thrusters)))
        saturated = _saturated(hold, bounds)
        fwd = float(np.abs(depths(fly(gcs, n, (1000, 0, 500, 0), 5.0))
                           - target).max())
        fly(gcs, n, NEUTRAL, 3.0)
        result, texts = set_mode(gcs, STABILIZE)
        assert result == 0, texts
        fly(gcs, n, NEUTRAL, 2.0)
        sway = fly(gcs, n, (0, 1000, 500, 0), 5.0)
        roll = float(np.degrees(max(abs(s.eta[3]) for s in sway.states)))
        pitch = float(np.degrees(max(abs(s.eta[4]) for s in sway.states)))
        tilt = max(roll, pitch)
        status = stack.status()
        assist = status["assist"]
        print(f"{name}: centred hold {pp * 100:.1f} cm p-p ({saturated} periods saturated), "
              f"full forward {fwd * 100:.1f} cm, full sway in STABILIZE roll {roll:.2f} "
              f"pitch {pitch:.2f} deg, guard trips {assist['guard']['trips']}, "
              f"arm {assist['arm']['height_error_m']:+.3f} m")
        assert pp <= HOLD_PP_M
        assert saturated == 0
        assert fwd <= FORWARD_M
        assert tilt <= TILT_DEG
        assert sum(status["assist"]["guard"]["trips"].values()) == 0
        assert status["assist"]["mode"] == "STABILIZE"  # never dropped to MANUAL
    finally:
        stack.stop()


def _diagonal_flight(stack: SimStack) -> tuple[float, dict[str, Any]]:
    """Armed, STABILIZE, 6 s of full surge and sway: the heading's largest drift (deg) from
    where it was held, and the status after."""
    gcs, n = _armed_in(stack, STABILIZE)
    held = fly(gcs, n, NEUTRAL, 3.0).states[-1].eta[5]
    run = fly(gcs, n, (1000, 1000, 500, 0), 6.0)
    drift = max(abs(math.remainder(s.eta[5] - held, math.tau)) for s in run.states)
    fly(gcs, n, NEUTRAL, 1.0)
    arm(gcs, False)  # the assists disengage: what they learned goes to its parameters
    fly(gcs, n, NEUTRAL, 0.5)
    return math.degrees(drift), stack.status()


def test_what_the_assists_learned_holds_the_next_flight_after_a_restart(tmp_path: Path) -> None:
    params = tmp_path / "params.json"
    first = _start(MEMBERS["sitl"], tmp_path, params, "first")
    try:
        kick, status = _diagonal_flight(first)
    finally:
        first.stop()
    learned = status["assist"]["yaw_balance"]["reverse_error"]
    arm_m = status["assist"]["arm"]["height_error_m"]
    saved = json.loads(params.read_text())
    # SITL's thrusters push 29 % harder in reverse than the file's T200s (51.5 against
    # 39.9 N); the forward branch differs too, so the learned error is what the yaw shows
    assert 0.2 <= learned <= 0.5
    assert saved["AS_LRN_BAL"] == pytest.approx(learned, abs=0.002)
    assert saved["AS_LRN_ARM"] == pytest.approx(arm_m, abs=0.0005)
    second = _start(MEMBERS["sitl"], tmp_path, params, "second")
    try:
        seeded = second.status()["assist"]["yaw_balance"]["reverse_error"]
        drift, _ = _diagonal_flight(second)
    finally:
        second.stop()
    print(f"sitl: first diagonal {kick:.2f} deg (learned {learned:+.3f}, arm {arm_m:+.4f} m), "
          f"after the restart {drift:.2f} deg")
    assert seeded == pytest.approx(saved["AS_LRN_BAL"], abs=1e-4)
    assert kick >= 4.0  # the imbalance is there: the first flight could not know it
    assert drift <= 1.5, (kick, drift, learned)
