"""Parameter specs of the daemon, the enum tables, the validator and allocator rebuilds."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from allocator import DirectionPolicy, Distribution, Feasibility, load_vehicle
from service.assist import GUARD_PARAMS, PARAM_IDS
from service.config.daemon_config import load_service_config
from service.daemon.control import ThrustControl
from service.params.assist_params import LEARNED_IDS
from service.params.registry import ParameterRegistry, ParamSpec
from service.params.table import (
    Effect,
    allocator_spec,
    build_allocator,
    build_specs,
    effect_of,
    make_validator,
    spec_values,
)

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def registry(tmp_path: Path) -> ParameterRegistry:
    config = load_service_config(REPO / "config" / "daemon.yaml")
    vehicle = load_vehicle(config.vehicle_path)
    return ParameterRegistry(build_specs(config, vehicle), tmp_path / "p.json",
                             validator=make_validator(vehicle))


def test_names_fit_mavlink_and_defaults(registry: ParameterRegistry) -> None:
    names = registry.names()
    assert all(len(n) <= 16 for n in names)
    # the allocator, scales, slew limits, pilot/failsafe/output, the pilot gain's four, battery,
    # per thruster; then the assists' mode, gains, oscillation guard and what they learned
    assert len(names) == (4 + 6 + 6 + 8 + 4 + 3 + 4 * 6 + 1 + len(PARAM_IDS) + len(GUARD_PARAMS)
                          + len(LEARNED_IDS))
    assert "AS_MODE" in names and set(PARAM_IDS.values()) | LEARNED_IDS <= set(names)
    assert {p.param_id for p in GUARD_PARAMS.values()} <= set(names)
    values = registry.snapshot()
    assert values["ALLOC_FEAS"] == 2 and values["ALLOC_DIST"] == 1
    assert values["ALLOC_COUPLE"] == 1
    assert values["ALLOC_DIR"] == 1  # whole_wrench
    assert values["THR1_FMAX"] == pytest.approx(51.4)
    assert values["THR1_FMIN"] == pytest.approx(-39.9)
    assert values["SUPPLY_V"] == 16.0 and values["OUT_RATE_HZ"] == 50.0
    assert values["OUT_MAX_HZ"] == 75.0
    assert values["FS_ACTION"] == 0 and values["FS_HOLD_S"] == 30.0  # neutral
    assert all(values[f"SLEW_{d}"] == 0.0 for d in "XYZKMN")  # off
    assert all(values[f"MOT{i}_DIR"] == 1 for i in range(1, 7))
    # ArduSub's pilot gain defaults (ArduSub/Parameters.cpp)
    assert [values[n] for n in ("JS_GAIN_DEFAULT", "JS_GAIN_MIN", "JS_GAIN_MAX",
                                "JS_GAIN_STEPS")] == [0.5, 0.25, 1.0, 4]
    assert (values["BATT_FOLLOW"], values["BATT_THRESH"], values["BATT_STALE"]) == (1, 0.2, 5.0)



def test_motor_direction_codes_and_the_spec(registry: ParameterRegistry) -> None:
    assert not registry.set("MOT3_DIR", 0).ok  # 1 or -1 only
    assert registry.set("MOT3_DIR", -1).ok
    spec = allocator_spec(registry.snapshot(), 6)
    assert spec.reversed == (False, False, True, False, False, False)
    assert spec_values(spec)["MOT3_DIR"] == -1.0


def test_motor_direction_is_seeded_by_the_vehicle_file_and_builds_the_same_allocator() -> None:
    config = load_service_config(REPO / "config" / "daemon.yaml")
    vehicle = load_vehicle(config.vehicle_path)
    flipped = dataclasses.replace(vehicle.thrusters[4], reversed=True, f_max_n=39.9,
                                  f_min_n=-51.4)
    mounted = dataclasses.replace(vehicle, thrusters=(*vehicle.thrusters[:4], flipped,
                                                      vehicle.thrusters[5]))
    values = {s.name: s.default for s in build_specs(config, mounted)}
    assert values["MOT5_DIR"] == -1 and values["MOT1_DIR"] == 1
    spec = allocator_spec(values, 6)
    assert spec.reversed == (False,) * 4 + (True, False)
    # from the file as it is, and from the shipped vehicle with MOT5_DIR = -1 and the bounds
    # mirrored: one allocator
    tau = np.array([10.0, -5.0, 30.0, 1.0, 0.0, 2.0])
    a = build_allocator(mounted, spec).allocate(tau)
    b = build_allocator(vehicle, spec).allocate(tau)
    np.testing.assert_array_equal(a.pwm_us, b.pwm_us)
    np.testing.assert_allclose(a.thrust_n, b.thrust_n)
    normal = build_allocator(vehicle, allocator_spec(
        {s.name: s.default for s in build_specs(config, vehicle)}, 6)).allocate(tau)
    assert normal.pwm_us[4] > 1500 > a.pwm_us[4]  # the verticals push down: PWM mirrored


def test_enum_codes_refuse_non_codes(registry: ParameterRegistry) -> None:
    assert not registry.set("ALLOC_FEAS", 1.5).ok
    assert not registry.set("ALLOC_FEAS", 3).ok
    assert registry.set("ALLOC_FEAS", 0).ok
    spec = allocator_spec(registry.snapshot(), 6)
    assert spec.feasibility is Feasibility.NONE and spec.distribution is Distribution.MIN_NORM


def test_gain_limits_keep_their_order(registry: ParameterRegistry) -> None:
    assert registry.set("JS_GAIN_MAX", 0.6).ok
    refused = registry.set("JS_GAIN_MAX", 0.2)  # below JS_GAIN_MIN 0.25
    assert not refused.ok and "JS_GAIN_MIN 0.25 exceeds JS_GAIN_MAX 0.2" in str(refused.reason)
    assert not registry.set("JS_GAIN_MIN", 0.7).ok  # above JS_GAIN_MAX 0.6
    assert not registry.set("JS_GAIN_STEPS", 2.5).ok  # a whole number
    assert not registry.set("JS_GAIN_STEPS", 11).ok  # ArduSub's range 1..10
    assert registry.snapshot()["JS_GAIN_MAX"] == 0.6


def test_validator_keeps_a_thruster_per_subsystem(registry: ParameterRegistry) -> None:
    assert registry.set("THR5_ENABLE", 0).ok  # one vertical left: degraded, allowed
    result = registry.set("THR6_ENABLE", 0)
    assert not result.ok and "vertical" in (result.reason or "")


def test_effects(registry: ParameterRegistry) -> None:
    assert effect_of(registry, "SCALE_Z") is Effect.PILOT
    assert effect_of(registry, "FS_TIMEOUT") is Effect.FAILSAFE
    assert effect_of(registry, "OUT_RATE_HZ") is Effect.OUTPUT_RATE
    assert effect_of(registry, "OUT_MAX_HZ") is Effect.OUTPUT_RATE
    assert effect_of(registry, "THR3_FMAX") is Effect.ALLOCATOR
    assert effect_of(registry, "MOT1_DIR") is Effect.MOTOR_DIRECTION
    assert effect_of(registry, "AS_MODE") is Effect.ASSIST
    assert effect_of(registry, "BATT_FOLLOW") is Effect.BATTERY
    assert effect_of(registry, "SLEW_X") is Effect.SHAPING


def test_every_declared_parameter_carries_its_effect(registry: ParameterRegistry) -> None:
    specs = [registry.spec(name) for name in registry.names()]
    assert all(isinstance(spec.effect, Effect) for spec in specs), [
        spec.name for spec in specs if spec.effect is None]
    assert {effect_of(registry, spec.name) for spec in specs} == set(Effect)  # each one in use


def test_an_unknown_parameter_has_no_effect(registry: ParameterRegistry) -> None:
    with pytest.raises(KeyError):
        effect_of(registry, "MOT9_DIR")  # a seventh thruster the vehicle does not have
    with pytest.raises(KeyError):
        effect_of(registry, "NOT_A_PARAM")
    bare = ParameterRegistry([ParamSpec("UNDECLARED", 0.0, 0.0, 1.0, "no effect")], None)
    with pytest.raises(KeyError, match="declared without an effect"):
        effect_of(bare, "UNDECLARED")


def test_motor_direction_mirrors_the_bounds_and_rebuilds(registry: ParameterRegistry) -> None:
    config = load_service_config(REPO / "config" / "daemon.yaml")
    control = ThrustControl(config, load_vehicle(config.vehicle_path), registry)
    control.rebuild_event.clear()
    before = registry.snapshot()
    assert registry.set("MOT1_DIR", -1).ok
    assert control.rebuild_event.is_set()
    assert registry.get("THR1_FMAX") == -before["THR1_FMIN"]
    assert registry.get("THR1_FMIN") == -before["THR1_FMAX"]
    assert registry.get("THR2_FMAX") == before["THR2_FMAX"]  # only thruster 1's
    control.rebuild_event.clear()
    assert registry.set("THR2_FMAX", 20.0).ok  # an allocator parameter: a rebuild, no mirror
    assert control.rebuild_event.is_set() and registry.get("THR2_FMIN") == before["THR2_FMIN"]


def test_spec_round_trip_and_rebuild(registry: ParameterRegistry) -> None:
    assert registry.set("THR2_FMAX", 20.0).ok
    assert registry.set("THR3_ENABLE", 0).ok
    spec = allocator_spec(registry.snapshot(), 6)
    values = spec_values(spec)
    assert all(registry.get(k) == pytest.approx(v) for k, v in values.items())
    alloc = build_allocator(load_vehicle(REPO / "config" / "bluerov2.yaml"), spec)
    result = alloc.allocate(np.array([-100.0, 0, 0, 0, 0, 0]))
    assert result.thrust_n[2] == 0.0
    assert result.thrust_n[1] <= 20.0 + 1e-9


def test_alloc_dir_selects_the_direction_policy_and_rebuilds(registry: ParameterRegistry) -> None:
    vehicle = load_vehicle(REPO / "config" / "bluerov2.yaml")
    assert effect_of(registry, "ALLOC_DIR") is Effect.ALLOCATOR
    assert not registry.set("ALLOC_DIR", 2).ok and not registry.set("ALLOC_DIR", 0.5).ok
    whole = allocator_spec(registry.snapshot(), 6)
    assert whole.direction_policy is DirectionPolicy.WHOLE_WRENCH
    assert registry.set("ALLOC_DIR", 0).ok
    per = allocator_spec(registry.snapshot(), 6)
    assert per.direction_policy is DirectionPolicy.PER_SUBSYSTEM and per != whole
    assert spec_values(per)["ALLOC_DIR"] == 0.0 and spec_values(whole)["ALLOC_DIR"] == 1.0
    # Full surge and sway: the horizontals give 0.646 of it; per subsystem the verticals
    # still give all of theirs (the roll cancellation), with one scale they follow.
    tau = [100.0, 100.0, 0.0, 0.0, 0.0, 0.0]
    per_scales = build_allocator(vehicle, per).allocate(tau).subsystem_scales
    whole_scales = build_allocator(vehicle, whole).allocate(tau).subsystem_scales
    assert per_scales == pytest.approx((0.6456, 1.0), abs=1e-4)
    assert whole_scales == pytest.approx((0.6456, 0.6456), abs=1e-4)


def test_config_key_sets_the_default_of_alloc_dir(tmp_path: Path) -> None:
    path = tmp_path / "d.yaml"
    path.write_text(f"vehicle: {REPO / 'config' / 'bluerov2.yaml'}\n"
                    "allocation: {direction_policy: per_subsystem}\n", encoding="utf-8")
    config = load_service_config(path)
    vehicle = load_vehicle(config.vehicle_path)
    specs = {s.name: s for s in build_specs(config, vehicle)}
    assert specs["ALLOC_DIR"].default == 0 and specs["ALLOC_DIR"].choices == {
        0: "per_subsystem", 1: "whole_wrench"}


def test_config_keys_share_the_parameter_ranges(tmp_path: Path) -> None:
    """A configured value outside its parameter's range is an error, never a silent clamp."""
    from service.config.declare import PARAM_RANGES
    from service.errors import ConfigError

    config = load_service_config(REPO / "config" / "daemon.yaml")
    vehicle = load_vehicle(config.vehicle_path)
    specs = {s.name: s for s in build_specs(config, vehicle)}
    for name, (low, high) in PARAM_RANGES.items():
        assert (specs[name].min_value, specs[name].max_value) == (low, high)
    assert (specs["SUPPLY_V"].min_value, specs["SUPPLY_V"].max_value) == \
        vehicle.curve_table.voltage_range_v
    cases = {
        "failsafe:\n  timeout_s: 30\n": ("failsafe.timeout_s", "[0.1, 3]"),
        "failsafe:\n  timeout_s: 0.05\n": ("failsafe.timeout_s", "[0.1, 3]"),
        "pilot:\n  deadzone: 0.6\n": ("pilot.deadzone", "[0, 0.5]"),
        "output:\n  rate_hz: 250\n": ("output.rate_hz", "[1, 200]"),
    }
    for text, (key, allowed) in cases.items():
        path = tmp_path / "daemon.yaml"
        path.write_text(f"vehicle: {config.vehicle_path}\n{text}")
        with pytest.raises(ConfigError) as info:
            load_service_config(path)
        assert info.value.key == key and allowed in str(info.value), str(info.value)
        assert str(path) in str(info.value)
    # a config built in code is held to the same ranges: the section refuses it when built
    import dataclasses

    from pydantic import ValidationError

    from service.config.daemon_config import FailsafeConfig

    with pytest.raises(ValidationError, match=r"timeout_s\n.*less than or equal to 3"):
        FailsafeConfig(timeout_s=30.0)
    # a thruster bound the parameter range cannot hold names the vehicle file
    weak = dataclasses.replace(vehicle.thrusters[2], f_min_n=-0.5)
    odd = dataclasses.replace(vehicle, thrusters=(*vehicle.thrusters[:2], weak,
                                                  *vehicle.thrusters[3:]))
    with pytest.raises(ConfigError) as info:
        build_specs(config, odd)
    assert info.value.path == vehicle.source and info.value.key == "thrusters[2].f_min_n"
