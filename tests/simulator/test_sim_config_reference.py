"""docs/sim-config-reference.md is what the simulation file's declarations say today."""

from __future__ import annotations

from pathlib import Path

from simulator.config_reference import sim_config_reference

REPO = Path(__file__).resolve().parents[2]


def test_committed_reference_is_fresh() -> None:
    committed = (REPO / "docs" / "sim-config-reference.md").read_text(encoding="utf-8")
    assert committed == sim_config_reference(), (
        "run `make config-reference` and commit the result")


def test_reference_carries_declared_bounds_and_defaults() -> None:
    text = sim_config_reference()
    assert "| `mass_kg` | number | required | (0, inf) |" in text
    assert "| `physics_rate_hz` | number | `200.0` | [100, inf) |" in text
    assert "| `added_mass` | list of 6 numbers | required | each [0, inf) |" in text
    assert "| `supply_voltage_v` | number or null | `null` | (0, inf) |" in text
    assert "`none` \\| `neutral` \\| `no_pulse`" in text
