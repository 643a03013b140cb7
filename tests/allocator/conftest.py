"""Shared fixtures: the shipped vehicles."""

from __future__ import annotations

from pathlib import Path

import pytest

from allocator import Vehicle, load_vehicle

CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"
STANDARD_YAML = CONFIG_DIR / "bluerov2.yaml"
HEAVY_YAML = CONFIG_DIR / "bluerov2_heavy.yaml"


@pytest.fixture(scope="session")
def standard() -> Vehicle:
    return load_vehicle(STANDARD_YAML)


@pytest.fixture(scope="session")
def heavy() -> Vehicle:
    return load_vehicle(HEAVY_YAML)
