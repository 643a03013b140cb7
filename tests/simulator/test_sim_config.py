"""Simulation config: the shipped file loads; bad files fail naming file, key and value."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from simulator.base.errors import SimConfigError
from simulator.config import SimConfig, load_sim_config

REPO = Path(__file__).resolve().parents[2]
VEHICLE_FILE = REPO / "config" / "bluerov2.yaml"
SIM_FILE = REPO / "config" / "sim_bluerov2.yaml"


def test_shipped_config_loads(sim_config: SimConfig) -> None:
    assert sim_config.body.mass_kg == 13.5
    assert sim_config.body.weight_n > sim_config.body.buoyancy_n  # von Benzon: slightly heavy
    assert sim_config.timing.physics_rate_hz >= 100.0
    assert sim_config.timing.steps_per_output * sim_config.timing.telemetry_rate_hz == (
        pytest.approx(sim_config.timing.physics_rate_hz))
    assert sim_config.vehicle.n_thrusters == 6
    assert sim_config.supply_voltage_v == sim_config.vehicle.supply_voltage_v


def _write(tmp_path: Path, mutate: Any) -> Path:
    raw = yaml.safe_load(SIM_FILE.read_text())
    raw["vehicle"] = str(VEHICLE_FILE)
    mutate(raw)
    path = tmp_path / "sim.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.mark.parametrize(
    ("mutate", "key", "fragment"),
    [
        (lambda r: r["body"].update(mass_kg=-3), "body.mass_kg", "must be > 0"),
        (lambda r: r["body"].update(extra=1), "body.extra", "unknown key"),
        (lambda r: r.update(spare=1), "spare", "unknown key"),
        (lambda r: r["body"].pop("inertia_cg_kg_m2"), "body.inertia_cg_kg_m2", "required"),
        (lambda r: r["body"].update(added_mass=[1, 2, 3]), "body.added_mass", "list of 6"),
        (lambda r: r["body"].update(r_g_b_m=[0, "x", 0]), "body.r_g_b_m[1]", "finite number"),
        (lambda r: r["timing"].update(physics_rate_hz=50), "timing.physics_rate_hz", ">= 100"),
        (lambda r: r["timing"].update(telemetry_rate_hz=30), "timing.telemetry_rate_hz",
         "whole number"),
        (lambda r: r["thrusters"].update(time_constant_s=-1), "thrusters.time_constant_s", ">="),
        (lambda r: r.update(vehicle="missing.yaml"), "vehicle", "cannot"),
        (lambda r: r["initial"].update(attitude_deg=[0, 89, 0]), "initial.attitude_deg[1]",
         "pitch"),
    ],
)
def test_bad_config_names_file_key_and_value(
    tmp_path: Path, mutate: Any, key: str, fragment: str
) -> None:
    path = _write(tmp_path, mutate)
    with pytest.raises(SimConfigError) as info:
        load_sim_config(path)
    assert info.value.key == key
    assert str(info.value).startswith(f"{path}: {key}: ")
    assert fragment in str(info.value)


def test_unreadable_and_invalid_files(tmp_path: Path) -> None:
    with pytest.raises(SimConfigError, match="cannot read"):
        load_sim_config(tmp_path / "absent.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("body: [unclosed\n")
    with pytest.raises(SimConfigError, match="invalid YAML"):
        load_sim_config(bad)
