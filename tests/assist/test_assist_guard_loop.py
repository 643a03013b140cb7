"""The oscillation guard in closed loop on the simulator: a loop made to limit-cycle (gains ten
times too high, or a slow link) is given back to the pilot; a healthy one never is."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from service.assist import AssistGains, AssistMode, GuardAxis, GuardConfig, ModeChange
from tests.assist.assist_loop import ClosedLoop

# The gains these tests destabilise, as absolute numbers (the tuned defaults may move): a
# well-behaved roll, heading and depth loop on this plant at 10 ms of latency.
SANE = dataclasses.replace(
    AssistGains(), roll_kp_nm_rad=20.0, roll_ki_nm_rads=20.0, roll_kd_nms_rad=5.0,
    yaw_kp_nm_rad=30.0, yaw_ki_nm_rads=10.0, yaw_kd_nms_rad=8.0,
    depth_kp_n_m=400.0, depth_ki_n_ms=400.0, depth_kd_ns_m=130.0)
DOF = {GuardAxis.DEPTH: 2, GuardAxis.ROLL: 3, GuardAxis.YAW: 5}


def out_max(gains: AssistGains, axis: GuardAxis) -> float:
    return {GuardAxis.DEPTH: gains.depth_out_max_n, GuardAxis.ROLL: gains.roll_out_max_nm,
            GuardAxis.YAW: gains.yaw_out_max_nm}[axis]


def ten_times(axis: GuardAxis) -> AssistGains:
    """SANE with the proportional and derivative gains of ``axis`` ten times too high."""
    g, name = SANE, {GuardAxis.DEPTH: ("depth_kp_n_m", "depth_kd_ns_m"),
                     GuardAxis.ROLL: ("roll_kp_nm_rad", "roll_kd_nms_rad"),
                     GuardAxis.YAW: ("yaw_kp_nm_rad", "yaw_kd_nms_rad")}[axis]
    return dataclasses.replace(g, **{n: 10.0 * getattr(g, n) for n in name})


def engaged(loop: ClosedLoop, mode: AssistMode) -> ClosedLoop:
    loop.run(0.2)
    assert loop.request(mode) is ModeChange.ACCEPTED
    return loop


CASES = [(GuardAxis.ROLL, AssistMode.STABILIZE), (GuardAxis.YAW, AssistMode.STABILIZE),
         (GuardAxis.DEPTH, AssistMode.DEPTH_HOLD)]


@pytest.mark.parametrize(("axis", "mode"), CASES)
def test_a_limit_cycling_loop_drops_to_manual_within_2_s_and_stays_there(
        axis: GuardAxis, mode: AssistMode) -> None:
    gains = ten_times(axis)
    loop = engaged(ClosedLoop(gains), mode)
    span = loop.run(6.0)
    outs = loop.trace.outputs[span]
    time_s = loop.trace.array("time_s")[span]
    bound = out_max(gains, axis)
    # the depth loop's output is a vertical force: on this level vehicle, its body Z
    started = next(i for i, o in enumerate(outs) if abs(o.tau_correction[DOF[axis]])
                   >= 0.95 * bound)  # the correction first at its bound: the cycle is on
    tripped = next(i for i, o in enumerate(outs) if o.mode is AssistMode.MANUAL)
    assert time_s[tripped] - time_s[started] <= 2.0
    assert outs[tripped].events[-1] == f"ASSIST: {axis.label} oscillating, MANUAL"
    assert outs[tripped].guard_tripped is axis
    assert loop.assist.guard.trips[axis] == 1 and sum(loop.assist.guard.trips.values()) == 1
    # From the tripping cycle on: MANUAL, no correction, no further event, no re-engagement.
    assert all(o.mode is AssistMode.MANUAL and o.tau_correction == (0.0,) * 6
               for o in outs[tripped:])
    assert not any(o.events for o in outs[tripped + 1:])


@pytest.mark.parametrize(("axis", "mode"), CASES)
def test_without_the_guard_the_same_loop_thrashes_on(axis: GuardAxis, mode: AssistMode) -> None:
    # The contrast that gives the test above its meaning: the plant really limit-cycles.
    gains = ten_times(axis)
    loop = ClosedLoop(gains)
    loop.assist.guard.configure(GuardConfig(enabled=False))
    engaged(loop, mode)
    span = loop.run(6.0)
    last_2_s = loop.trace.outputs[span][-100:]
    assert all(o.mode is mode for o in last_2_s)
    u = np.array([o.tau_correction[DOF[axis]] for o in last_2_s])
    bound = out_max(gains, axis)
    assert u.max() >= 0.95 * bound and u.min() <= -0.95 * bound  # bang-bang, both ways
    assert np.count_nonzero(np.diff(np.sign(u))) >= 4


def test_a_slow_link_makes_the_roll_loop_swing_and_the_guard_trips_on_the_swing() -> None:
    # 150 ms of ATTITUDE latency on gains tuned for 10 ms: a growing roll oscillation, mostly
    # short of the moment bound; criterion (b) trips within 2 s of the first swing over 6°.
    loop = engaged(ClosedLoop(SANE, latency_s=0.15), AssistMode.STABILIZE)
    span = loop.run(8.0)
    time_s = loop.trace.array("time_s")[span]
    roll = np.degrees(loop.trace.array("roll_rad")[span])
    outs = loop.trace.outputs[span]
    tripped = next(i for i, o in enumerate(outs) if o.mode is AssistMode.MANUAL)
    turns = [i for i in range(1, tripped) if (roll[i] - roll[i - 1]) * (roll[i + 1] - roll[i]) < 0]
    first_big = next(a for a, b in itertools.pairwise(turns) if abs(roll[b] - roll[a]) > 6.0)
    assert time_s[tripped] - time_s[first_big] <= 2.0
    assert outs[tripped].events[-1] == "ASSIST: ROLL oscillating, MANUAL"
    last = loop.assist.guard.last_trip
    assert last is not None and last[1].value == "hold_swing"
    # the contrast: at 10 ms the same gains hold level without a trip
    calm = engaged(ClosedLoop(SANE), AssistMode.STABILIZE)
    calm.run(8.0)
    assert calm.assist.mode is AssistMode.STABILIZE


def test_asking_again_after_a_trip_engages_and_the_guard_watches_afresh() -> None:
    loop = engaged(ClosedLoop(ten_times(GuardAxis.ROLL)), AssistMode.STABILIZE)
    while loop.assist.mode is not AssistMode.MANUAL:
        loop.cycle()
        assert loop.sim.time_s < 5.0
    loop.run(3.0)  # the pilot flies by hand a while: nothing re-engages
    assert loop.assist.mode is AssistMode.MANUAL
    assert loop.request(AssistMode.STABILIZE) is ModeChange.ACCEPTED
    out = loop.cycle()
    assert out.mode is AssistMode.STABILIZE and out.guard_tripped is None
    while loop.assist.mode is not AssistMode.MANUAL:  # the gains are still wrong: again
        loop.cycle()
        assert loop.sim.time_s < 12.0
    assert loop.assist.guard.trips[GuardAxis.ROLL] == 2


def test_a_healthy_loop_never_trips_through_saturating_manoeuvres() -> None:
    loop = engaged(ClosedLoop(), AssistMode.DEPTH_HOLD)
    loop.run(3.0)
    span = loop.run(20.0, x=1000, r=1000)  # full forward and full yaw
    turned = np.unwrap(loop.trace.array("yaw_rad")[span])
    assert abs(turned[-1] - turned[0]) > 10.0  # it turned, briskly
    span = loop.run(10.0, x=1000, y=1000, r=1000)  # beyond the horizontal attainable set
    assert np.median([a.subsystem_scales[0] for a in loop.trace.allocations[span]]) < 0.8
    loop.run(3.0)  # released: the heading brakes at the moment bound, then holds
    for r in (1000, -1000):
        loop.run(2.0, r=r)
    loop.run(3.0)
    loop.sim.set_external_force_ned(0.0, 0.0, 100.0)  # more than the verticals can hold
    loop.run(4.0)
    loop.sim.set_external_force_ned(0.0, 0.0, 0.0)
    loop.run(6.0)
    assert loop.assist.set_depth_target(4.0, loop.estimate.snapshot(loop.sim.time_s))
    loop.run(8.0)
    outs = loop.trace.outputs
    assert all(o.mode is AssistMode.DEPTH_HOLD and o.guard_tripped is None for o in outs[11:])
    assert sum(loop.assist.guard.trips.values()) == 0
    assert math.isclose(loop.trace.depth_m[-1], 4.0, abs_tol=0.05)
