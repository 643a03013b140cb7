"""The pilot gain: ArduSub's start value, steps and limits (ArduSub/joystick.cpp), and the gain
multiplying the whole stick demand in the pilot mapping."""

from __future__ import annotations

import numpy as np
import pytest

from service.config.daemon_config import PilotConfig
from service.config.pilot_controls import GainConfig
from service.pilot.gain import GainLimits, PilotGain, gain_text
from service.pilot.mapping import PilotMapper

FULL = (100.0, 90.0, 80.0, 4.0, 2.0, 15.0)


def test_defaults_are_ardusubs_and_step_by_a_quarter() -> None:
    gain = PilotGain()
    assert gain.value == 0.5
    heard: list[float] = []
    gain.listeners.append(heard.append)
    assert [gain.step(+1) for _ in range(3)] == [0.75, 1.0, 1.0]  # clamped at JS_GAIN_MAX
    assert [gain.step(-1) for _ in range(4)] == [0.75, 0.5, 0.25, 0.25]  # at JS_GAIN_MIN
    assert heard == [0.75, 1.0, 1.0, 0.75, 0.5, 0.25, 0.25]  # every press answered
    # ArduSub's wording; the "#" makes QGroundControl read it aloud (and not show the "#")
    assert gain_text(0.75) == "#Gain: 75%" and gain_text(0.25) == "#Gain: 25%"


def test_start_value_as_init_joystick() -> None:
    assert GainLimits(default=0.9, low=0.25, high=1.0, steps=4).initial() == 0.9
    # a default outside [min, max]: the step nearest the middle, min + (4 // 2 - 1) * 0.25
    assert GainLimits(default=0.1, low=0.25, high=1.0, steps=4).initial() == 0.5
    # one step: the default, constrained to [min, max]
    assert GainLimits(default=0.1, low=0.25, high=1.0, steps=1).initial() == 0.25
    # within 0.01 of the range counts as inside (then constrained)
    assert GainLimits(default=0.245, low=0.25, high=1.0, steps=4).initial() == 0.25


def test_one_step_goes_back_to_the_default() -> None:
    gain = PilotGain(GainLimits(default=0.6, low=0.25, high=1.0, steps=1))
    assert gain.step(+1) == 0.6 and gain.step(-1) == 0.6


def test_max_below_min_is_taken_as_min() -> None:
    gain = PilotGain(GainLimits(default=0.5, low=0.5, high=0.3, steps=3))
    assert gain.limits.high_in_force == 0.5
    assert gain.step(+1) == 0.5


def test_live_limits_keep_the_gain_a_new_default_sets_it() -> None:
    gain = PilotGain()
    gain.step(+1)
    assert gain.value == 0.75
    heard: list[float] = []
    gain.listeners.append(heard.append)
    assert not gain.configure(GainLimits(default=0.5, low=0.25, high=1.0, steps=7))
    assert gain.value == 0.75 and heard == []  # same default: the pilot's gain stays
    assert gain.configure(GainLimits(default=0.5, low=0.25, high=0.6, steps=7))
    assert gain.value == 0.6 and heard == [0.6]  # constrained to the new maximum
    assert gain.configure(GainLimits(default=0.3, low=0.25, high=0.6, steps=7))
    assert gain.value == 0.3  # a new default is the gain asked for now
    assert gain.step(+1) == pytest.approx(0.3 + 0.35 / 6)


def test_the_gain_multiplies_every_dof_of_the_demand() -> None:
    def mapper(default: float) -> PilotMapper:
        return PilotMapper(PilotConfig(full_stick=FULL, deadzone=0.0,
                                       gain=GainConfig(default=default)))

    sticks = (1000, -1000, 1000, 1000, 1000, 1000, 0b11)  # every axis full, s and t too
    full = mapper(1.0).wrench(*sticks).copy()
    np.testing.assert_allclose(full, [100, -90, -80, 4, 2, 15])
    half = mapper(0.5)
    np.testing.assert_allclose(half.wrench(*sticks), 0.5 * full)
    half.gain.step(+1)
    np.testing.assert_allclose(half.wrench(*sticks), 0.75 * full)
    half.set_scale(0, 0.5)  # the per-DOF scale and the gain multiply
    np.testing.assert_allclose(half.wrench(1000, 0, 500, 0), [37.5, 0, 0, 0, 0, 0])
    half.set_gain_limits(GainLimits(default=0.5, low=0.25, high=0.5, steps=4))
    np.testing.assert_allclose(half.wrench(1000, 0, 500, 0), [25.0, 0, 0, 0, 0, 0])
