"""The assists' loop design: the default gains are the design's, their margins meet the
design's floor on the nominal model, and they hold where the gains of before did not."""

from __future__ import annotations

import cmath
import dataclasses
import math

import pytest

from allocator import VehicleDynamics, load_vehicle
from service.assist import AssistController, AssistGains
from service.assist.design import (
    ATTITUDE_TIMING,
    AXES,
    DEPTH_TIMING,
    GAIN_MARGIN_DB,
    GAIN_REDUCTION_DB,
    PHASE_MARGIN_DEG,
    REFERENCE_DYNAMICS,
    AxisPlant,
    LoopTiming,
    axis_plants,
    gain_scales,
    loop_margins,
    loop_transfer,
    reference_design,
)
from tests.assist.assist_loop import ROOT

_TIMINGS = dict(zip(AXES, (DEPTH_TIMING, ATTITUDE_TIMING, ATTITUDE_TIMING, ATTITUDE_TIMING),
                    strict=True))
_PLANTS = dict(zip(AXES, axis_plants(REFERENCE_DYNAMICS), strict=True))


def _defaults(axis: str) -> tuple[float, float, float]:
    g = getattr(AssistGains(), axis)()
    return g.kp, g.ki, g.kd


@pytest.mark.parametrize("axis", AXES)
def test_default_gains_are_the_reference_design_to_three_figures(axis: str) -> None:
    design = reference_design()[axis]
    for given, designed in zip(_defaults(axis), (design.kp, design.ki, design.kd), strict=True):
        assert given == pytest.approx(designed, rel=5e-3)


@pytest.mark.parametrize("axis", AXES)
def test_default_gains_keep_the_design_margins_on_the_nominal_model(axis: str) -> None:
    m = loop_margins(_PLANTS[axis], _TIMINGS[axis], *_defaults(axis))
    assert m.gain_margin_db >= GAIN_MARGIN_DB - 0.1
    assert m.phase_margin_deg >= PHASE_MARGIN_DEG - 0.5
    assert m.gain_reduction_db >= GAIN_REDUCTION_DB - 0.1
    assert 1.0 < m.crossover_rad_s < 10.0


@pytest.mark.parametrize("axis", ("roll", "yaw", "depth"))
def test_a_plant_four_times_as_responsive_without_thruster_lag_stays_stable(axis: str) -> None:
    # ArduSub SITL's vehicle against the reference: 3-4x the response per N or N·m, no lag.
    plant = dataclasses.replace(_PLANTS[axis].scaled(4.0), lag_s=0.0)
    m = loop_margins(plant, _TIMINGS[axis], *_defaults(axis))
    assert m.gain_margin_db > 4.0 and m.phase_margin_deg > 25.0


@pytest.mark.parametrize(("axis", "old"), [("roll", (20.0, 20.0, 5.0)), ("yaw", (30.0, 10.0, 8.0)),
                                           ("depth", (400.0, 400.0, 130.0))])
def test_the_gains_of_before_had_little_margin_and_none_on_the_faster_plant(
        axis: str, old: tuple[float, float, float]) -> None:
    nominal = loop_margins(_PLANTS[axis], _TIMINGS[axis], *old)
    assert nominal.phase_margin_deg < 35.0
    fast = dataclasses.replace(_PLANTS[axis].scaled(4.0), lag_s=0.0)
    assert loop_margins(fast, _TIMINGS[axis], *old).phase_margin_deg < 17.0


def test_margins_fall_with_slower_sensing_and_the_stated_corner_is_still_stable() -> None:
    # ATTITUDE at 10 Hz and 100 ms of latency: the family's slowest sensing.
    slow = LoopTiming(sample_period_s=0.1, latency_s=0.1, control_period_s=0.02)
    nominal = loop_margins(_PLANTS["roll"], ATTITUDE_TIMING, *_defaults("roll"))
    worse = loop_margins(_PLANTS["roll"], slow, *_defaults("roll"))
    assert worse.phase_margin_deg < nominal.phase_margin_deg - 20.0
    assert worse.gain_margin_db > 0.0 and worse.phase_margin_deg > 0.0


@pytest.mark.parametrize("w_rad_s", [1e-3, 0.7, 12.0, math.pi / 0.02])
def test_the_swept_loop_transfer_is_the_written_out_one(w_rad_s: float) -> None:
    plant = AxisPlant(19.2, damping=3.0, stiffness=1.5, lag_s=0.05)
    kp, ki, kd = 40.0, 6.0, 25.0
    s = complex(0.0, w_rad_s)
    c = kp + ki / s + kd * s / (1.0 + DEPTH_TIMING.rate_filter_s * s)
    p = 1.0 / ((19.2 * s * s + 3.0 * s + 1.5) * (1.0 + 0.05 * s))
    expected = c * p * cmath.exp(-s * DEPTH_TIMING.dead_time_s)
    assert abs(loop_transfer(plant, DEPTH_TIMING, kp, ki, kd, w_rad_s) - expected) <= (
        1e-12 * abs(expected))


def test_a_pure_double_integrator_with_pd_has_the_textbook_phase_margin() -> None:
    # Oracle: J s² with kd s + kp, no delay: L = (kp + kd s)/(J s²); at |L| = 1 the phase
    # is -180° + atan(w kd / kp), solved here in closed form.
    plant = AxisPlant(2.0)
    timing = LoopTiming(sample_period_s=0.0, latency_s=0.0, control_period_s=0.001,
                        output_delay_s=0.0)
    kp, kd = 8.0, 4.0
    # |L|² = (kp² + kd² w²) / (J² w⁴) = 1  →  J² w⁴ − kd² w² − kp² = 0
    w2 = (kd**2 + math.sqrt(kd**4 + 4 * 4.0 * kp**2)) / (2 * 4.0)
    expected = math.degrees(math.atan(math.sqrt(w2) * kd / kp))
    m = loop_margins(plant, timing, kp, 0.0, kd)
    assert m.phase_margin_deg == pytest.approx(expected, abs=0.5)
    assert m.crossover_rad_s == pytest.approx(math.sqrt(w2), rel=0.01)
    assert m.gain_margin_db > 40.0  # only the 0.5 ms control hold: a margin no plant reaches


def test_a_heavier_vehicle_gets_gains_in_proportion_to_its_inertia() -> None:
    heavy = VehicleDynamics(mass_kg=27.0, inertia_kg_m2=(0.52, 0.46, 0.74),
                            added_mass=tuple(2 * a for a in REFERENCE_DYNAMICS.added_mass))
    assert gain_scales(heavy) == pytest.approx((2.0, 2.0, 2.0, 2.0))
    assert gain_scales(None) == (1.0, 1.0, 1.0, 1.0)
    vehicle = load_vehicle(ROOT / "config" / "bluerov2.yaml")
    assert vehicle.dynamics == REFERENCE_DYNAMICS  # the shipped file is the reference
    heavier = dataclasses.replace(vehicle, dynamics=heavy)
    ctl = AssistController.for_vehicle(heavier)
    assert ctl.scales == pytest.approx((2.0, 2.0, 2.0, 2.0))
    # The same closed loop: the margins of the scaled gains on the scaled plant are the same.
    plant = axis_plants(heavy)[1]
    g = AssistGains().roll().scaled(ctl.scales[1])
    same = loop_margins(plant, ATTITUDE_TIMING, g.kp, g.ki, g.kd)
    ref = loop_margins(_PLANTS["roll"], ATTITUDE_TIMING, *_defaults("roll"))
    assert same.phase_margin_deg == pytest.approx(ref.phase_margin_deg, abs=0.1)
    assert same.gain_margin_db == pytest.approx(ref.gain_margin_db, abs=0.1)


def test_slower_sensing_schedules_the_crossover_down_and_keeps_the_margins() -> None:
    from service.assist.design import sensing_ratio

    assert sensing_ratio(ATTITUDE_TIMING, None) == 1.0
    assert sensing_ratio(ATTITUDE_TIMING, 0.01) == 1.0  # faster than designed: never raised
    assert sensing_ratio(ATTITUDE_TIMING, 0.1) == pytest.approx(0.03 / 0.07)
    assert sensing_ratio(DEPTH_TIMING, 0.2) == pytest.approx(0.08 / 0.16)
    for axis, timing in (("roll", ATTITUDE_TIMING), ("yaw", ATTITUDE_TIMING),
                         ("depth", DEPTH_TIMING)):
        for period in (0.1, 0.2, 0.33):
            slow = dataclasses.replace(timing, sample_period_s=period)
            g = getattr(AssistGains(), axis)()
            unscheduled = loop_margins(_PLANTS[axis], slow, g.kp, g.ki, g.kd)
            s = g.scheduled(sensing_ratio(timing, period))
            m = loop_margins(_PLANTS[axis], slow, s.kp, s.ki, s.kd)
            assert m.meets(GAIN_MARGIN_DB - 2.0, PHASE_MARGIN_DEG, GAIN_REDUCTION_DB), (axis, m)
            assert m.phase_margin_deg > unscheduled.phase_margin_deg
            # and the faster vehicle without thruster lag (SITL's) stays stable too
            fast = dataclasses.replace(_PLANTS[axis].scaled(3.5), lag_s=0.0)
            f = loop_margins(fast, slow, s.kp, s.ki, s.kd)
            assert f.gain_margin_db > 3.0 and f.phase_margin_deg > 25.0, (axis, period, f)


def test_the_controller_follows_the_rate_the_autopilot_streams_at() -> None:
    from service.assist import AssistMode, PilotSticks, VehicleEstimate

    ctl = AssistController.for_vehicle(load_vehicle(ROOT / "config" / "bluerov2.yaml"))
    est = VehicleEstimate()
    t = 0.0
    for k in range(60):  # ATTITUDE at 10 Hz, not the 50 Hz asked for
        t = 0.1 * k
        est.feed_attitude(t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        est.feed_relative_alt(t, -2000.0)
    ctl.request_mode(AssistMode.STABILIZE, est.snapshot(t))
    out = ctl.update(t, PilotSticks(), (0.0,) * 6, est.snapshot(t))
    r_att, r_dep = ctl.sensing_ratios
    assert r_att == pytest.approx(0.03 / 0.07, rel=0.02)
    assert r_dep == pytest.approx(0.08 / 0.11, rel=0.02)  # depth at 10 Hz too
    assert any("ATTITUDE every 100 ms, loops at 43%" in e for e in out.events), out.events
    nominal = AssistGains().roll()
    assert ctl.gains_in_force[1].kd == pytest.approx(nominal.kd * r_att)
    assert ctl.gains_in_force[1].kp == pytest.approx(nominal.kp * r_att**2)


def test_the_depth_loop_is_faster_on_the_autopilots_own_vertical_speed() -> None:
    """With GLOBAL_POSITION_INT's vz as the depth rate the derivative has no filter of ours:
    the design rule gives a crossover about 1.4 times the tracker's at the same margins, and
    the controller schedules the depth loop up by that while vz leads."""
    from service.assist import AssistMode, PilotSticks, VehicleEstimate
    from service.assist.design import DEPTH_TIMING_MEASURED_RATE, measured_rate_boost

    boost = measured_rate_boost()
    assert 1.2 < boost < 1.6
    g = AssistGains().depth().scheduled(boost)
    m = loop_margins(_PLANTS["depth"], DEPTH_TIMING_MEASURED_RATE, g.kp, g.ki, g.kd)
    assert m.meets(GAIN_MARGIN_DB, PHASE_MARGIN_DEG, GAIN_REDUCTION_DB), m
    # the same gains behind the tracker's filter would not keep them
    tracked = loop_margins(_PLANTS["depth"], DEPTH_TIMING, g.kp, g.ki, g.kd)
    assert not tracked.meets(GAIN_MARGIN_DB, PHASE_MARGIN_DEG, GAIN_REDUCTION_DB)
    ctl = AssistController.for_vehicle(load_vehicle(ROOT / "config" / "bluerov2.yaml"))
    est = VehicleEstimate()
    t = 0.0
    for k in range(100):  # ATTITUDE at 50 Hz, GLOBAL_POSITION_INT with vz at 25 Hz
        t = 0.02 * k
        est.feed_attitude(t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if k % 2 == 0:
            est.feed_relative_alt(t, -2000.0, 0.0)
    ctl.request_mode(AssistMode.DEPTH_HOLD, est.snapshot(t))
    ctl.update(t, PilotSticks(), (0.0,) * 6, est.snapshot(t))
    assert ctl.sensing_ratios[1] == pytest.approx(boost)
    assert ctl.gains_in_force[0].kd == pytest.approx(AssistGains().depth().kd * boost)
