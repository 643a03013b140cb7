"""What the simulated ArduSub publishes for the pilot assists, and MAV_CMD_SET_MESSAGE_INTERVAL."""

from __future__ import annotations

from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from simulator.config import SimConfig
from simulator.streams import SURFACE_HPA
from tests.simulator.sim_helpers import ACCEPTED, PASSTHROUGH, count_of, run_periods, set_interval


async def test_depth_streams_at_ardusubs_defaults_then_as_asked(
        start_sim: Any, sim_config: SimConfig) -> None:
    sim, peer = await start_sim(lockstep=True, params=PASSTHROUGH)
    period_s = sim.output_period_s
    periods = round(2.0 / period_s)  # 2 s of simulation time
    msgs = await run_periods(peer, periods)
    # ArduSub: RAW_SENSORS (SCALED_PRESSURE2) 2 Hz, POSITION (GLOBAL_POSITION_INT) 3 Hz
    assert 3 <= count_of(msgs, "SCALED_PRESSURE2") <= 5
    assert 5 <= count_of(msgs, "GLOBAL_POSITION_INT") <= 7
    assert count_of(msgs, "ATTITUDE") >= periods  # every output period, as before
    body = sim_config.body
    depth_at = {m.time_boot_ms: m.z for m in msgs if m.get_type() == "LOCAL_POSITION_NED"}
    press = [m for m in msgs if m.get_type() == "SCALED_PRESSURE2"][-1]
    gpi = [m for m in msgs if m.get_type() == "GLOBAL_POSITION_INT"][-1]
    depth = depth_at[press.time_boot_ms]
    expected = SURFACE_HPA + body.rho_kg_m3 * body.g_m_s2 * depth / 100.0
    assert press.press_abs == pytest.approx(expected, abs=0.01)
    assert gpi.relative_alt == pytest.approx(-depth_at[gpi.time_boot_ms] * 1000.0, abs=1.0)
    assert depth > 0.1  # a submerged vehicle: the sign of relative_alt is seen

    assert await set_interval(peer, 137, 40_000) == ACCEPTED  # 25 Hz
    assert await set_interval(peer, 33, -1) == ACCEPTED  # off
    assert await set_interval(peer, 99, 1000) == int(mavlink2.MAV_RESULT_DENIED)
    msgs = await run_periods(peer, periods)
    assert count_of(msgs, "SCALED_PRESSURE2") >= min(periods, 45)
    assert count_of(msgs, "GLOBAL_POSITION_INT") == 0

    # A reboot forgets the intervals (ArduPilot keeps no SET_MESSAGE_INTERVAL across it).
    sim.streams.reset()
    msgs = await run_periods(peer, periods)
    assert 3 <= count_of(msgs, "SCALED_PRESSURE2") <= 5
