"""The failsafe action end to end: FS_ACTION 1 holds depth when the pilot is lost, 0 goes neutral.

On simulated time (`start_sim_stack`: the daemon's failsafe timeout, the assists' loops and the
simulator's physics on one clock, the simulation's), ATTITUDE at 50 Hz, the depth streams the
daemon asks for after its preflight. The pilot sits in MANUAL with centred sticks, then goes
silent while a 10 N upward tug (the simulator's DEBUG_VECT "EXT_F", N, NED) pulls at the
vehicle: held, the depth stays within a few cm; neutral, the tug lifts it. Without a depth source
(the simulator's depth streams switched off) FS_ACTION 1 goes neutral as well. Depth from the
simulator's LOCAL_POSITION_NED, thruster PWM from its SERVO_OUTPUT_RAW, both read by a direct
peer of the simulator. The simulated ArduSub's pilot-input failsafe is set to warn only
(``FS_PILOT_INPUT`` 1): with its default (2, disarm) ArduSub disarms ``FS_PILOT_TIMEOUT`` after the
last MANUAL_CONTROL in the script output mode, and the hold ends there.
"""

from __future__ import annotations

from typing import Any

import pytest

from allocator import Vehicle
from tests.e2e.e2e_helpers import arm, fly
from tests.support.procs import MavPeer, statustexts
from tests.support.simstack import SimStack

FAILSAFE_S = 0.5
HOLD_S = 6.0  # FS_HOLD_S: the hold ends in neutral after this
TUG_UP_N = -10.0  # NED: up
CALM_S = 1.5  # watched after the timeout, before the tug
TUG_S = 3.0
NEUTRAL = (0, 0, 500, 0)
# ArduSub's own pilot-input failsafe disarms FS_PILOT_TIMEOUT (3 s) after the last MANUAL_CONTROL
# with its default FS_PILOT_INPUT 2, which ends any hold; 1 is "warn only"
AUTOPILOT_WARNS = {"FS_PILOT_INPUT": 1.0}
SET_MESSAGE_INTERVAL = 511
DEPTH_STREAMS = (137, 33)  # SCALED_PRESSURE2, GLOBAL_POSITION_INT


def _pwm(msg: Any, vehicle: Vehicle) -> list[int]:
    return [int(getattr(msg, f"servo{t.channel}_raw")) for t in vehicle.thrusters]


def _watch(sim: MavPeer, vehicle: Vehicle,
           duration_s: float) -> tuple[list[float], list[list[int]]]:
    """Depths (m) and thruster PWMs the simulator publishes for `duration_s`."""
    depths: list[float] = []
    pwms: list[list[int]] = []
    for msg in sim.collect(duration_s, ("LOCAL_POSITION_NED", "SERVO_OUTPUT_RAW")):
        if msg.get_type() == "LOCAL_POSITION_NED":
            depths.append(float(msg.z))
        else:
            pwms.append(_pwm(msg, vehicle))
    return depths, pwms


def _lose_the_pilot(action: str, depth_source: bool, start_sim_stack: Any, gcs_for: Any,
                    sim_peer_for: Any, vehicle: Vehicle,
                    sim_params: dict[str, float] = AUTOPILOT_WARNS) -> dict[str, Any]:
    stack: SimStack = start_sim_stack(
        sim_telemetry_rate_hz=50.0, failsafe_timeout_s=FAILSAFE_S,
        daemon_overrides={"failsafe": {"action": action, "hold_s": HOLD_S}},
        sim_params=sim_params)
    gcs = gcs_for(stack)
    sim = sim_peer_for(stack)
    stack.wait_preflight()
    arm(gcs)
    n = vehicle.n_thrusters
    fly(gcs, n, NEUTRAL, 1.0)
    deadline = stack.now() + 10.0
    while stack.status().get("assist", {}).get("depth_m") is None:
        assert stack.now() < deadline, "no depth from the simulator"
        fly(gcs, n, NEUTRAL, 0.2)
    if not depth_source:
        for msg_id in DEPTH_STREAMS:
            sim.send(sim.mav.command_long_encode(1, 1, SET_MESSAGE_INTERVAL, 0, float(msg_id),
                                                 -1.0, 0, 0, 0, 0, 0))
        while stack.status().get("assist", {}).get("depth_m") is not None:
            assert stack.now() < deadline, "the depth streams did not stop"
            fly(gcs, n, NEUTRAL, 0.2)
    fly(gcs, n, NEUTRAL, 1.0)
    sim.drain()
    gcs.drain()
    at_loss, _ = _watch(sim, vehicle, 0.1)
    silent_from = stack.now()  # no MANUAL_CONTROL from here on
    calm, calm_pwms = _watch(sim, vehicle, FAILSAFE_S + CALM_S)
    status = stack.status()
    sim.send(sim.mav.debug_vect_encode(b"EXT_F", 0, 0.0, 0.0, TUG_UP_N))
    tugged, pwms = _watch(sim, vehicle, TUG_S)
    sim.send(sim.mav.debug_vect_encode(b"EXT_F", 0, 0.0, 0.0, 0.0))
    texts = statustexts(gcs.collect(0.3, "STATUSTEXT"))
    return {"stack": stack, "sim": sim, "d0": at_loss[-1], "calm": calm, "tugged": tugged,
            "pwms": calm_pwms + pwms, "status": status, "texts": texts,
            "silent_from": silent_from}


def test_hold_depth_on_pilot_loss(start_sim_stack, gcs_for, sim_peer_for,
                                  vehicle: Vehicle) -> None:
    run = _lose_the_pilot("depth_hold", True, start_sim_stack, gcs_for, sim_peer_for, vehicle)
    calm = max(abs(d - run["d0"]) for d in run["calm"])
    target = run["status"]["assist"]["depth_target_m"]
    tugged = max(abs(d - target) for d in run["tugged"])
    print(f"FS_ACTION 1: depth within {calm * 100:.1f} cm of the depth at the loss for "
          f"{FAILSAFE_S + CALM_S:.1f} s; then within {tugged * 100:.1f} cm of the held "
          f"{target:.3f} m for {TUG_S:g} s of a {abs(TUG_UP_N):g} N tug")
    assert calm <= 0.03, run["status"]
    assert tugged <= 0.05
    verticals = [p[4:] for p in run["pwms"][-10:]]
    assert all(v != [1500, 1500] for v in verticals)  # the verticals hold against the tug
    assert run["status"]["failsafe"] is True
    assert run["status"]["failsafe_action"]["holding"] is True
    assert run["status"]["assist"]["mode"] == "DEPTH HOLD"
    assert any("Pilot input lost: holding depth" in t for t in run["texts"]), run["texts"]
    # FS_HOLD_S after the loss: neutral, whatever the depth does
    sim = run["sim"]
    left_s = FAILSAFE_S + HOLD_S - (run["stack"].now() - run["silent_from"])
    _, later = _watch(sim, vehicle, left_s + 0.5)
    assert later[-1] == [1500] * 6
    assert not run["stack"].status()["failsafe_action"]["holding"]


@pytest.mark.parametrize("action,depth_source", [("neutral", True), ("depth_hold", False)],
                         ids=["fs-action-0", "no-depth-source"])
def test_neutral_on_pilot_loss(start_sim_stack, gcs_for, sim_peer_for, vehicle: Vehicle,
                               action: str, depth_source: bool) -> None:
    run = _lose_the_pilot(action, depth_source, start_sim_stack, gcs_for, sim_peer_for, vehicle)
    rise = run["d0"] - min(run["tugged"])
    print(f"{action}, depth source {depth_source}: the tug lifted it {rise * 100:.1f} cm")
    after = run["pwms"][len(run["pwms"]) // 3:]  # well past the timeout
    assert after and all(p == [1500] * 6 for p in after), after
    assert rise > 0.10  # the contrast: nothing holds it
    assert run["status"]["failsafe"] is True
    assert run["status"]["failsafe_action"]["holding"] is False
    assert any("Pilot input lost: thrusters neutral" in t for t in run["texts"]), run["texts"]


def test_ardusubs_own_pilot_failsafe_ends_the_hold(start_sim_stack, gcs_for, sim_peer_for,
                                                   vehicle: Vehicle) -> None:
    # ArduSub's default FS_PILOT_INPUT 2: the preflight says what it does to the hold
    run = _lose_the_pilot("depth_hold", True, start_sim_stack, gcs_for, sim_peer_for, vehicle,
                          sim_params={})
    stack = run["stack"]
    findings = {f["parameter"]: f for f in stack.status()["preflight"]["findings"]}
    assert findings["FS_PILOT_INPUT"]["fatal"] is False
    assert run["status"]["failsafe_action"]["holding"] is True  # held at first
    # FS_PILOT_TIMEOUT (3 s) after the last MANUAL_CONTROL ArduSub disarms; the daemon follows
    _, later = _watch(run["sim"], vehicle, max(0.5, 3.5 - (stack.now() - run["silent_from"])))
    assert later[-1] == [1500] * 6
    status = stack.status()
    assert status["armed"] is False and status["failsafe_action"]["holding"] is False
