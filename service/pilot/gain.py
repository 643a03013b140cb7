"""The pilot gain: one factor on the whole stick demand, stepped by joystick buttons.

As ArduSub's joystick does it (``ArduSub/joystick.cpp`` ``init_joystick``,
``handle_jsbutton_press`` ``k_gain_inc`` / ``k_gain_dec``; parameters in
``ArduSub/Parameters.cpp``):

* ``JS_GAIN_DEFAULT`` (0.5, range 0.1..1), ``JS_GAIN_MIN`` (0.25, 0.1..0.8), ``JS_GAIN_MAX``
  (1.0, 0.2..1), ``JS_GAIN_STEPS`` (4, 1..10).
* At start the gain is ``JS_GAIN_DEFAULT`` constrained to [min, max] (when it lies within them,
  or when there is one step); otherwise the step nearest the middle,
  ``min + (steps // 2 − 1)·(max − min)/(steps − 1)``; then constrained to [0.1, 1].
* A step adds or takes ``(max − min)/(steps − 1)`` and is constrained to [min, max]; with one
  step a press goes back to the default. The defaults give 0.25, 0.5, 0.75, 1.0.
* The maximum in force is ``JS_GAIN_MAX`` constrained to [``JS_GAIN_MIN``, 1].

The gain multiplies every DOF of the demanded wrench (ArduSub scales x, y, r by ``0.4·gain``
and z by ``0.8·gain``). The pilot sees it as the STATUSTEXT ``#Gain: 50%`` (`gain_text`):
ArduSub's own wording (its ``k_gain_toggle`` text); QGroundControl reads a text that starts with
``#`` aloud and shows it without the ``#`` (``Vehicle::_handleStatusText``).

A live change of the limits keeps the gain in force, constrained to the new range; a change of
``JS_GAIN_DEFAULT`` sets the gain to it (the value a pilot tuning it asks for now).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

__all__ = [
    "GAIN_DEFAULT",
    "GAIN_MAX",
    "GAIN_MIN",
    "GAIN_PARAMS",
    "GAIN_STEPS",
    "GainLimits",
    "PilotGain",
    "gain_limits_problem",
    "gain_text",
]

GAIN_DEFAULT = "JS_GAIN_DEFAULT"
GAIN_MIN = "JS_GAIN_MIN"
GAIN_MAX = "JS_GAIN_MAX"
GAIN_STEPS = "JS_GAIN_STEPS"
GAIN_PARAMS = (GAIN_DEFAULT, GAIN_MIN, GAIN_MAX, GAIN_STEPS)
_FLOOR, _CEILING = 0.1, 1.0  # init_joystick's final constrain
_NEAR = 0.01  # init_joystick's tolerance on "the default lies within [min, max]"


def _clamp(value: float, low: float, high: float) -> float:
    return low if value < low else high if value > high else value


@dataclass(frozen=True)
class GainLimits:
    """The four gain parameters (fractions of full stick; `steps` a whole number)."""

    default: float = 0.5
    low: float = 0.25
    high: float = 1.0
    steps: int = 4

    @classmethod
    def from_params(cls, values: Mapping[str, float]) -> GainLimits:
        """The limits held in a parameter set."""
        return cls(values[GAIN_DEFAULT], values[GAIN_MIN], values[GAIN_MAX],
                   int(values[GAIN_STEPS]))

    @property
    def high_in_force(self) -> float:
        """``JS_GAIN_MAX`` constrained to [``JS_GAIN_MIN``, 1], as ArduSub uses it."""
        return _clamp(self.high, self.low, _CEILING)

    @property
    def step(self) -> float:
        """One button press (0 with a single step)."""
        return 0.0 if self.steps <= 1 else (self.high_in_force - self.low) / (self.steps - 1)

    def initial(self) -> float:
        """The gain at start (`init_joystick`)."""
        low, high = self.low, self.high_in_force
        if self.steps <= 1 or low - _NEAR < self.default < high + _NEAR:
            gain = _clamp(self.default, low, high)
        else:
            gain = low + (self.steps // 2 - 1) * self.step
        return _clamp(gain, _FLOOR, _CEILING)


def gain_limits_problem(values: Mapping[str, float]) -> str | None:
    """Why a parameter set's gain limits are inconsistent (None: they are not)."""
    if values[GAIN_MIN] > values[GAIN_MAX]:
        return f"{GAIN_MIN} {values[GAIN_MIN]:g} exceeds {GAIN_MAX} {values[GAIN_MAX]:g}"
    return None


def gain_text(gain: float) -> str:
    """The STATUSTEXT a gain change shows, ``#Gain: 75%`` (QGroundControl: "Gain: 75%", read
    aloud)."""
    return f"#Gain: {gain * 100.0:.0f}%"


class PilotGain:
    """The gain in force and the rules that change it; `listeners` hear every change."""

    def __init__(self, limits: GainLimits | None = None) -> None:
        self.limits = limits or GainLimits()
        self.value = self.limits.initial()
        self.listeners: list[Callable[[float], None]] = []

    def step(self, direction: int) -> float:
        """One press: up (`direction` > 0) or down; the new gain. Listeners are told even at a
        limit (ArduSub answers every press)."""
        limits = self.limits
        if limits.steps <= 1:
            gain = limits.default
        else:
            gain = self.value + (limits.step if direction > 0 else -limits.step)
        # rounded to a millionth: 0.25 + 0.25 + 0.25 is 0.75, not 0.7500000000000001
        self.value = round(_clamp(gain, limits.low, limits.high_in_force), 6)
        self._tell()
        return self.value

    def configure(self, limits: GainLimits) -> bool:
        """New limits (a parameter change); returns whether the gain changed."""
        old, previous = self.value, self.limits
        self.limits = limits
        if limits.default != previous.default:
            self.value = limits.initial()
        else:
            self.value = _clamp(self.value, limits.low, limits.high_in_force)
        if self.value == old:
            return False
        self._tell()
        return True

    def _tell(self) -> None:
        for listener in self.listeners:
            listener(self.value)
