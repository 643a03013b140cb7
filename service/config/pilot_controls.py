"""The pilot's gain and joystick buttons in the daemon configuration (`pilot.gain`,
`pilot.buttons`).

`pilot.gain` seeds the parameters ``JS_GAIN_DEFAULT``, ``JS_GAIN_MIN``, ``JS_GAIN_MAX`` and
``JS_GAIN_STEPS`` (ArduSub's names, defaults and ranges; `service.pilot.gain`).
`pilot.buttons` maps MANUAL_CONTROL button numbers (0..31) to the daemon's button functions
(`service.pilot.buttons`); those buttons are the daemon's and never reach the autopilot.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any

import pydantic.dataclasses
from pydantic import AfterValidator, BeforeValidator, Field, Strict, model_validator

from service.config.declare import SECTION, Number, seeded
from service.config.values import Button
from service.params.ranges import PARAM_RANGES
from service.pilot.buttons import DEFAULT_BUTTONS, ButtonFunction, ButtonMapping

__all__ = ["ButtonMap", "GainConfig"]

_STEPS_LOW, _STEPS_HIGH = PARAM_RANGES["JS_GAIN_STEPS"]


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class GainConfig:
    """Pilot gain (ArduSub's JS_GAIN_*): one factor on the whole stick demand, stepped by the
    gain buttons."""

    default: Number = seeded("JS_GAIN_DEFAULT", 0.5, "gain at start")
    min: Number = seeded("JS_GAIN_MIN", 0.25, "lowest gain a gain button reaches")
    max: Number = seeded("JS_GAIN_MAX", 1.0, "highest gain a gain button reaches")
    steps: Annotated[int, Strict()] = Field(
        default=4, ge=int(_STEPS_LOW), le=int(_STEPS_HIGH),
        description="gain steps from min to max; 1: a gain button goes back to the default "
                    "(seeds JS_GAIN_STEPS)",
        json_schema_extra={"parameter": "JS_GAIN_STEPS"})

    @model_validator(mode="after")
    def _ordered(self) -> GainConfig:
        if self.min > self.max:
            raise ValueError(f"min {self.min:g} exceeds max {self.max:g}")
        return self


def _button_map(value: object) -> object:
    # YAML gives {11: "gain_up"}; the keys are checked here for one plain reason in the error
    if not isinstance(value, Mapping):
        raise ValueError("must be a mapping of button number to function")
    for key in value:
        if isinstance(key, bool) or not isinstance(key, int) or not 0 <= key <= 31:
            raise ValueError("button numbers must be whole numbers 0..31 (MANUAL_CONTROL "
                             "buttons, then buttons2)")
    return value


def _frozen(value: dict[int, ButtonFunction]) -> Mapping[int, ButtonFunction]:
    return ButtonMapping(value)


ButtonMap = Annotated[
    dict[Button, ButtonFunction],
    BeforeValidator(_button_map),
    AfterValidator(_frozen),
]


def default_buttons() -> Any:
    """The default `pilot.buttons` (the field's default factory)."""
    return DEFAULT_BUTTONS
