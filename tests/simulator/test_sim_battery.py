"""The simulated battery: a falling supply, thrust at the true voltage, reported as ArduSub does."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
import yaml
from pymavlink.dialects.v20 import common as mavlink2

from simulator.base.errors import SimConfigError
from simulator.battery import BatterySchedule, parse_battery
from simulator.config import SimConfig, parse_sim_config
from simulator.simulation import Simulation
from simulator.thrusters import ThrusterBank
from tests.simulator.sim_helpers import (
    ACCEPTED,
    PASSTHROUGH,
    SIM_FILE,
    count_of,
    run_periods,
    set_interval,
)

RANGE_V = (10.0, 20.0)


def test_schedule_falls_linearly_then_holds() -> None:
    s = parse_battery({"start_v": 16.8, "end_v": 13.0, "drain_s": 100}, "sim.yaml", 16.0, RANGE_V)
    assert s == BatterySchedule(16.8, 13.0, 100.0)
    assert [s.voltage_v(t) for t in (0.0, 50.0, 100.0, 500.0)] == pytest.approx(
        [16.8, 14.9, 13.0, 13.0])
    constant = parse_battery(None, "sim.yaml", 15.0, RANGE_V)
    assert constant.voltage_v(0.0) == constant.voltage_v(1e6) == 15.0
    assert parse_battery({"start_v": 14.0}, "sim.yaml", 16.0, RANGE_V).voltage_v(1e3) == 14.0


@pytest.mark.parametrize(("section", "key"), [
    ({"start_v": 21.0}, "battery.start_v"),
    ({"end_v": 9.0}, "battery.end_v"),
    ({"end_v": "low"}, "battery.end_v"),
    ({"end_v": True}, "battery.end_v"),
    ({"drain_s": 0}, "battery.drain_s"),
    ({"volts": 12}, "battery.volts"),
])
def test_bad_sections_name_the_key(section: dict[str, Any], key: str) -> None:
    with pytest.raises(SimConfigError) as info:
        parse_battery(section, "sim.yaml", 16.0, RANGE_V)
    assert key in str(info.value) and "sim.yaml" in str(info.value)


def test_the_sim_config_reads_the_section(sim_config: SimConfig, tmp_path: Any) -> None:
    doc = yaml.safe_load(SIM_FILE.read_text())
    doc["vehicle"] = str(SIM_FILE.parent / doc["vehicle"])
    doc["battery"] = {"start_v": 16.5, "end_v": 13.0, "drain_s": 60}
    config = parse_sim_config(doc, str(tmp_path / "sim.yaml"))
    assert config.battery_schedule == BatterySchedule(16.5, 13.0, 60.0)
    assert sim_config.battery_schedule == BatterySchedule.constant(16.0)  # the vehicle file's


def test_thrust_follows_the_true_voltage(sim_config: SimConfig) -> None:
    config = dataclasses.replace(sim_config, battery=BatterySchedule(16.5, 13.0, 1.0))
    sim = Simulation(config)
    pwm = np.full(sim.thrusters.n, 1800.0)
    curve = config.vehicle.curve_table
    assert sim.thrusters.steady_thrust_n(pwm)[4] == pytest.approx(
        float(curve.thrust_from_pwm(1800.0, 16.5)))
    sim.advance(round(2.0 / sim.dt_s))
    assert sim.thrusters.supply_voltage_v == pytest.approx(13.0)
    at_13 = float(curve.thrust_from_pwm(1800.0, 13.0))
    assert sim.thrusters.steady_thrust_n(pwm)[4] == pytest.approx(at_13)
    assert at_13 < 0.8 * float(curve.thrust_from_pwm(1800.0, 16.5))  # a contrast worth testing


def test_blend_is_the_tables_interpolation(sim_config: SimConfig) -> None:
    bank = ThrusterBank(sim_config.vehicle, 0.05)
    pwm = np.linspace(1100.0, 1900.0, 401)
    for voltage_v in (10.0, 12.7, 13.0, 15.31, 16.5, 20.0):
        bank.supply_voltage_v = voltage_v
        want = sim_config.vehicle.curve_table.thrust_from_pwm(pwm, voltage_v)
        signs = np.where([t.reversed for t in sim_config.vehicle.thrusters], -1.0, 1.0)
        for k in range(bank.n):
            got = bank.steady_thrust_n(np.full(bank.n, pwm[k * 60]))[k]
            assert got == pytest.approx(signs[k] * want[k * 60], abs=1e-9)


async def test_reported_like_ardusub_and_intervals_honoured(
        start_sim: Any, sim_config: SimConfig) -> None:
    config = dataclasses.replace(sim_config, battery=BatterySchedule(16.8, 13.0, 3.0))
    sim, peer = await start_sim(lockstep=True, params=PASSTHROUGH, config=config)
    periods = round(2.0 / sim.output_period_s)
    msgs = await run_periods(peer, periods)
    # ArduSub: EXTENDED_STATUS (SYS_STATUS) 2 Hz, EXTRA3 (BATTERY_STATUS) 3 Hz
    assert 3 <= count_of(msgs, "SYS_STATUS") <= 5
    assert 5 <= count_of(msgs, "BATTERY_STATUS") <= 7
    sys_mv = [m.voltage_battery for m in msgs if m.get_type() == "SYS_STATUS"]
    assert sys_mv == sorted(sys_mv, reverse=True) and sys_mv[0] > sys_mv[-1]  # draining
    assert 13_500 < sys_mv[-1] < 16_800
    batt = [m for m in msgs if m.get_type() == "BATTERY_STATUS"][-1]
    assert batt.id == 0 and batt.voltages[0] > 14_000 and set(batt.voltages[1:]) == {0xFFFF}
    assert await set_interval(peer, 1, 40_000) == ACCEPTED  # SYS_STATUS at 25 Hz
    assert await set_interval(peer, 147, -1) == ACCEPTED  # BATTERY_STATUS off
    msgs = await run_periods(peer, periods)
    assert count_of(msgs, "SYS_STATUS") >= min(periods, 45)
    assert count_of(msgs, "BATTERY_STATUS") == 0
    last = [m.voltage_battery for m in msgs if m.get_type() == "SYS_STATUS"][-1]
    assert last == 13_000  # the schedule's end, held
    sys_status = next(m for m in msgs if m.get_type() == "SYS_STATUS")
    assert sys_status.onboard_control_sensors_health & mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY
    assert (sys_status.current_battery, sys_status.battery_remaining) == (-1, -1)
