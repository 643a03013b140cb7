"""The daemon configuration's share of the declaration blocks: its error type and seeded keys.

The value types (`Number`, `Int`, `Flag`, `Text`, `RelativePath`), the section config `SECTION`
and the translation of pydantic's errors are those of every configuration file of the product,
declared in `allocator.declare`; this module re-exports them for the daemon's and the MQTT
sections, raises the daemon's `ConfigError`, and bounds a key that seeds a tunable parameter by
that parameter's range (`PARAM_RANGES`, declared here once: `service.params.ranges` bounds the
parameters with it).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

from pydantic import Field, ValidationError

from allocator.declare import (
    BASE_DIR,
    SECTION,
    Flag,
    Int,
    Number,
    RelativePath,
    Text,
    config_problem,
)
from allocator.errors import NO_VALUE
from service.errors import ConfigError

__all__ = [
    "BASE_DIR",
    "PARAM_RANGES",
    "SECTION",
    "Flag",
    "Int",
    "Number",
    "RelativePath",
    "Text",
    "config_error",
    "seeded",
]

PARAM_RANGES: Mapping[str, tuple[float, float]] = MappingProxyType({
    "PILOT_DZ": (0.0, 0.5),  # seeded by pilot.deadzone
    "PILOT_EXPO": (0.0, 1.0),  # pilot.expo
    # ArduSub's FS_PILOT_TIMEOUT range (ArduSub/Parameters.cpp: 0.1 .. 3 s)
    "FS_TIMEOUT": (0.1, 3.0),  # failsafe.timeout_s
    "FS_HOLD_S": (1.0, 600.0),  # failsafe.hold_s
    "OUT_RATE_HZ": (1.0, 200.0),  # output.rate_hz
    # pilot.gain.*: ArduSub's own ranges (ArduSub/Parameters.cpp)
    "JS_GAIN_DEFAULT": (0.1, 1.0),
    "JS_GAIN_MIN": (0.1, 0.8),
    "JS_GAIN_MAX": (0.2, 1.0),
    "JS_GAIN_STEPS": (1.0, 10.0),
    "BATT_THRESH": (0.1, 2.0),  # battery.threshold_v
    "BATT_STALE": (1.0, 60.0),  # battery.stale_s
})
"""[min, max] of each parameter with a fixed range that a daemon-config key seeds."""


def seeded(param: str, default: float, description: str) -> Any:
    """A key that seeds tunable parameter `param`: bounded by that parameter's range (one source:
    `PARAM_RANGES`), so the file can never hold a value the parameter would clamp."""
    low, high = PARAM_RANGES[param]
    return Field(default, ge=low, le=high, description=f"{description} (seeds {param})",
                 json_schema_extra={"parameter": param})


def config_error(exc: ValidationError, path: str, root: type, prefix: str = "") -> ConfigError:
    """The first of pydantic's errors as the one-line ConfigError naming file, key and value.

    List indices are left out of the key (``pilot.gcs_system_ids``, got the element): the value
    shown names the offending element.
    """
    problem = config_problem(exc, root, prefix=prefix)
    # the daemon's line for a missing key ends "got None" (what the key holds: nothing)
    value = None if problem.value is NO_VALUE else problem.value
    return ConfigError(path, problem.key, value, problem.reason)
