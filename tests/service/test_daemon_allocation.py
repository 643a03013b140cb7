"""`rovalloc allocate --config` computes what the daemon's ThrustControl computes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml
from pymavlink.dialects.v20 import common as mavlink2

from allocator import DirectionPolicy, Feasibility, load_vehicle
from service.cli.main import main
from service.config.daemon_config import load_service_config
from service.daemon.allocation_setup import daemon_allocation
from service.daemon.daemon import Daemon
from service.params.registry import ParameterRegistry
from service.params.table import build_specs, make_validator

REPO = Path(__file__).resolve().parents[2]
STICKS = [(0, 1000, 1000, 0), (1000, 1000, 500, 0), (1000, 0, 500, 1000), (-300, 650, 120, -800),
          (0, 0, 500, 0), (20, -20, 510, 0)]


def _write(tmp_path: Path, params: dict[str, float] | None) -> Path:
    config = {"vehicle": str(REPO / "config" / "bluerov2.yaml"),
              "allocation": {"feasibility": "garus", "compensate_coupling": True,
                             "direction_policy": "per_subsystem"},
              "pilot": {"expo": 0.2},
              "arming": {"start_armed": True},
              "parameters": {"file": "params.json"}}
    path = tmp_path / "daemon.yaml"
    path.write_text(yaml.safe_dump(config), encoding="utf-8")
    if params is not None:
        (tmp_path / "params.json").write_text(json.dumps(params), encoding="utf-8")
    return path


def _daemon_control(path: Path) -> Any:
    """The daemon's ThrustControl, built as `rovalloc run` builds it (service.cli.run)."""
    config = load_service_config(path)
    vehicle = load_vehicle(config.vehicle_path)
    registry = ParameterRegistry(build_specs(config, vehicle), config.parameters.file,
                                 validator=make_validator(vehicle))
    control = Daemon(config, vehicle, registry).control
    # start_armed arms once the autopilot preflight passed; there is no autopilot here, and what
    # is compared is the allocation, so the control is armed directly
    control.arming.command(True)
    return control


_GCS = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)  # one sender: its seq advances


def _manual_control(x: int, y: int, z: int, r: int) -> Any:
    """A MANUAL_CONTROL from the ground station (system 255), through pymavlink's codec."""
    data = _GCS.manual_control_encode(1, x, y, z, r, 0).pack(_GCS)
    _GCS.seq = (_GCS.seq + 1) % 256  # what MAVLink.send does after packing
    return mavlink2.MAVLink(None).parse_char(data)


@pytest.mark.parametrize("params", [None, {"SUPPLY_V": 14.0, "ALLOC_DIR": 1, "SCALE_Y": 0.5,
                                           "THR2_FMAX": 30.0, "ALLOC_FEAS": 2,
                                           "THR6_ENABLE": 0, "PILOT_DZ": 0.1}])
def test_allocate_with_the_daemon_config_equals_the_daemons_command(
        tmp_path: Path, params: dict[str, float] | None,
        capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, params)
    control = _daemon_control(path)
    built = daemon_allocation(path)
    if params is None:
        assert built.spec.feasibility is Feasibility.GARUS
        assert built.spec.direction_policy is DirectionPolicy.PER_SUBSYSTEM
    else:
        assert built.spec.feasibility is Feasibility.EXACT and built.spec.supply_voltage_v == 14.0
        assert built.spec.direction_policy is DirectionPolicy.WHOLE_WRENCH
    assert built.spec == control.spec
    for x, y, z, r in STICKS:
        control.on_manual_control(_manual_control(x, y, z, r), None)
        want = control.command
        assert main(["allocate", "--config", str(path), "--json", "--sticks",
                     str(x), str(y), str(z), str(r)]) == 0
        captured = capsys.readouterr()
        doc = json.loads(captured.out)
        assert doc["tau_demanded"] == want.tau_demanded.tolist()
        assert doc["thrust_n"] == want.thrust_n.tolist()
        assert doc["pwm_us"] == want.pwm_us.tolist()
        assert doc["subsystem_scales"] == list(want.subsystem_scales)
        # The same wrench given directly, as a tool user would type it.
        wrench = [repr(v) for v in want.tau_demanded.tolist()]
        assert main(["allocate", "--config", str(path), "--json", "--", *wrench]) == 0
        assert json.loads(capsys.readouterr().out)["pwm_us"] == want.pwm_us.tolist()
    err = captured.err
    assert f"direction {built.spec.direction_policy.value}" in err
    assert f"feasibility {built.spec.feasibility.value}" in err and "coupling on" in err
    assert str(path) in err and "params.json" in err
    if params is not None:
        assert "thrusters disabled 6" in err and '"SUPPLY_V": 14.0' in err


def test_daemon_config_refuses_conflicting_options_and_bad_parameter_files(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, {"ALLOC_DIR": 7})
    assert main(["allocate", "--config", str(path), "1", "0", "0", "0", "0", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(str(tmp_path / "params.json") + ": ALLOC_DIR:") and "7" in err
    path = _write(tmp_path, {})
    assert main(["allocate", "--config", str(path), "--feasibility", "none",
                 "1", "0", "0", "0", "0", "0"]) == 2
    assert "--feasibility" in capsys.readouterr().err
    assert main(["allocate", "--sticks", "0", "0", "500", "0", "--vehicle",
                 str(REPO / "config" / "bluerov2.yaml")]) == 2
    assert "--config" in capsys.readouterr().err
    # Nothing was written next to the parameter file by reading it.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["daemon.yaml", "params.json"]


def test_plain_allocate_names_its_options(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["allocate", "--vehicle", str(REPO / "config" / "bluerov2.yaml"),
                 "--direction-policy", "per_subsystem", "--compensate-coupling", "--json",
                 "100", "100", "0", "0", "0", "0"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["subsystem_scales"] == pytest.approx([0.6456, 1.0], abs=1e-4)
    assert "direction per_subsystem" in captured.err and "coupling on" in captured.err


def test_sticks_with_the_pitch_and_roll_extensions(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    sticks = ["--sticks", "0", "0", "500", "0", "0", "1000"]
    path = _write(tmp_path, None)
    assert main(["allocate", "--config", str(path), "--json", *sticks]) == 0
    doc = json.loads(capsys.readouterr().out)
    # the daemon's gain at start, 0.5 (ArduSub's JS_GAIN_DEFAULT): full roll right, +K 2 N·m
    assert doc["tau_demanded"] == [0.0, 0.0, 0.0, 2.0, 0.0, 0.0]
    path = _write(tmp_path, {"JS_GAIN_DEFAULT": 1.0})  # tuned to full gain: the 4 N·m
    assert main(["allocate", "--config", str(path), "--json", *sticks]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["tau_demanded"] == [0.0, 0.0, 0.0, 4.0, 0.0, 0.0]
    assert doc["tau_achieved"][3] == pytest.approx(4.0, abs=1e-9)
