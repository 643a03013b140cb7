"""The plant family and its manoeuvres run (smoke), and the closed loop flies other plants.

No bounds on the figures here: the family bench (bench/assist_family.py) shows them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.assist import AssistMode
from simulator import PlantSection
from tests.assist.assist_loop import BUOYANCY_N, ClosedLoop, DepthFeed, Sensors, sitl_config
from tests.assist.manoeuvres import FIGURES, MANOEUVRES, STICKS_CENTRED, fly_all
from tests.assist.plant_family import FAMILY, case_named

QUICK = 0.25  # every phase a quarter as long


@pytest.mark.parametrize("name", ["nominal", "sitl"])
def test_each_manoeuvre_gives_its_figures(name: str) -> None:
    flights = fly_all(case_named(name).loop, QUICK)
    assert set(flights) == set(MANOEUVRES)
    figures = {k: v for f in flights.values() for k, v in f.items() if k != "left_mode"}
    assert set(figures) == {f.name for f in FIGURES}
    for key, value in figures.items():
        # a step that has not settled in the shortened window says so with inf
        assert math.isfinite(value) or (key == "step_settle_s" and value == math.inf), key
    assert {f["left_mode"] for f in flights.values()} <= {0.0, 1.0}


def test_family_members_are_distinct_and_build() -> None:
    names = [c.name for c in FAMILY]
    assert len(set(names)) == len(names) >= 15
    for case in FAMILY:
        body = case.config().body
        own = BUOYANCY_N if case.sim_file is None else 10.5 / 16.76  # SITL's, see its file
        expected = own if case.plant.buoyancy_n is None else case.plant.buoyancy_n
        assert body.buoyancy_n - body.weight_n == pytest.approx(expected, abs=0.01), case.name
    assert case_named("sitl").config().vehicle.name == "sitl_vectored"
    with pytest.raises(KeyError, match="nominal"):
        case_named("absent")


def test_the_pilot_gain_does_not_reach_the_centred_manoeuvres() -> None:
    name = sorted(STICKS_CENTRED)[0]
    low, high = (MANOEUVRES[name](ClosedLoop(pilot_gain=g), QUICK) for g in (0.5, 1.0))
    assert low == high
    full = MANOEUVRES["full_forward"](ClosedLoop(pilot_gain=1.0), QUICK)
    half = MANOEUVRES["full_forward"](ClosedLoop(pilot_gain=0.5), QUICK)
    assert full != half  # the stick flights do feel it


def test_plant_and_allocated_vehicle_are_separate() -> None:
    loop = ClosedLoop(plant=sitl_config())
    assert loop.config.vehicle.name == "sitl_vectored"
    assert loop.vehicle.name == "bluerov2"  # the allocator's and the assists'
    loop.run(0.2)
    loop.request(AssistMode.DEPTH_HOLD)
    loop.run(1.0, z=0)
    assert loop.trace.depth_m[-1] > 2.05  # the bluerov2's PWMs drive SITL's verticals down
    stronger = ClosedLoop(plant=PlantSection(thrust_scale=1.5))
    assert stronger.sim.thrusters.thrust_scale.tolist() == [1.5] * 6


def test_sensing_options() -> None:
    loop = ClosedLoop(sensors=Sensors(attitude_hz=10.0, depth_hz=5.0, latency_s=0.1,
                                      depth_feed=DepthFeed.EKF, depth_noise_m=0.02))
    heard: list[tuple[float, float]] = []
    loop.on_climb_rate = lambda t, vz: heard.append((t, vz))
    loop.run(1.0, z=0)
    assert loop.estimate.accepted["ATTITUDE"] == 9  # 10 Hz, the first 0.1 s late
    assert loop.estimate.accepted["GLOBAL_POSITION_INT"] == 5
    assert loop.estimate.accepted["SCALED_PRESSURE2"] == 0
    assert [round(t, 3) for t, _ in heard] == [0.1, 0.3, 0.5, 0.7, 0.9]
    assert heard[-1][1] > 0.0  # sinking under full down stick: vz down positive
    assert ClosedLoop(latency_s=0.03, sensors=Sensors(latency_s=0.1)).latency_s == 0.03
    with pytest.raises(ValueError, match="depth_hz"):
        ClosedLoop(sensors=Sensors(depth_hz=15.0))
    with pytest.raises(ValueError, match="latency_s"):
        Sensors(latency_s=-0.01)


def test_sitl_depth_noise_is_uniform_within_its_bound() -> None:
    loop = ClosedLoop(sensors=Sensors(depth_hz=50.0, depth_feed=DepthFeed.EKF,
                                      depth_noise_m=0.02))
    readings: list[float] = []
    feed = loop.estimate.feed_relative_alt

    def heard(time_s: float, relative_alt_mm: float, vz_cm_s: float | None = None) -> bool:
        readings.append(relative_alt_mm)
        return feed(time_s, relative_alt_mm, vz_cm_s)

    loop.estimate.feed_relative_alt = heard  # type: ignore[method-assign]
    loop.run(4.0)
    body, sensing = loop.config.body, loop.estimate.config
    reported_per_m = body.rho_kg_m3 * body.g_m_s2 / (sensing.water_density_kg_m3 * sensing.g_m_s2)
    sampled_at = np.array([2.0, *loop.trace.depth_m])[:len(readings)]  # each cycle's start
    noise = -np.array(readings) / 1000.0 - sampled_at * reported_per_m
    assert 0.015 < np.abs(noise).max() <= 0.0205  # ±0.02 m, and 1 mm of rounding
    assert abs(noise.mean()) < 0.004
