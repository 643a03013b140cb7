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
"""

from __future__ import annotations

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


def _start(member: dict[str, Any], tmp_path: Path) -> SimStack:
    base = member.get("sim_file", DEFAULT_SIM_CONFIG)
    plant_vehicle = member.get("plant_vehicle", VEHICLE_FILE)
    daemon_vehicle = member.get("daemon_vehicle", VEHICLE_FILE)
    options = StackOptions(
        vehicle_path=plant_vehicle, sim_config_path=_sim_file(tmp_path, base,
                                                              member.get("plant", {})),
        sim_telemetry_rate_hz=50.0,
        # the shipped pilot gain (0.5), at which docs/assist.md states the targets
        daemon_overrides={"vehicle": str(daemon_vehicle), "pilot": {"gain": {"default": 0.5}}},
        sim_params=member.get("sim_params", {}))
    return SimStack(options, tmp_path / "stack", latency_s=member.get("latency_s", 0.0)).start()


def _saturated(flight: Flight, vehicle_bounds: tuple[float, float]) -> int:
    """Output periods in which a thruster sat at a bound of its thrust."""
    low, high = vehicle_bounds
    return sum(1 for s in flight.states
               if np.any(s.thrust_n >= high - 0.5) or np.any(s.thrust_n <= low + 0.5))


@pytest.mark.parametrize("name", list(MEMBERS))
def test_the_assists_hold_through_the_daemon_on_a_plant_they_were_not_tuned_on(
        name: str, tmp_path: Path) -> None:
    stack = _start(MEMBERS[name], tmp_path)
    try:
        assert stack.daemon is not None
        n = stack.daemon.vehicle.n_thrusters
        gcs = stack.peer(system=255, component=190, remote=stack.gcs_address)
        gcs.send(gcs.mav.heartbeat_encode(6, 8, 0, 0, 4))
        stack.wait_preflight()
        arm(gcs)
        fly(gcs, n, NEUTRAL, 1.0)
        for _ in range(20):  # the depth stream arrives once the daemon has asked for it
            result, texts = set_mode(gcs, DEPTH_HOLD)
            if result == 0:
                break
        assert result == 0, texts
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
