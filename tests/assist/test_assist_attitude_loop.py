"""STABILIZE in closed loop on the simulator: heading hold, yaw stick release, level in sway."""

from __future__ import annotations

import math

import numpy as np

from service.assist import AssistMode, ModeChange
from tests.assist.assist_loop import ClosedLoop, heading_unwrapped


def stabilized(seconds: float = 2.0) -> ClosedLoop:
    loop = ClosedLoop()
    loop.run(0.2)
    assert loop.request(AssistMode.STABILIZE) is ModeChange.ACCEPTED
    loop.run(seconds)
    return loop


def test_heading_drifts_under_2_degrees_in_60_s_of_full_surge_and_sway() -> None:
    loop = stabilized()
    start = heading_unwrapped(loop.trace)[-1]
    span = loop.run(60.0, x=1000, y=1000)
    heading = heading_unwrapped(loop.trace)[span]
    # 1.4° measured; 0.5° with the gains of before, which had 21° of phase margin
    # (docs/assist.md §2)
    assert math.degrees(np.abs(heading - start).max()) <= 2.0
    travelled = loop.sim.eta[:2]
    assert np.hypot(*travelled) > 20.0  # it did fly, diagonally, at over 0.3 m/s
    scales = [a.subsystem_scales[0] for a in loop.trace.allocations[span]]
    assert max(scales) < 0.8  # beyond the attainable set the whole time: P holds alone


def test_heading_holds_in_manual_it_does_not() -> None:
    # The same manoeuvre without the assist turns the vehicle (the contrast to the test above).
    loop = ClosedLoop()
    span = loop.run(20.0, x=1000, y=1000)
    heading = heading_unwrapped(loop.trace)[span]
    assert math.degrees(np.abs(heading - heading[0]).max()) > 20.0


def test_yaw_stick_through_90_degrees_then_release_stops_within_5_degrees() -> None:
    for r in (1000, -1000):
        loop = stabilized()
        start = heading_unwrapped(loop.trace)[-1]
        while abs(heading_unwrapped(loop.trace)[-1] - start) < math.radians(90.0):
            loop.cycle(r=r)
            assert loop.sim.time_s < 10.0
        released = heading_unwrapped(loop.trace)[-1]
        rate = loop.trace.yaw_rate_rad_s[-1]
        assert abs(rate) > math.radians(35.0)  # it was turning briskly when let go
        span = loop.run(5.0)
        after = heading_unwrapped(loop.trace)[span]
        # 4.6° measured with the braking feed-forward (6.4° on the derivative term alone)
        assert math.degrees(np.abs(after - released).max()) <= 5.0
        held = loop.trace.outputs[-1].heading_target_rad
        assert held is not None
        # back on the heading captured (0.6° off 5 s later: the loop closes the last of the stop
        # on its integral term)
        assert math.degrees(abs(math.remainder(held - loop.trace.yaw_rad[-1],
                                               2 * math.pi))) <= 1.0


def test_stabilize_keeps_roll_and_pitch_within_4_5_degrees_in_full_sway() -> None:
    for y in (1000, -1000):
        loop = stabilized()
        span = loop.run(10.0, y=y)
        # 3.8° measured (MANUAL: 15°, the test below)
        assert math.degrees(np.abs(loop.trace.array("roll_rad")[span]).max()) <= 4.5
        assert math.degrees(np.abs(loop.trace.array("pitch_rad")[span]).max()) <= 2.0
        assert abs(loop.sim.nu[1]) > 0.5  # swaying at over half a metre per second


def test_full_sway_rolls_the_vehicle_in_manual() -> None:
    loop = ClosedLoop()
    span = loop.run(10.0, y=1000)
    assert math.degrees(np.abs(loop.trace.array("roll_rad")[span]).max()) > 5.0


def test_attitude_lost_in_flight_drops_to_manual_with_a_status_text() -> None:
    loop = stabilized()
    loop.sensors_on["attitude"] = False
    events: list[str] = []
    for _ in range(40):
        events += loop.cycle(y=1000).events
    assert loop.assist.mode is AssistMode.MANUAL
    assert len(events) == 1 and events[0].startswith("ASSIST: no ATTITUDE for 0.5")
    assert loop.trace.outputs[-1].tau_correction == (0.0,) * 6
    assert loop.request(AssistMode.STABILIZE) is ModeChange.REFUSED
