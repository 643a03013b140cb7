"""ArduSub's joystick: MANUAL_CONTROL sticks → RC overrides on channels 1..6, buttons → actions.

As ``ArduSub/joystick.cpp`` (``transform_manual_control_to_rc_override``,
``handle_jsbutton_press``, ``default_js_buttons``) does it, in float32 like the C++:

- gain starts at ``JS_GAIN_DEFAULT`` (within ``JS_GAIN_MIN..JS_GAIN_MAX``); x, y, r are scaled by
  ``0.4·gain`` around 1500, z (0..1000, 500 neutral) by ``0.8·gain·JS_THR_GAIN`` from
  ``1500 − 500·scale``; each value is constrained to 1100..1900 and written as an RC override on
  the channels ArduSub's RCMAP gives them: 1 pitch (trim only), 2 roll (trim only),
  3 throttle (z), 4 yaw (r), 5 forward (x), 6 lateral (y).
- a button acts when pressed (a held button repeats only the functions ArduSub repeats);
  ``BTNn_FUNCTION``, or ``BTNn_SFUNCTION`` while a button with the shift function is held;
  32 buttons (``buttons``, then ``buttons2`` as bits 16..31).

Gain steps (``JS_GAIN_STEPS``), the gain toggle and the roll/pitch trims are modelled; the
vehicle applies arm, disarm and mode changes; every other function (lights, camera mount,
relays, input hold, ...) is counted only.
"""

from __future__ import annotations

import enum
import math
import struct
from collections import Counter
from collections.abc import Callable

__all__ = [
    "DEFAULT_BUTTONS",
    "MAX_BUTTONS",
    "ArduSubMode",
    "ButtonFunction",
    "Joystick",
    "float32",
]

MAX_BUTTONS = 32


class ButtonFunction(enum.IntEnum):
    """``BTNn_FUNCTION`` values (libraries/AP_JSButton/AP_JSButton.h), the ones named here."""

    NONE = 0
    SHIFT = 1
    ARM_TOGGLE = 2
    ARM = 3
    DISARM = 4
    MODE_MANUAL = 5
    MODE_STABILIZE = 6
    MODE_DEPTH_HOLD = 7
    MODE_POSHOLD = 8
    MODE_AUTO = 9
    MODE_CIRCLE = 10
    MODE_GUIDED = 11
    MODE_ACRO = 12
    MODE_SURFTRAK = 13
    MOUNT_CENTER = 21
    MOUNT_TILT_UP = 22
    MOUNT_TILT_DOWN = 23
    CAMERA_TRIGGER = 24
    CAMERA_SOURCE_TOGGLE = 25
    MOUNT_PAN_RIGHT = 26
    MOUNT_PAN_LEFT = 27
    LIGHTS1_CYCLE = 31
    LIGHTS1_BRIGHTER = 32
    LIGHTS1_DIMMER = 33
    LIGHTS2_CYCLE = 34
    LIGHTS2_BRIGHTER = 35
    LIGHTS2_DIMMER = 36
    GAIN_TOGGLE = 41
    GAIN_INC = 42
    GAIN_DEC = 43
    TRIM_ROLL_INC = 44
    TRIM_ROLL_DEC = 45
    TRIM_PITCH_INC = 46
    TRIM_PITCH_DEC = 47
    INPUT_HOLD_SET = 48
    ROLL_PITCH_TOGGLE = 49


class ArduSubMode(enum.IntEnum):
    """ArduSub's flight mode numbers (HEARTBEAT custom_mode; ArduSub/mode.h)."""

    STABILIZE = 0
    ACRO = 1
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    CIRCLE = 7
    SURFACE = 9
    POSHOLD = 16
    MANUAL = 19
    SURFTRAK = 21


B = ButtonFunction
# (function, shifted function) of buttons 0..15 (ArduSub/joystick.cpp default_js_buttons);
# buttons 16..31 default to none
DEFAULT_BUTTONS: tuple[tuple[int, int], ...] = (
    (B.NONE, B.NONE), (B.MODE_MANUAL, B.NONE), (B.MODE_DEPTH_HOLD, B.NONE),
    (B.MODE_STABILIZE, B.NONE), (B.DISARM, B.NONE), (B.SHIFT, B.NONE), (B.ARM, B.NONE),
    (B.MOUNT_CENTER, B.NONE), (B.INPUT_HOLD_SET, B.NONE),
    (B.MOUNT_TILT_DOWN, B.MOUNT_PAN_LEFT), (B.MOUNT_TILT_UP, B.MOUNT_PAN_RIGHT),
    (B.GAIN_INC, B.TRIM_PITCH_DEC), (B.GAIN_DEC, B.TRIM_PITCH_INC),
    (B.LIGHTS1_DIMMER, B.TRIM_ROLL_DEC), (B.LIGHTS1_BRIGHTER, B.TRIM_ROLL_INC), (B.NONE, B.NONE),
)
del B

# functions that act again on every MANUAL_CONTROL while their button is held; the rest act
# only on the press (their C++ branch tests `held`)
_REPEATING = frozenset({
    ButtonFunction.ARM_TOGGLE, ButtonFunction.ARM, ButtonFunction.DISARM,
    ButtonFunction.MODE_MANUAL, ButtonFunction.MODE_STABILIZE, ButtonFunction.MODE_DEPTH_HOLD,
    ButtonFunction.MODE_POSHOLD, ButtonFunction.MODE_AUTO, ButtonFunction.MODE_CIRCLE,
    ButtonFunction.MODE_GUIDED, ButtonFunction.MODE_ACRO, ButtonFunction.MODE_SURFTRAK,
    ButtonFunction.MOUNT_CENTER, ButtonFunction.CAMERA_TRIGGER,
    ButtonFunction.MOUNT_TILT_UP, ButtonFunction.MOUNT_TILT_DOWN,
    ButtonFunction.MOUNT_PAN_RIGHT, ButtonFunction.MOUNT_PAN_LEFT,
    ButtonFunction.TRIM_ROLL_INC, ButtonFunction.TRIM_ROLL_DEC,
    ButtonFunction.TRIM_PITCH_INC, ButtonFunction.TRIM_PITCH_DEC,
})

_TRIM_STEPS = {ButtonFunction.TRIM_ROLL_INC: (1, 0), ButtonFunction.TRIM_ROLL_DEC: (-1, 0),
               ButtonFunction.TRIM_PITCH_INC: (0, 1), ButtonFunction.TRIM_PITCH_DEC: (0, -1)}
_RPY_CENTER = 1500
_OUT_MIN, _OUT_MAX = 1100, 1900
_TRIM_STEP, _TRIM_LIMIT = 10, 200
_FLOAT32 = struct.Struct("<f")
_FLOAT32_PACK, _FLOAT32_UNPACK = _FLOAT32.pack, _FLOAT32.unpack


def float32(value: float) -> float:
    """``value`` rounded to the nearest float32 (the C++ computes in float); ±inf beyond."""
    # a float32 round trip through struct rounds as numpy.float32 does, at a fifth of its cost
    try:
        rounded: float = _FLOAT32_UNPACK(_FLOAT32_PACK(value))[0]
    except OverflowError:
        return math.copysign(math.inf, value)
    return rounded


def _constrain_int16(value: float) -> int:
    # C++ converts the float argument to int16_t (toward zero) before constraining
    return min(max(int(value), _OUT_MIN), _OUT_MAX)


class Joystick:
    """The joystick state of one boot: gain, trims, the buttons held last time."""

    def __init__(self, param: Callable[[str], float]) -> None:
        """``param(name)`` reads a parameter's current value."""
        self._param = param
        self.presses: Counter[int] = Counter()  # presses by button function, kept by reset()
        self.reset()

    def reset(self) -> None:
        """The state of a fresh boot (the press counts are kept)."""
        param = self._param
        self._buttons_prev = 0
        self.roll_trim = 0
        self.pitch_trim = 0
        self._low_gain = False
        steps = max(1, int(param("JS_GAIN_STEPS")))
        low, high, default = (param("JS_GAIN_MIN"), param("JS_GAIN_MAX"),
                              param("JS_GAIN_DEFAULT"))
        if steps == 1 or low - 0.01 < default < high + 0.01:
            gain = min(max(default, low), high)
        else:
            gain = low + (steps // 2 - 1) * (high - low) / (steps - 1)
        self.gain = float32(min(max(gain, 0.1), 1.0))

    def button_events(self, buttons: int) -> list[int]:
        """The functions to act on for this MANUAL_CONTROL's 32 button bits, in button order."""
        functions = [(int(self._param(f"BTN{i}_FUNCTION")), int(self._param(f"BTN{i}_SFUNCTION")))
                     for i in range(MAX_BUTTONS)]
        shift = any(buttons >> i & 1 and functions[i][0] == ButtonFunction.SHIFT
                    for i in range(MAX_BUTTONS))
        events: list[int] = []
        for i in range(MAX_BUTTONS):
            if not buttons >> i & 1:
                continue
            function = functions[i][1] if shift else functions[i][0]
            held = bool(self._buttons_prev >> i & 1)
            if function != ButtonFunction.NONE and (not held or function in _REPEATING):
                events.append(function)
                if not held:
                    self.presses[function] += 1
        self._buttons_prev = buttons
        return events

    def act(self, function: int) -> str | None:
        """Apply a joystick-local function (gain, trims); the STATUSTEXT ArduSub sends, if any."""
        if function in (ButtonFunction.GAIN_INC, ButtonFunction.GAIN_DEC):
            low = min(max(self._param("JS_GAIN_MIN"), 0.10), 0.80)
            high = min(max(self._param("JS_GAIN_MAX"), low), 1.0)
            steps = min(max(int(self._param("JS_GAIN_STEPS")), 1), 10)
            if steps == 1:
                gain = min(max(self._param("JS_GAIN_DEFAULT"), low), high)
            else:
                step = (high - low) / (steps - 1)
                gain = self.gain + (step if function == ButtonFunction.GAIN_INC else -step)
            self.gain = float32(min(max(gain, low), high))
            return f"#Gain is {self.gain * 100:2.0f}%"
        if function == ButtonFunction.GAIN_TOGGLE:
            self._low_gain = not self._low_gain
            self.gain = 0.5 if self._low_gain else 1.0
            return f"#Gain: {self.gain * 100:2.0f}%"
        if function in _TRIM_STEPS:
            d_roll, d_pitch = _TRIM_STEPS[ButtonFunction(function)]
            self.roll_trim = min(max(self.roll_trim + d_roll * _TRIM_STEP, -_TRIM_LIMIT),
                                 _TRIM_LIMIT)
            self.pitch_trim = min(max(self.pitch_trim + d_pitch * _TRIM_STEP, -_TRIM_LIMIT),
                                  _TRIM_LIMIT)
        return None

    def rc_overrides(self, x: int, y: int, z: int, r: int, s: int = 0,
                     t: int = 0) -> dict[int, int]:
        """RC channel (1-based) → override PWM for these sticks at the current gain."""
        rpy_scale = float32(0.4 * self.gain)
        throttle_scale = float32(0.8 * self.gain * self._param("JS_THR_GAIN"))
        throttle_base = int(float32(1500 - float32(500 * throttle_scale)))

        def rpy(value: int, trim: int = 0) -> int:
            return _constrain_int16(float32(float32(value * rpy_scale) + trim + _RPY_CENTER))

        return {
            1: _constrain_int16(s + self.pitch_trim + _RPY_CENTER),
            2: _constrain_int16(t + self.roll_trim + _RPY_CENTER),
            3: _constrain_int16(float32(float32(z * throttle_scale) + throttle_base)),
            4: rpy(r),
            5: rpy(x),
            6: rpy(y),
        }
