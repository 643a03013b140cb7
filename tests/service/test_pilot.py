"""Stick → wrench mapping: ranges, signs, deadzone, expo, absent axes, extensions, clamping."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from service.config.daemon_config import PilotConfig, ZMode
from service.config.pilot_controls import GainConfig
from service.pilot.mapping import AXIS_ABSENT, PilotMapper, shape_axis

FULL = (100.0, 90.0, 80.0, 4.0, 2.0, 15.0)


def mapper(z_mode: ZMode = ZMode.ARDUSUB) -> PilotMapper:
    # gain 1: a full stick is the full-stick wrench (the gain has its own tests)
    return PilotMapper(PilotConfig(z_mode=z_mode, full_stick=FULL, deadzone=0.0, expo=0.0,
                                   gain=GainConfig(default=1.0)))


def test_signs_follow_fossen_frame() -> None:
    m = mapper()
    np.testing.assert_allclose(m.wrench(1000, 0, 500, 0), [100, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(m.wrench(0, 1000, 500, 0), [0, 90, 0, 0, 0, 0])
    np.testing.assert_allclose(m.wrench(0, 0, 1000, 0), [0, 0, -80, 0, 0, 0])  # up = -Z
    np.testing.assert_allclose(m.wrench(0, 0, 0, 0), [0, 0, 80, 0, 0, 0])  # down = +Z
    np.testing.assert_allclose(m.wrench(0, 0, 500, 1000), [0, 0, 0, 0, 0, 15])


def test_symmetric_z_mode() -> None:
    m = mapper(z_mode=ZMode.SYMMETRIC)
    np.testing.assert_allclose(m.wrench(0, 0, 0, 0), np.zeros(6))
    np.testing.assert_allclose(m.wrench(0, 0, 500, 0), [0, 0, -40, 0, 0, 0])


def test_absent_axes_are_neutral() -> None:
    m = mapper()
    tau = m.wrench(AXIS_ABSENT, AXIS_ABSENT, AXIS_ABSENT, AXIS_ABSENT)
    np.testing.assert_allclose(tau, np.zeros(6))
    assert m.counters.clamped == 0


def test_extensions_only_when_enabled() -> None:
    m = mapper()
    np.testing.assert_allclose(m.wrench(0, 0, 500, 0, s=1000, t=1000), np.zeros(6))
    np.testing.assert_allclose(m.wrench(0, 0, 500, 0, s=1000, t=-500, enabled_extensions=3),
                               [0, 0, 0, -2.0, 2.0, 0])


def test_out_of_range_clamped_and_counted() -> None:
    m = mapper()
    np.testing.assert_allclose(m.wrench(3000, -3000, 1200, 0), [100, -90, -80, 0, 0, 0])
    assert m.counters.clamped == 3


def test_deadzone_and_expo() -> None:
    assert shape_axis(0.04, 0.05, 0.0) == 0.0
    assert shape_axis(1.0, 0.05, 0.5) == pytest.approx(1.0)
    assert shape_axis(-1.0, 0.2, 0.0) == pytest.approx(-1.0)
    assert shape_axis(0.5, 0.0, 1.0) == pytest.approx(0.125)
    assert shape_axis(0.6, 0.2, 0.0) == pytest.approx(0.5)


def test_live_scale() -> None:
    m = mapper()
    m.set_scale(0, 0.25)
    assert m.wrench(1000, 0, 500, 0)[0] == pytest.approx(25.0)


raw_axis = st.integers(-32768, 32767)


@given(raw_axis, raw_axis, raw_axis, raw_axis, raw_axis, raw_axis, st.floats(0, 0.5),
       st.floats(0, 1))
def test_normalised_output_bounded_and_each_axis_its_own(
        x: int, y: int, z: int, r: int, s: int, t: int, deadzone: float, expo: float) -> None:
    m = mapper()
    m.deadzone, m.expo = deadzone, expo
    tau = m.wrench(x, y, z, r, s, t, enabled_extensions=0b11).copy()
    assert np.all(np.abs(tau) <= np.asarray(FULL) + 1e-9)
    # one value per axis: each DOF follows its own stick alone, whatever the others do
    alone = [m.wrench(x, 0, 500, 0)[0], m.wrench(0, y, 500, 0)[1], m.wrench(0, 0, z, 0)[2],
             m.wrench(0, 0, 500, 0, 0, t, 0b11)[3], m.wrench(0, 0, 500, 0, s, 0, 0b11)[4],
             m.wrench(0, 0, 500, r)[5]]
    np.testing.assert_allclose(tau, alone, rtol=0, atol=1e-12)
