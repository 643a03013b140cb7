"""The battery follower: filter, staleness, implausible and jumping samples, the voltage chosen."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mavlink_bridge import mavlink2
from service.daemon.battery import (
    JUMP_CONFIRM,
    BatteryFollower,
    FollowSettings,
    Sample,
    SupplySource,
    VoltageFilter,
    battery_status_v,
    sys_status_v,
)

RANGE_V = (10.0, 20.0)
SUPPLY_V = 16.0
UNKNOWN = 0xFFFF


def sys_status(mv: int) -> object:
    return mavlink2.MAVLink_sys_status_message(0, 0, 0, 0, mv, -1, -1, 0, 0, 0, 0, 0, 0)


def battery_status(cells_mv: list[int], battery_id: int = 0,
                   ext_mv: tuple[int, int, int, int] = (0, 0, 0, 0)) -> object:
    cells = cells_mv + [UNKNOWN] * (10 - len(cells_mv))
    return mavlink2.MAVLink_battery_status_message(
        battery_id, 0, 0, 0x7FFF, cells, -1, -1, -1, -1, voltages_ext=ext_mv)


class Follower:
    """A follower with its wake-ups and notices recorded."""

    def __init__(self, **settings: float | bool) -> None:
        self.wakes = 0
        self.notices: list[tuple[int, str]] = []
        self.f = BatteryFollower(FollowSettings(**settings), RANGE_V, SUPPLY_V,  # type: ignore[arg-type]
                                 self._wake, lambda sev, text: self.notices.append((sev, text)))

    def _wake(self) -> None:
        self.wakes += 1

    def apply(self, now_s: float) -> tuple[float, SupplySource]:
        """What the rebuild loop does: select, build, commit."""
        chosen = self.f.select(SUPPLY_V, now_s)
        self.f.commit(*chosen)
        return chosen


# ---------------------------------------------------------------- decoding

def test_sys_status_voltage_and_unknown() -> None:
    assert sys_status_v(sys_status(14_800)) == pytest.approx(14.8)
    assert sys_status_v(sys_status(UNKNOWN)) is None
    assert sys_status_v(sys_status(0)) is None  # ArduPilot without a battery monitor


def test_battery_status_total_is_the_sum_of_the_cells() -> None:
    assert battery_status_v(battery_status([15_600])) == pytest.approx(15.6)  # total in cell 0
    assert battery_status_v(battery_status([3_900] * 4)) == pytest.approx(15.6)  # 4S cells
    ext = battery_status([3_900] * 10, ext_mv=(3_900, 0, 0, 0))
    assert battery_status_v(ext) == pytest.approx(42.9)  # 11 cells, one in voltages_ext
    assert battery_status_v(battery_status([])) is None


# ---------------------------------------------------------------- the filter

def test_filter_is_a_first_order_low_pass() -> None:
    filt = VoltageFilter(RANGE_V, FollowSettings(filter_tau_s=2.0))
    assert filt.feed(16.0, 0.0) is Sample.ACCEPTED and filt.value_v == 16.0  # seeded
    assert filt.feed(15.0, 2.0) is Sample.ACCEPTED
    assert filt.value_v == pytest.approx(16.0 - (1.0 - math.exp(-1.0)))  # one time constant
    for k in range(3, 40):
        filt.feed(15.0, float(k))
    assert filt.value_v == pytest.approx(15.0, abs=1e-6)


def test_noise_is_smoothed() -> None:
    filt = VoltageFilter(RANGE_V, FollowSettings(filter_tau_s=2.0))
    for k in range(200):  # ±0.4 V of noise at 2 Hz around 15 V
        filt.feed(15.0 + (0.4 if k % 2 else -0.4), k * 0.5)
    assert filt.value_v == pytest.approx(15.0, abs=0.06)


@pytest.mark.parametrize("bad_v", [math.nan, math.inf, -math.inf, 9.99, 20.01, 0.0, 65.535])
def test_implausible_samples_are_ignored(bad_v: float) -> None:
    filt = VoltageFilter(RANGE_V, FollowSettings())
    filt.feed(15.0, 0.0)
    assert filt.feed(bad_v, 1.0) is Sample.IMPLAUSIBLE
    assert filt.value_v == 15.0 and filt.last_s == 0.0


def test_a_single_jump_is_ignored_a_persistent_one_is_a_new_level() -> None:
    filt = VoltageFilter(RANGE_V, FollowSettings(max_jump_v=1.5))
    filt.feed(16.0, 0.0)
    assert filt.feed(11.0, 0.5) is Sample.JUMP  # a spike
    assert filt.feed(16.0, 1.0) is Sample.ACCEPTED and filt.value_v == pytest.approx(16.0)
    # spikes that disagree with each other never make a level
    for k, v in enumerate((11.0, 19.0, 11.0, 19.0, 11.0)):
        assert filt.feed(v, 2.0 + k) is Sample.JUMP
    assert filt.value_v == pytest.approx(16.0)
    results = [filt.feed(v, 4.5 + k * 0.5) for k, v in enumerate((13.0, 13.1, 12.9))]
    assert results == [Sample.JUMP] * (JUMP_CONFIRM - 1) + [Sample.RESEEDED]
    assert filt.value_v == pytest.approx(13.0)


def test_staleness_and_reseed_after_silence() -> None:
    filt = VoltageFilter(RANGE_V, FollowSettings(stale_s=5.0))
    assert filt.current(0.0) is None
    filt.feed(16.0, 0.0)
    assert filt.current(5.0) == 16.0
    assert filt.current(5.01) is None
    # after the silence the first sample starts again (no jump test against an old value)
    assert filt.feed(12.0, 30.0) is Sample.ACCEPTED and filt.current(30.0) == 12.0


# ---------------------------------------------------------------- the follower

def test_follows_with_a_threshold() -> None:
    t = Follower(threshold_v=0.2)
    assert t.f.source is SupplySource.FALLBACK and t.f.in_use_v == SUPPLY_V  # nothing heard
    t.f.on_autopilot(sys_status(15_230), 0.0)
    assert t.wakes == 1
    assert t.apply(0.0) == (pytest.approx(15.25), SupplySource.TELEMETRY)  # 0.05 V steps
    assert t.notices and "15.2" in t.notices[-1][1]
    wakes = t.wakes
    for k in range(1, 20):  # 0.1 V lower: within the threshold, nothing to rebuild
        t.f.on_autopilot(sys_status(15_130), k * 0.5)
    assert t.wakes == wakes and not t.f.due(10.0)
    for k in range(20, 40):  # 0.5 V lower: a rebuild at the new voltage
        t.f.on_autopilot(sys_status(14_730), k * 0.5)
    assert t.wakes > wakes
    assert t.apply(20.0) == (pytest.approx(14.75), SupplySource.TELEMETRY)
    assert t.f.counters.voltage_changes == 2 and t.f.counters.accepted == 40


def test_stale_telemetry_falls_back_to_supply_v_and_recovers() -> None:
    t = Follower(stale_s=3.0)
    t.f.on_autopilot(sys_status(13_000), 0.0)
    t.apply(0.0)
    assert t.f.in_use_v == pytest.approx(13.0)
    assert not t.f.due(3.0) and t.f.due(3.1)
    assert t.apply(3.1) == (SUPPLY_V, SupplySource.FALLBACK)
    assert t.f.counters.stale == 1
    assert t.notices[-1][0] == mavlink2.MAV_SEVERITY_WARNING
    t.f.on_autopilot(battery_status([13_400]), 10.0)
    assert t.apply(10.0) == (pytest.approx(13.4), SupplySource.TELEMETRY)
    assert t.f.counters.battery_status == 1


def test_bad_messages_are_counted_and_change_nothing() -> None:
    t = Follower()
    t.f.on_autopilot(sys_status(15_000), 0.0)
    t.apply(0.0)
    wakes = t.wakes
    t.f.on_autopilot(sys_status(UNKNOWN), 0.5)
    t.f.on_autopilot(sys_status(0), 0.6)
    t.f.on_autopilot(sys_status(25_000), 0.7)  # outside the table
    t.f.on_autopilot(sys_status(9_000), 0.8)
    t.f.on_autopilot(battery_status([11_000], battery_id=1), 0.9)  # another battery
    t.f.on_autopilot(sys_status(11_000), 1.0)  # a sag spike
    c = t.f.counters
    assert (c.unknown, c.implausible, c.other_battery, c.jumps) == (2, 2, 1, 1)
    assert t.wakes == wakes and t.f.select(SUPPLY_V, 1.0) == (15.0, SupplySource.TELEMETRY)


def test_not_following_uses_supply_v_but_still_measures() -> None:
    t = Follower(follow=False)
    assert t.f.source is SupplySource.CONFIG
    t.f.on_autopilot(sys_status(13_000), 0.0)
    assert t.wakes == 0 and t.f.select(SUPPLY_V, 0.0) == (SUPPLY_V, SupplySource.CONFIG)
    assert t.f.status()["measured_v"] == pytest.approx(13.0)
    t.f.configure(FollowSettings(follow=True))  # BATT_FOLLOW 1, live
    assert t.wakes == 1 and t.f.due(0.0)


def test_thruster_bounds_still_cap_the_curve_at_any_voltage() -> None:
    import dataclasses
    from pathlib import Path

    from allocator import load_vehicle
    from service.config.daemon_config import load_service_config
    from service.params.registry import ParameterRegistry
    from service.params.table import allocator_spec, build_allocator, build_specs

    config = load_service_config(Path(__file__).resolve().parents[2] / "config" / "daemon.yaml")
    vehicle = load_vehicle(config.vehicle_path)
    registry = ParameterRegistry(build_specs(config, vehicle), None)
    registry.set_many({"THR1_FMAX": 45.0, "THR1_FMIN": -35.0})
    spec = allocator_spec(registry.snapshot(), vehicle.n_thrusters)
    curve = vehicle.curve_table
    high = build_allocator(vehicle, dataclasses.replace(spec, supply_voltage_v=16.5))
    assert curve.thrust_range_n(16.5)[1] > 53.0  # the curve could give more ...
    assert high.f_max_n[0] == 45.0 and high.f_min_n[0] == -35.0  # ... THR1 caps it
    assert high.f_max_n[2] == pytest.approx(51.4)  # the vehicle file's bound
    low = build_allocator(vehicle, dataclasses.replace(spec, supply_voltage_v=13.0))
    f_min_13, f_max_13 = curve.thrust_range_n(13.0)
    assert f_max_13 < 45.0 and low.f_max_n[0] == pytest.approx(f_max_13)  # the curve limits
    assert low.f_max_n[2] == pytest.approx(f_max_13) and low.f_min_n[2] == pytest.approx(f_min_13)


@given(st.lists(st.tuples(st.booleans(), st.integers(0, 0xFFFF), st.floats(0.0, 3.0)),
                max_size=60))
def test_any_sample_sequence_keeps_the_voltage_in_the_table(
        samples: list[tuple[bool, int, float]]) -> None:
    t = Follower(max_jump_v=1.5)
    now_s = 0.0
    for is_sys_status, mv, dt_s in samples:
        now_s += dt_s
        msg = sys_status(mv) if is_sys_status else battery_status([mv, mv])
        t.f.on_autopilot(msg, now_s)
        voltage_v, source = t.apply(now_s)
        assert RANGE_V[0] <= voltage_v <= RANGE_V[1]
        assert (source is SupplySource.TELEMETRY) == (t.f.filter.current(now_s) is not None)
        if source is not SupplySource.TELEMETRY:
            assert voltage_v == SUPPLY_V
