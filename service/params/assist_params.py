"""The pilot assists' parameters: ``AS_MODE``, the ``AS_*`` gains of `AssistGains` and the
``AS_GUARD*`` thresholds of the oscillation guard (`GuardConfig`)."""

from __future__ import annotations

from service.assist import GUARD_PARAMS, PARAM_IDS, AssistGains, AssistMode, GuardConfig
from service.params.registry import ParamSpec

__all__ = ["GAIN_IDS", "GUARD_IDS", "MODE_PARAM", "assist_param_specs", "is_assist_param"]

MODE_PARAM = "AS_MODE"
GAIN_IDS = frozenset(PARAM_IDS.values())
GUARD_IDS = frozenset(p.param_id for p in GUARD_PARAMS.values())


def assist_param_specs() -> list[ParamSpec]:
    """``AS_MODE``, every gain of :class:`AssistGains` (range 0 .. 10 × the default) and every
    threshold of :class:`GuardConfig` (its declared range)."""
    specs = [ParamSpec(MODE_PARAM, int(AssistMode.MANUAL), 0, 19,
                       "Pilot assist mode (ArduSub's numbers): 19 manual, 0 stabilize, "
                       "2 depth hold", choices={int(m): m.label.lower() for m in AssistMode})]
    for param_id, value in AssistGains().params().items():
        specs.append(ParamSpec(param_id, value, 0.0, max(10.0 * value, 1.0),
                               f"Pilot assist: {_field_of(param_id)} (see docs/assist.md)"))
    defaults = GuardConfig().params()
    for guard in GUARD_PARAMS.values():
        specs.append(ParamSpec(guard.param_id, defaults[guard.param_id], guard.min_value,
                               guard.max_value, guard.description, integer=guard.integer,
                               choices=guard.choices))
    return specs


def _field_of(param_id: str) -> str:
    return next(name for name, p in PARAM_IDS.items() if p == param_id)


def is_assist_param(name: str) -> bool:
    """Whether parameter ``name`` belongs to the assists."""
    return name == MODE_PARAM or name in GAIN_IDS or name in GUARD_IDS
