"""AssistController without a vehicle: modes, supervision, bumpless engagement, holds, windup."""

from __future__ import annotations

import math

import pytest

from service.assist import (
    AssistController,
    AssistGains,
    AssistMode,
    EstimateSnapshot,
    ModeChange,
    PilotSticks,
    SaturationFeedback,
    VehicleEstimate,
    split_for_allocation,
)

BLUEROV2_OWNERS = (0, 0, 1, 1, None, 0)  # horizontal X Y N, vertical Z K, no M
SURFACE_HPA = 1013.25
HOLD = PilotSticks()


class Bench:
    """An estimate fed by hand, a controller, and a clock in 20 ms cycles."""

    def __init__(self, gains: AssistGains | None = None) -> None:
        self.est = VehicleEstimate()
        self.ctl = AssistController(gains, owners=BLUEROV2_OWNERS)
        self.t = 0.0

    def sense(self, *, depth_m: float | None = 2.0, roll: float = 0.0, pitch: float = 0.0,
              yaw: float = 0.0, r: float = 0.0) -> None:
        self.est.feed_attitude(self.t, roll, pitch, yaw, 0.0, 0.0, r)
        if depth_m is not None:
            self.est.feed_pressure(self.t, SURFACE_HPA + 1000.0 * 9.80665 * depth_m / 100.0)

    def snap(self) -> EstimateSnapshot:
        return self.est.snapshot(self.t)

    def step(self, pilot: tuple[float, ...] = (0.0,) * 6, sticks: PilotSticks = HOLD,
             feedback: SaturationFeedback | None = None,
             **sense: float) -> tuple[float, ...]:
        self.t += 0.02
        self.sense(**sense)  # type: ignore[arg-type]
        fb = feedback or SaturationFeedback((0.0,) * 6, (0.0,) * 6, (1.0, 1.0))
        self.out = self.ctl.update(self.t, sticks, pilot, self.snap(), fb)
        return self.out.tau_correction


def test_modes_are_ardusubs_custom_mode_numbers() -> None:
    assert (int(AssistMode.STABILIZE), int(AssistMode.DEPTH_HOLD), int(AssistMode.MANUAL)) == (
        0, 2, 19)
    assert AssistMode.from_custom_mode(2) is AssistMode.DEPTH_HOLD
    assert AssistMode.from_custom_mode(4) is None  # GUIDED: not ours
    assert AssistMode.DEPTH_HOLD.label == "DEPTH HOLD"


def test_depth_hold_is_refused_without_depth_and_stabilize_without_attitude() -> None:
    b = Bench()
    change, text = b.ctl.request_mode(AssistMode.STABILIZE, b.snap())
    assert change is ModeChange.REFUSED and "no attitude" in text
    b.sense(depth_m=None)
    change, text = b.ctl.request_mode(AssistMode.DEPTH_HOLD, b.snap())
    assert change is ModeChange.REFUSED and "no depth" in text
    assert b.ctl.mode is AssistMode.MANUAL
    b.step(depth_m=None)
    assert b.out.events == ("ASSIST: STABILIZE refused: no attitude",
                            "ASSIST: DEPTH HOLD refused: no depth")
    assert b.ctl.request_mode(AssistMode.STABILIZE, b.snap())[0] is ModeChange.ACCEPTED
    assert b.ctl.request_mode(AssistMode.STABILIZE, b.snap())[0] is ModeChange.UNCHANGED


def test_stale_sensor_drops_to_manual_with_the_reason() -> None:
    b = Bench()
    b.sense()
    assert b.ctl.request_mode(AssistMode.DEPTH_HOLD, b.snap())[0] is ModeChange.ACCEPTED
    b.step()
    for _ in range(24):  # the pressure sensor stops; 0.5 s is the limit
        b.step(depth_m=None)
        assert b.ctl.mode is AssistMode.DEPTH_HOLD
    events = []
    for _ in range(2):  # to 0.52 s
        b.step(depth_m=None)
        events += b.out.events
    assert b.ctl.mode is AssistMode.MANUAL
    assert events == ["ASSIST: no depth for 0.5 s, MANUAL"]
    assert b.out.tau_correction == (0.0,) * 6
    assert b.out.depth_target_m is None and b.out.integrators == (0.0, 0.0, 0.0, 0.0)


def test_manual_adds_nothing() -> None:
    b = Bench()
    assert b.step(pilot=(50.0, 0.0, 10.0, 0.0, 0.0, 5.0), roll=0.2) == (0.0,) * 6


def test_engaging_depth_hold_at_rest_keeps_the_pilots_hover_force() -> None:
    b = Bench()
    hover = (0.0, 0.0, 4.9, 0.0, 0.0, 0.0)  # pushing down against 4.9 N of buoyancy
    for _ in range(10):
        b.step(pilot=hover)
    assert b.ctl.request_mode(AssistMode.DEPTH_HOLD, b.snap())[0] is ModeChange.ACCEPTED
    corr = b.step(pilot=hover)
    assert corr == pytest.approx((0.0,) * 6, abs=1e-9)  # the total wrench does not step
    assert b.out.integrators[0] == pytest.approx(4.9)
    assert b.out.depth_target_m == pytest.approx(2.0, abs=1e-9)
    # Stick centred after engagement: the pilot's Z is gone, the held force stays.
    corr = b.step()
    assert corr[2] == pytest.approx(4.9, abs=0.05)


def depth_hold_bench(pitch: float = 0.0) -> Bench:
    b = Bench()
    b.sense(pitch=pitch)
    b.ctl.request_mode(AssistMode.DEPTH_HOLD, b.snap())
    b.step(pitch=pitch)
    return b


def test_depth_hold_replaces_the_pilots_throttle() -> None:
    totals = []
    for pilot_z in (0.0, -20.0, 35.0):  # a throttle force from the pilot's mapping
        b = depth_hold_bench()
        corr = b.step(pilot=(0.0, 0.0, pilot_z, 0.0, 0.0, 0.0), depth_m=1.95)
        totals.append(corr[2] + pilot_z)
    assert totals[0] > 0.0  # shallower than held: pushes down
    assert totals == pytest.approx([totals[0]] * 3, abs=1e-9)  # whatever the pilot's Z


def test_depth_force_is_applied_along_the_world_vertical_when_tilted() -> None:
    level = depth_hold_bench().step(depth_m=1.95)
    force = level[2]  # level: the depth loop's force is all body Z
    assert force > 10.0 and level[0] == 0.0
    pitch = math.radians(20.0)
    tilted = depth_hold_bench(pitch)
    corr = tilted.step(pitch=pitch, depth_m=1.95)
    assert corr[0] == pytest.approx(-math.sin(pitch) * force, rel=1e-6)
    assert corr[2] == pytest.approx(math.cos(pitch) * force, rel=1e-6)
    # When pitched the pilot's surge has a world-vertical part; it is cancelled.
    tilted = depth_hold_bench(pitch)
    surge = tilted.step(pilot=(100.0, 0.0, 0.0, 0.0, 0.0, 0.0), pitch=pitch, depth_m=1.95)
    down = (-math.sin(pitch), 0.0, math.cos(pitch))
    total = (100.0 + surge[0], surge[1], surge[2])
    assert sum(d * f for d, f in zip(down, total, strict=True)) == pytest.approx(force, rel=1e-6)


def test_heading_error_wraps_at_pi() -> None:
    b = Bench()
    b.sense(yaw=math.radians(179.0))
    b.ctl.request_mode(AssistMode.STABILIZE, b.snap())
    b.step(yaw=math.radians(179.0))
    assert b.out.heading_target_rad == pytest.approx(math.radians(179.0))
    corr = b.step(yaw=math.radians(-179.0))  # 2° to starboard of the target, across ±180°
    assert corr[5] == pytest.approx(-b.ctl.gains.yaw_kp_nm_rad * math.radians(2.0), rel=0.02)


def test_heading_is_captured_once_the_yaw_rate_has_settled() -> None:
    b = Bench()
    b.sense()
    b.ctl.request_mode(AssistMode.STABILIZE, b.snap())
    b.step()
    yaw_stick = PilotSticks(yaw=1.0)
    corr = b.step(sticks=yaw_stick, r=0.0)
    assert corr[5] > 0.0 and b.out.heading_target_rad is None  # rate command, no target
    b.step(sticks=yaw_stick, yaw=0.5, r=0.7)
    b.step(yaw=0.52, r=0.6)  # released, still turning: braking, no target yet
    assert b.out.heading_target_rad is None and b.out.tau_correction[5] < 0.0
    b.step(yaw=0.53, r=0.2)
    assert b.out.heading_target_rad is None
    b.step(yaw=0.535, r=0.01)  # below 3°/s: the heading reached is held
    assert b.out.heading_target_rad == pytest.approx(0.535)


def test_throttle_outside_its_band_commands_a_climb_rate() -> None:
    b = Bench()
    b.sense()
    b.ctl.request_mode(AssistMode.DEPTH_HOLD, b.snap())
    b.step()
    up = b.step(sticks=PilotSticks(throttle=1.0))
    g = b.ctl.gains
    assert up[2] == pytest.approx(-min(g.depth_kd_ns_m * g.climb_rate_max_m_s, g.depth_out_max_n),
                                  abs=0.5)
    assert b.out.depth_target_m is None
    assert b.step(sticks=PilotSticks(throttle=0.08))[2] == pytest.approx(0.0, abs=0.5)


def test_integrator_does_not_grow_while_its_dof_is_saturated() -> None:
    b = Bench()
    b.sense()
    b.ctl.request_mode(AssistMode.DEPTH_HOLD, b.snap())
    b.step()
    # Vertical subsystem at its limit downwards (demand 110 N, 100 N delivered).
    saturated = SaturationFeedback((0.0, 0.0, 110.0, 0.0, 0.0, 0.0),
                                   (0.0, 0.0, 100.0, 0.0, 0.0, 0.0), (1.0, 0.909))
    held = b.out.integrators[0]
    for _ in range(50):
        b.step(feedback=saturated, depth_m=1.9)
        assert b.out.frozen[0] and b.out.integrators[0] == held
    b.step(depth_m=1.9)  # delivered in full again: integrates
    assert b.out.integrators[0] > held


def test_pitch_is_left_alone_when_no_thruster_drives_it() -> None:
    b = Bench()
    b.sense(pitch=0.2, roll=0.1)
    b.ctl.request_mode(AssistMode.STABILIZE, b.snap())
    corr = b.step(pitch=0.2, roll=0.1)
    assert corr[4] == 0.0 and corr[3] < 0.0  # roll corrected, pitch not asked for


def test_roll_stick_in_use_leaves_roll_to_the_pilot() -> None:
    b = Bench()
    b.sense(roll=0.1)
    b.ctl.request_mode(AssistMode.STABILIZE, b.snap())
    assert b.step(sticks=PilotSticks(roll=0.5), roll=0.1)[3] == 0.0


def test_new_gains_apply_and_keep_the_integrators() -> None:
    b = Bench()
    b.sense()
    b.ctl.request_mode(AssistMode.DEPTH_HOLD, b.snap())
    b.step()
    for _ in range(20):
        b.step(depth_m=1.9)
    before, old = b.out.integrators[0], b.out.tau_correction[2]
    assert before > 1.0
    b.ctl.set_gains(AssistGains(depth_kp_n_m=30.0))
    corr = b.step(depth_m=1.9)
    assert b.out.integrators[0] >= before  # kept, still integrating the same error
    assert corr[2] < old - 0.09 * (AssistGains().depth_kp_n_m - 30.0)  # the new P is in force


def test_sticks_from_raw_manual_control() -> None:
    s = PilotSticks.from_manual_control(500, -1000, 1000, 32767, s=250, t=-500,
                                        enabled_extensions=0x02)
    assert (s.forward, s.lateral, s.throttle, s.yaw, s.roll, s.pitch) == (
        0.5, -1.0, 1.0, 0.0, -0.5, 0.0)
    assert PilotSticks.from_manual_control(0, 0, -1000, 0, symmetric_z=True).throttle == -1.0


def test_disengaged_keeps_the_mode_relaxes_the_loops_and_recaptures_when_engaged() -> None:
    b = Bench()
    b.sense()
    b.ctl.request_mode(AssistMode.DEPTH_HOLD, b.snap())
    b.step()
    for _ in range(20):
        b.step(depth_m=1.9)
    assert b.out.integrators[0] > 1.0
    for k in range(100):  # disarmed: it floats up from 1.9 m to 1.5 m in 2 s
        b.t += 0.02
        b.sense(depth_m=1.9 - 0.004 * (k + 1))
        out = b.ctl.update(b.t, HOLD, (0.0,) * 6, b.snap(), engaged=False)
        assert out.mode is AssistMode.DEPTH_HOLD and out.tau_correction == (0.0,) * 6
        assert out.integrators == (0.0, 0.0, 0.0, 0.0) and out.depth_target_m is None
    for _ in range(30):  # armed again, at rest at 1.5 m: that depth is held now
        b.step(depth_m=1.5)
    assert b.out.depth_target_m == pytest.approx(1.5, abs=0.01)
    assert abs(b.out.tau_correction[2]) < 5.0  # no leftover of the 1.9 m hold


def test_split_puts_the_axes_a_mode_takes_over_into_the_priority() -> None:
    pilot = [50.0, 10.0, -8.0, 0.0, 0.0, 6.0]
    corr = [1.0, 0.5, 20.0, -2.0, 0.0, -4.0]
    part, prio = split_for_allocation(AssistMode.MANUAL, pilot, corr)
    assert part == pilot and prio == corr
    part, prio = split_for_allocation(AssistMode.STABILIZE, pilot, corr)
    assert part == [50.0, 10.0, -8.0, 0.0, 0.0, 0.0] and prio[5] == 2.0 and prio[2] == 20.0
    part, prio = split_for_allocation(AssistMode.DEPTH_HOLD, pilot, corr)
    assert part == [50.0, 10.0, 0.0, 0.0, 0.0, 0.0] and prio[2] == 12.0 and prio[5] == 2.0
    # the split never changes the sum the controller asked for
    assert [a + b for a, b in zip(part, prio, strict=True)] == [
        a + b for a, b in zip(pilot, corr, strict=True)]


def test_a_depth_target_given_before_engagement_is_applied_after_it() -> None:
    bench = Bench()
    bench.step()
    assert not bench.ctl.set_depth_target(3.0, bench.snap())  # MANUAL: refused
    assert bench.ctl.request_mode(AssistMode.DEPTH_HOLD, bench.snap())[0] is ModeChange.ACCEPTED
    assert bench.ctl.set_depth_target(3.0, bench.snap())  # accepted, not engaged yet
    bench.step()
    assert bench.out.depth_target_m == pytest.approx(3.0)  # not the 2.0 m of engagement
    assert not bench.ctl.set_depth_target(math.nan, bench.snap())
    bench.ctl.request_mode(AssistMode.MANUAL, bench.snap())
    bench.step()
    assert bench.ctl.request_mode(AssistMode.DEPTH_HOLD, bench.snap())[0] is ModeChange.ACCEPTED
    bench.step()
    assert bench.out.depth_target_m == pytest.approx(2.0, abs=0.01)  # the old target forgotten
