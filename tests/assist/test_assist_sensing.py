"""VehicleEstimate: conversions, plausibility, staleness, the depth tracker and the handover."""

from __future__ import annotations

import math

import pytest

from service.assist import AssistError, DepthSource, SensingConfig, VehicleEstimate

RHO_G = 1000.0 * 9.80665  # SensingConfig defaults, Pa per m


def hpa_at(depth_m: float, surface_hpa: float = 1013.25) -> float:
    return surface_hpa + RHO_G * depth_m / 100.0


def test_pressure_converts_to_depth_with_surface_pressure_and_density() -> None:
    est = VehicleEstimate()
    assert est.feed_pressure(10.0, hpa_at(2.0))
    snap = est.snapshot(10.0)
    assert snap.depth_m == pytest.approx(2.0, abs=1e-9)
    assert snap.depth_source is DepthSource.PRESSURE
    salt = VehicleEstimate(SensingConfig(water_density_kg_m3=1025.0))
    salt.feed_pressure(10.0, hpa_at(2.0))
    assert salt.snapshot(10.0).depth_m == pytest.approx(2.0 * 1000.0 / 1025.0, rel=1e-9)
    lake = VehicleEstimate()
    lake.set_surface_pressure(1000.0)  # a surface reading taken before the dive
    lake.feed_pressure(10.0, 1000.0 + RHO_G * 1.9 / 100.0)
    assert lake.snapshot(10.0).depth_m == pytest.approx(1.9, abs=1e-9)


def test_relative_alt_is_negative_depth() -> None:
    est = VehicleEstimate()
    assert est.feed_relative_alt(5.0, -1500.0)
    snap = est.snapshot(5.0)
    assert snap.depth_m == pytest.approx(1.5)
    assert snap.depth_source is DepthSource.RELATIVE_ALT


@pytest.mark.parametrize("values", [
    (math.nan, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.0, 1.7, 0.0, 0.0, 0.0, 0.0),  # pitch beyond 90°
    (0.0, 0.0, 3.3, 0.0, 0.0, 0.0),  # yaw beyond pi
    (0.0, 0.0, 0.0, 0.0, 0.0, 40.0),  # faster than a gyro measures
    (0.0, 0.0, 0.0, math.inf, 0.0, 0.0),
])
def test_implausible_attitude_is_rejected_and_counted(values: tuple[float, ...]) -> None:
    est = VehicleEstimate()
    assert not est.feed_attitude(1.0, *values)
    assert est.rejected["ATTITUDE"] == 1
    assert est.snapshot(1.0).attitude is None


def test_out_of_order_and_glitched_depth_samples_are_rejected() -> None:
    est = VehicleEstimate()
    assert est.feed_pressure(1.00, hpa_at(2.0))
    assert not est.feed_pressure(0.99, hpa_at(2.0))  # older than the last one
    assert not est.feed_pressure(1.04, hpa_at(5.0))  # 3 m in 40 ms
    assert not est.feed_pressure(1.08, hpa_at(400.0))  # deeper than plausible
    assert not est.feed_pressure(1.12, math.nan)
    assert est.rejected["SCALED_PRESSURE2"] == 4
    assert est.feed_pressure(1.16, hpa_at(2.01))
    assert est.snapshot(1.16).depth_m == pytest.approx(2.0, abs=0.01)


def test_sources_go_stale_after_the_timeout() -> None:
    est = VehicleEstimate(SensingConfig(stale_timeout_s=0.5))
    est.feed_attitude(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    est.feed_pressure(1.0, hpa_at(2.0))
    fresh = est.snapshot(1.5)
    assert fresh.attitude is not None and fresh.depth_m is not None
    stale = est.snapshot(1.51)
    assert stale.attitude is None and stale.depth_m is None and stale.depth_source is None
    assert stale.attitude_age_s == pytest.approx(0.51)
    assert VehicleEstimate().snapshot(0.0).attitude_age_s == math.inf


def test_tracker_measures_a_descent_rate() -> None:
    est = VehicleEstimate()
    for k in range(50):  # 2 s at 25 Hz, descending at 0.3 m/s
        t = 0.04 * k
        est.feed_pressure(t, hpa_at(1.0 + 0.3 * t))
    snap = est.snapshot(0.04 * 49)
    assert snap.depth_rate_m_s == pytest.approx(0.3, rel=0.01)
    assert snap.depth_m == pytest.approx(1.0 + 0.3 * 0.04 * 49, abs=0.002)
    assert est.snapshot(0.04 * 49 + 0.02).depth_m == pytest.approx(
        1.0 + 0.3 * (0.04 * 49 + 0.02), abs=0.002)  # predicted forward to now


def test_relative_alt_takes_over_without_a_jump_when_pressure_stops() -> None:
    # The EKF's height is referenced to home, the pressure to the surface: 0.3 m apart.
    est = VehicleEstimate(SensingConfig(prefer_relative_alt=False))
    t = 0.0
    for k in range(100):
        t = 0.04 * k
        est.feed_pressure(t, hpa_at(2.0))
        if k % 8 == 0:
            est.feed_relative_alt(t, -1700.0)
    before = est.snapshot(t).depth_m
    assert before == pytest.approx(2.0, abs=1e-6)
    for k in range(1, 10):  # pressure gone; GLOBAL_POSITION_INT at 3 Hz keeps depth valid
        now = t + k / 3.0
        assert est.feed_relative_alt(now, -1700.0)
        snap = est.snapshot(now)
        assert snap.depth_source is DepthSource.RELATIVE_ALT
        assert snap.depth_m == pytest.approx(2.0, abs=0.01)


def test_by_default_the_ekf_depth_leads_and_pressure_stands_in_without_a_jump() -> None:
    # ArduSub's own depth hold flies on the EKF; a noisy second barometer (SITL's SCALED_PRESSURE2
    # carries ±0.2 m) must not lead while the EKF depth is fresh.
    est = VehicleEstimate()
    t = 0.0
    for k in range(100):
        t = 0.04 * k
        est.feed_relative_alt(t, -2000.0)
        est.feed_pressure(t, hpa_at(2.3 + (0.2 if k % 2 else -0.2)))
    snap = est.snapshot(t)
    assert snap.depth_source is DepthSource.RELATIVE_ALT
    assert snap.depth_m == pytest.approx(2.0, abs=1e-6)
    for k in range(1, 10):  # EKF depth gone: the pressure, shifted by the learnt offset
        now = t + 0.2 * k
        assert est.feed_pressure(now, hpa_at(2.3))
        snap = est.snapshot(now)
        # handed over once the EKF depth is half the staleness limit old
        assert snap.depth_source is (DepthSource.PRESSURE if k >= 2 else DepthSource.RELATIVE_ALT)
        assert snap.depth_m == pytest.approx(2.0, abs=0.05)


def test_attitude_is_carried_forward_to_now_and_wrapped() -> None:
    est = VehicleEstimate()
    est.feed_attitude(1.0, 0.0, 0.0, math.pi - 0.01, 0.0, 0.0, 1.0)  # yawing right at 1 rad/s
    att = est.snapshot(1.02).attitude
    assert att is not None
    assert att.yaw_rad == pytest.approx(-math.pi + 0.01, abs=1e-9)
    assert att.time_s == 1.02


def test_bad_config_is_refused() -> None:
    with pytest.raises(AssistError, match="stale_timeout_s"):
        SensingConfig(stale_timeout_s=0.0)
    with pytest.raises(AssistError, match="surface pressure"):
        VehicleEstimate().set_surface_pressure(-1.0)


def test_telemetry_requests_name_the_messages_the_estimate_reads() -> None:
    from pymavlink.dialects.v20 import common as mavlink2

    from service.assist import TELEMETRY_INTERVALS_US

    requested = dict(TELEMETRY_INTERVALS_US)
    assert requested[mavlink2.MAVLINK_MSG_ID_ATTITUDE] == 20_000  # 50 Hz
    assert requested[mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT] == 40_000  # 25 Hz, EKF
    assert requested[mavlink2.MAVLINK_MSG_ID_SCALED_PRESSURE2] == 200_000  # 5 Hz, stand-in
    assert all(interval <= 1e6 * SensingConfig().stale_timeout_s / 2
               for interval in requested.values())  # two samples per staleness limit at least


def test_relative_alt_reference_moving_by_584_m_keeps_the_depth_continuous() -> None:
    # ArduSub SITL once its GPS sets the EKF origin: relative_alt steps by about +584 m.
    est = VehicleEstimate()
    t = 0.0
    for k in range(50):
        t = 0.04 * k
        assert est.feed_relative_alt(t, -3000.0)
    assert est.feed_relative_alt(t + 0.04, -3000.0 + 584_000.0) is False  # a lone step: glitch
    assert est.feed_relative_alt(t + 0.08, -3000.0) is True  # and it was one
    accepted = []
    for k in range(3, 20):  # the reference moved for good, the vehicle sinking 1 cm per sample
        accepted.append(est.feed_relative_alt(t + 0.04 * k, -3000.0 - 10.0 * k + 584_000.0))
    assert accepted[:2] == [False, False] and all(accepted[2:])
    assert est.rereferenced == 1
    snap = est.snapshot(t + 0.04 * 19)
    assert snap.depth_source is DepthSource.RELATIVE_ALT
    # continuous and still sinking; off by at most the motion while the step was confirmed
    assert snap.depth_m == pytest.approx(3.0 + 0.01 * 17, abs=0.05)


def test_the_ekf_vertical_speed_is_the_depth_rate_while_it_agrees() -> None:
    est = VehicleEstimate()
    for i in range(50):  # 2 s at 25 Hz, descending at 0.30 m/s, vz says 0.31 (cm/s units)
        t = i * 0.04
        assert est.feed_relative_alt(t, -(1000.0 + 300.0 * t), 31.0)
    snap = est.snapshot(50 * 0.04 - 0.04)
    assert snap.depth_rate_measured and snap.depth_rate_m_s == pytest.approx(0.31)
    # without vz, or with one that is not a number, the tracker's rate
    est.feed_relative_alt(2.0, -1600.0)
    snap = est.snapshot(2.0)
    assert not snap.depth_rate_measured and snap.depth_rate_m_s == pytest.approx(0.3, abs=0.02)
    est.feed_relative_alt(2.04, -1612.0, math.nan)
    assert not est.snapshot(2.04).depth_rate_measured
    # pressure leading (relative_alt not preferred): vz is not the rate of that depth
    pressure_first = VehicleEstimate(SensingConfig(prefer_relative_alt=False))
    pressure_first.feed_pressure(0.0, hpa_at(1.0))
    pressure_first.feed_relative_alt(0.01, -1000.0, 50.0)
    assert not pressure_first.snapshot(0.02).depth_rate_measured


def test_a_vertical_speed_that_disagrees_with_the_depth_is_dropped() -> None:
    """An autopilot that sends vz 0 while the vehicle descends: within about a second the
    depth rate is the tracker's again."""
    est = VehicleEstimate()
    measured_at = []
    for i in range(75):  # 3 s at 25 Hz, descending at 0.5 m/s
        t = i * 0.04
        est.feed_relative_alt(t, -(1000.0 + 500.0 * t), 0.0)
        measured_at.append(est.snapshot(t).depth_rate_measured)
    assert measured_at[5]  # believed at first
    first_dropped = measured_at.index(False)
    assert first_dropped * 0.04 <= 1.5 and not any(measured_at[first_dropped:])
    assert est.snapshot(74 * 0.04).depth_rate_m_s == pytest.approx(0.5, abs=0.02)
    # vz right again: trusted once the mean disagreement is back within half the bound
    back = []
    for i in range(75, 200):
        t = i * 0.04
        est.feed_relative_alt(t, -(1000.0 + 500.0 * t), 50.0)
        back.append(est.snapshot(t).depth_rate_measured)
    regained = back.index(True)
    assert 0.4 <= regained * 0.04 <= 3.0 and all(back[regained:])
