"""The sim file's `plant:` variation: scaled body and thrust, set buoyancy, replaced lag."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from simulator import Simulation
from simulator.base.errors import SimConfigError
from simulator.config import PlantSection, SimConfig, load_sim_config
from simulator.thrusters import ThrusterBank
from tests.simulator.sim_helpers import REPO, SIM_FILE


def _net_buoyancy_n(config: SimConfig) -> float:
    return config.body.buoyancy_n - config.body.weight_n


def test_no_plant_section_is_the_file_as_given(sim_config: SimConfig) -> None:
    raw = yaml.safe_load(SIM_FILE.read_text())
    assert "plant" not in raw
    assert sim_config.plant == PlantSection()
    assert sim_config.body.volume_m3 == raw["body"]["volume_m3"]  # bit for bit
    assert sim_config.with_plant(PlantSection()).body == sim_config.body
    assert sim_config.thrust_scales == (1.0,) * 6


def test_mass_scale_keeps_the_net_buoyancy(sim_config: SimConfig) -> None:
    heavy = sim_config.with_plant(PlantSection(mass_scale=2.0))
    assert heavy.body.mass_kg == pytest.approx(27.0)
    assert _net_buoyancy_n(heavy) == pytest.approx(_net_buoyancy_n(sim_config), abs=1e-9)
    assert heavy.body.added_mass == sim_config.body.added_mass
    assert heavy.body.inertia_cg_kg_m2 == sim_config.body.inertia_cg_kg_m2


def test_buoyancy_sets_the_volume(sim_config: SimConfig) -> None:
    for net in (-10.0, 0.0, 10.0):
        varied = sim_config.with_plant(PlantSection(mass_scale=0.5, buoyancy_n=net))
        assert _net_buoyancy_n(varied) == pytest.approx(net, abs=1e-9)
        assert varied.body.mass_kg == pytest.approx(6.75)


def test_scales_reach_their_coefficients_only(sim_config: SimConfig) -> None:
    body = sim_config.body
    varied = sim_config.with_plant(PlantSection(added_mass_scale=2.0, inertia_scale=3.0,
                                                damping_scale=0.5)).body
    np.testing.assert_allclose(varied.added_mass[:3], np.array(body.added_mass[:3]) * 2.0)
    np.testing.assert_allclose(varied.added_mass[3:], np.array(body.added_mass[3:]) * 3.0)
    np.testing.assert_allclose(varied.inertia_cg_kg_m2, np.array(body.inertia_cg_kg_m2) * 3.0)
    np.testing.assert_allclose(varied.damping_linear, np.array(body.damping_linear) * 0.5)
    np.testing.assert_allclose(varied.damping_quadratic, np.array(body.damping_quadratic) * 0.5)
    assert (varied.mass_kg, varied.volume_m3) == (body.mass_kg, body.volume_m3)


def test_variations_compose(sim_config: SimConfig) -> None:
    first = PlantSection(mass_scale=2.0, damping_scale=3.0, thrust_scale=0.5, buoyancy_n=5.0,
                         thrust_scale_by_thruster=(1.0, 2.0, 1.0, 1.0, 1.0, 1.0))
    later = PlantSection(mass_scale=0.25, inertia_scale=2.0, thrust_time_constant_s=0.0)
    twice = sim_config.with_plant(first).with_plant(later)
    once = sim_config.with_plant(first.then(later))
    for name, value in dataclasses.asdict(twice.body).items():
        np.testing.assert_allclose(value, getattr(once.body, name), err_msg=name)
    assert _net_buoyancy_n(twice) == pytest.approx(5.0)
    assert twice.plant == first.then(later)
    assert twice.thrust_scales == (0.5, 1.0, 0.5, 0.5, 0.5, 0.5)
    assert twice.thrusters.time_constant_s == 0.0


def test_thrust_scale_multiplies_the_curve(sim_config: SimConfig) -> None:
    pwm = np.array([1700.0, 1300.0, 1750.0, 1250.0, 1900.0, 1100.0])
    plain = ThrusterBank(sim_config.vehicle, 0.0).steady_thrust_n(pwm)
    scales = (1.5, 1.5, 1.5, 1.5, 0.5, 2.0)
    scaled = ThrusterBank(sim_config.vehicle, 0.0, thrust_scale=scales).steady_thrust_n(pwm)
    np.testing.assert_allclose(scaled, plain * np.array(scales))
    with pytest.raises(ValueError, match="thrust_scale"):
        ThrusterBank(sim_config.vehicle, 0.0, thrust_scale=(1.0, 2.0))
    sim = Simulation(sim_config.with_plant(PlantSection(thrust_scale=1.5,
                                                        thrust_time_constant_s=0.0)))
    np.testing.assert_allclose(sim.thrusters.steady_thrust_n(pwm), plain * 1.5)
    assert sim.thrusters.time_constant_s == 0.0


def _write(tmp_path: Path, plant: dict[str, Any]) -> Path:
    raw = yaml.safe_load(SIM_FILE.read_text())
    raw["vehicle"] = str(REPO / "config" / "bluerov2.yaml")
    raw["plant"] = plant
    path = tmp_path / "sim.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_the_file_section_is_applied(tmp_path: Path, sim_config: SimConfig) -> None:
    config = load_sim_config(_write(tmp_path, {"inertia_scale": 0.33, "buoyancy_n": -10,
                                               "thrust_scale": 1.5}))
    assert config.body == sim_config.with_plant(config.plant).body
    assert _net_buoyancy_n(config) == pytest.approx(-10.0)
    assert config.thrust_scales == (1.5,) * 6


@pytest.mark.parametrize(
    ("plant", "key", "fragment"),
    [
        ({"mass_scale": 0}, "plant.mass_scale", "must be > 0"),
        ({"damping_scale": -1}, "plant.damping_scale", "must be > 0"),
        ({"thrust_scale": "x"}, "plant.thrust_scale", "finite number"),
        ({"thrust_time_constant_s": -0.1}, "plant.thrust_time_constant_s", ">= 0"),
        ({"spare": 1}, "plant.spare", "unknown key"),
        ({"buoyancy_n": -200}, "plant.buoyancy_n", "negative volume"),
        ({"mass_scale": 0.05, "buoyancy_n": -130}, "plant.buoyancy_n", "negative volume"),
        ({"thrust_scale_by_thruster": [1, 1]}, "plant.thrust_scale_by_thruster",
         "one scale per thruster (6)"),
        ({"thrust_scale_by_thruster": [1, 1, 1, 0, 1, 1]}, "plant.thrust_scale_by_thruster[3]",
         "must be > 0"),
    ],
)
def test_bad_plant_names_file_key_and_value(
        tmp_path: Path, plant: dict[str, Any], key: str, fragment: str) -> None:
    path = _write(tmp_path, plant)
    with pytest.raises(SimConfigError) as info:
        load_sim_config(path)
    assert info.value.key == key
    assert str(info.value).startswith(f"{path}: {key}: ")
    assert fragment in str(info.value)


def test_a_variation_in_code_names_the_key(sim_config: SimConfig) -> None:
    with pytest.raises(SimConfigError) as info:
        sim_config.with_plant(PlantSection(buoyancy_n=-500.0))
    assert info.value.key == "plant.buoyancy_n"
    assert str(info.value).startswith(f"{sim_config.source}: plant.buoyancy_n: ")
