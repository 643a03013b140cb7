"""The pilot's gain and joystick buttons in the daemon configuration (`pilot.gain`,
`pilot.buttons`).

`pilot.gain` seeds the parameters ``JS_GAIN_DEFAULT``, ``JS_GAIN_MIN``, ``JS_GAIN_MAX`` and
``JS_GAIN_STEPS`` (ArduSub's names, defaults and ranges; `service.pilot.gain`).
`pilot.buttons` maps MANUAL_CONTROL button numbers (0..31) to the daemon's button functions
(`ButtonFunction`, by default `DEFAULT_BUTTONS`; their presses are `service.pilot.buttons`');
those buttons are the daemon's and never reach the autopilot.
"""

from __future__ import annotations

import enum
from collections.abc import Iterator, Mapping
from typing import Annotated, Any

import pydantic.dataclasses
from pydantic import AfterValidator, BeforeValidator, Field, Strict, model_validator

from service.config.declare import PARAM_RANGES, SECTION, Number, seeded
from service.config.values import Button

__all__ = [
    "DEFAULT_BUTTONS",
    "ButtonFunction",
    "ButtonMap",
    "ButtonMapping",
    "GainConfig",
]

_STEPS_LOW, _STEPS_HIGH = PARAM_RANGES["JS_GAIN_STEPS"]


class ButtonFunction(enum.Enum):
    """What a button of the daemon's does."""

    GAIN_UP = "gain_up"  # pilot gain one step up (ArduSub gain_inc)
    GAIN_DOWN = "gain_down"  # one step down (gain_dec)
    ARM = "arm"  # arm the thrust allocator (and, in script mode, the autopilot)
    DISARM = "disarm"
    MODE_MANUAL = "mode_manual"  # assist modes (AS_MODE)
    MODE_STABILIZE = "mode_stabilize"
    MODE_DEPTH_HOLD = "mode_depth_hold"
    RESERVED = "reserved"  # kept from the autopilot, no action here


class ButtonMapping(Mapping[int, ButtonFunction]):
    """An immutable, hashable button number -> function mapping, in button order (what a frozen
    configuration section holds)."""

    __slots__ = ("_items",)

    def __init__(self, items: Mapping[int, ButtonFunction]) -> None:
        self._items = dict(sorted(items.items()))

    def __getitem__(self, button: int) -> ButtonFunction:
        return self._items[button]

    def __iter__(self) -> Iterator[int]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(tuple(self._items.items()))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Mapping) and dict(self._items) == dict(other)

    def __repr__(self) -> str:
        return f"ButtonMapping({self._items!r})"


# ArduSub's default BTNn_FUNCTION (ArduSub/joystick.cpp default_js_buttons): 1 mode_manual,
# 2 mode_depth_hold, 3 mode_stabilize, 4 disarm, 5 shift, 6 arm, 7 mount_center,
# 8 input_hold_set, 9/10 camera tilt, 11 gain_inc, 12 gain_dec, 13/14 lights1.
# The daemon takes the same buttons for the functions whose effect is now its own (the gain
# and the modes act on the thrust the daemon allocates; ArduSub's would act on a mixer that no
# longer drives the thrusters), so a pilot's joystick does what it did on a stock BlueROV2.
# Arm and disarm stay ArduSub's: in script mode the daemon follows the autopilot's armed bit,
# so one press still arms both. The camera, lights, shift and input hold stay ArduSub's.
DEFAULT_BUTTONS: Mapping[int, ButtonFunction] = ButtonMapping({
    1: ButtonFunction.MODE_MANUAL,
    2: ButtonFunction.MODE_DEPTH_HOLD,
    3: ButtonFunction.MODE_STABILIZE,
    11: ButtonFunction.GAIN_UP,
    12: ButtonFunction.GAIN_DOWN,
})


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
