"""A thruster mounted the other way round: MOT1_DIR = -1 restores the motion, the bounds hold.

The simulator's vehicle has thruster 1 (front right) reversed; the daemon allocates for the
shipped vehicle until MOT1_DIR = -1 is set over MAVLink. Then the allocator is rebuilt with the
thruster reversed (its PWM mirrored, its bounds mirrored: a T200's forward side now pushes
against d_b) and the simulator applies the wrench asked for. On simulated time
(`start_sim_stack`), 50 Hz output.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from allocator import Allocator, Vehicle
from tests.e2e.e2e_helpers import arm, demanded, drain, fly
from tests.support.procs import VEHICLE_FILE, MavPeer, manual_control
from tests.support.simstack import SimStack

FLIGHT_S = 1.5  # per manoeuvre, simulation time: the thrust has settled (T200 lag) by its end
HALF_FORWARD = (500, 0, 500, 0)
# full astern and to starboard: thruster 1 (d_b aft and to starboard) at its positive bound,
# which reversed is the T200's weaker reverse side
ASTERN_STARBOARD = (-1000, 1000, 500, 0)
AHEAD_PORT = (1000, -1000, 500, 0)


def _thruster_1_reversed(tmp_path: Path) -> Path:
    """The shipped vehicle file with thruster 1 mounted the other way round."""
    raw = yaml.safe_load(VEHICLE_FILE.read_text())
    raw["curve_table"] = str(VEHICLE_FILE.parent / raw["curve_table"])
    raw["thrusters"][0]["reversed"] = True
    path = tmp_path / "reversed.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def _set_and_read(gcs: MavPeer, name: str, value: float, names: set[str]) -> dict[str, float]:
    """PARAM_SET `name`, then the PARAM_VALUEs of `names` that come within 5 s; the pilot's
    input goes on meanwhile (no failsafe)."""
    drain(gcs)  # the telemetry piled up meanwhile: the answer must not wait behind it
    gcs.send(gcs.mav.param_set_encode(1, 191, name.encode(), value, 9))
    got: dict[str, float] = {}
    deadline = gcs.now() + 5.0
    while set(got) != names and gcs.now() < deadline:
        manual_control(gcs)
        for msg in gcs.collect(0.05, "PARAM_VALUE"):
            if msg.param_id in names:
                got[msg.param_id] = float(msg.param_value)
    return got


def test_reversed_thruster_restored_by_mot_dir(start_sim_stack, gcs_for, vehicle: Vehicle,
                                               tmp_path: Path) -> None:
    # the stack gives its vehicle to the simulator; the daemon keeps the shipped one
    stack: SimStack = start_sim_stack(vehicle_path=_thruster_1_reversed(tmp_path),
                                      daemon_overrides={"vehicle": str(VEHICLE_FILE)})
    gcs = gcs_for(stack)
    arm(gcs)
    n = vehicle.n_thrusters
    fly(gcs, n, (0, 0, 500, 0), FLIGHT_S)
    tau_d = demanded(stack, *HALF_FORWARD[:2])
    wrong = fly(gcs, n, HALF_FORWARD, FLIGHT_S).states[-1].tau_b
    # the premise: the reversed thruster pushes against the allocation (yaw and sway appear)
    assert np.abs(wrong[[0, 1, 5]] - tau_d[[0, 1, 5]]).max() > 10.0, wrong

    echoed = _set_and_read(gcs, "MOT1_DIR", -1.0, {"MOT1_DIR", "THR1_FMAX", "THR1_FMIN"})
    assert echoed.get("MOT1_DIR") == -1.0, echoed
    # the T200's forward 51.4 N now points against d_b, its reverse 39.9 N along it
    assert echoed["THR1_FMAX"] == np.float32(39.9) and echoed["THR1_FMIN"] == np.float32(-51.4)
    status: dict[str, Any] = {}
    for _ in range(50):  # rebuilt off the hot path
        status = stack.status()
        if status.get("allocator", {}).get("reversed", [False])[0]:
            break
        fly(gcs, n, (0, 0, 500, 0), 0.1)
    assert status["allocator"]["reversed"] == [True] + [False] * 5

    # what the daemon should now command: the thruster reversed, its bounds mirrored
    reversed_vehicle = vehicle.with_thruster(0, reversed_=True, f_min_n=-51.4, f_max_n=39.9)
    allocator = Allocator(reversed_vehicle, compensate_coupling=True)
    want_half = allocator.allocate(tau_d).tau_achieved  # pitch (M) is no thruster's here
    right = fly(gcs, n, HALF_FORWARD, FLIGHT_S).states[-1].tau_b
    print(f"half forward: |TAU_B - wanted| {np.abs(wrong - want_half).max():.1f} with the "
          f"thruster reversed, {np.abs(right - want_half).max():.2f} after MOT1_DIR = -1")
    np.testing.assert_allclose(right, want_half, atol=0.2)

    # saturated: thruster 1 stays inside its mirrored bounds
    want = allocator.allocate(demanded(stack, *ASTERN_STARBOARD[:2]))
    flight = fly(gcs, n, ASTERN_STARBOARD, FLIGHT_S)
    last = flight.states[-1]
    print(f"full astern + starboard: thruster 1 {last.thrust_n[0]:+.2f} N (allocated "
          f"{want.thrust_n[0]:+.2f} N, bounds [{allocator.f_min_n[0]:.1f}, "
          f"{allocator.f_max_n[0]:.1f}]), TAU_B {np.round(last.tau_b, 2)}")
    assert not want.feasible  # the premise: saturated, thruster 1 at 39.9 N, not 51.4 N
    assert want.thrust_n[0] == np.float64(allocator.f_max_n[0]) < 40.0
    np.testing.assert_allclose(last.thrust_n, want.thrust_n, atol=0.5)
    np.testing.assert_allclose(last.tau_b, want.tau_achieved, atol=0.5)
    for state in flight.states:
        assert allocator.f_min_n[0] - 0.5 <= state.thrust_n[0] <= allocator.f_max_n[0] + 0.5

    # full ahead and to port: thruster 1 at its negative bound, the T200's forward side, -51.4 N
    # (unmirrored bounds would have held it to -39.9 N)
    want = allocator.allocate(demanded(stack, *AHEAD_PORT[:2]))
    last = fly(gcs, n, AHEAD_PORT, FLIGHT_S).states[-1]
    print(f"full ahead + port: thruster 1 {last.thrust_n[0]:+.2f} N (allocated "
          f"{want.thrust_n[0]:+.2f} N)")
    assert want.thrust_n[0] == np.float64(allocator.f_min_n[0]) < -51.0
    np.testing.assert_allclose(last.thrust_n, want.thrust_n, atol=0.5)
