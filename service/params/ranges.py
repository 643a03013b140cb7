"""A parameter seeded by a daemon-config key, within the range that bounds the key too.

`PARAM_RANGES` (declared with the configuration's seeded keys, `service.config.declare`) bounds
both the parameter (MAVLink, MQTT) and the configuration key that seeds it, so the file and the
ground station never disagree, and no configured value is ever clamped silently.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from service.config.declare import PARAM_RANGES
from service.errors import ConfigError
from service.params.effect import Effect
from service.params.registry import ParamSpec

if TYPE_CHECKING:
    from service.config.daemon_config import ServiceConfig

__all__ = ["seeded"]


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
