"""docs/vehicle-reference.md is what the vehicle file's declarations say today."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from allocator.declare_reference import vehicle_reference

REPO = Path(__file__).resolve().parents[2]


def test_committed_reference_is_fresh() -> None:
    committed = (REPO / "docs" / "vehicle-reference.md").read_text(encoding="utf-8")
    assert committed == vehicle_reference(), "run `make config-reference` and commit the result"


def test_reference_carries_declared_bounds_and_defaults() -> None:
    text = vehicle_reference()
    assert "| `f_max_n` | number | required | (0, inf) |" in text
    assert "| `supply_voltage_v` | number | `16.0` |" in text
    assert "| `neutral_us` | integer | `1500` |" in text
    assert "## `thrusters[]:`" in text and "## `subsystems[]:`" in text


def test_import_allocator_does_not_import_pydantic() -> None:
    # the allocator alone is numpy and PyYAML; pydantic loads with the first vehicle file
    code = ("import sys, allocator; assert 'pydantic' not in sys.modules; "
            "allocator.load_vehicle(sys.argv[1]); assert 'pydantic' in sys.modules")
    subprocess.run([sys.executable, "-c", code, str(REPO / "config" / "bluerov2.yaml")],
                   check=True, cwd=REPO)
