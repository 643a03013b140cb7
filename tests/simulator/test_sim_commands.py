"""Channel commands: normalised → PWM, per-channel timeout, neutral when stale or disarmed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simulator.commands import ChannelCommands, pwm_from_normalised
from simulator.config import SimConfig
from simulator.simulation import Simulation


@pytest.mark.parametrize(
    ("c", "pwm"), [(0.0, 1500.0), (1.0, 1900.0), (-1.0, 1100.0), (0.5, 1700.0), (-0.25, 1400.0)]
)
def test_normalised_maps_to_neutral_plus_half_range(c: float, pwm: float) -> None:
    assert pwm_from_normalised(c, 1500, 1100, 1900) == pytest.approx(pwm)


def test_normalised_uses_the_half_range_of_its_side() -> None:
    assert pwm_from_normalised(1.0, 1500, 1200, 1900) == pytest.approx(1900.0)
    assert pwm_from_normalised(-1.0, 1500, 1200, 1900) == pytest.approx(1200.0)


@pytest.mark.parametrize("c", [1.01, -2.0, math.nan, math.inf])
def test_normalised_out_of_range_is_refused(c: float) -> None:
    with pytest.raises(ValueError):
        pwm_from_normalised(c, 1500, 1100, 1900)


def test_channel_times_out() -> None:
    commands = ChannelCommands(timeout_s=1.0)
    commands.set(3, 1650.0, now_s=10.0)
    assert commands.get(3, 10.99) == 1650.0
    assert commands.active(10.5) == 1
    assert commands.get(3, 11.01) is None
    assert commands.get(3, 10.5) is None  # once released it stays released
    with pytest.raises(ValueError):
        commands.set(17, 1500.0, 0.0)
    with pytest.raises(ValueError):
        commands.set(1, math.nan, 0.0)


def test_simulation_falls_back_to_neutral_after_timeout(sim_config: SimConfig) -> None:
    sim = Simulation(sim_config, override_timeout_s=0.5)
    channels = sim.thrusters.channels
    for ch in channels:
        sim.commands.set(ch, 1700.0, sim.time_s)
    sim.advance(80)  # 0.4 s: still commanded
    assert np.all(sim.state().pwm_us == 1700.0)
    assert np.all(sim.state().thrust_n > 5.0)
    sim.advance(40)  # 0.6 s: timed out
    state = sim.state()
    assert np.all(state.pwm_us == 1500.0)
    sim.advance(100)
    np.testing.assert_allclose(sim.state().thrust_n, 0.0, atol=1e-3)


def test_disarmed_simulation_is_neutral(sim_config: SimConfig) -> None:
    sim = Simulation(sim_config, armed=False)
    for ch in sim.thrusters.channels:
        sim.commands.set(ch, 1800.0, 0.0)
    sim.advance(20)
    assert np.all(sim.state().pwm_us == 1500.0)
    np.testing.assert_allclose(sim.state().thrust_n, 0.0)
