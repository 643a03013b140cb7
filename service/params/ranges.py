"""The ranges of the parameters a daemon-config key seeds, declared once.

`PARAM_RANGES` bounds both the parameter (MAVLink, MQTT) and the configuration key that seeds it
(`service.config.declare` reads it), so the file and the ground station never disagree, and
no configured value is ever clamped silently.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import TYPE_CHECKING

from service.errors import ConfigError
from service.params.effect import Effect
from service.params.registry import ParamSpec

if TYPE_CHECKING:
    from service.config.daemon_config import ServiceConfig

__all__ = ["PARAM_RANGES", "seeded"]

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


def seeded(name: str, config: ServiceConfig, key: str, value: float, text: str,
           effect: Effect, integer: bool = False) -> ParamSpec:
    """The parameter `name` seeded by the config key `key` (its value `value`), refused with a
    `ConfigError` outside `PARAM_RANGES`; a change of it touches `effect`."""
    # service.config.daemon_config refuses these keys outside PARAM_RANGES; a config built in
    # code is held to the same rule here instead of being clamped
    low, high = PARAM_RANGES[name]
    if not low <= value <= high:
        raise ConfigError(config.source, key, value,
                          f"must be in [{low:g}, {high:g}] (the range of parameter {name})")
    return ParamSpec(name, value, low, high, text, integer=integer, effect=effect)
