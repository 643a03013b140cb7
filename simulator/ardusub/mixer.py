"""ArduSub's own motor mixer: MANUAL mode's pilot inputs → Motor1..8 PWM (float32, as the C++).

``ArduSub/mode_manual.cpp`` hands the RC inputs' ``norm_input`` to the motor library: roll
(RC 2), pitch (RC 1), yaw (RC 4, times ``ACRO_YAW_P`` / 4.5), throttle (RC 3, bidirectional:
the normalised input itself), forward (RC 5), lateral (RC 6).
``libraries/AP_Motors/AP_Motors6DOF.cpp`` mixes them with the frame's factors:

- VECTORED (``FRAME_CONFIG`` 1, ``output_armed_stabilizing_vectored``): per motor,
  roll·f_r + pitch·f_p + yaw·f_y + throttle·f_t + forward'·f_f + lateral·f_l, where forward'
  is the forward input limited to ±(1 − ``MOT_FV_CPLNG_K``·|throttle|) on the "rear" vectored
  pair of the direction of travel (motors 1, 2 backwards, 3, 4 forwards);
- VECTORED_6DOF (2, ``output_armed_stabilizing_vectored_6dof``): roll/pitch/throttle and
  yaw/forward/lateral sums each normalised by their largest magnitude when above 1;

times ``MOT_n_DIRECTION``, constrained to ±1, then PWM = 1500 + thrust·(``MOT_PWM_MAX`` − 1500)
upward or ·(1500 − ``MOT_PWM_MIN``) downward, truncated to an integer. Disarmed every motor is
at 1500. Other frames are not modelled (their motors stay at 1500). ArduSub's other modes run
attitude controllers; the simulator mixes them as MANUAL.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from simulator.ardusub.joystick import float32
from simulator.ardusub.params import FRAME_VECTORED, FRAME_VECTORED_6DOF

__all__ = ["PilotInputs", "mix_motors"]

NEUTRAL_US = 1500
_ACRO_YAW_P_DEFAULT = 4.5  # ACRO_YAW_P's compiled default: the yaw scale is the ratio to it

# (roll, pitch, yaw, throttle, forward, lateral) factors per motor (setup_motors)
_FACTORS: dict[int, tuple[tuple[float, ...], ...]] = {
    FRAME_VECTORED: (
        (0, 0, 1, 0, -1, 1), (0, 0, -1, 0, -1, -1), (0, 0, -1, 0, 1, 1),
        (0, 0, 1, 0, 1, -1), (1, 0, 0, -1, 0, 0), (-1, 0, 0, -1, 0, 0),
    ),
    FRAME_VECTORED_6DOF: (
        (0, 0, 1, 0, -1, 1), (0, 0, -1, 0, -1, -1), (0, 0, -1, 0, 1, 1),
        (0, 0, 1, 0, 1, -1), (1, -1, 0, -1, 0, 0), (-1, -1, 0, -1, 0, 0),
        (1, 1, 0, -1, 0, 0), (-1, 1, 0, -1, 0, 0),
    ),
}
_COUPLING_DIRECTION = (-1, -1, 1, 1, 0, 0, 0, 0)  # the vectored frame's "rear" pairs


@dataclass(frozen=True)
class PilotInputs:
    """The six normalised inputs the motor library gets, each in [-1, 1]."""

    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    throttle: float = 0.0  # bidirectional: + up
    forward: float = 0.0
    lateral: float = 0.0


# MOT_n_DIRECTION by motor index, formatted once (the mixer runs every physics step)
_DIRECTION_NAMES = tuple(f"MOT_{k}_DIRECTION" for k in range(1, 9))


def _f32_sum(a: float, b: float, c: float) -> float:
    """((a + b) + c) in float32, for float32 terms: 0.0 + a is exact, so two roundings."""
    return float32(float32((0.0 + a) + b) + c)


def _vectored(inputs: Sequence[float], factors: Sequence[Sequence[float]],
              coupling_k: float) -> list[float]:
    roll, pitch, yaw, throttle, forward, lateral = inputs
    # float32 k times the float32 throttle: the double product is exact, so one rounding
    limit = max(0.0, float32(1.0 - float32(float32(coupling_k) * abs(throttle))))
    out = []
    for (f_r, f_p, f_y, f_t, f_f, f_l), direction in zip(factors, _COUPLING_DIRECTION,
                                                         strict=False):
        f_fwd = forward
        if f_fwd != 0.0 and direction != 0 and (f_fwd < 0) == (direction < 0):
            f_fwd = min(max(f_fwd, -limit), limit)
        rpy = _f32_sum(roll * f_r, pitch * f_p, yaw * f_y)
        linear = _f32_sum(throttle * f_t, f_fwd * f_f, lateral * f_l)
        out.append(float32(rpy + linear))
    return out


def _vectored_6dof(inputs: Sequence[float], factors: Sequence[Sequence[float]]) -> list[float]:
    roll, pitch, yaw, throttle, forward, lateral = inputs
    rpt = [_f32_sum(roll * f[0], pitch * f[1], throttle * f[3]) for f in factors]
    yfl = [_f32_sum(yaw * f[2], forward * f[4], lateral * f[5]) for f in factors]
    rpt_max = max(1.0, *(abs(v) for v in rpt))
    yfl_max = max(1.0, *(abs(v) for v in yfl))
    return [float32(float32(a / rpt_max) + float32(b / yfl_max))
            for a, b in zip(rpt, yfl, strict=True)]


def mix_motors(inputs: PilotInputs | None, param: Callable[[str], float],
               frame: int) -> list[int]:
    """PWM (µs) of each motor the frame has (Motor1..), for ``inputs`` (None: disarmed)."""
    factors = _FACTORS.get(frame)
    if factors is None:
        return [NEUTRAL_US] * 8
    if inputs is None:
        return [NEUTRAL_US] * len(factors)
    coupling_k = param("MOT_FV_CPLNG_K") if frame == FRAME_VECTORED else 0.0
    directions = tuple(param(name) for name in _DIRECTION_NAMES[:len(factors)])
    return list(_mix(inputs, frame, param("ACRO_YAW_P"), coupling_k, int(param("MOT_PWM_MIN")),
                     int(param("MOT_PWM_MAX")), directions))


# A pure function of its arguments: the sticks change at the ground station's rate, the mix
# runs at the physics rate, so most mixes repeat the one before.
@functools.lru_cache(maxsize=256)
def _mix(inputs: PilotInputs, frame: int, acro_yaw_p: float, coupling_k: float, pwm_min: int,
         pwm_max: int, directions: tuple[float, ...]) -> tuple[int, ...]:
    up, down = pwm_max - NEUTRAL_US, NEUTRAL_US - pwm_min
    out = []
    for value in _thrusts(inputs, frame, acro_yaw_p, coupling_k, directions):
        pwm = int(float32(NEUTRAL_US + float32(value * (up if value > 0 else down))))
        out.append(min(max(pwm, pwm_min), pwm_max))
    return tuple(out)


def _thrusts(inputs: PilotInputs, frame: int, acro_yaw_p: float, coupling_k: float,
             directions: Sequence[float]) -> list[float]:
    """Each motor's output in [-1, 1], times its direction (float32 values)."""
    factors = _FACTORS[frame]
    yaw_scale = acro_yaw_p / _ACRO_YAW_P_DEFAULT
    # Every factor is -1, 0 or 1, so a float32 input times one is float32 already: rounding
    # each input once is rounding each product, and clamping commutes with the rounding.
    scaled = (float32(inputs.roll), float32(inputs.pitch), float32(inputs.yaw * yaw_scale),
              float32(inputs.throttle), float32(inputs.forward), float32(inputs.lateral))
    if frame == FRAME_VECTORED:
        thrust = _vectored(scaled, factors, coupling_k)
    else:
        thrust = _vectored_6dof(scaled, factors)
    return [min(max(float32(direction * value), -1.0), 1.0)
            for value, direction in zip(thrust, directions, strict=True)]
