"""ArduSub's servo outputs 1..16: what each carries, decided by its ``SERVOn_FUNCTION``.

As ``libraries/SRV_Channel`` (``SRV_Channel::output_ch``, ``SRV_Channels::
set_output_pwm_chan_timeout``) and ``AP_ServoRelayEvents::do_set_servo`` do it, every loop:

- RCPassThru (1) and RCIN1..16 (51..66): the RC input's current value, **whatever the arming
  state**; RCIN1..16Scaled (140..155) the same mapped onto the output's ``SERVOn_MIN/TRIM/MAX``.
  After an accepted DO_SET_SERVO the output keeps that value until its RC input moves by more
  than the input's dead zone (``ignore_small_rcin_changes``); a script hold has no effect.
- Motor1..12 (33..40, 82..85): ArduSub's mixer output (1500 disarmed), unless a script hold
  (``set_output_pwm_chan_timeout``) is running on the output: then the script's value, armed
  or not, until the hold expires and the next motor write wins. A motor the frame does not
  have gets no pulse.
- Disabled (0) and every other function: the last value written to it (DO_SET_SERVO, a
  script), held; no pulse (0) before any.

A value of 0 is no pulse. Times are simulation seconds.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence

from simulator.ardusub.params import (
    FUNCTION_RC_PASSTHRU,
    FUNCTION_RCIN1,
    FUNCTION_RCIN1_SCALED,
    SERVO_OUTPUTS,
    motor_of_function,
)
from simulator.ardusub.rc_input import RcInputs

__all__ = ["ServoOutputs", "passthrough_source"]


def passthrough_source(output: int, function: int) -> tuple[int, bool] | None:
    """(RC input, scaled) an output with ``function`` passes through, or None."""
    if function == FUNCTION_RC_PASSTHRU:
        return output, False
    if FUNCTION_RCIN1 <= function < FUNCTION_RCIN1 + 16:
        return function - FUNCTION_RCIN1 + 1, False
    if FUNCTION_RCIN1_SCALED <= function < FUNCTION_RCIN1_SCALED + 16:
        return function - FUNCTION_RCIN1_SCALED + 1, True
    return None


@functools.lru_cache(maxsize=16)
def _routes(functions: tuple[int, ...]) -> tuple[tuple[tuple[int, bool] | None, int | None], ...]:
    """(passthrough source, motor) of each output for its function: a pure table, cached
    because the functions rarely change and the outputs run every physics step."""
    return tuple((passthrough_source(n, f), motor_of_function(f))
                 for n, f in enumerate(functions, start=1))


class ServoOutputs:
    """The 16 outputs of one boot (1-based output numbers)."""

    def __init__(self) -> None:
        self._output_us = [0] * SERVO_OUTPUTS  # SRV_Channel::output_pwm
        self._hold_until_s = [-math.inf] * SERVO_OUTPUTS
        self._ignore_rc = [False] * SERVO_OUTPUTS
        self._previous_rc_us = [0] * SERVO_OUTPUTS

    def held(self, output: int, now_s: float) -> bool:
        """True while a script hold runs on ``output``."""
        return now_s < self._hold_until_s[output - 1]

    def hold(self, output: int, pwm_us: int, until_s: float) -> None:
        """``set_output_pwm_chan_timeout``: force ``pwm_us`` and keep the motors off until then."""
        self._output_us[output - 1] = int(pwm_us)
        self._hold_until_s[output - 1] = until_s

    def set_servo(self, output: int, pwm_us: int, now_s: float) -> None:
        """An accepted DO_SET_SERVO (its function was checked by the caller)."""
        if not self.held(output, now_s):  # a running hold skips unforced writes
            self._output_us[output - 1] = int(pwm_us)
        self._ignore_rc[output - 1] = True

    def update(self, now_s: float, functions: Sequence[int], rc: RcInputs,
               motors_us: Sequence[int], param: Callable[[str], float]) -> None:
        """One output loop: ``functions`` are SERVO1..16_FUNCTION, ``motors_us`` the mixer's."""
        for i, (source, motor) in enumerate(_routes(tuple(functions))):
            if source is not None:
                self._pass_through(i + 1, rc, *source, param)
            elif motor is not None and not now_s < self._hold_until_s[i]:
                self._output_us[i] = motors_us[motor - 1] if motor <= len(motors_us) else 0

    def _pass_through(self, n: int, rc: RcInputs, channel: int, scaled: bool,
                      param: Callable[[str], float]) -> None:
        radio_in = rc.radio_in(channel)
        if scaled and radio_in != 0:
            norm = rc.norm_input(channel)
            trim = param(f"SERVO{n}_TRIM")
            span = param(f"SERVO{n}_MAX") - trim if norm >= 0 else trim - param(f"SERVO{n}_MIN")
            radio_in = int(trim + norm * span)
        i = n - 1
        if not self._ignore_rc[i]:
            self._output_us[i] = radio_in
            self._previous_rc_us[i] = radio_in
        elif abs(radio_in - self._previous_rc_us[i]) > rc.dead_zone(channel):
            self._output_us[i] = radio_in
            self._ignore_rc[i] = False

    def pulse_us(self, output: int) -> int:
        """What ``output`` carries (µs; 0 = no pulse)."""
        return self._output_us[output - 1] if 1 <= output <= SERVO_OUTPUTS else 0
