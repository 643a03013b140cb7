"""The pilot assists' parameters: ``AS_MODE``, the ``AS_*`` gains of `AssistGains` and the
``AS_GUARD*`` thresholds of the oscillation guard (`GuardConfig`)."""

from __future__ import annotations

from service.assist import GUARD_PARAMS, PARAM_IDS, AssistGains, AssistMode, GuardConfig
from service.assist.coupling import BALANCE_MAX
from service.params.effect import Effect
from service.params.registry import ParamSpec

__all__ = ["GAIN_IDS", "GUARD_IDS", "LEARNED_ARM_PARAM", "LEARNED_BALANCE_PARAM",
           "LEARNED_IDS", "MODE_PARAM", "assist_param_specs", "is_assist_param"]

MODE_PARAM = "AS_MODE"
# What the assists learned in flight (service.assist.coupling), kept for the next flight
LEARNED_ARM_PARAM = "AS_LRN_ARM"
LEARNED_BALANCE_PARAM = "AS_LRN_BAL"
LEARNED_IDS = frozenset((LEARNED_ARM_PARAM, LEARNED_BALANCE_PARAM))
GAIN_IDS = frozenset(PARAM_IDS.values())
GUARD_IDS = frozenset(p.param_id for p in GUARD_PARAMS.values())

# What each gain of `AssistGains` does, as a ground station shows it, with its unit last (the
# unit the field's name carries: service/assist/gains.py). A gain missing here falls back to its
# field name; tests/service/test_param_reference.py asks for every one.
_MEANINGS: dict[str, str] = {
    "depth_kp_n_m": "Depth hold: proportional gain, N/m",
    "depth_i_max_n": "Depth hold: bound of the integral term, N",
    "depth_out_max_n": "Depth hold: bound of the loop's output, N",
    "roll_kp_nm_rad": "Roll level: proportional gain, N·m/rad",
    "roll_i_max_nm": "Roll level: bound of the integral term, N·m",
    "roll_out_max_nm": "Roll level: bound of the loop's output, N·m",
    "pitch_kp_nm_rad": "Pitch level: proportional gain, N·m/rad",
    "pitch_i_max_nm": "Pitch level: bound of the integral term, N·m",
    "pitch_out_max_nm": "Pitch level: bound of the loop's output, N·m",
    "yaw_kp_nm_rad": "Heading hold: proportional gain, N·m/rad",
    "yaw_i_max_nm": "Heading hold: bound of the integral term, N·m",
    "yaw_out_max_nm": "Heading hold: bound of the loop's output, N·m",
    "depth_ki_n_ms": "Depth hold: integral gain, N/(m·s)",
    "depth_kd_ns_m": "Depth hold: derivative gain, N·s/m",
    "roll_ki_nm_rads": "Roll level: integral gain, N·m/(rad·s)",
    "roll_kd_nms_rad": "Roll level: derivative gain, N·m·s/rad",
    "pitch_ki_nm_rads": "Pitch level: integral gain, N·m/(rad·s)",
    "pitch_kd_nms_rad": "Pitch level: derivative gain, N·m·s/rad",
    "yaw_ki_nm_rads": "Heading hold: integral gain, N·m/(rad·s)",
    "yaw_kd_nms_rad": "Heading hold: derivative gain, N·m·s/rad",
    "yaw_rate_ff_nms_rad": "Heading: feed-forward of the commanded yaw rate, N·m·s/rad",
    "climb_rate_max_m_s": "Depth hold: climb rate at full up stick (ArduSub's PILOT_SPEED_UP), "
                          "m/s",
    "descent_rate_max_m_s": "Depth hold: descent rate at full down stick, m/s",
    "yaw_rate_max_rad_s": "Heading hold: yaw rate at full yaw stick, rad/s",
    "depth_brake_m_s2": "Depth hold: deceleration of the reference once the throttle returns "
                        "(0: the derivative term alone), m/s²",
    "yaw_brake_rad_s2": "Heading hold: deceleration of the reference once the yaw stick "
                        "returns (0: the derivative term alone), rad/s²",
    "surface_depth_m": "Depth hold: no target shallower than this (ArduSub's SURFACE_DEPTH), m",
    "throttle_band": "Depth hold: throttle within this part of its half travel holds depth, "
                     "fraction",
    "yaw_band": "Heading hold: yaw (and roll, pitch) stick within this holds, fraction",
    "depth_settle_m_s": "Depth hold: captured once the vertical speed is below this, m/s",
    "yaw_settle_rad_s": "Heading hold: captured once the yaw rate is below this, rad/s",
    "settle_timeout_s": "Hold captured at the latest this long after the stick returns, s",
    "tilt_ff": "Cancel the world-vertical part of the pilot's surge and sway force when "
               "tilted (1 all of it, 0 none), fraction",
    "arm_learn_s": "Roll and pitch: forgetting horizon of the horizontal thrusters' height error "
                   "learned in flight and fed forward (0 off), s",
    "arm_max_m": "Roll and pitch: largest height error of the horizontal thrusters believed, m",
}


def assist_param_specs() -> list[ParamSpec]:
    """``AS_MODE``, every gain of :class:`AssistGains` (range 0 .. 10 × the default), what the
    assists learned in flight (``AS_LRN_*``) and every threshold of :class:`GuardConfig` (its
    declared range)."""
    specs = [ParamSpec(MODE_PARAM, int(AssistMode.MANUAL), 0, 19,
                       "Pilot assist mode (ArduSub's numbers): 19 manual, 0 stabilize, "
                       "2 depth hold", choices={int(m): m.label.lower() for m in AssistMode},
                       effect=Effect.ASSIST)]
    for param_id, value in AssistGains().params().items():
        specs.append(ParamSpec(param_id, value, 0.0, max(10.0 * value, 1.0),
                               gain_meaning(param_id), effect=Effect.ASSIST))
    specs.append(ParamSpec(LEARNED_ARM_PARAM, 0.0, -BALANCE_MAX, BALANCE_MAX,
                           "Roll and pitch: the horizontal thrusters' height error learned in "
                           "flight (positive: lower than the vehicle file says), kept for the "
                           "next flight; 0 forgets it, m", effect=Effect.ASSIST))
    specs.append(ParamSpec(LEARNED_BALANCE_PARAM, 0.0, -BALANCE_MAX, BALANCE_MAX,
                           "Heading: the horizontals' reverse thrust error learned in flight "
                           "(positive: stronger in reverse than the vehicle file's curve), "
                           "kept for the next flight; 0 forgets it, fraction",
                           effect=Effect.ASSIST))
    defaults = GuardConfig().params()
    for guard in GUARD_PARAMS.values():
        specs.append(ParamSpec(guard.param_id, defaults[guard.param_id], guard.min_value,
                               guard.max_value, guard.description, integer=guard.integer,
                               choices=guard.choices, effect=Effect.ASSIST))
    return specs


def gain_meaning(param_id: str) -> str:
    """The description of gain ``param_id``: what it does, its unit last; a gain nobody
    described yet is named by its field (see docs/assist.md)."""
    field = next(name for name, p in PARAM_IDS.items() if p == param_id)
    return _MEANINGS.get(field, f"Pilot assist: {field} (see docs/assist.md)")


def is_assist_param(name: str) -> bool:
    """Whether parameter ``name`` belongs to the assists."""
    return name == MODE_PARAM or name in GAIN_IDS or name in GUARD_IDS or name in LEARNED_IDS
