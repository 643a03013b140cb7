"""Every package's configuration error takes the same arguments in the same order (file, key,
value, reason) and prints the same line."""

from __future__ import annotations

import inspect

import pytest

from allocator.errors import NO_VALUE, VehicleConfigError
from service.errors import ConfigError
from simulator.base.errors import SimConfigError

_KINDS = (ConfigError, SimConfigError, VehicleConfigError)


@pytest.mark.parametrize("kind", _KINDS)
def test_one_argument_order(kind: type[ValueError]) -> None:
    assert list(inspect.signature(kind).parameters) == ["path", "key", "value", "reason"]
    err = kind("config/bluerov2.yaml", "thrusters[2].f_max_n", -3, "must be > 0")
    assert str(err) == "config/bluerov2.yaml: thrusters[2].f_max_n: must be > 0, got -3"
    assert (err.path, err.key, err.value, err.reason) == (  # type: ignore[attr-defined]
        "config/bluerov2.yaml", "thrusters[2].f_max_n", -3, "must be > 0")


@pytest.mark.parametrize("kind", _KINDS)
def test_no_value_shows_no_got(kind: type[ValueError]) -> None:
    err = kind("v.yaml", "<file>", NO_VALUE, "holds no rows")
    assert str(err) == "v.yaml: <file>: holds no rows"
