"""Pilot assists end to end: the daemon holds depth on the simulator's ArduSub telemetry.

On simulated time (`start_sim_stack`): the daemon, the simulated ArduSub and the ground station
run in one event loop whose clock is the simulation's, and the daemon is given that clock. The
assists date their samples by reception and step their loops on the daemon's clock, as on the
vehicle, so they meet the plant at its own pace however fast the machine computes it (a
simulation merely sped up against a wall-clock daemon would hand them a faster plant).
ATTITUDE at 50 Hz; the daemon asks for SCALED_PRESSURE2 itself after its preflight
(MAV_CMD_SET_MESSAGE_INTERVAL); DEPTH HOLD is selected with MAV_CMD_DO_SET_MODE to component
191, as a ground station does; the tether tug is a simulator-only DEBUG_VECT "EXT_F" (N, NED);
a commanded depth is SET_POSITION_TARGET_GLOBAL_INT to component 191. Depths and headings are
the simulator's true state (LOCAL_POSITION_NED, ATTITUDE as forwarded to the ground station).
The scenarios share one stack per mode family.
"""

from __future__ import annotations

import math

import numpy as np

from allocator import Vehicle
from tests.e2e.e2e_helpers import (
    DAEMON_COMPONENT,
    DEPTH_HOLD,
    MANUAL,
    NEUTRAL,
    Flight,
    Tracker,
    arm,
    depths,
    fly,
    set_mode,
)
from tests.support.procs import MavPeer
from tests.support.simstack import SimStack

Z_ONLY = 0b0000_1101_1111_1011  # POSITION_TARGET_TYPEMASK: every field ignored but z


def _step_response(flight: object, target_m: float) -> tuple[float, float, float]:
    """A depth step's overshoot past `target_m`, the time after which it stays within 2 cm and
    the mean error from 5 s on (m, s, m), on the simulator's true depth."""
    depth = depths(flight)
    states = flight.states  # type: ignore[attr-defined]
    t_s = np.array([s.t_s for s in states]) - states[0].t_s
    steady = float(np.abs(depth[t_s >= 5.0] - target_m).mean())
    over = float(max(0.0, (depth - target_m).max()))
    outside = t_s[np.abs(depth - target_m) > 0.02]
    return over, float(outside.max()) if outside.size else 0.0, steady


def test_depth_hold_end_to_end(start_sim_stack, gcs_for, sim_peer_for, vehicle: Vehicle) -> None:
    stack: SimStack = start_sim_stack(sim_telemetry_rate_hz=50.0)
    gcs = gcs_for(stack)
    sim = sim_peer_for(stack)
    stack.wait_preflight()
    arm(gcs)
    n = vehicle.n_thrusters
    fly(gcs, n, NEUTRAL, 1.0)
    hb = gcs.recv("HEARTBEAT", 2.0, lambda m: m.get_srcComponent() == DAEMON_COMPONENT)
    assert hb is not None and hb.custom_mode == MANUAL

    result, texts = set_mode(gcs, 7)  # CIRCLE: not ours
    assert result == 2  # DENIED
    for _ in range(20):  # the depth stream arrives once the daemon has asked for it
        result, texts = set_mode(gcs, DEPTH_HOLD)
        if result == 0:
            break
    assert result == 0, texts
    assert any("DEPTH HOLD" in t for t in texts), texts
    hb = gcs.recv("HEARTBEAT", 2.0, lambda m: m.get_srcComponent() == DAEMON_COMPONENT)
    assert hb is not None and hb.custom_mode == DEPTH_HOLD
    assert stack.status()["assist"]["mode"] == "DEPTH HOLD"

    # Settle, then take the target the daemon captured.
    fly(gcs, n, NEUTRAL, 3.0)
    target = stack.status()["assist"]["depth_target_m"]
    assert target is not None
    hold = depths(fly(gcs, n, NEUTRAL, 2.0))
    print(f"hold: target {target:.3f} m, error {np.abs(hold - target).max() * 100:.1f} cm")
    assert np.abs(hold - target).max() <= 0.02

    # Full forward: depth within ±4 cm (the loops' margins cost the last centimetre, §2 of
    # docs/assist.md).
    fwd = depths(fly(gcs, n, (1000, 0, 500, 0), 5.0))
    err_fwd = np.abs(fwd - target).max()
    # Full forward + full yaw (the horizontals saturated): within 5 cm, the verticals keep
    # their authority under the default whole-wrench policy.
    sat = depths(fly(gcs, n, (1000, 0, 500, 1000), 5.0))
    err_sat = np.abs(sat - target).max()
    print(f"full forward: {err_fwd * 100:.1f} cm; full forward + full yaw: {err_sat * 100:.1f} cm")
    assert err_fwd <= 0.04
    assert err_sat <= 0.05

    # A 20 N downward tug: back within 2 cm of the target within 5 s.
    fly(gcs, n, NEUTRAL, 3.0)
    sim.send(sim.mav.debug_vect_encode(b"EXT_F", 0, 0.0, 0.0, 20.0))
    tug = fly(gcs, n, NEUTRAL, 7.0)
    sim.send(sim.mav.debug_vect_encode(b"EXT_F", 0, 0.0, 0.0, 0.0))
    t = np.array([s.t_s for s in tug.states]) - tug.states[0].t_s
    d = depths(tug) - target
    outside = t[np.abs(d) > 0.02]
    back_s = float(outside.max()) if outside.size else 0.0
    print(f"20 N tug: peak {np.abs(d).max() * 100:.1f} cm, back within 2 cm after {back_s:.2f} s")
    assert np.abs(d).max() > 0.005  # the tug did move the vehicle
    assert back_s <= 5.0

    # Descend on the throttle, release: the depth reached is held (0.5 m step on the stick).
    start = depths(fly(gcs, n, NEUTRAL, 0.5))[-1]
    fly(gcs, n, (0, 0, 0, 0), 1.0)  # full down: 1 m/s once the rate is up
    step = fly(gcs, n, NEUTRAL, 6.0)
    target2 = stack.status()["assist"]["depth_target_m"]
    over, settle_s, steady = _step_response(step, target2)
    print(f"stick step {target2 - start:.2f} m: overshoot {over * 100:.1f} cm, settled within "
          f"2 cm after {settle_s:.2f} s, steady error {steady * 100:.1f} cm")
    assert target2 - start > 0.4
    assert over <= 0.10 and settle_s <= 5.0 and steady <= 0.02

    # A commanded 0.5 m step (SET_POSITION_TARGET_GLOBAL_INT, as ArduSub takes in ALT_HOLD),
    # measured on the simulator's true depth.
    start = depths(fly(gcs, n, NEUTRAL, 0.5))[-1]
    goal = float(target2) + 0.5
    _depth_target(gcs, goal)
    cmd = fly(gcs, n, NEUTRAL, 6.0)
    d3 = depths(cmd)
    over, settle_s, steady = _step_response(cmd, goal)
    print(f"commanded step {goal - start:.2f} m: overshoot {over * 100:.1f} cm, settled within "
          f"2 cm after {settle_s:.2f} s, steady error {steady * 100:.1f} cm")
    assert abs(d3[0] - goal) > 0.4  # it started 0.5 m away: the command moved it
    assert over <= 0.10 and settle_s <= 5.0 and steady <= 0.02
    assert stack.status()["assist"]["position_targets"]["accepted"] == 1

    result, _ = set_mode(gcs, MANUAL)
    assert result == 0


def _depth_target(gcs: MavPeer, depth_m: float) -> None:
    """SET_POSITION_TARGET_GLOBAL_INT to component 191: alt above home (the surface), z only."""
    gcs.send(gcs.mav.set_position_target_global_int_encode(
        0, 1, DAEMON_COMPONENT, 6, Z_ONLY, 0, 0, -depth_m, 0, 0, 0, 0, 0, 0, 0, 0))


def _headings(flight: Flight) -> np.ndarray:
    return np.unwrap(np.array([s.eta[5] for s in flight.states]))


def _yaw_and_release(gcs: MavPeer, n: int, turn_rad: float, after_s: float,
                     stick: int = 1000) -> tuple[float, float]:
    """Yaw stick until the heading has turned ``turn_rad``, then centred for ``after_s``:
    (the rate at release, rad/s; the largest excursion past the heading at release, rad)."""
    flight, tracker = Flight(), Tracker(n)
    release: int | None = None  # index of the last state before the stick was centred
    rate = 0.0
    deadline = gcs.now() + 30.0
    next_send = 0.0
    while gcs.now() < deadline:
        now = gcs.now()
        if now >= next_send:
            yaw = 0 if release is not None else stick
            gcs.send(gcs.mav.manual_control_encode(1, 0, 0, 500, yaw, 0))
            next_send = now + 0.05
        for msg in gcs.read_datagram(max(0.001, next_send - gcs.now())):
            tracker.feed(msg, flight)
        if not flight.states:
            continue
        psi = _headings(flight)  # unwrapped over the whole manoeuvre
        if release is None and psi[-1] - psi[0] >= turn_rad:
            release, rate = len(psi) - 1, float(flight.states[-1].nu[5])
            next_send = 0.0  # centre the stick now
        elif (release is not None
              and flight.states[-1].t_s - flight.states[release].t_s >= after_s):
            return rate, float(np.abs(psi[release:] - psi[release]).max())
    raise AssertionError("the yaw manoeuvre did not complete in 30 s of simulated time")


def test_stabilize_keeps_level_and_heading(start_sim_stack, gcs_for, vehicle: Vehicle) -> None:
    stack: SimStack = start_sim_stack(sim_telemetry_rate_hz=50.0)
    gcs = gcs_for(stack)
    stack.wait_preflight()
    arm(gcs)
    n = vehicle.n_thrusters
    manual = fly(gcs, n, (0, 1000, 500, 0), 4.0)  # full sway in MANUAL: it rolls
    roll_manual = max(abs(s.eta[3]) for s in manual.window(2.0))
    fly(gcs, n, NEUTRAL, 3.0)
    for _ in range(20):
        result, texts = set_mode(gcs, 0)  # STABILIZE
        if result == 0:
            break
    assert result == 0, texts
    fly(gcs, n, NEUTRAL, 2.0)
    stab = fly(gcs, n, (0, 1000, 500, 0), 6.0)
    roll = max(abs(s.eta[3]) for s in stab.states)
    print(f"full sway: roll {np.degrees(roll_manual):.1f} deg in MANUAL, "
          f"{np.degrees(roll):.2f} deg in STABILIZE")
    assert np.degrees(roll_manual) > 5.0
    assert np.degrees(roll) <= 2.0

    # Heading held with the yaw stick centred: 60 s of full surge and sway.
    psi0 = _headings(fly(gcs, n, NEUTRAL, 3.0))[-1]
    drift = np.degrees(np.abs(_headings(fly(gcs, n, (1000, 1000, 500, 0), 60.0,
                                            timeout_s=90.0)) - psi0).max())
    # Full yaw stick to 90 degrees (45 deg/s), released: it stops where it was let go.
    fly(gcs, n, NEUTRAL, 3.0)
    rate, past = _yaw_and_release(gcs, n, math.radians(90.0), 5.0)
    # A depth target outside DEPTH HOLD is refused and moves nothing.
    depth0 = depths(fly(gcs, n, NEUTRAL, 0.5))[-1]
    _depth_target(gcs, depth0 + 0.5)
    # (taken, it would have the vehicle 0.4 m deeper within these 2 s)
    kept = np.abs(depths(fly(gcs, n, NEUTRAL, 2.0)) - depth0).max()
    assert stack.status()["assist"]["position_targets"]["wrong_mode"] == 1

    # MANUAL: the same surge and sway turn it (the hull's Munk moment in diagonal motion); a
    # yaw stick giving about the same rate, released, lets it coast on.
    result, _ = set_mode(gcs, MANUAL)
    assert result == 0
    psi_m = _headings(fly(gcs, n, NEUTRAL, 3.0))[-1]
    drift_m = np.degrees(np.abs(_headings(fly(gcs, n, (1000, 1000, 500, 0), 5.0)) - psi_m).max())
    fly(gcs, n, NEUTRAL, 3.0)
    rate_m, past_m = _yaw_and_release(gcs, n, math.radians(90.0), 5.0, stick=120)
    print(f"heading drift, full surge + sway: {drift:.2f} deg in 60 s in STABILIZE, "
          f"{drift_m:.1f} deg in 5 s in MANUAL; yaw release at {np.degrees(rate):.0f} deg/s: "
          f"{np.degrees(past):.1f} deg past (MANUAL at {np.degrees(rate_m):.0f} deg/s: "
          f"{np.degrees(past_m):.1f} deg); depth with a refused target within "
          f"{kept * 100:.1f} cm")
    assert drift <= 2.0  # 1.1-1.5° measured (0.2-0.6° before the loops had margins, §2)
    assert np.degrees(past) <= 5.0
    assert kept <= 0.1
    assert drift_m > 1.0
    assert past_m > 2.0 * past
